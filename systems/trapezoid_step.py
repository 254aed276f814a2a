"""The trapezoid generator's control step, compiled: one 10 ms step of ``N`` generators.

:func:`trapezoid_step` is the one place of :class:`systems.trapezoid.TrapezoidGenerator`'s law
(that class's docstring states it): ramp up, plateau, ramp down over the predicted window, then
the slew limit (``systems/slew.py``). It loops over the block's instances and steps each with
its own parameters, so a batched block gives each instance exactly what a block of one gives.
``NUMBA_DISABLE_JIT=1`` runs the same source as plain Python (``tests/interpreted.py``).

Array layouts (built once per block):

* ``memory`` (N * :data:`MEMORY_SIZE`,) float64, instance-major: per instance the generator's
  memory ``[output_us, ticks_in_window, predicted_window_s, in_window]``
  (``systems.trapezoid.MEMORY_FIELDS``), advanced in place;
* ``phase`` (N,) float64: each instance's ``Phase`` code (NaN = outside every window);
* ``params`` (N, :data:`PARAMS_SIZE`) float64: per instance at the offsets ``P_*`` below: peak
  [us], period [s], ramp up and down [s], slew step [us], plausible window range [s], whether
  the window starts at late stance (0/1), and the ``Phase`` codes of late stance and swing
  (passed in, so numba's on-disk cache cannot hold stale codes).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from systems.slew import slew_limit

MEMORY_SIZE = 4
M_OUTPUT, M_TICKS, M_PREDICTED, M_IN_WINDOW = range(MEMORY_SIZE)

(
    P_PEAK,
    P_DT,
    P_RAMP_UP,
    P_RAMP_DOWN,
    P_SLEW,
    P_MIN_WINDOW,
    P_MAX_WINDOW,
    P_FROM_LATE,
    P_LATE_CODE,
    P_SWING_CODE,
) = range(10)
PARAMS_SIZE = 10


@njit("float64(float64, float64, float64, float64, float64)", cache=True)
def profile(peak: float, ramp_up: float, ramp_down: float, tau: float, duration: float) -> float:
    """The trapezoid's target [us] at ``tau`` s into a window predicted to last ``duration``
    [s]: ``peak * clip(min(tau/ramp_up, (duration - tau)/ramp_down), 0, 1)``."""
    fraction = tau / ramp_up
    down = (duration - tau) / ramp_down
    if down < fraction:  # min(a, b, 1.0) with Python's tie rule: the first of equal values
        fraction = down
    if 1.0 < fraction:
        fraction = 1.0
    return peak * fraction if fraction > 0.0 else 0.0


@njit("int64(float64[::1], float64[::1], float64[:, ::1])", cache=True)
def trapezoid_step(phase: np.ndarray, memory: np.ndarray, params: np.ndarray) -> int:
    """Advance every instance's ``memory`` by one control step from its ``phase``; return how
    many instances' output (``memory[M_OUTPUT]``) changed.

    Inside the window the target is :func:`profile` at ``ticks * period`` into the predicted
    window; leaving it, a window of plausible length becomes the prediction; outside it the
    target is 0; the output follows the target through the slew limit."""
    changed = 0
    for i in range(phase.shape[0]):
        p = params[i]
        m = i * MEMORY_SIZE
        previous = memory[m + M_OUTPUT]
        ticks = memory[m + M_TICKS]
        predicted = memory[m + M_PREDICTED]
        was_in = memory[m + M_IN_WINDOW]
        ph = phase[i]
        inside = ph == p[P_SWING_CODE] or (p[P_FROM_LATE] != 0.0 and ph == p[P_LATE_CODE])
        if inside:
            if was_in < 0.5:
                ticks = 0.0
            ticks += 1.0
            target = profile(p[P_PEAK], p[P_RAMP_UP], p[P_RAMP_DOWN], ticks * p[P_DT], predicted)
        else:
            if was_in > 0.5:
                observed = ticks * p[P_DT]
                if p[P_MIN_WINDOW] <= observed <= p[P_MAX_WINDOW]:
                    predicted = observed
            ticks = 0.0
            target = 0.0
        output = slew_limit(previous, target, p[P_SLEW])
        if output != previous:
            changed += 1
        memory[m + M_OUTPUT] = output
        memory[m + M_TICKS] = ticks
        memory[m + M_PREDICTED] = predicted
        memory[m + M_IN_WINDOW] = 1.0 if inside else 0.0
    return changed
