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
* ``config`` (:data:`CONFIG_SIZE`,): at the named offsets ``CFG_*`` below: charge per us*mA
  per step [mC], max rise per step [us], stale time [s], stale steps, latch mask (Fault bits),
  latch stale markers (0/1), latch invalid clearance (0/1);
* ``legs`` (2, 3) int64: per leg (left, right) its TA and GS channel indices and its
  ``CLEARANCE_INVALID_*`` Fault bit (columns ``LEG_TA``, ``LEG_GS``, ``LEG_BIT``);
* ``fault_bits`` (9,) int64: :data:`FAULT_BITS`, the Fault bits of the pulse-width, current,
  charge-per-pulse, total-charge, stimulator and stale-stream faults, then of the set-up
  checks' faults (ground mismatch, marker swap, marker slip), in the order of their ``health``
  entries 4-6.

The channel count is that of ``limits`` (4). Nothing from another module is compiled in, so
the cached machine code cannot go stale when another module changes.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from systems.channels import NUM_CHANNELS
from systems.gait_codes import Fault

FAULT_BITS = np.array(
    [
        int(Fault.PULSE_WIDTH_LIMIT),
        int(Fault.CURRENT_LIMIT),
        int(Fault.CHARGE_PER_PULSE_LIMIT),
        int(Fault.TOTAL_CHARGE_LIMIT),
        int(Fault.STIMULATOR),
        int(Fault.MARKERS_STALE),
        int(Fault.GROUND_MISMATCH),
        int(Fault.MARKER_SWAP),
        int(Fault.MARKER_SLIP),
    ],
    dtype=np.int64,
)
"""The ``fault_bits`` argument of :func:`apply_rules`. The Fault codes are passed in, not
compiled in: numba's on-disk cache is keyed on this file only, so a constant taken from
:mod:`systems.gait_codes` would survive a change there in stale machine code."""
_B_PW, _B_MA, _B_Q, _B_TOTAL, _B_STIMULATOR, _B_STALE, _B_SET_UP = range(7)
NUM_SET_UP = 3  # the set-up checks: health entries 4-6, fault bits _B_SET_UP.. in that order
SET_UP_FAULTS = int(np.bitwise_or.reduce(FAULT_BITS[_B_SET_UP:]))
"""The set-up checks' Fault bits (ground mismatch, marker swap, marker slip): always latched."""
LIMIT_FAULTS = int(np.bitwise_or.reduce(FAULT_BITS[:_B_STIMULATOR]))
"""The four hard-limit Fault bits (pulse width, current, charge per pulse, total charge)."""
STIMULATOR_FAULT = int(FAULT_BITS[_B_STIMULATOR])

# Config layout (named offsets into the ``config`` argument).
CFG_MC_PER_US_MA = 0  # charge of one step per us*mA of command [mC]
CFG_MAX_RISE = 1  # largest rise of a pulse width per step [us]
CFG_STALE_TIME = 2  # marker age above which the stream is stale [s]
CFG_STALE_STEPS = 3  # invalid-clearance steps tolerated (longer = fault)
CFG_LATCH_MASK = 4  # Fault bits that latch whatever their cause
CFG_LATCH_STALE = 5  # 1: a stale stream latches
CFG_LATCH_INVALID = 6  # 1: a foot's long invalid clearance latches
CONFIG_SIZE = 7

# Legs layout (columns of the ``legs`` argument).
LEG_TA, LEG_GS, LEG_BIT = 0, 1, 2

# State layout (one discrete group).
LATCHED = 0  # latched Fault flags
PREV_RESET = 1  # reset input at the previous update (for the rising edge)
INVALID_STEPS = 2  # 2, 3: consecutive steps with clearance_valid == 0, left and right
CHARGE = 4  # 4..7: charge let through so far per channel [mC]
PREV_PW = CHARGE + NUM_CHANNELS  # 8..11: pulse width sent at the previous step [us]
STATE_SIZE = PREV_PW + NUM_CHANNELS


@njit(
    "UniTuple(int64, 2)(float64[::1], float64[::1], float64[::1], float64, float64[:, ::1], "
    "float64[::1], int64[:, ::1], int64[::1], float64[::1])",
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
    fault_bits: np.ndarray,
    out: np.ndarray,
) -> tuple[int, int]:
    """One step of the rules: write what to send into ``out`` (8: pulse widths [us], then
    currents [mA]), advance ``state`` (12, in place) to the state after this step, and return
    ``(fault flags acting now, latched flags after this step)``.

    ``stim`` (8): the commands; ``health`` (9): marker age [s], clearance validity left and
    right (0/1), stimulator DeviceStatus (0 = OK), then the set-up checks: ground mismatch,
    marker swap, marker slip (0/1 each; any other value, NaN included, is the fault: latched,
    every channel 0), then each leg's gait markers seen (0/1: its PP2 and the pelvis, without
    which its gait phase holds; a leg is valid when both its clearance and its gait markers
    are); ``reset``: the operator input (a rising edge through 0.5 clears the latch). NaN
    anywhere fails its test (a fault, never a pass).

    Long: the supervisor's rules are one compiled step by design (module docstring): one place,
    one call per control step.
    """
    n = limits.shape[0]
    pw_fault, ma_fault = fault_bits[_B_PW], fault_bits[_B_MA]
    q_fault, total_fault = fault_bits[_B_Q], fault_bits[_B_TOTAL]
    stimulator_fault = fault_bits[_B_STIMULATOR]
    stale_fault = fault_bits[_B_STALE]
    prev_pw = CHARGE + n  # PREV_PW, from the channel count of the arguments
    mc_per_us_ma = config[CFG_MC_PER_US_MA]
    rise = config[CFG_MAX_RISE]
    stale_time = config[CFG_STALE_TIME]
    stale_steps = config[CFG_STALE_STEPS]
    latch_mask = int(config[CFG_LATCH_MASK])
    age = health[0]
    device = health[3]
    latched = 0 if (reset > 0.5 and not state[PREV_RESET] > 0.5) else int(state[LATCHED])
    faults = 0
    latching = 0
    for i in range(2 * n):
        out[i] = stim[i]
    # per-channel hard limits (NaN and negative values fail the range tests): refused, not cut
    for c in range(n):
        pw, ma = out[c], out[n + c]
        if not (0.0 <= pw <= limits[c, 0]):
            faults |= pw_fault
        elif not (0.0 <= ma <= limits[c, 1]):
            faults |= ma_fault
        elif pw * ma * 1e-3 > limits[c, 2]:
            faults |= q_fault
        elif state[CHARGE + c] + pw * ma * mc_per_us_ma > limits[c, 3]:
            faults |= total_fault
        else:
            continue
        out[c] = 0.0
        out[n + c] = 0.0
    latching |= faults & latch_mask
    # stimulator health (NaN counts as a fault)
    if not device == 0.0:
        faults |= stimulator_fault
        latching |= latch_mask & stimulator_fault
    # the set-up checks (ground, markers): a set-up that does not match stays wrong: latched
    for i in range(NUM_SET_UP):
        if not health[4 + i] == 0.0:
            faults |= fault_bits[_B_SET_UP + i]
            latching |= fault_bits[_B_SET_UP + i]
    # marker watchdog: stream age (both legs) and per-leg clearance validity duration
    if not age <= stale_time:
        faults |= stale_fault
        if config[CFG_LATCH_STALE] != 0.0:
            latching |= stale_fault
    for leg in range(2):
        valid = health[1 + leg] > 0.5 and health[4 + NUM_SET_UP + leg] > 0.5
        steps = 0.0 if valid else state[INVALID_STEPS + leg] + 1.0
        state[INVALID_STEPS + leg] = steps
        bit = legs[leg, LEG_BIT]
        if steps > stale_steps:
            faults |= bit
            if config[CFG_LATCH_INVALID] != 0.0:
                latching |= bit
        if faults & (bit | stale_fault):
            for j in (LEG_TA, LEG_GS):
                c = legs[leg, j]
                out[c] = 0.0
                out[n + c] = 0.0
    latched |= latching
    if latched:
        for i in range(2 * n):
            out[i] = 0.0  # nothing is sent while a fault is latched
    for c in range(n):
        # rise limit on what was actually sent last step (after the hard limits, so an
        # over-limit command is still refused, not ramped; decreases, e.g. a stop, are free)
        pw = out[c]
        top = state[prev_pw + c] + rise
        if pw > top:
            pw = top
            out[c] = top
        state[prev_pw + c] = pw  # exactly what this step sends
        state[CHARGE + c] += pw * out[n + c] * mc_per_us_ma
    state[LATCHED] = float(latched)
    state[PREV_RESET] = reset
    return faults | latched, latched


@njit(
    "void(float64[::1], float64[::1], float64[::1], float64[::1], float64[:, :, ::1], "
    "float64[:, ::1], int64[:, ::1], int64[::1], float64[::1], float64[::1])",
    cache=True,
)
def apply_rules_batch(
    state: np.ndarray,
    stim: np.ndarray,
    health: np.ndarray,
    reset: np.ndarray,
    limits: np.ndarray,
    config: np.ndarray,
    legs: np.ndarray,
    fault_bits: np.ndarray,
    out: np.ndarray,
    fault: np.ndarray,
) -> None:
    """:func:`apply_rules` for each of N supervisors: instance ``i`` steps its own ``state``
    (entries ``[STATE_SIZE i, STATE_SIZE (i + 1))``) with its ``stim`` (8 from ``8 i``),
    ``health`` (9 from ``9 i``), ``reset[i]``, ``limits[i]`` and ``config[i]``, writes its
    ``out`` (8 from ``8 i``) and its flags acting now into ``fault[i]``. One instance's fault
    never touches another's stimulation."""
    n2 = 2 * limits.shape[1]
    h = health.shape[0] // reset.shape[0]
    s = state.shape[0] // reset.shape[0]
    for i in range(reset.shape[0]):
        faults, _ = apply_rules(
            state[s * i : s * i + s], stim[n2 * i : n2 * i + n2], health[h * i : h * i + h],
            reset[i], limits[i], config[i], legs, fault_bits, out[n2 * i : n2 * i + n2],
        )
        fault[i] = float(faults)
