"""The gait phase estimator's per-step logic, compiled: one capture period of one leg.

:func:`gait_step` is the one place the estimator's rules of :mod:`systems.gait_phase` live
(that module and ``docs/blocks/gait_phase.md`` state them): position along the walking
direction, backward-difference velocity over gaps, hysteresis with confirmation count and
minimum phase durations, mid-stance onset, synchronisation at the first heel strike, and the
one-step events. It is a numba ``njit`` kernel, cached on disk after the first compilation, so
the estimator's update costs one port read, one compiled call and, on the few steps where an
output changes, the writes of those output groups. ``NUMBA_DISABLE_JIT=1`` runs the very same
source as plain Python; the tests compare the two bit for bit (``tests/interpreted.py``).

Array layouts (built once per estimator by :func:`pack_config`):

* ``x`` (:data:`STATE_SIZE`,) float64, the estimator state (discrete-state group 0), advanced
  in place: entries :data:`PHASE` .. :data:`MID_STANCE` are the five outputs (phase code,
  heel strikes counted, toe-off / heel-strike / mid-stance flags), then the internal phase code
  (tracked before synchronisation too), control steps since the last swing/stance transition,
  last valid walking-direction coordinate [m] (NaN until the first), steps since it, filtered
  velocity [m/s] (NaN until two valid frames), consecutive samples beyond the transition
  threshold, synchronised (0/1);
* ``markers`` (3M,) float64: the marker vector [m], NaN = occluded;
* ``config`` (:data:`CONFIG_SIZE`,) float64: walking-direction sign (+1/-1), velocity
  low-pass coefficient ``a``, longest bridged gap [steps], period [s], swing-enter and
  stance-enter thresholds [m/s], confirmation count [samples], then the minimum duration
  [steps] of each internal phase, indexed by its ``Phase`` code (early stance, late stance,
  swing), then those three ``Phase`` codes themselves (passed in, not compiled in: numba's
  on-disk cache is keyed on this file only, so a code taken from :mod:`systems.gait_codes`
  would survive a change there in stale machine code);
* ``layout`` (:data:`LAYOUT_SIZE`,) int64: index in the marker vector of the walking-direction
  coordinate of the leg's PP2, of LASI and of RASI, and 1 for the pelvis velocity reference
  (0 for the lab reference).

The return value is a bit mask of the outputs that changed: bit ``i`` set when ``x[i]``
(``i`` in 0..4) differs from its value before the step.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from systems.gait_codes import Phase

# State layout (group 0 of the estimator).
PHASE = 0  # output phase (EARLY_STANCE until synchronised)
CYCLE = 1  # heel strikes counted
TOE_OFF = 2
HEEL_STRIKE = 3
MID_STANCE = 4
INTERNAL = 5  # internal phase code (tracked before synchronisation too)
FRAMES_IN_PHASE = 6  # control steps since the last swing/stance transition
PREV_POS = 7  # last valid walking-direction coordinate [m]
GAP = 8  # steps since that valid coordinate (1 = the previous step)
VEL = 9  # filtered velocity [m/s]; NaN until two valid frames
CONFIRM = 10  # consecutive velocity samples beyond the transition threshold
SYNCED = 11  # 1 after the first heel strike
STATE_SIZE = 12
NUM_OUTPUTS = 5  # entries PHASE..MID_STANCE are the outputs

# Config layout (float64).
C_SIGN = 0
C_ALPHA = 1
C_MAX_GAP = 2
C_PERIOD = 3
C_SWING_ENTER = 4
C_STANCE_ENTER = 5
C_CONFIRM = 6
C_MIN_FRAMES = 7  # 7..9: minimum steps in each internal phase, indexed by Phase code
C_EARLY = 10  # 10..12: the Phase codes of early stance, late stance and swing
C_LATE = 11
C_SWING = 12
CONFIG_SIZE = 13

# Layout (int64).
L_PP2 = 0
L_LASI = 1
L_RASI = 2
L_USE_PELVIS = 3
LAYOUT_SIZE = 4

_EARLY = int(Phase.EARLY_STANCE)
_LATE = int(Phase.LATE_STANCE)
_SWING = int(Phase.SWING)


def pack_config(
    *,
    sign: float,
    alpha: float,
    max_gap: int,
    period: float,
    swing_enter: float,
    stance_enter: float,
    confirm_frames: int,
    min_stance: int,
    min_swing: int,
    i_pp2: int,
    i_lasi: int,
    i_rasi: int,
    use_pelvis: bool,
) -> tuple[np.ndarray, np.ndarray]:
    """``(config, layout)`` arrays of the module docstring. The step counts are whole numbers,
    exact in float64, so comparing the state's float counters with them is the same as
    comparing with the ints."""
    min_frames = [0.0] * 3
    min_frames[_EARLY] = float(min_stance)
    min_frames[_LATE] = float(min_stance)
    min_frames[_SWING] = float(min_swing)
    config = np.array(
        [
            float(sign), float(alpha), float(max_gap), float(period), float(swing_enter),
            float(stance_enter), float(confirm_frames), *min_frames,
            float(_EARLY), float(_LATE), float(_SWING),
        ]
    )
    layout = np.array([i_pp2, i_lasi, i_rasi, 1 if use_pelvis else 0], dtype=np.int64)
    return config, layout


@njit(cache=True)
def _advance(
    x: np.ndarray, pp2: float, lasi: float, rasi: float, config: np.ndarray, use_pelvis: bool
) -> None:
    """The step after the events were cleared and the phase counter advanced."""
    sign = config[C_SIGN]
    pelvis = 0.5 * (lasi + rasi)  # NaN if either ASIS is occluded
    rel = sign * (pp2 - pelvis)  # PP2 ahead of the pelvis > 0
    pos = rel if use_pelvis else sign * pp2
    if math.isnan(pos):
        x[GAP] += 1.0  # hold: no velocity, no transition, no event
        return
    gap = x[GAP] + 1.0
    prev = x[PREV_POS]
    x[PREV_POS] = pos
    x[GAP] = 0.0
    if math.isnan(prev) or gap > config[C_MAX_GAP]:
        x[VEL] = math.nan  # restart the difference after a long gap
        return
    v = (pos - prev) / (gap * config[C_PERIOD])
    vf = x[VEL]
    vf = v if math.isnan(vf) else vf + config[C_ALPHA] * (v - vf)
    x[VEL] = vf

    early_f, late_f, swing_f = config[C_EARLY], config[C_LATE], config[C_SWING]
    stance_enter = config[C_STANCE_ENTER]
    internal = int(x[INTERNAL])
    synced = x[SYNCED] > 0.5
    in_swing = internal == int(swing_f)
    beyond = vf < stance_enter if in_swing else vf > config[C_SWING_ENTER]
    x[CONFIRM] = x[CONFIRM] + 1.0 if beyond else 0.0
    locked = x[FRAMES_IN_PHASE] < config[C_MIN_FRAMES + internal]
    if x[CONFIRM] >= config[C_CONFIRM] and not locked:
        x[CONFIRM] = 0.0
        x[FRAMES_IN_PHASE] = 0.0
        if in_swing:  # heel strike
            x[INTERNAL] = early_f
            x[SYNCED] = 1.0
            x[CYCLE] += 1.0
            x[HEEL_STRIKE] = 1.0
        else:  # toe-off (from late stance, or from early stance if mid-stance was missed)
            x[INTERNAL] = swing_f
            if synced:
                x[TOE_OFF] = 1.0
    elif (
        internal == int(early_f) and rel <= 0.0 and vf < stance_enter
    ):  # mid-stance onset: PP2 passes the pelvis going backwards (NaN rel never passes)
        x[INTERNAL] = late_f
        if synced:
            x[MID_STANCE] = 1.0
    x[PHASE] = x[INTERNAL] if x[SYNCED] > 0.5 else early_f


@njit("int64(float64[::1], float64[::1], float64[::1], int64[::1])", cache=True)
def gait_step(x: np.ndarray, markers: np.ndarray, config: np.ndarray, layout: np.ndarray) -> int:
    """Advance the estimator state ``x`` by one capture period, in place, from ``markers``;
    return the bit mask of the outputs (``x[0..4]``) that changed.

    A frame where a needed marker is NaN holds the state (no velocity, no transition, no event;
    the gap grows); the events of the previous step are cleared either way.
    """
    old0, old1, old2, old3, old4 = x[PHASE], x[CYCLE], x[TOE_OFF], x[HEEL_STRIKE], x[MID_STANCE]
    x[TOE_OFF] = 0.0
    x[HEEL_STRIKE] = 0.0
    x[MID_STANCE] = 0.0
    x[FRAMES_IN_PHASE] += 1.0
    _advance(x, markers[layout[L_PP2]], markers[layout[L_LASI]], markers[layout[L_RASI]],
             config, layout[L_USE_PELVIS] != 0)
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


@njit("int64(float64[::1], float64[::1], float64[:, ::1], int64[:, ::1])", cache=True)
def gait_step_batch(
    x: np.ndarray, markers: np.ndarray, config: np.ndarray, layout: np.ndarray
) -> int:
    """:func:`gait_step` for each of N detectors (one leg each): instance ``i`` advances its state
    ``x[STATE_SIZE i:STATE_SIZE (i + 1)]`` from its markers (``markers[k i:k i + k]``, ``k``
    the marker layout's size, ``markers.shape[0] // N``) with its ``config[i]`` and
    ``layout[i]``; returns the bit mask of the outputs that changed in any instance."""
    batch = config.shape[0]
    k = markers.shape[0] // batch
    mask = 0
    for i in range(batch):
        mask |= gait_step(
            x[STATE_SIZE * i : STATE_SIZE * i + STATE_SIZE], markers[k * i : k * i + k],
            config[i], layout[i],
        )
    return mask
