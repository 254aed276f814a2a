"""Simulated experiments of the walker's response to assistance (``docs/plant.md``, "Response
to assistance"): the experiments ``fesdiagram validate`` reports in its "Response to
assistance" section and the mechanism tests run.

Each steps a :class:`~systems.plant.walker_core.WalkerCore` (the tick the Drake system calls)
with stimulation timed from the walker's own gait phase, as an ideal gait-event detector
would: the TA trapezoid over swing (reference foot off to heel strike), the foot-drop GS
trapezoid from mid-stance (30 % of the cycle) to heel strike, 0.1 s ramps ending at the
predicted heel strike, at 25 mA; the plateaus are the protocol's (``systems/trapezoid.py``:
``u_thr + (u_max - u_thr) / 2`` for TA, ``u_thr + 10 us`` for GS). Whether a cycle of a leg is
stimulated is decided at its heel strike, as the protocol's gate does.

* :func:`constant_assist`: the TA trapezoid on every stride of the right leg for a while, then
  catch strides without it (adaptation and after-effect, Noel et al. 2009).
* :func:`random_perturbations`: GS foot drop on a random fraction ``p`` of each leg's cycles
  (the same draws for every ``p``: a cycle perturbed at ``p`` is perturbed at every larger
  ``p``), the protocol's design (Scheidt et al. 2001).
* :func:`superposition`: the isometric torque of stimulation at rest and on top of voluntary
  effort (Kooistra et al. 2007; Langzam et al. 2007), on the walker's muscle at a dynamometer.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from systems.channels import CHANNELS
from systems.plant import walker_kernel as kernel
from systems.plant.dynamometer import IsometricMuscle
from systems.plant.participant import Participant
from systems.plant.walker import Treadmill, WalkerOptions, make_walker_core
from systems.plant.walker_core import WalkerCore
from systems.trapezoid import TrapezoidConfig, paper_peak_us

MID_STANCE = 0.3
"""Cycle phase at which the foot-drop GS trapezoid starts (the gait-phase FSM's mid-stance)."""
CURRENT_MA = 25.0
"""Stimulation current of every pulse [mA] (the paper's)."""
LEGS = (kernel.LEFT, kernel.RIGHT)


@dataclass(frozen=True)
class Stride:
    """One gait cycle of one leg, read at the heel strike that ends it."""

    leg: int
    end_s: float
    """Time of that heel strike [s]."""
    ta: bool
    gs: bool
    """Whether the leg's TA / GS was stimulated in this cycle."""
    mtc_m: float
    """Lowest true clearance in 20-80 % of the swing after the toe lifted [m] (NaN: none)."""
    hip_deg: float
    knee_deg: float
    ankle_deg: float
    """Mean joint angles over the swing [deg]."""
    ta_voluntary: float
    """Mean voluntary activation of the leg's TA over the swing (0..1 of the maximal voluntary
    dorsiflexion torque)."""
    contribution_m: float
    """The participant's own contribution to clearance after this heel strike's update [m]
    (< 0: slacking)."""
    impedance_level: int
    toe_contact: bool


def _trapezoid(tau_s: float, left_s: float, peak_us: float) -> float:
    """Pulse width [us] ``tau_s`` into a window with ``left_s`` to its predicted end."""
    ramp_up, ramp_down = TrapezoidConfig.ramp_up_s, TrapezoidConfig.ramp_down_s
    return peak_us * max(0.0, min(1.0, tau_s / ramp_up, left_s / ramp_down))


def walk_strides(
    core: WalkerCore,
    seconds: float,
    plan: Callable[[int, int], tuple[bool, bool]],
) -> list[Stride]:
    """Walk ``seconds`` and return every complete cycle of both legs. ``plan(leg, cycle)`` says
    at the start of that leg's ``cycle``-th cycle (0 = the first after the start) whether its
    TA and its GS are stimulated."""
    p = core.participant
    fo, t_stride, h = core.ref.foot_off, core.stride_time_s, core.h
    ta_peak = [paper_peak_us(p.muscle(f"ta_{s}").u_thr_us, p.muscle(f"ta_{s}").u_max_us)
               for s in ("left", "right")]
    gs_peak = [min(p.muscle(f"gs_{s}").u_thr_us + TrapezoidConfig.gs_peak_above_thr_us,
                   p.muscle(f"gs_{s}").u_max_us) for s in ("left", "right")]
    x = core.initial_state()
    cycle = [0, 0]
    doing = [plan(leg, 0) for leg in LEGS]
    acc = [_Swing() for _ in LEGS]
    out: list[Stride] = []
    stim = np.zeros(8)
    for k in range(round(seconds / h)):
        phi = x[kernel.I_PHI]
        stim[:4] = 0.0
        stim[4:] = CURRENT_MA
        for leg, phase in zip(LEGS, ((phi + 0.5) % 1.0, phi), strict=True):
            left_s = (1.0 - phase) * t_stride
            ta, gs = doing[leg]
            if ta and phase >= fo:
                stim[kernel.LEG_CHANNELS[leg][0]] = _trapezoid((phase - fo) * t_stride, left_s,
                                                               ta_peak[leg])
            if gs and phase >= MID_STANCE:
                stim[kernel.LEG_CHANNELS[leg][1]] = _trapezoid(
                    (phase - MID_STANCE) * t_stride, left_s, gs_peak[leg])
        core.step(x, stim)
        for leg in LEGS:
            if x[kernel.O_EVENTS + 3 * leg] > 0.5:  # heel strike: the cycle is done
                out.append(acc[leg].stride(x, leg, (k + 1) * h, doing[leg]))
                acc[leg] = _Swing()
                cycle[leg] += 1
                doing[leg] = plan(leg, cycle[leg])
            elif x[kernel.O_EVENTS + 3 * leg + 2] > 0.5:  # swing, after the toe lifted
                acc[leg].add(x, leg, core.ref.foot_off)
    # the first cycle of each leg began at t = 0 in mid-cycle (left) or at its heel strike
    # with the walker's adaptation at rest: keep every full cycle after it
    first = {leg: min((s.end_s for s in out if s.leg == leg), default=0.0) for leg in LEGS}
    return [s for s in out if s.end_s > first[s.leg]]


class _Swing:
    """Accumulates one swing's samples (after the toe lifted)."""

    def __init__(self) -> None:
        self.n = 0
        self.mtc = math.inf
        self.angles = np.zeros(3)
        self.ta = 0.0
        self.contact = False

    def add(self, x: np.ndarray, leg: int, foot_off: float) -> None:
        phase = (x[kernel.I_PHI] + (0.5 if leg == kernel.LEFT else 0.0)) % 1.0
        sw = (phase - foot_off) / (1.0 - foot_off)
        if kernel.MTC_SEARCH[0] <= sw <= kernel.MTC_SEARCH[1]:
            self.mtc = min(self.mtc, float(x[kernel.O_CLEAR + leg]))
        self.angles += x[kernel.O_ANGLES + 3 * leg : kernel.O_ANGLES + 3 * leg + 3]
        self.ta += x[kernel.I_VOL + kernel.LEG_CHANNELS[leg][0]]
        self.contact |= bool(x[kernel.O_CONTACT + leg] > 0.5)
        self.n += 1

    def stride(self, x: np.ndarray, leg: int, end_s: float, doing: tuple[bool, bool]) -> Stride:
        n = max(self.n, 1)
        hip, knee, ankle = (self.angles / n).tolist() if self.n else (math.nan,) * 3
        return Stride(
            leg=leg, end_s=end_s, ta=doing[0], gs=doing[1],
            mtc_m=self.mtc if math.isfinite(self.mtc) else math.nan,
            hip_deg=hip, knee_deg=knee, ankle_deg=ankle,
            ta_voluntary=self.ta / n if self.n else math.nan,
            contribution_m=float(x[kernel.I_REG + leg]),
            impedance_level=int(x[kernel.I_LEVEL + leg]),
            toe_contact=self.contact,
        )


def _core(participant: Participant, speed_m_s: float, slope_deg: float, seed: int) -> WalkerCore:
    return make_walker_core(participant, Treadmill(speed_m_s, slope_deg), seed=seed,
                            options=WalkerOptions(marker_noise_m=0.0))


@dataclass(frozen=True)
class AssistWalk:
    """:func:`constant_assist`'s walk: the right leg's strides and the phases' limits [s]."""

    strides: list[Stride]
    assist_from_s: float
    assist_until_s: float

    def phase(self, name: str) -> list[Stride]:
        """The right leg's strides ``"baseline"`` (before), ``"assist"`` (the TA on every
        stride) or ``"catch"`` (after, without it), in order."""
        right = [s for s in self.strides if s.leg == kernel.RIGHT]
        if name == "assist":
            return [s for s in right if s.ta]
        if name == "baseline":
            return [s for s in right if not s.ta and s.end_s <= self.assist_from_s]
        if name == "catch":
            return [s for s in right if not s.ta and s.end_s > self.assist_until_s]
        raise ValueError(f"name: got {name!r}, allowed values are baseline, assist, catch")


def constant_assist(
    participant: Participant,
    *,
    speed_m_s: float = 1.2,
    slope_deg: float = 0.0,
    baseline_s: float = 30.0,
    assist_s: float = 180.0,
    catch_s: float = 60.0,
    seed: int = 1,
) -> AssistWalk:
    """Walk ``baseline_s`` unstimulated, then ``assist_s`` with the right TA's open-loop
    trapezoid on every stride, then ``catch_s`` without it."""
    core = _core(participant, speed_m_s, slope_deg, seed)
    t_stride = core.stride_time_s
    first = math.ceil(baseline_s / t_stride)
    last = first + math.ceil(assist_s / t_stride)

    def plan(leg: int, cycle: int) -> tuple[bool, bool]:
        return leg == kernel.RIGHT and first <= cycle < last, False

    strides = walk_strides(core, baseline_s + assist_s + catch_s, plan)
    right = [s for s in strides if s.leg == kernel.RIGHT]
    on = [s.end_s for s in right if s.ta]
    return AssistWalk(strides, on[0] - t_stride if on else baseline_s,
                      on[-1] if on else baseline_s)


def random_perturbations(
    participant: Participant,
    probabilities: Sequence[float],
    *,
    speed_m_s: float = 1.2,
    slope_deg: float = 0.0,
    seconds: float = 180.0,
    seed: int = 1,
) -> dict[float, list[Stride]]:
    """Per probability ``p`` the strides of a walk with the foot-drop GS on each leg's cycle
    drawn with probability ``p`` (the same walker seed and the same draws for every ``p``)."""
    draws = np.random.default_rng([seed, participant.seed, 0xFD]).random((2, 4096))
    out = {}
    for p in probabilities:
        core = _core(participant, speed_m_s, slope_deg, seed)
        out[float(p)] = walk_strides(
            core, seconds, lambda leg, cycle, p=p: (False, bool(draws[leg, cycle % 4096] < p))
        )
    return out


@dataclass(frozen=True)
class Superposition:
    """Isometric torque of one channel's stimulation on top of voluntary effort."""

    channel: str
    pulse_width_us: float
    efforts: tuple[float, ...]
    """Voluntary effort, fraction of the muscle group's maximal voluntary torque."""
    total_nm: tuple[float, ...]
    """Torque with stimulation at each effort [N*m]."""
    voluntary_nm: tuple[float, ...]
    """Torque of the effort alone [N*m]."""
    maximum_nm: float
    """The muscle group's maximal voluntary torque [N*m]."""

    @property
    def superimposed_nm(self) -> tuple[float, ...]:
        """What the stimulation adds at each effort [N*m]."""
        return tuple(t - v for t, v in zip(self.total_nm, self.voluntary_nm, strict=True))

    @property
    def relative(self) -> tuple[float, ...]:
        """The superimposed torque relative to the evoked torque at rest."""
        rest = self.superimposed_nm[0]
        return tuple(s / rest for s in self.superimposed_nm)


def superposition(
    participant: Participant,
    *,
    channel: str = "ta_right",
    efforts: Sequence[float] = (0.0, 0.2, 0.5, 0.8),
    pulse_width_us: float | None = None,
    burst_s: float = 1.0,
) -> Superposition:
    """The isometric torque at the end of a ``burst_s`` burst at ``pulse_width_us`` (default
    the channel's ``u_max_us``; 25 Hz, 25 mA) on a fresh muscle, at rest and on top of each
    voluntary effort (the first of ``efforts`` must be 0: at rest)."""
    if channel not in CHANNELS:
        raise ValueError(f"channel: got {channel!r}, allowed channels are {CHANNELS}")
    if not efforts or efforts[0] != 0.0:
        raise ValueError(f"efforts: got {tuple(efforts)!r}, the first must be 0 (at rest)")
    pw = participant.muscle(channel).u_max_us if pulse_width_us is None else pulse_width_us
    totals, voluntary = [], []
    for effort in efforts:
        muscle = IsometricMuscle(participant, channel, noise_nm=0.0, seed=0)
        r = muscle.recruitment(pw, CURRENT_MA)
        for _ in range(round(burst_s / muscle.period_s)):
            muscle.step(r)
        totals.append(muscle.torque_nm(float(effort)))
        voluntary.append(muscle.voluntary_max_nm * float(effort))
    return Superposition(channel, float(pw), tuple(float(e) for e in efforts), tuple(totals),
                         tuple(voluntary), muscle.voluntary_max_nm)
