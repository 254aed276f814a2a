"""FES muscle model: recruitment from pulse width and current, activation dynamics, fatigue.

Per channel (``CHANNELS`` order), all evaluated once per 10 ms tick on numpy arrays of 4:

1. **Recruitment** ``r(pw, I)`` in [0, 1] (Ding et al. 2007's exponential pulse-width scaling,
   normalised to saturate at ``u_max_us``, see :class:`~systems.plant.participant.MuscleParams`).
   Current enters through the charge per pulse: the effective pulse width is
   ``pw * I / I_cal`` (strength-duration trade-off linearised about the calibration current;
   a current of 0 recruits nothing). Frequency is fixed at the calibration frequency (25 Hz):
   this lumped model has no force-frequency relation.
2. **Activation**: a pure electromechanical delay ``d`` then a critically damped second-order
   lag ``tau^2 a'' + 2 tau a' + a = r(t - d)``. With the input held over each tick (zero-order
   hold) the update is exact: the delayed input switches once inside a tick, at ``d mod h``, so
   the tick is two exact matrix-exponential steps, precomputed here.
3. **Fatigue** (Riener & Veltink 1998 fitness state, as in cocofest S7):
   ``dmu/dt = (mu_min - mu) a / T_fat + (1 - mu)(1 - a) / T_rec``, integrated exactly over a tick
   with ``a`` held at its tick mean. Torque ``= max_torque_nm * mu * a``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

from systems.channels import CHANNELS
from systems.plant.participant import MuscleParams, Participant

MAX_DELAY_TICKS = 12
"""Length of the recruitment history kept in state (covers delays up to 0.11 s at 10 ms)."""


def recruitment(pw_us: float, current_ma: float, muscle: MuscleParams) -> float:
    """Recruited fraction (0..1) at a pulse width [us] and current [mA] (module docstring)."""
    if current_ma <= 0.0 or pw_us <= 0.0:
        return 0.0
    pw_eff = pw_us * current_ma / muscle.calibration_current_ma
    pw0 = muscle.model_threshold_us
    if pw_eff <= pw0:
        return 0.0
    tau = muscle.recruitment_tau_us
    norm = 1.0 - math.exp(-(muscle.u_max_us - pw0) / tau)
    return min(1.0, (1.0 - math.exp(-(pw_eff - pw0) / tau)) / norm)


def _lag_matrices(tau: float) -> tuple[np.ndarray, np.ndarray]:
    a = np.array([[0.0, 1.0], [-1.0 / tau**2, -2.0 / tau]])
    b = np.array([0.0, 1.0 / tau**2])
    return a, b


def exact_step(a: np.ndarray, b: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """``(Phi, Gamma)`` with ``x(t+dt) = Phi x(t) + Gamma u`` for ``x' = a x + b u``, u constant."""
    n = a.shape[0]
    aug = np.zeros((n + 1, n + 1))
    aug[:n, :n] = a
    aug[:n, n] = b
    e = expm(aug * dt)
    return e[:n, :n], e[:n, n]


@dataclass(frozen=True)
class MuscleBank:
    """Precomputed per-channel constants and exact update matrices for one tick of ``h`` s."""

    pw0_us: np.ndarray
    tau_us: np.ndarray
    norm: np.ndarray
    cal_ma: np.ndarray
    max_torque_nm: np.ndarray
    delay_ticks: np.ndarray
    """(4,) int: history index ``m`` of the input active at the end of a tick."""
    phi: np.ndarray
    """(4, 2, 2) activation state transition over one tick."""
    g_old: np.ndarray
    """(4, 2) response to the input ``m + 1`` ticks old (active for the first ``delta`` s)."""
    g_new: np.ndarray
    """(4, 2) response to the input ``m`` ticks old (active for the rest of the tick)."""
    sub_c: np.ndarray
    """(4, N, 2) activation at the N sub-step midpoints from the tick-start state."""
    sub_old: np.ndarray
    """(4, N) activation at the sub-step midpoints per unit of the older input."""
    sub_new: np.ndarray
    """(4, N) same for the newer input."""
    fatigue_min: np.ndarray
    fatigue_time_s: np.ndarray
    recovery_time_s: np.ndarray

    def recruit(self, pw_us: np.ndarray, current_ma: np.ndarray) -> np.ndarray:
        """Vectorised :func:`recruitment` over the 4 channels."""
        pw_eff = pw_us * np.maximum(current_ma, 0.0) / self.cal_ma
        x = np.maximum(pw_eff - self.pw0_us, 0.0) / self.tau_us
        return np.minimum(1.0, -np.expm1(-x) * self.norm)


def make_muscle_bank(participant: Participant, period_s: float, num_substeps: int) -> MuscleBank:
    """Constants of the four channels of ``participant`` for ticks of ``period_s``."""
    muscles = [participant.muscle(c) for c in CHANNELS]
    h = period_s
    n = len(muscles)
    phi = np.zeros((n, 2, 2))
    g_old = np.zeros((n, 2))
    g_new = np.zeros((n, 2))
    sub_c = np.zeros((n, num_substeps, 2))
    sub_old = np.zeros((n, num_substeps))
    sub_new = np.zeros((n, num_substeps))
    delay_ticks = np.zeros(n, dtype=int)
    for i, m in enumerate(muscles):
        a, b = _lag_matrices(m.activation_time_constant_s)
        mt = int(math.floor(m.delay_s / h + 1e-12))
        if mt + 1 >= MAX_DELAY_TICKS:
            raise ValueError(
                f"{CHANNELS[i]}.delay_s: got {m.delay_s!r}, must be < {(MAX_DELAY_TICKS - 1) * h}"
            )
        delta = m.delay_s - mt * h
        delay_ticks[i] = mt
        p_d, g_d = exact_step(a, b, delta)
        p_rest, g_rest = exact_step(a, b, h - delta)
        phi[i] = p_rest @ p_d
        g_old[i] = p_rest @ g_d
        g_new[i] = g_rest
        for j in range(num_substeps):
            tj = (j + 0.5) * h / num_substeps
            p_j, _ = exact_step(a, b, tj)
            sub_c[i, j] = p_j[0]
            if tj <= delta:
                sub_old[i, j] = exact_step(a, b, tj)[1][0]
            else:
                p_after, g_after = exact_step(a, b, tj - delta)
                sub_old[i, j] = (p_after @ g_d)[0]
                sub_new[i, j] = g_after[0]
    pw0 = np.array([m.model_threshold_us for m in muscles])
    tau = np.array([m.recruitment_tau_us for m in muscles])
    umax = np.array([m.u_max_us for m in muscles])
    return MuscleBank(
        pw0_us=pw0,
        tau_us=tau,
        norm=1.0 / (1.0 - np.exp(-(umax - pw0) / tau)),
        cal_ma=np.array([m.calibration_current_ma for m in muscles]),
        max_torque_nm=np.array([m.max_torque_nm for m in muscles]),
        delay_ticks=delay_ticks,
        phi=phi,
        g_old=g_old,
        g_new=g_new,
        sub_c=sub_c,
        sub_old=sub_old,
        sub_new=sub_new,
        fatigue_min=np.array([m.fatigue_min for m in muscles]),
        fatigue_time_s=np.array([m.fatigue_time_s for m in muscles]),
        recovery_time_s=np.array([m.recovery_time_s for m in muscles]),
    )


def fatigue_step(
    mu: np.ndarray, a_mean: np.ndarray, bank: MuscleBank, dt: float
) -> np.ndarray:
    """Exact Riener fitness update over ``dt`` with activation held at ``a_mean`` (module doc)."""
    a = np.clip(a_mean, 0.0, 1.0)
    rate = a / bank.fatigue_time_s + (1.0 - a) / bank.recovery_time_s
    target = (bank.fatigue_min * a / bank.fatigue_time_s + (1.0 - a) / bank.recovery_time_s) / rate
    return target + (mu - target) * np.exp(-rate * dt)
