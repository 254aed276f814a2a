"""Gait phase of one leg from its shoe markers (PP2, HEEL) and the two ASIS markers.

Two event methods (``GaitPhaseParams.method``, ``docs/blocks/gait_phase.md``):

- ``"adaptive_velocity"`` (the default): heel and toe velocity relative to the pelvis against
  thresholds that scale with the walking speed learnt from the last strides (the compiled
  kernel of ``systems/gait_events_step.py``);
- ``"pp2_velocity"``: the paper's method (``docs/method.md``, "Gait phase"). Swing vs stance
  comes from the anterior-posterior velocity of PP2 *relative to the pelvis* (the ASIS
  midpoint), by backward difference over the capture period, with hysteresis, a confirmation
  count and minimum phase durations (``systems/gait_phase_step.py``).

In both, mid-stance onset is when PP2 passes the ASIS midpoint going backwards during early
stance.

Why pelvis-relative velocity: on a treadmill the pelvis stays in place, the stance foot moves
backwards at belt speed (``v_rel ~ -v``) and the swing foot forwards; overground the whole body
progresses, the stance foot is still on the floor (lab velocity ~ 0) but relative to the pelvis
it again moves backwards at walking speed (``v_rel ~ -v``), and the swing foot overtakes the
pelvis (``v_rel > 0``). So the same thresholds work in both worlds. ``velocity_reference="lab"``
uses PP2 alone (treadmill only; it keeps working when the ASIS markers are occluded).

Before the first detected heel strike the phase is unknown: the block reports EARLY_STANCE and
emits no toe-off or mid-stance event, so no stimulation window (toe-off -> heel strike for the TA,
mid-stance -> heel strike for the GS) can open on a guess. The first heel strike synchronises it
(``cycle_index`` becomes 1). At most one partial gait cycle at the start is lost.

Each method's per-step logic is one compiled kernel (numba; ``NUMBA_DISABLE_JIT=1`` runs the same
source as plain Python); this module holds the parameters and the Drake block.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import Context, DiscreteValues, LeafSystem

from systems import gait_events_step
from systems.batch import per_instance, shared
from systems.channels import CONTROL_PERIOD_S
from systems.control_stages import check_offset
from systems.gait_codes import Phase
from systems.gait_phase_step import (
    CYCLE,
    FRAMES_IN_PHASE,
    HEEL_STRIKE,
    INTERNAL,
    MID_STANCE,
    PHASE,
    PREV_POS,
    STATE_SIZE,
    TOE_OFF,
    VEL,
    gait_step,
    gait_step_batch,
    pack_config,
)
from systems.markers import MARKER_PORT_SIZE, check_leg, leg_prefix, marker_index

_VELOCITY_REFERENCES = ("pelvis", "lab")
METHODS: tuple[str, ...] = ("adaptive_velocity", "pp2_velocity")
"""Event detection methods: ``"adaptive_velocity"`` (default: heel and toe velocity relative to
the pelvis against thresholds scaled to the learnt walking speed, ``systems/gait_events_step.py``)
and ``"pp2_velocity"`` (the paper's: PP2's rate of change against fixed thresholds,
``systems/gait_phase_step.py``)."""

# Discrete state layout of group 0 (groups 1..5 hold one output each, see _OUTPUTS): the
# module docstring of systems.gait_phase_step, where the per-step logic lives (compiled).
_OUTPUTS: tuple[tuple[str, int], ...] = (
    ("phase", PHASE),
    ("cycle_index", CYCLE),
    ("toe_off", TOE_OFF),
    ("heel_strike", HEEL_STRIKE),
    ("mid_stance", MID_STANCE),
)
"""Output ports and the state entry each mirrors (entries 0..4, in order: bit ``i`` of
:func:`~systems.gait_phase_step.gait_step`'s change mask is entry ``i``)."""


@dataclass(frozen=True)
class GaitPhaseParams:
    """Parameters of :class:`GaitPhaseEstimator` (the paper leaves all of them open).

    method: event detection method, one of :data:`METHODS`. Default ``"adaptive_velocity"``
        (measured best on the recordings of tests/data, docs/blocks/gait_phase.md);
        ``"pp2_velocity"`` is the paper's method. The parameters below marked (pp2_velocity) or
        (adaptive) apply to that method only; the others to both.
    period_s: capture and update period [s] (the paper: 100 Hz Vicon).
    offset_s: when in each period the update runs [s], in [0, period_s) (the control stage,
        ``systems/control_stages.py``; default 0, the period's start).
    axis: lab axis of the walking direction (0 = X, the lab frame's anterior axis).
    sign: +1 if walking towards +axis, -1 towards -axis.
    velocity_reference: ``"pelvis"`` (PP2 relative to the ASIS midpoint: treadmill and
        overground) or ``"lab"`` (PP2 alone: treadmill only; pp2_velocity only).
    swing_enter_m_s: (pp2_velocity) stance -> swing (toe-off) when the velocity rises above
        this [m/s].
        Default 0.15: the stance foot moves at about -v (-0.7 to -1.2 m/s in the paper), the swing
        foot at up to +2-3 v; 0.15 m/s sits ~10 noise SDs above stance at 0.5 mm marker noise.
    stance_enter_m_s: (pp2_velocity) swing -> stance (heel strike) when the velocity falls
        below this [m/s].
        Default -0.10 (< swing_enter_m_s: the hysteresis band is 0.25 m/s). Negative so the foot
        must already move backwards relative to the pelvis, as it does once on the belt/floor.
    confirm_frames: a threshold crossing counts after this many consecutive samples beyond the
        threshold (default 2: one noisy frame cannot flip the phase; costs one frame of lag).
    min_stance_s: shortest stance [s] (default 0.2; stance lasts >= 0.45 s at 1.2 m/s).
    min_swing_s: shortest swing [s] (default 0.15; swing lasts 0.35-0.5 s in adults).
    smoothing_tau_s: (pp2_velocity) time constant of the first-order low-pass on the velocity [s]
        (``v_f += a (v - v_f)``, ``a = period / (tau + period)``); default 0 = no smoothing, as the
        thresholds sit far from the noise and smoothing adds about ``tau`` of lag.
    max_gap_s: longest marker gap [s] bridged by the backward difference (the difference is
        taken over the gap); after a longer gap the velocity restarts from the next two frames.
    heel_strike_fraction: (adaptive) heel strike when the heel's velocity relative to the pelvis
        falls below this fraction of the learnt walking speed (negative: already moving back).
        Default -0.2: fitted on the twelve recordings of tests/data with reference events
        (``fesdiagram/studies/event_validation.py``; cross-validated by ``benchmarks/events.py
        --cross-validate``, docs/blocks/gait_phase.md): the heel at the marked strike moves back
        at 0.3-1.2 v relative to the pelvis, and crossing -0.2 v 20-30 ms earlier pays for the
        two confirmation frames and the step until the port shows it.
    heel_strike_fraction_pp2: (adaptive) the same where PP2 decides the heel strike (no heel
        marker in the frame: toe-only marker sets, an occluded heel). Default 0.0 (fitted as
        above): PP2 on the forefoot slows down a few milliseconds after the heel (measured on the
        recordings with both markers: 3-5 ms at the same fraction), and toe-only recordings are
        fitted on their own.
    toe_off_fraction: (adaptive) toe-off when PP2's velocity relative to the pelvis rises above
        this fraction of the learnt walking speed ``v``, lowered by the push-off term below.
        Default -0.2 (fitted as above): the marked foot-offs of toe-box markers sit near the toe's
        pelvis-relative velocity zero crossing (Zeni 2008: toe most posterior) give or take
        40 ms (the marker's place on the forefoot).
    push_off_peak_gain: (adaptive) the toe-off threshold is lowered by this times the excess of
        the current stance's peak backward toe speed (low-passed, ``bootstrap_tau_s``) over
        ``v``. A PP2 that is rigid with the rear foot (a virtual PP2 placed from FM1/FM5/heel,
        the walker's) picks up the foot's rotation about the toes as the heel rises: it moves
        back at 1.3-2 v in push-off and still at 0.5-1 v when the toes leave; a marker on the
        toe box stops with the toes (peak about 1.1 v). Learnt in each stance (the peak comes
        60-170 ms before the toe-off, so it costs no look-ahead). Default 1.5 (fitted, as
        above); 0 = a fixed fraction of ``v``.
    toe_off_min_fraction: (adaptive) the toe-off threshold never goes below this fraction of
        ``v`` (default -1.0: a toe moving back faster than the floor is still pushing off: it
        rolls over the toes; the floor moves back at -v relative to the pelvis).
    toe_off_lift_fraction: (adaptive) toe-off also when PP2 rises faster than this fraction of
        ``v`` while it no longer moves back faster than the floor (``toe_off_min_fraction``):
        the toe leaving the floor upwards. Default 0.25 (fitted as above): where the toe marker
        sits decides whether it first moves forward or up at foot-off (at the marked foot offs of
        two toe-only recordings the toe rises at 0.5-0.7 v while still moving back); a PP2
        rigid with the rear foot (the walker's, Qualisys' placed one) rises with the heel while
        it still moves back faster than the floor, which the second condition leaves out. 0 =
        off (the velocity alone, as before issue 25).
    toe_off_lead_s: (adaptive) declare swing this long before the predicted toe-off [s]: when
        the stance has lasted the last strides' stance duration minus the lead, PP2 is behind the
        pelvis and the heel has risen (``heel_rise_m``; so the lead is capped by heel-off). Default
        0 (the paper's behaviour: swing at the detected toe-off). The kinematic toe-off is still
        detected (and learnt from), with no second event.
    heel_rise_m: (adaptive) heel-off for the toe-off lead: the HEEL marker this far above its
        lowest height of the current stance [m] (default 0.01: 20 times the 0.5 mm marker noise;
        the heel rises 150-250 mm by toe-off, so the gate opens well before it).
    toe_off_min_stance_fraction: (adaptive) no toe-off before this fraction of the learnt stance
        duration (heel strike to toe-off, averaged over the last strides; off until one stance is
        learnt). Default 0.7: in steady walking stance durations vary by a few per cent stride
        to stride, and a walk that speeds up from 0.7 to 1.2 m/s shortens its stance to 0.78 of
        the last one; the walker at 0.7 m/s on +-5 deg otherwise passes a late-stance slow-down
        of its stance foot at 55-60 % of the stance for a toe-off (2 in 40 s). 0 = off.
    min_walking_speed_m_s: (adaptive) floor of the walking speed the thresholds scale with
        [m/s] (default 0.1: below it the thresholds would sit inside the marker noise).
    stride_weight: (adaptive) weight of the newest stance in the learnt walking speed and
        stance duration (exponential average over strides; default 0.5: the last 2-3 strides).
    bootstrap_tau_s: (adaptive) time constant of the low-pass on the toe's backward speed whose
        peak stands in for the walking speed until the first stance is complete [s] (default
        0.03: three frames, enough to keep a marker jump from inflating it).
    """

    method: str = "adaptive_velocity"
    period_s: float = CONTROL_PERIOD_S
    offset_s: float = 0.0
    axis: int = 0
    sign: int = 1
    velocity_reference: str = "pelvis"
    swing_enter_m_s: float = 0.15
    stance_enter_m_s: float = -0.10
    confirm_frames: int = 2
    min_stance_s: float = 0.2
    min_swing_s: float = 0.15
    smoothing_tau_s: float = 0.0
    max_gap_s: float = 0.1
    heel_strike_fraction: float = -0.2
    toe_off_fraction: float = -0.2
    toe_off_lead_s: float = 0.0
    min_walking_speed_m_s: float = 0.1
    stride_weight: float = 0.5
    bootstrap_tau_s: float = 0.03
    push_off_peak_gain: float = 1.5
    toe_off_min_fraction: float = -1.0
    heel_rise_m: float = 0.01
    toe_off_min_stance_fraction: float = 0.7
    toe_off_lift_fraction: float = 0.25
    heel_strike_fraction_pp2: float = 0.0

    def __post_init__(self) -> None:
        """Long: one range check per parameter, in field order, each naming the field, its
        value and the allowed range."""
        if self.method not in METHODS:
            raise ValueError(f"method: got {self.method!r}, must be one of {METHODS}")
        if self.method != "pp2_velocity" and self.velocity_reference == "lab":
            raise ValueError(
                f"velocity_reference: got {self.velocity_reference!r} with method "
                f"{self.method!r}; 'lab' needs method 'pp2_velocity'"
            )
        for name in ("heel_strike_fraction", "heel_strike_fraction_pp2", "toe_off_fraction"):
            value = getattr(self, name)
            if not (math.isfinite(value) and -1.0 < value < 1.0):
                raise ValueError(f"{name}: got {value}, must be in (-1, 1) (of walking speed)")
        if not (math.isfinite(self.push_off_peak_gain) and 0.0 <= self.push_off_peak_gain <= 5.0):
            raise ValueError(
                f"push_off_peak_gain: got {self.push_off_peak_gain}, must be in [0, 5]"
            )
        if not (
            math.isfinite(self.toe_off_min_fraction)
            and -3.0 <= self.toe_off_min_fraction <= self.toe_off_fraction
        ):
            raise ValueError(
                f"toe_off_min_fraction: got {self.toe_off_min_fraction}, must be in "
                f"[-3, toe_off_fraction ({self.toe_off_fraction})] (of walking speed)"
            )
        if not (
            math.isfinite(self.toe_off_min_stance_fraction)
            and 0.0 <= self.toe_off_min_stance_fraction <= 0.9
        ):
            raise ValueError(
                f"toe_off_min_stance_fraction: got {self.toe_off_min_stance_fraction}, must be in "
                "[0, 0.9] (of the learnt stance duration)"
            )
        if not (math.isfinite(self.toe_off_lift_fraction)
                and 0.0 <= self.toe_off_lift_fraction <= 2.0):
            raise ValueError(
                f"toe_off_lift_fraction: got {self.toe_off_lift_fraction}, must be in [0, 2] "
                "(of walking speed; 0 = off)"
            )
        if not (math.isfinite(self.heel_rise_m) and 0.0 < self.heel_rise_m <= 0.1):
            raise ValueError(f"heel_rise_m: got {self.heel_rise_m}, must be in (0, 0.1] m")
        if not (math.isfinite(self.toe_off_lead_s) and 0.0 <= self.toe_off_lead_s <= 0.3):
            raise ValueError(f"toe_off_lead_s: got {self.toe_off_lead_s}, must be in [0, 0.3] s")
        if not (
            math.isfinite(self.min_walking_speed_m_s) and 0.0 < self.min_walking_speed_m_s <= 1.0
        ):
            raise ValueError(
                f"min_walking_speed_m_s: got {self.min_walking_speed_m_s}, must be in (0, 1] m/s"
            )
        if not (math.isfinite(self.stride_weight) and 0.0 < self.stride_weight <= 1.0):
            raise ValueError(f"stride_weight: got {self.stride_weight}, must be in (0, 1]")
        if not (math.isfinite(self.bootstrap_tau_s) and 0.0 <= self.bootstrap_tau_s <= 1.0):
            raise ValueError(f"bootstrap_tau_s: got {self.bootstrap_tau_s}, must be in [0, 1] s")
        if not (math.isfinite(self.period_s) and 0.0 < self.period_s <= 0.1):
            raise ValueError(f"period_s: got {self.period_s}, must be in (0, 0.1] s")
        if self.axis not in (0, 1, 2):
            raise ValueError(f"axis: got {self.axis}, must be one of 0, 1, 2 (lab X, Y, Z)")
        if self.sign not in (1, -1):
            raise ValueError(f"sign: got {self.sign}, must be +1 or -1")
        if self.velocity_reference not in _VELOCITY_REFERENCES:
            raise ValueError(
                f"velocity_reference: got {self.velocity_reference!r}, "
                f"must be one of {_VELOCITY_REFERENCES}"
            )
        if not (math.isfinite(self.swing_enter_m_s) and -5.0 < self.swing_enter_m_s < 5.0):
            raise ValueError(f"swing_enter_m_s: got {self.swing_enter_m_s}, must be in (-5, 5) m/s")
        if not (
            math.isfinite(self.stance_enter_m_s) and self.stance_enter_m_s < self.swing_enter_m_s
        ):
            raise ValueError(
                f"stance_enter_m_s: got {self.stance_enter_m_s}, must be finite and "
                f"< swing_enter_m_s ({self.swing_enter_m_s})"
            )
        if not (isinstance(self.confirm_frames, int) and 1 <= self.confirm_frames <= 10):
            raise ValueError(
                f"confirm_frames: got {self.confirm_frames}, must be an int in [1, 10]"
            )
        for name in ("min_stance_s", "min_swing_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and 0.0 <= value <= 2.0):
                raise ValueError(f"{name}: got {value}, must be in [0, 2] s")
        if not (math.isfinite(self.smoothing_tau_s) and 0.0 <= self.smoothing_tau_s <= 1.0):
            raise ValueError(f"smoothing_tau_s: got {self.smoothing_tau_s}, must be in [0, 1] s")
        if not (math.isfinite(self.max_gap_s) and self.period_s <= self.max_gap_s <= 1.0):
            raise ValueError(
                f"max_gap_s: got {self.max_gap_s}, must be in [period_s ({self.period_s}), 1] s"
            )
        check_offset("offset_s", self.offset_s, self.period_s)

    def frames(self, seconds: float) -> int:
        """Number of whole periods in ``seconds`` (rounded, so 0.15 s at 10 ms is 15)."""
        return int(round(seconds / self.period_s))


def adaptive_arrays(params: GaitPhaseParams, leg: str) -> tuple[np.ndarray, np.ndarray]:
    """``(config, layout)`` of the adaptive kernel (:mod:`systems.gait_events_step`) for one
    leg: what :class:`GaitPhaseEstimator` steps with (``method="adaptive_velocity"``)."""
    prefix = leg_prefix(leg)
    a = params.axis
    return gait_events_step.pack_events_config(
        sign=float(params.sign),
        period=params.period_s,
        max_gap=params.frames(params.max_gap_s),
        hs_fraction=params.heel_strike_fraction,
        to_fraction=params.toe_off_fraction,
        confirm_frames=params.confirm_frames,
        min_stance=params.frames(params.min_stance_s),
        min_swing=params.frames(params.min_swing_s),
        lead=params.frames(params.toe_off_lead_s),
        v_min=params.min_walking_speed_m_s,
        stride_weight=params.stride_weight,
        boot_alpha=params.period_s / (params.bootstrap_tau_s + params.period_s),
        peak_gain=params.push_off_peak_gain,
        to_min=params.toe_off_min_fraction,
        heel_rise=params.heel_rise_m,
        min_stance_fraction=params.toe_off_min_stance_fraction,
        to_lift=params.toe_off_lift_fraction,
        hs_fraction_pp2=params.heel_strike_fraction_pp2,
        i_pp2=3 * marker_index(prefix + "PP2") + a,
        i_heel=3 * marker_index(prefix + "HEEL") + a,
        i_lasi=3 * marker_index("LASI") + a,
        i_rasi=3 * marker_index("RASI") + a,
        i_heel_z=3 * marker_index(prefix + "HEEL") + 2,
        i_pp2_z=3 * marker_index(prefix + "PP2") + 2,
        i_ank=3 * marker_index(prefix + "ANK") + a,
        i_ank_z=3 * marker_index(prefix + "ANK") + 2,
    )


def detect_adaptive(params: GaitPhaseParams, leg: str, frames: np.ndarray) -> np.ndarray:
    """:meth:`GaitPhaseEstimator.detect` of the adaptive method without building the block:
    rows (N, 5) of ``phase, cycle_index, toe_off, heel_strike, mid_stance`` as the ports show
    them from ``t_k + period_s``, for ``frames`` (N, 3M), one per period. For parameter sweeps
    (the detector's cross-validation)."""
    if params.method != "adaptive_velocity":
        raise ValueError(f"method: got {params.method!r}, detect_adaptive needs "
                         "'adaptive_velocity'")
    config, layout = adaptive_arrays(params, leg)
    x = np.array(gait_events_step.initial_state())
    frames = np.ascontiguousarray(frames, dtype=np.float64)
    rows = np.empty((len(frames), len(_OUTPUTS)))
    gait_events_step.events_run(x, frames, config, layout, rows)
    return rows


class GaitPhaseEstimator(LeafSystem):
    """Gait phase, cycle count and one-step gait events of one leg.

    Input ``markers`` (3M, m; NaN = occluded). Outputs, all state-backed (discrete, updated
    every ``params.period_s``; each output is its own discrete-state group served by
    ``DeclareStateOutputPort``, so reading one runs no Python), each of size 1:

    - ``phase``: :class:`systems.gait_codes.Phase` code (0 EARLY_STANCE heel strike ->
      mid-stance onset, 1 LATE_STANCE mid-stance -> toe-off, 2 SWING toe-off -> heel strike);
    - ``cycle_index``: heel strikes detected so far (0 before the first one);
    - ``toe_off``, ``heel_strike``, ``mid_stance``: 1 for exactly one step at the detected event.

    A frame where a needed marker is NaN holds the state (no transition, no event); the next
    valid frame differences over the gap. Detection is velocity based, so events come some frames
    after the kinematic event (see ``docs/blocks/gait_phase.md`` for the measured lag).

    ``batch`` = N detectors of this leg in one block (``systems/batch.py``; ports N x 3M and
    N each, instance-major): ``params`` is one :class:`GaitPhaseParams` for all or one per
    instance; they share ``method``, ``period_s`` and ``offset_s`` (one kernel, one periodic
    event).
    """

    def __init__(
        self,
        leg: str,
        params: GaitPhaseParams | Sequence[GaitPhaseParams] = GaitPhaseParams(),
        *,
        batch: int = 1,
        name: str = "",
    ) -> None:
        super().__init__()
        self.leg = check_leg(leg)
        instances = per_instance("params", params, batch, GaitPhaseParams)
        method = shared("method", [p.method for p in instances])
        period = shared("period_s", [p.period_s for p in instances])
        offset = shared("offset_s", [p.offset_s for p in instances])
        self.params = instances[0]
        self.instance_params = tuple(instances)
        self.batch = batch
        self.set_name(name or f"gait_phase_{leg}")
        self._markers = self.DeclareVectorInputPort("markers", batch * MARKER_PORT_SIZE)
        packed = [
            _pp2_velocity(p, leg) if method == "pp2_velocity" else _adaptive(p, leg)
            for p in instances
        ]
        # per instance, stacked (the batch kernel's); instance 0's alone (the one-step kernel's)
        self._configs = np.ascontiguousarray(np.array([c for c, _, _ in packed]))
        self._layouts = np.ascontiguousarray(np.array([lay for _, lay, _ in packed]))
        self._config, self._layout = self._configs[0], self._layouts[0]
        x0 = np.concatenate([x for _, _, x in packed])
        self._size = len(packed[0][2])  # the kernel's state size
        if method == "pp2_velocity":
            self._gait_step, self._gait_step_batch = gait_step, gait_step_batch
        else:
            self._gait_step = gait_events_step.events_step
            self._gait_step_batch = gait_events_step.events_step_batch
        # Group 0: the whole estimator state of every instance, stepped in place by the compiled
        # kernel. Groups 1-5: one per output, mirroring entries PHASE..MID_STANCE of group 0 (the
        # same in both kernels) of every instance, so Drake serves the outputs in C++
        # (DeclareStateOutputPort, no Python callback); they are written only on the steps where
        # one of them changes.
        self._xd = int(self.DeclareDiscreteState(x0))  # int: faster lookups
        self._outputs: list[tuple[int, int]] = []
        for port_name, index in _OUTPUTS:
            group = self.DeclareDiscreteState(np.array(x0[index :: self._size]))
            self.DeclareStateOutputPort(port_name, group)
            self._outputs.append((index, int(group)))
        self.DeclarePeriodicDiscreteUpdateEvent(period, offset, self._update)

    def _update(self, context: Context, discrete_state: DiscreteValues) -> None:
        # ``discrete_state`` starts as a copy of the current state: step group 0 in place with
        # the compiled kernel (pydrake gives a writeable contiguous float64 view of it and a
        # float64 array for the input), then write only the output groups that changed.
        state = discrete_state.get_mutable_value(self._xd)
        changed = self._gait_step_batch(state, self._markers.Eval(context), self._configs,
                                        self._layouts)
        if changed:
            size = self._size
            for bit, (index, group) in enumerate(self._outputs):
                if changed >> bit & 1:
                    discrete_state.get_mutable_value(group)[:] = state[index::size]

    def detect(self, frames: np.ndarray, instance: int = 0) -> np.ndarray:
        """Step a fresh copy of this estimator's initial state (of ``instance``) over ``frames``
        ((N, 3M) marker frames, one per ``period_s``, NaN = occluded) with the same compiled
        kernel as the block; row ``k`` of the result (N, 5) holds the outputs ``phase,
        cycle_index, toe_off, heel_strike, mid_stance`` as the ports show them from
        ``t_k + period_s``.

        For offline evaluation (benchmarks, tests, event reports): the same numbers as stepping
        the block in a diagram, without one."""
        size = self._size
        x0 = self.CreateDefaultContext().get_discrete_state(self._xd).value()
        x = np.array(x0[size * instance : size * (instance + 1)])
        config, layout = self._configs[instance], self._layouts[instance]
        frames = np.ascontiguousarray(frames, dtype=np.float64)
        rows = np.empty((len(frames), len(_OUTPUTS)))
        if self._gait_step is gait_events_step.events_step:  # one compiled loop
            gait_events_step.events_run(x, frames, config, layout, rows)
            return rows
        for k in range(len(frames)):
            self._gait_step(x, frames[k], config, layout)
            rows[k] = x[: len(_OUTPUTS)]
        return rows


def _adaptive(params: GaitPhaseParams, leg: str) -> tuple[np.ndarray, np.ndarray, list[float]]:
    """Config, layout and initial state of the adaptive kernel (systems.gait_events_step)."""
    config, layout = adaptive_arrays(params, leg)
    return config, layout, gait_events_step.initial_state()


def _pp2_velocity(
    params: GaitPhaseParams, leg: str
) -> tuple[np.ndarray, np.ndarray, list[float]]:
    """Config, layout and initial state of the paper's kernel (systems.gait_phase_step)."""
    prefix = leg_prefix(leg)
    a = params.axis
    # The step's constants as the arrays of systems.gait_phase_step (fixed for the run).
    config, layout = pack_config(
        sign=float(params.sign),
        alpha=params.period_s / (params.smoothing_tau_s + params.period_s),
        max_gap=params.frames(params.max_gap_s),
        period=params.period_s,
        swing_enter=params.swing_enter_m_s,
        stance_enter=params.stance_enter_m_s,
        confirm_frames=params.confirm_frames,
        min_stance=params.frames(params.min_stance_s),
        min_swing=params.frames(params.min_swing_s),
        i_pp2=3 * marker_index(prefix + "PP2") + a,
        i_lasi=3 * marker_index("LASI") + a,
        i_rasi=3 * marker_index("RASI") + a,
        use_pelvis=params.velocity_reference == "pelvis",
    )
    x0 = [0.0] * STATE_SIZE
    x0[PHASE] = x0[INTERNAL] = float(Phase.EARLY_STANCE)
    x0[FRAMES_IN_PHASE] = 1e6  # no minimum-duration lockout at start
    x0[PREV_POS] = math.nan
    x0[VEL] = math.nan
    return config, layout, x0
