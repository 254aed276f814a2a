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


def piecewise_response(
    a: np.ndarray, b: np.ndarray, delta: float, h: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact ``x(h) = Phi x0 + g_old u_old + g_new u_new`` for ``x' = a x + b u`` when ``u`` is
    ``u_old`` on ``[0, delta)`` and ``u_new`` on ``[delta, h)`` (a delayed zero-order hold)."""
    p_d, g_d = exact_step(a, b, delta)
    p_r, g_r = exact_step(a, b, h - delta)
    return p_r @ p_d, p_r @ g_d, g_r


def activation_system(tau: float) -> tuple[np.ndarray, np.ndarray]:
    """``(A, B)`` of the critically damped lag ``tau^2 a'' + 2 tau a' + a = r``, state (a, a')."""
    return _lag_matrices(tau)


@dataclass(frozen=True)
class MuscleBank:
    """Precomputed per-channel constants and exact one-tick update matrices.

    Per channel ``c`` the tick input is ``s_c = [a, a', r_old, r_new]`` (activation state at the
    tick start and the two delayed recruitment values active during the tick, see the module
    docstring); ``[a, a']_end = transition[c] @ s_c`` and the tick-mean activation is
    ``mean[c] @ s_c``.
    """

    pw0_us: np.ndarray
    tau_us: np.ndarray
    norm: np.ndarray
    cal_ma: np.ndarray
    max_torque_nm: np.ndarray
    delay_ticks: np.ndarray
    """(4,) int: ``m = floor(delay / h)``; ``r_new`` is the input ``m`` ticks old."""
    delay_fraction_s: np.ndarray
    """(4,) ``delay - m h``: when inside the tick the delayed input switches."""
    transition: np.ndarray
    """(4, 2, 4)."""
    mean: np.ndarray
    """(4, 4)."""
    fatigue_min: np.ndarray
    fatigue_time_s: np.ndarray
    recovery_time_s: np.ndarray
    activation_tau_s: np.ndarray

    def recruit(self, pw_us: np.ndarray, current_ma: np.ndarray) -> np.ndarray:
        """Vectorised :func:`recruitment` over the 4 channels."""
        pw_eff = pw_us * np.maximum(current_ma, 0.0) / self.cal_ma
        x = np.maximum(pw_eff - self.pw0_us, 0.0) / self.tau_us
        return np.minimum(1.0, -np.expm1(-x) * self.norm)


def make_muscle_bank(participant: Participant, period_s: float) -> MuscleBank:
    """Constants of the four channels of ``participant`` for ticks of ``period_s``."""
    muscles = [participant.muscle(c) for c in CHANNELS]
    h = period_s
    n = len(muscles)
    transition = np.zeros((n, 2, 4))
    mean = np.zeros((n, 4))
    delay_ticks = np.zeros(n, dtype=int)
    delay_fraction = np.zeros(n)
    for i, m in enumerate(muscles):
        mt = int(math.floor(m.delay_s / h + 1e-12))
        if mt + 1 >= MAX_DELAY_TICKS:
            raise ValueError(
                f"{CHANNELS[i]}.delay_s: got {m.delay_s!r}, must be < {(MAX_DELAY_TICKS - 1) * h}"
            )
        delta = m.delay_s - mt * h
        delay_ticks[i], delay_fraction[i] = mt, delta
        a, b = _lag_matrices(m.activation_time_constant_s)
        phi, g_old, g_new = piecewise_response(a, b, delta, h)
        transition[i] = np.column_stack([phi, g_old, g_new])
        # Integral of a over the tick: augment with q' = a.
        a3 = np.zeros((3, 3))
        a3[:2, :2] = a
        a3[2, 0] = 1.0
        b3 = np.array([b[0], b[1], 0.0])
        phi3, g3_old, g3_new = piecewise_response(a3, b3, delta, h)
        mean[i] = np.array([phi3[2, 0], phi3[2, 1], g3_old[2], g3_new[2]]) / h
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
        delay_fraction_s=delay_fraction,
        transition=transition,
        mean=mean,
        fatigue_min=np.array([m.fatigue_min for m in muscles]),
        fatigue_time_s=np.array([m.fatigue_time_s for m in muscles]),
        recovery_time_s=np.array([m.recovery_time_s for m in muscles]),
        activation_tau_s=np.array([m.activation_time_constant_s for m in muscles]),
    )


def fatigue_step(mu: np.ndarray, a_mean: np.ndarray, bank: MuscleBank, dt: float) -> np.ndarray:
    """Exact Riener fitness update over ``dt`` with activation held at ``a_mean`` (module doc)."""
    a = np.clip(a_mean, 0.0, 1.0)
    rate = a / bank.fatigue_time_s + (1.0 - a) / bank.recovery_time_s
    target = (bank.fatigue_min * a / bank.fatigue_time_s + (1.0 - a) / bank.recovery_time_s) / rate
    return target + (mu - target) * np.exp(-rate * dt)
