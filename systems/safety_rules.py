"""The safety supervisor's rules, compiled: one step of limits, watchdog, latch and rise limit.

:func:`apply_rules` is the one place the rules of :mod:`systems.safety_supervisor` live (that
module's docstring states them). It is a numba ``njit`` kernel, cached on disk after the first
compilation, so the supervisor's step costs its port reads and one compiled call.
``NUMBA_DISABLE_JIT=1`` runs the very same source as plain Python; the tests run both.

Array layouts (built once per supervisor from its parameters):

* ``state`` (12,): latched Fault flags, reset input at the previous step, consecutive invalid
  steps left and right, charge let through per channel [mC] (4), pulse width sent at the
  previous step per channel [us] (4) (:data:`STATE_SIZE`);
* ``limits`` (4, 4): per channel (rows in ``CHANNELS`` order) max pulse width [us], max current
  [mA], max charge per pulse [uC], max total charge [mC];
* ``config`` (7,): charge per us*mA per step [mC], max rise per step [us], stale time [s],
  stale steps, latch mask (Fault bits), latch stale markers (0/1), latch invalid clearance
  (0/1);
* ``legs`` (2, 3) int64: per leg (left, right) its TA and GS channel indices and its
  ``MARKERS_STALE_*`` Fault bit.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from systems.channels import NUM_CHANNELS
from systems.gait_codes import Fault

# Plain ints (numba compile-time constants; IntFlag arithmetic is ~10x slower in Python).
PW_FAULT = int(Fault.PULSE_WIDTH_LIMIT)
MA_FAULT = int(Fault.CURRENT_LIMIT)
Q_FAULT = int(Fault.CHARGE_PER_PULSE_LIMIT)
TOTAL_FAULT = int(Fault.TOTAL_CHARGE_LIMIT)
STIMULATOR_FAULT = int(Fault.STIMULATOR)
LIMIT_FAULTS = PW_FAULT | MA_FAULT | Q_FAULT | TOTAL_FAULT
STALE_BOTH = int(Fault.MARKERS_STALE_LEFT | Fault.MARKERS_STALE_RIGHT)

# State layout (one discrete group).
LATCHED = 0  # latched Fault flags
PREV_RESET = 1  # reset input at the previous update (for the rising edge)
INVALID_STEPS = 2  # 2, 3: consecutive steps with clearance_valid == 0, left and right
CHARGE = 4  # 4..7: charge let through so far per channel [mC]
PREV_PW = CHARGE + NUM_CHANNELS  # 8..11: pulse width sent at the previous step [us]
STATE_SIZE = PREV_PW + NUM_CHANNELS

_N = NUM_CHANNELS


@njit(
    "UniTuple(int64, 2)(float64[::1], float64[::1], float64[::1], float64, float64[:, ::1], "
    "float64[::1], int64[:, ::1], float64[::1])",
    cache=True,
)
def apply_rules(
    state: np.ndarray,
    stim: np.ndarray,
    health: np.ndarray,
    reset: float,
    limits: np.ndarray,
    config: np.ndarray,
    legs: np.ndarray,
    out: np.ndarray,
) -> tuple[int, int]:
    """One step of the rules: write what to send into ``out`` (8: pulse widths [us], then
    currents [mA]), advance ``state`` (12, in place) to the state after this step, and return
    ``(fault flags acting now, latched flags after this step)``.

    ``stim`` (8): the commands; ``health`` (4): marker age [s], clearance validity left and
    right (0/1), stimulator DeviceStatus (0 = OK); ``reset``: the operator input (a rising
    edge through 0.5 clears the latch). NaN anywhere fails its test (a fault, never a pass).
    """
    mc_per_us_ma = config[0]
    rise = config[1]
    stale_time = config[2]
    stale_steps = config[3]
    latch_mask = int(config[4])
    age = health[0]
    device = health[3]
    latched = 0 if (reset > 0.5 and not state[PREV_RESET] > 0.5) else int(state[LATCHED])
    faults = 0
    latching = 0
    for i in range(2 * _N):
        out[i] = stim[i]
    # per-channel hard limits (NaN and negative values fail the range tests): refused, not cut
    for c in range(_N):
        pw, ma = out[c], out[_N + c]
        if not (0.0 <= pw <= limits[c, 0]):
            faults |= PW_FAULT
        elif not (0.0 <= ma <= limits[c, 1]):
            faults |= MA_FAULT
        elif pw * ma * 1e-3 > limits[c, 2]:
            faults |= Q_FAULT
        elif state[CHARGE + c] + pw * ma * mc_per_us_ma > limits[c, 3]:
            faults |= TOTAL_FAULT
        else:
            continue
        out[c] = 0.0
        out[_N + c] = 0.0
    latching |= faults & latch_mask
    # stimulator health (NaN counts as a fault)
    if not device == 0.0:
        faults |= STIMULATOR_FAULT
        latching |= latch_mask & STIMULATOR_FAULT
    # marker watchdog: stream age (both legs) and per-leg clearance validity duration
    if not age <= stale_time:
        faults |= STALE_BOTH
        if config[5] != 0.0:
            latching |= STALE_BOTH
    for leg in range(2):
        steps = 0.0 if health[1 + leg] > 0.5 else state[INVALID_STEPS + leg] + 1.0
        state[INVALID_STEPS + leg] = steps
        bit = legs[leg, 2]
        if steps > stale_steps:
            faults |= bit
            if config[6] != 0.0:
                latching |= bit
        if faults & bit:
            for j in range(2):
                c = legs[leg, j]
                out[c] = 0.0
                out[_N + c] = 0.0
    latched |= latching
    if latched:
        for i in range(2 * _N):
            out[i] = 0.0  # nothing is sent while a fault is latched
    for c in range(_N):
        # rise limit on what was actually sent last step (after the hard limits, so an
        # over-limit command is still refused, not ramped; decreases, e.g. a stop, are free)
        pw = out[c]
        top = state[PREV_PW + c] + rise
        if pw > top:
            pw = top
            out[c] = top
        state[PREV_PW + c] = pw  # exactly what this step sends
        state[CHARGE + c] += pw * out[_N + c] * mc_per_us_ma
    state[LATCHED] = float(latched)
    state[PREV_RESET] = reset
    return faults | latched, latched
