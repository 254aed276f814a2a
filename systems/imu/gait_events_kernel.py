"""The IMU gait-event detector's per-sample logic, compiled with numba: heel strike, toe-off and
foot flat of one foot from its gyroscope's sagittal angular velocity.

:func:`events_tick` consumes one control tick's K samples of every instance; the rules and why
are in ``docs/blocks/imu_gait_events.md`` and :mod:`systems.imu.gait_events`. In short, with
``w`` the shoe's sagittal angular velocity (about the shoe's y axis, ``> 0`` toe down) [rad/s]:

* **toe-off** (in stance, once it has lasted ``min_stance``): the push-off's toe-down rotation
  peaks (``w > push_rate`` on ``push_samples`` samples, risen from ``w <= push_rate`` after the
  lockout, arms it, ``peak`` its running maximum) and the rate falls to ``to_drop * peak``;
  or, failing that (the peak hidden by lost samples, a start mid-swing), at the first sample
  of the swing's toe-up rotation (``w < -swing_rate``);
* **heel strike** (in swing, once it has lasted ``min_swing`` and the swing's toe-up rotation
  ``w < -swing_rate`` has been seen, ``swing_peak`` its most negative value): the rate rises
  back through ``hs_fraction * |swing_peak|`` (the foot slap's toe-down rotation beginning);
* a swing that has found no heel strike after ``max_swing`` samples (a toe-up rotation too
  weak to see, lost samples) ends without an event: the phase goes back to early stance, so no
  swing window stays open through a stance;
* **foot flat** (the ``mid_stance`` event, in early stance): ``|w| < flat_rate`` on
  ``flat_samples`` consecutive samples, once the foot slap has been seen (``w > flat_rate``
  since the heel strike) or ``flat_wait`` samples have passed.

The phase machine is the marker detector's (``systems/gait_events_step.py``): entries 0..4 of
the state are the same five outputs (phase code, heel strikes counted, toe-off / heel-strike /
mid-stance flags); before the first heel strike the phase is EARLY_STANCE and no toe-off or
mid-stance is emitted (lock-on). Entry 5, the sixth output, says whether the sensor is there:
1 unless more than ``max_gap`` samples in a row are lost (the supervisor's gait validity of
the leg, as the gait markers' for the marker detector). A lost sample (NaN) decides nothing;
more than ``max_gap`` lost samples in a row forget the push-off peak and the foot-flat count,
so no event is made of a signal seen on both sides of a gap.

Array layouts:

* ``x`` (N * :data:`STATE_SIZE`) float64, advanced in place (offsets below);
* ``imu`` (N * K * 6) float64: per instance K samples ``[f (3) m/s^2, w (3) rad/s]``, sensor
  frame, oldest first (the ``ImuSensor`` layout); NaN = lost;
* ``config`` (N, :data:`CONFIG_SIZE`) float64, offsets ``C_*``: the shoe's y axis in the
  sensor frame (3; the mount's rotation's second row), the thresholds, the durations in
  samples and the three ``Phase`` codes (passed in so numba's on-disk cache cannot hold stale
  codes).

Returns the bit mask of the outputs that changed in any instance (bit ``i``: ``x[i]``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from systems.gait_codes import Phase
from systems.gait_events_step import CYCLE, HEEL_STRIKE, MID_STANCE, PHASE, TOE_OFF

# State layout: entries 0..4 the marker kernel's (the block's outputs), then
SEEN = 5  # 0/1: no more than max_gap lost samples at the tick's end (the sensor is there)
INTERNAL = 6  # kinematic phase code (tracked before lock-on too)
SINCE = 7  # samples since the last heel strike or toe-off
SYNCED = 8  # 1 after the first heel strike
GAP = 9  # consecutive lost samples
PEAK = 10  # this stance's push-off peak [rad/s]; 0 until w > push_rate
SWING_PEAK = 11  # this swing's most negative rate [rad/s]; 0 until w < -swing_rate
SLAP = 12  # 1 once w > flat_rate since the heel strike
FLAT = 13  # consecutive samples with |w| < flat_rate
PUSH = 14  # samples of this stance with w > push_rate
LOW = 15  # 1 once w <= push_rate was seen in this stance after its lockout (a push-off rises)
STATE_SIZE = 16
NUM_OUTPUTS = 6

# Config layout (float64).
C_AXIS = 0  # 0..2: the shoe's y axis in the sensor frame
C_PUSH_RATE = 3  # [rad/s] toe-down rate that arms the push-off peak
C_TO_DROP = 4  # toe-off when the rate falls to this fraction of the push-off peak
C_SWING_RATE = 5  # [rad/s] toe-up rate that shows a swing
C_HS_FRACTION = 6  # heel strike when the rate rises through this fraction of |swing peak|
C_FLAT_RATE = 7  # [rad/s] |w| below this is a flat foot
C_FLAT_SAMPLES = 8  # consecutive flat samples that make a foot flat
C_FLAT_WAIT = 9  # samples after a heel strike after which a foot flat needs no foot slap
C_MIN_STANCE = 10  # samples
C_MIN_SWING = 11  # samples
C_MAX_GAP = 12  # lost samples in a row beyond which the push-off and foot flat are forgotten
C_EARLY = 13
C_LATE = 14
C_SWING = 15
C_MAX_SWING = 16  # samples: a swing with no heel strike by then ends, without an event
C_PUSH_SAMPLES = 17  # samples above push_rate before a push-off peak counts
CONFIG_SIZE = 18

START_SAMPLES = 1e6
"""``SINCE`` before any transition: no minimum-duration lockout at the start."""
SAMPLE_SIZE = 6


def pack_config(
    *, axis: np.ndarray, push_rate: float, to_drop: float, swing_rate: float,
    hs_fraction: float, flat_rate: float, flat_samples: int, flat_wait: int, min_stance: int,
    min_swing: int, max_gap: int, max_swing: int, push_samples: int,
) -> np.ndarray:
    """One instance's ``config`` row (module docstring)."""
    return np.array([
        *(float(a) for a in axis), float(push_rate), float(to_drop), float(swing_rate),
        float(hs_fraction), float(flat_rate), float(flat_samples), float(flat_wait),
        float(min_stance), float(min_swing), float(max_gap), float(Phase.EARLY_STANCE),
        float(Phase.LATE_STANCE), float(Phase.SWING), float(max_swing), float(push_samples),
    ])


def initial_state() -> list[float]:
    """The detector's state before the first sample (unknown phase, nothing seen)."""
    x = [0.0] * STATE_SIZE
    x[PHASE] = x[INTERNAL] = float(Phase.EARLY_STANCE)
    x[SINCE] = START_SAMPLES
    x[SEEN] = 1.0  # nothing lost yet
    return x


@njit(cache=True)
def _to_stance(x: np.ndarray, early: float, slap: float) -> None:
    """Back to early stance: a heel strike (``slap`` 0: the foot slap is to come) or a swing
    that found none (``slap`` 1)."""
    x[INTERNAL] = early
    x[SINCE] = 0.0
    x[PEAK] = 0.0
    x[PUSH] = 0.0
    x[LOW] = 0.0
    x[SLAP] = slap
    x[FLAT] = 0.0


@njit(cache=True)
def _heel_strike(x: np.ndarray, early: float) -> None:
    _to_stance(x, early, 0.0)
    x[SYNCED] = 1.0
    x[CYCLE] += 1.0
    x[HEEL_STRIKE] = 1.0


@njit(cache=True)
def _toe_off(x: np.ndarray, swing: float, w: float, swing_rate: float) -> None:
    x[INTERNAL] = swing
    x[SINCE] = 0.0
    x[SWING_PEAK] = w if w < -swing_rate else 0.0
    x[PEAK] = 0.0
    x[PUSH] = 0.0
    x[LOW] = 0.0
    if x[SYNCED] > 0.5:
        x[TOE_OFF] = 1.0


@njit(cache=True)
def _sample(x: np.ndarray, w: float, c: np.ndarray) -> None:
    """One sample's rate ``w`` [rad/s] (NaN: lost)."""
    if math.isnan(w):
        x[GAP] += 1.0
        x[FLAT] = 0.0
        if x[GAP] > c[C_MAX_GAP]:
            x[PEAK] = 0.0
            x[PUSH] = 0.0
        return
    x[GAP] = 0.0
    x[SINCE] += 1.0
    early, swing, swing_rate = c[C_EARLY], c[C_SWING], c[C_SWING_RATE]
    if x[INTERNAL] == swing:
        if w < -swing_rate and w < x[SWING_PEAK]:
            x[SWING_PEAK] = w
        if (x[SWING_PEAK] < 0.0 and x[SINCE] >= c[C_MIN_SWING]
                and w >= -c[C_HS_FRACTION] * x[SWING_PEAK]):
            _heel_strike(x, early)
        elif x[SINCE] >= c[C_MAX_SWING]:  # no heel strike seen: not a swing (no event)
            _to_stance(x, early, 1.0)
        return
    if x[INTERNAL] == early:  # foot flat: the mid-stance event
        flat_rate = c[C_FLAT_RATE]
        if w > flat_rate:
            x[SLAP] = 1.0
        x[FLAT] = x[FLAT] + 1.0 if abs(w) < flat_rate else 0.0
        if x[FLAT] >= c[C_FLAT_SAMPLES] and (x[SLAP] > 0.5 or x[SINCE] >= c[C_FLAT_WAIT]):
            x[INTERNAL] = c[C_LATE]
            if x[SYNCED] > 0.5:
                x[MID_STANCE] = 1.0
            return
    if x[SINCE] < c[C_MIN_STANCE]:
        return
    if w <= c[C_PUSH_RATE]:
        x[LOW] = 1.0
    elif x[LOW] > 0.5:  # a push-off rises from a slower foot: not the tail of a foot slap
        x[PUSH] += 1.0
        if w > x[PEAK]:
            x[PEAK] = w
    pushed = x[PEAK] > 0.0 and x[PUSH] >= c[C_PUSH_SAMPLES]
    if (pushed and w <= c[C_TO_DROP] * x[PEAK]) or w < -swing_rate:
        _toe_off(x, swing, w, swing_rate)


@njit("int64(float64[::1], float64[::1], float64[:, ::1])", cache=True)
def events_tick(x: np.ndarray, imu: np.ndarray, config: np.ndarray) -> int:
    """Advance every instance's state by one tick of K samples (module docstring), in place;
    return the bit mask of the outputs that changed in any instance."""
    batch = config.shape[0]
    k = imu.shape[0] // (batch * SAMPLE_SIZE)
    mask = 0
    for i in range(batch):
        s = x[STATE_SIZE * i : STATE_SIZE * (i + 1)]
        c = config[i]
        old = s[:NUM_OUTPUTS].copy()
        s[TOE_OFF] = 0.0
        s[HEEL_STRIKE] = 0.0
        s[MID_STANCE] = 0.0
        for j in range(k):
            base = SAMPLE_SIZE * (k * i + j) + 3
            w = c[C_AXIS] * imu[base] + c[C_AXIS + 1] * imu[base + 1] + c[C_AXIS + 2] * imu[
                base + 2]
            _sample(s, w, c)
        s[PHASE] = s[INTERNAL] if s[SYNCED] > 0.5 else c[C_EARLY]
        s[SEEN] = 1.0 if s[GAP] <= c[C_MAX_GAP] else 0.0
        for b in range(NUM_OUTPUTS):
            if s[b] != old[b]:
                mask |= 1 << b
    return mask


@njit("void(float64[::1], float64[::1], float64[:, ::1], int64, float64[:, ::1])", cache=True)
def events_run(x: np.ndarray, imu: np.ndarray, config: np.ndarray, ticks: int,
               rows: np.ndarray) -> None:
    """:func:`events_tick` of one instance (``config`` (1, C)) over ``ticks`` ticks of
    ``imu`` (ticks * K * 6, tick-major); row ``j`` of ``rows`` ((ticks, :data:`NUM_OUTPUTS`))
    gets the outputs after tick ``j``. The offline run (tests, benchmarks)."""
    per_tick = imu.shape[0] // ticks
    for j in range(ticks):
        events_tick(x, imu[per_tick * j : per_tick * (j + 1)], config)
        for b in range(NUM_OUTPUTS):
            rows[j, b] = x[b]
