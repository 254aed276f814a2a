"""The adaptive gait-event detector's per-step logic, compiled: one capture period of one leg.

:func:`events_step` is the default method (``"adaptive_velocity"``) of
:class:`systems.gait_phase.GaitPhaseEstimator`; ``docs/blocks/gait_phase.md`` states its rules
and why. In short, per leg, from the walking-direction coordinates of PP2 (toe), HEEL and the
ASIS midpoint (pelvis), all relative to the pelvis:

* **heel strike** when the heel's pelvis-relative velocity falls below ``hs_fraction * v_walk``
  (PP2's below ``hs_fraction_pp2 * v_walk`` where the heel marker is missing) while the heel
  (PP2) is ahead of the pelvis, on ``confirm`` consecutive samples;
* **toe-off** when PP2's pelvis-relative velocity rises above
  ``max(to_fraction * v_walk - peak_gain * max(0, peak - v_walk), to_min * v_walk)``, or PP2
  rises faster than ``to_lift * v_walk`` while no longer moving back faster than the floor
  (``to_min * v_walk``), while PP2 is behind the pelvis and the heel has left the floor (its
  pelvis-relative velocity is above -PLATEAU_FRACTION of the walking speed, or it has no
  marker), on ``confirm`` consecutive samples; ``peak`` is this stance's peak low-passed
  backward toe speed (the push-off: a PP2 rigid with the rear foot keeps moving back as the heel
  rises, so its toe-off comes at a lower velocity). With a toe-off lead: also when the stance
  has lasted the predicted stance duration minus the lead, PP2 is behind the pelvis and the heel
  has risen (heel-off: the HEEL marker ``heel_rise`` above its lowest height of this stance, or
  no heel marker); and never before ``min_stance_fraction`` of the learnt stance duration (once
  one stance is learnt). Where the heel marker is missing, the lateral-malleolus marker (ANK)
  stands in for it in both heel-off tests: on the shank's distal end it stays with the flat
  foot, moving back with the floor, and rises and moves forward from heel-off on;
* **mid-stance onset** as in the paper (PP2 passes the ASIS midpoint going backwards);
* ``v_walk``, the walking speed, is learnt: the mean backward speed of the stance toe relative
  to the pelvis over each stance's plateau, averaged over the last strides (before the first
  complete stance: a peak-hold of the low-passed backward toe speed while PP2 is ahead of the
  pelvis, the loading stance). Thresholds are fractions of it (Bruening & Ridge 2014:
  thresholds scaled to walking speed).

No look-ahead: the step at ``t`` reads the markers at ``t`` only. A frame where PP2 or the
pelvis is NaN holds everything (no velocity, no transition, no event); a missing heel falls back
to PP2 for that frame.

Array layouts (built once per estimator by :func:`pack_events_config`):

* ``x`` (:data:`STATE_SIZE`,) float64, advanced in place. Entries 0..4 are the five outputs
  (phase code, heel strikes counted, toe-off / heel-strike / mid-stance flags), the same as the
  ``pp2_velocity`` kernel's (:mod:`systems.gait_phase_step`); then: internal phase code, steps
  since the last kinematic swing/stance transition, synchronised (0/1), last valid pelvis-
  relative PP2 coordinate [m] (NaN until the first) and steps since it, PP2 velocity [m/s]
  (NaN until two valid frames), the same three for the heel, consecutive samples beyond the
  transition threshold, walking speed [m/s] (NaN until learnt), low-passed backward toe speed
  [m/s], sum and count of the current stance's plateau speeds, completed stances, predicted
  stance duration [steps] (NaN until one stance), toe-off declared early in this stance (0/1),
  this stance's peak low-passed backward toe speed [m/s] (0 from each heel strike), lowest heel
  height of this stance [m], last valid PP2 height [m] (NaN until the first), steps since it,
  PP2 vertical velocity [m/s] (NaN until two valid frames), last valid pelvis-relative ANK
  coordinate [m] (NaN until the first), steps since it, ANK velocity [m/s] (NaN until two valid
  frames), lowest ANK height of this stance [m] (NaN from each heel strike until seen);
* ``markers`` (``MARKER_PORT_SIZE``,) float64 [m], NaN = occluded;
* ``config`` (:data:`CONFIG_SIZE`,) float64: walking-direction sign, period [s], longest bridged
  gap [steps], heel-strike and toe-off fractions of the walking speed, confirmation count,
  minimum steps in each internal phase (indexed by ``Phase`` code), those three ``Phase`` codes
  (passed in so numba's on-disk cache cannot hold stale codes), toe-off lead [steps], lowest
  walking speed used for the thresholds [m/s], weight of a new stride in the learnt speed and
  stance duration, low-pass coefficient of the bootstrap toe speed, gain of the push-off peak's
  excess over the walking speed in the toe-off threshold, lowest toe-off threshold [fraction of
  the walking speed], heel rise that counts as heel-off [m], shortest stance before a toe-off
  [fraction of the learnt stance duration], PP2 rise speed that counts as a toe-off [fraction of
  the walking speed; 0 = off], heel-strike fraction where PP2 decides;
* ``layout`` (:data:`LAYOUT_SIZE`,) int64: indices in the marker vector of the
  walking-direction coordinate of the leg's PP2, HEEL, LASI and RASI, then of the leg's HEEL and
  PP2 vertical (Z) coordinates, then the walking-direction and vertical coordinates of its ANK.

The return value is the bit mask of the outputs that changed (bit ``i``: ``x[i]``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from systems.gait_codes import Phase

# State layout; entries 0..4 as in systems.gait_phase_step (the block's outputs).
PHASE = 0
CYCLE = 1
TOE_OFF = 2
HEEL_STRIKE = 3
MID_STANCE = 4
INTERNAL = 5  # kinematic phase code (tracked before synchronisation too)
FRAMES_IN_PHASE = 6  # steps since the last kinematic swing/stance transition
SYNCED = 7  # 1 after the first heel strike
TOE_PREV = 8  # last valid pelvis-relative PP2 coordinate [m]
TOE_GAP = 9  # steps since it
TOE_VEL = 10  # PP2 velocity relative to the pelvis [m/s]; NaN until two valid frames
HEEL_PREV = 11
HEEL_GAP = 12
HEEL_VEL = 13
CONFIRM = 14  # consecutive samples beyond the transition threshold
V_WALK = 15  # learnt walking speed [m/s]; NaN until known
V_BOOT = 16  # low-passed backward toe speed [m/s] (bootstrap of V_WALK)
STANCE_SUM = 17  # sum of this stance's plateau speeds [m/s]
STANCE_COUNT = 18  # their number
STANCES = 19  # completed stances that taught V_WALK
STANCE_PRED = 20  # predicted stance duration [steps]; NaN until one stance
DECLARED = 21  # 1 when this stance's toe-off was declared early (toe-off lead)
PUSH_PEAK = 22  # this stance's peak low-passed backward toe speed [m/s]
HEEL_LOW = 23  # lowest heel height of this stance [m]; NaN from each heel strike until seen
TOE_Z_PREV = 24  # last valid PP2 height [m]
TOE_Z_GAP = 25  # steps since it
TOE_Z_VEL = 26  # PP2 vertical velocity [m/s]; NaN until two valid frames
ANK_PREV = 27  # last valid pelvis-relative lateral-malleolus (ANK) coordinate [m]
ANK_GAP = 28  # steps since it
ANK_VEL = 29  # ANK velocity relative to the pelvis [m/s]; NaN until two valid frames
ANK_LOW = 30  # lowest ANK height of this stance [m]; NaN from each heel strike until seen
STATE_SIZE = 31
NUM_OUTPUTS = 5

# Config layout (float64).
C_SIGN = 0
C_PERIOD = 1
C_MAX_GAP = 2
C_HS_FRACTION = 3
C_TO_FRACTION = 4
C_CONFIRM = 5
C_MIN_FRAMES = 6  # 6..8: minimum steps in each internal phase, indexed by Phase code
C_EARLY = 9
C_LATE = 10
C_SWING = 11
C_LEAD = 12  # toe-off lead [steps]; 0 = off
C_V_MIN = 13  # lowest walking speed used for the thresholds [m/s]
C_STRIDE_WEIGHT = 14  # weight of the newest stride in the learnt speed and stance duration
C_BOOT_ALPHA = 15  # low-pass coefficient of the bootstrap toe speed
C_PEAK_GAIN = 16  # toe-off threshold lowered by this times the push-off peak's excess over v
C_TO_MIN = 17  # lowest toe-off threshold, as a fraction of the walking speed
C_HEEL_RISE = 18  # heel rise above its lowest stance height that counts as heel-off [m]
C_TO_MIN_STANCE = 19  # no toe-off before this fraction of the learnt stance duration
C_TO_LIFT = 20  # toe-off also when PP2 rises faster than this fraction of the speed; 0 = off
C_HS_FRACTION_PP2 = 21  # heel-strike fraction where PP2 decides (no heel marker in the frame)
CONFIG_SIZE = 22

# Layout (int64).
L_PP2 = 0
L_HEEL = 1
L_LASI = 2
L_RASI = 3
L_HEEL_Z = 4
L_PP2_Z = 5
L_ANK = 6
L_ANK_Z = 7
LAYOUT_SIZE = 8

PLATEAU_FRACTION = 0.5
"""A stance sample counts towards the learnt walking speed when the toe moves backwards at more
than this fraction of the current estimate (the stance plateau, not the loading or push-off)."""

START_FRAMES = 1e6
"""Steps-in-phase value of the initial state: no transition seen yet (no minimum-duration lockout,
and the toe-off rule's position gate is off so a start in swing locks on)."""

_EARLY = int(Phase.EARLY_STANCE)
_LATE = int(Phase.LATE_STANCE)
_SWING = int(Phase.SWING)


def pack_events_config(
    *,
    sign: float,
    period: float,
    max_gap: int,
    hs_fraction: float,
    to_fraction: float,
    confirm_frames: int,
    min_stance: int,
    min_swing: int,
    lead: int,
    v_min: float,
    stride_weight: float,
    boot_alpha: float,
    peak_gain: float,
    to_min: float,
    heel_rise: float,
    min_stance_fraction: float,
    to_lift: float,
    hs_fraction_pp2: float,
    i_pp2: int,
    i_heel: int,
    i_lasi: int,
    i_rasi: int,
    i_heel_z: int,
    i_pp2_z: int,
    i_ank: int,
    i_ank_z: int,
) -> tuple[np.ndarray, np.ndarray]:
    """``(config, layout)`` arrays of the module docstring (step counts are whole numbers)."""
    min_frames = [0.0] * 3
    min_frames[_EARLY] = float(min_stance)
    min_frames[_LATE] = float(min_stance)
    min_frames[_SWING] = float(min_swing)
    config = np.array(
        [
            float(sign), float(period), float(max_gap), float(hs_fraction), float(to_fraction),
            float(confirm_frames), *min_frames, float(_EARLY), float(_LATE), float(_SWING),
            float(lead), float(v_min), float(stride_weight), float(boot_alpha),
            float(peak_gain), float(to_min), float(heel_rise), float(min_stance_fraction),
            float(to_lift), float(hs_fraction_pp2),
        ]
    )
    layout = np.array([i_pp2, i_heel, i_lasi, i_rasi, i_heel_z, i_pp2_z, i_ank, i_ank_z],
                      dtype=np.int64)
    return config, layout


def initial_state() -> list[float]:
    """The detector's state before the first frame (unknown phase, nothing learnt)."""
    x = [0.0] * STATE_SIZE
    x[PHASE] = x[INTERNAL] = float(_EARLY)
    x[FRAMES_IN_PHASE] = START_FRAMES  # no transition yet
    for i in (TOE_PREV, TOE_VEL, HEEL_PREV, HEEL_VEL, V_WALK, V_BOOT, STANCE_PRED, HEEL_LOW,
              TOE_Z_PREV, TOE_Z_VEL, ANK_PREV, ANK_VEL, ANK_LOW):
        x[i] = math.nan
    return x


@njit(cache=True)
def _velocity(x: np.ndarray, pos: float, i_prev: int, i_gap: int, i_vel: int,
              max_gap: float, period: float) -> None:
    """Backward difference of ``pos`` over the gap since the last valid sample, into
    ``x[i_vel]`` (NaN for a NaN sample or after a gap longer than ``max_gap`` steps)."""
    if math.isnan(pos):
        x[i_gap] += 1.0
        x[i_vel] = math.nan
        return
    gap = x[i_gap] + 1.0
    prev = x[i_prev]
    x[i_prev] = pos
    x[i_gap] = 0.0
    if math.isnan(prev) or gap > max_gap:
        x[i_vel] = math.nan
    else:
        x[i_vel] = (pos - prev) / (gap * period)


@njit(cache=True)
def _learn_stance(x: np.ndarray, config: np.ndarray) -> None:
    """At a kinematic toe-off: fold this stance's plateau speed and duration into the learnt
    walking speed and stance duration, and reset the stance's sums."""
    w = config[C_STRIDE_WEIGHT]
    if x[STANCE_COUNT] >= 5.0:
        mean = x[STANCE_SUM] / x[STANCE_COUNT]
        if x[STANCES] < 0.5 or math.isnan(x[V_WALK]):
            x[V_WALK] = mean
        else:
            x[V_WALK] += w * (mean - x[V_WALK])
        x[STANCES] += 1.0
    if x[SYNCED] > 0.5:  # a stance that began at a detected heel strike: its duration is known
        d = x[FRAMES_IN_PHASE]
        x[STANCE_PRED] = d if math.isnan(x[STANCE_PRED]) else x[STANCE_PRED] + w * (
            d - x[STANCE_PRED]
        )
    x[STANCE_SUM] = 0.0
    x[STANCE_COUNT] = 0.0


@njit(cache=True)
def _advance(x: np.ndarray, toe: float, heel: float, lasi: float, rasi: float,
             heel_z: float, toe_z: float, ank: float, ank_z: float, config: np.ndarray) -> None:
    """The step after the events were cleared and the phase counter advanced.

    Long: the adaptive method's phase machine in one compiled function: every transition reads the
    same few state entries, in the gait cycle's order, and a step stays one call.
    """
    sign = config[C_SIGN]
    period = config[C_PERIOD]
    max_gap = config[C_MAX_GAP]
    pelvis = 0.5 * (lasi + rasi)  # NaN if either ASIS is occluded
    toe_rel = sign * (toe - pelvis)  # PP2 ahead of the pelvis > 0
    heel_rel = sign * (heel - pelvis)
    if math.isnan(toe_rel):  # hold: no velocity, no transition, no event
        x[TOE_GAP] += 1.0
        x[HEEL_GAP] += 1.0
        x[TOE_Z_GAP] += 1.0
        x[ANK_GAP] += 1.0
        return
    _velocity(x, toe_rel, TOE_PREV, TOE_GAP, TOE_VEL, max_gap, period)
    _velocity(x, heel_rel, HEEL_PREV, HEEL_GAP, HEEL_VEL, max_gap, period)
    _velocity(x, toe_z, TOE_Z_PREV, TOE_Z_GAP, TOE_Z_VEL, max_gap, period)
    _velocity(x, sign * (ank - pelvis), ANK_PREV, ANK_GAP, ANK_VEL, max_gap, period)
    v_toe = x[TOE_VEL]
    if math.isnan(v_toe):
        return  # first frame after a long gap: hold until the velocity restarts

    # Walking speed: bootstrap peak-hold until a stance has taught it, plateau sums meanwhile.
    back = -v_toe
    boot = x[V_BOOT]
    boot = back if math.isnan(boot) else boot + config[C_BOOT_ALPHA] * (back - boot)
    x[V_BOOT] = boot
    # (only while PP2 is ahead of the pelvis: the loading stance, foot flat; behind it the
    # heel rises and the foot turns about the toes, and PP2 moves back up to twice as fast)
    if (
        x[STANCES] < 0.5 and boot > 0.0 and toe_rel > 0.0
        and (math.isnan(x[V_WALK]) or boot > x[V_WALK])
    ):
        x[V_WALK] = boot
    v_walk = x[V_WALK]
    internal = int(x[INTERNAL])
    swing_f = config[C_SWING]
    in_swing = internal == int(swing_f)
    if not in_swing and not (boot <= x[PUSH_PEAK]):
        x[PUSH_PEAK] = boot
    if not in_swing and not (heel_z >= x[HEEL_LOW]) and not math.isnan(heel_z):
        x[HEEL_LOW] = heel_z
    if not in_swing and not (ank_z >= x[ANK_LOW]) and not math.isnan(ank_z):
        x[ANK_LOW] = ank_z
    # Heel-off, for the toe-off's heel gate and the lead: the heel marker's velocity and rise,
    # or where it is missing the ankle marker's (NaN where neither is seen: the gates open).
    off_vel, rise = x[HEEL_VEL], heel_z - x[HEEL_LOW]
    if math.isnan(off_vel) and math.isnan(heel_z):
        off_vel, rise = x[ANK_VEL], ank_z - x[ANK_LOW]
    if not in_swing and not math.isnan(v_walk) and back > PLATEAU_FRACTION * v_walk:
        x[STANCE_SUM] += back
        x[STANCE_COUNT] += 1.0
    # until a walking speed is known (a start in swing) the thresholds scale with the floor
    scale = config[C_V_MIN] if math.isnan(v_walk) else max(v_walk, config[C_V_MIN])

    early_f, late_f = config[C_EARLY], config[C_LATE]
    synced = x[SYNCED] > 0.5
    if in_swing:
        # heel strike: the heel (PP2 without a heel marker) decelerates to the floor's speed
        # relative to the pelvis, ahead of the pelvis
        v_hs, rel_hs, fraction = x[HEEL_VEL], heel_rel, config[C_HS_FRACTION]
        if math.isnan(v_hs):  # (the toe slows down a few ms after the heel: its own fraction)
            v_hs, rel_hs, fraction = v_toe, toe_rel, config[C_HS_FRACTION_PP2]
        beyond = v_hs < fraction * scale and rel_hs > 0.0
    else:
        # toe-off: the toe leaves the floor's speed, behind the pelvis (before the first
        # transition the start may be mid-swing, toe ahead: the velocity alone decides)
        excess = x[PUSH_PEAK] - scale
        excess = excess if excess > 0.0 else 0.0
        thr = config[C_TO_FRACTION] * scale - config[C_PEAK_GAIN] * excess
        floor = config[C_TO_MIN] * scale
        thr = thr if thr > floor else floor
        # (or the toe lifts off the floor faster than the set share of the walking speed, once
        # it no longer moves back faster than the floor: a PP2 rigid with the rear foot rises
        # with the heel while the foot still rolls over the toes)
        lift = config[C_TO_LIFT]
        lifting = lift > 0.0 and x[TOE_Z_VEL] > lift * scale and v_toe > floor
        beyond = (
            (v_toe > thr or lifting)
            and (toe_rel < 0.0 or x[FRAMES_IN_PHASE] >= START_FRAMES)
            # the heel has left the floor (no longer moving back with it; without a heel marker
            # the ankle marker tells, without either the gate is open); so a slow-down of the
            # stance foot in mid-stance is not a toe-off
            and not (off_vel <= -PLATEAU_FRACTION * scale)
            # and the stance has lasted the learnt share of the last strides' stances (no
            # toe-off in the first half of a stance, whatever the foot does)
            and not (x[FRAMES_IN_PHASE] < config[C_TO_MIN_STANCE] * x[STANCE_PRED])
        )
    x[CONFIRM] = x[CONFIRM] + 1.0 if beyond else 0.0
    locked = x[FRAMES_IN_PHASE] < config[C_MIN_FRAMES + internal]
    if x[CONFIRM] >= config[C_CONFIRM] and not locked:
        x[CONFIRM] = 0.0
        if in_swing:  # heel strike
            x[FRAMES_IN_PHASE] = 0.0
            x[INTERNAL] = early_f
            x[SYNCED] = 1.0
            x[CYCLE] += 1.0
            x[HEEL_STRIKE] = 1.0
            x[DECLARED] = 0.0
            x[PUSH_PEAK] = 0.0
            x[HEEL_LOW] = math.nan
            x[ANK_LOW] = math.nan
            x[STANCE_SUM] = 0.0
            x[STANCE_COUNT] = 0.0
        else:  # toe-off (from late stance, or early stance if mid-stance was missed)
            _learn_stance(x, config)
            x[FRAMES_IN_PHASE] = 0.0
            x[INTERNAL] = swing_f
            if synced and x[DECLARED] < 0.5:
                x[TOE_OFF] = 1.0
            x[DECLARED] = 0.0
    elif not in_swing:
        mid = internal == int(early_f) and toe_rel <= 0.0 and v_toe < 0.0
        if mid:  # mid-stance onset: PP2 passes the pelvis going backwards
            x[INTERNAL] = late_f
            if synced and x[DECLARED] < 0.5:
                x[MID_STANCE] = 1.0
        lead = config[C_LEAD]
        pred = x[STANCE_PRED]
        if (
            not mid  # one event per step: an anticipated toe-off waits for the next one
            and lead > 0.0 and synced and x[DECLARED] < 0.5 and not math.isnan(pred)
            and x[FRAMES_IN_PHASE] >= pred - lead and toe_rel < 0.0
            # heel-off: the heel (without a heel marker, the ankle) has risen above its lowest
            # height of this stance (or neither has a marker)
            and not (rise < config[C_HEEL_RISE])
        ):
            x[DECLARED] = 1.0  # toe-off anticipated: swing declared before the foot leaves
            x[TOE_OFF] = 1.0
    if x[SYNCED] > 0.5:
        x[PHASE] = swing_f if x[DECLARED] > 0.5 else x[INTERNAL]
    else:
        x[PHASE] = early_f


@njit("int64(float64[::1], float64[::1], float64[::1], int64[::1])", cache=True)
def events_step(
    x: np.ndarray, markers: np.ndarray, config: np.ndarray, layout: np.ndarray
) -> int:
    """Advance the detector state ``x`` by one capture period, in place, from ``markers``;
    return the bit mask of the outputs (``x[0..4]``) that changed.

    A frame where PP2 or either ASIS is NaN holds the state (no transition, no event); the
    events of the previous step are cleared either way.
    """
    old0, old1, old2, old3, old4 = x[PHASE], x[CYCLE], x[TOE_OFF], x[HEEL_STRIKE], x[MID_STANCE]
    x[TOE_OFF] = 0.0
    x[HEEL_STRIKE] = 0.0
    x[MID_STANCE] = 0.0
    x[FRAMES_IN_PHASE] += 1.0
    _advance(x, markers[layout[L_PP2]], markers[layout[L_HEEL]], markers[layout[L_LASI]],
             markers[layout[L_RASI]], markers[layout[L_HEEL_Z]], markers[layout[L_PP2_Z]],
             markers[layout[L_ANK]], markers[layout[L_ANK_Z]], config)
    mask = 0
    if x[PHASE] != old0:
        mask |= 1
    if x[CYCLE] != old1:
        mask |= 2
    if x[TOE_OFF] != old2:
        mask |= 4
    if x[HEEL_STRIKE] != old3:
        mask |= 8
    if x[MID_STANCE] != old4:
        mask |= 16
    return mask


@njit("void(float64[::1], float64[:, ::1], float64[::1], int64[::1], float64[:, ::1])", cache=True)
def events_run(
    x: np.ndarray, frames: np.ndarray, config: np.ndarray, layout: np.ndarray, rows: np.ndarray
) -> None:
    """:func:`events_step` over ``frames`` ((N, ``MARKER_PORT_SIZE``), one per period) from state
    ``x`` (advanced in place); row ``k`` of ``rows`` ((N, :data:`NUM_OUTPUTS`)) gets the outputs
    after step ``k``.

    The offline run of the same kernel, in one compiled loop (the estimator's ``detect``, the
    event benchmarks and the cross-validation's parameter sweeps)."""
    for k in range(frames.shape[0]):
        events_step(x, frames[k], config, layout)
        for i in range(NUM_OUTPUTS):
            rows[k, i] = x[i]


@njit("int64(float64[::1], float64[::1], float64[:, ::1], int64[:, ::1])", cache=True)
def events_step_batch(
    x: np.ndarray, markers: np.ndarray, config: np.ndarray, layout: np.ndarray
) -> int:
    """:func:`events_step` for each of N detectors (one leg each): instance ``i`` advances its state
    ``x[STATE_SIZE i:STATE_SIZE (i + 1)]`` from its markers (``markers[k i:k i + k]``, ``k``
    the marker layout's size, ``markers.shape[0] // N``) with its ``config[i]`` and
    ``layout[i]``; returns the bit mask of the outputs that changed in any instance."""
    batch = config.shape[0]
    k = markers.shape[0] // batch
    mask = 0
    for i in range(batch):
        mask |= events_step(
            x[STATE_SIZE * i : STATE_SIZE * i + STATE_SIZE], markers[k * i : k * i + k],
            config[i], layout[i],
        )
    return mask
