"""The assist-as-needed controller's law and control step, compiled: one step of ``N`` controllers.

:func:`law` is the paper's piecewise law, written once (``docs/method.md``, "Controllers";
:class:`systems.assist_as_needed.AssistAsNeededController` states it and the choices where the
paper is silent); :func:`aan_step` is one 10 ms step of every instance: derivative, integral,
law, clip to the calibration in swing, slew limit (``systems/slew.py``). A batched block gives
each instance exactly what a block of one gives: the loop steps each with its own parameters.
``NUMBA_DISABLE_JIT=1`` runs the same source as plain Python (``tests/interpreted.py``).

Array layouts (built once per block):

* ``memory`` (N * :data:`MEMORY_SIZE`,) float64, instance-major: per instance
  ``[output_us, target_us, integral_mm_s, prev_clearance_mm, derivative_mm_per_s, prev_valid,
  prev_swing]`` (``systems.assist_as_needed.MEMORY_FIELDS``), advanced in place;
* ``clearance`` [m, NaN invalid], ``valid`` (0/1), ``phase`` (``Phase`` code): (N,) each;
* ``params`` (N, :data:`PARAMS_SIZE`) float64 at the offsets ``P_*`` below: c_min, c_thr [mm];
  kp [us/mm], kd [us s/mm], ki [us/(mm s)]; period [s]; derivative filter coefficient
  ``period / (tau + period)``; u_thr, u_max [us]; slew step [us]; integral reset at toe-off,
  integral reset outside c_min, hold when invalid (0/1 each); the ``Phase`` code of swing
  (passed in, so numba's on-disk cache cannot hold a stale code).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from systems.slew import slew_limit

MEMORY_SIZE = 7
(
    M_OUTPUT,
    M_TARGET,
    M_INTEGRAL,
    M_PREV_CLEARANCE,
    M_DERIVATIVE,
    M_PREV_VALID,
    M_PREV_SWING,
) = range(MEMORY_SIZE)

(
    P_C_MIN,
    P_C_THR,
    P_KP,
    P_KD,
    P_KI,
    P_DT,
    P_ALPHA,
    P_U_THR,
    P_U_MAX,
    P_SLEW,
    P_RESET_AT_TOE_OFF,
    P_RESET_OUTSIDE_C_MIN,
    P_HOLD_WHEN_INVALID,
    P_SWING_CODE,
) = range(14)
PARAMS_SIZE = 14

MAX_CLEARANCE_M = 10.0
"""A clearance at or beyond +/- this [m] is no toe clearance (and would overflow in mm)."""


@njit("float64(float64, float64, float64, float64[::1])", cache=True)
def law(c_mm: float, derivative: float, integral: float, p: np.ndarray) -> float:
    """The paper's piecewise law [us] (``p``: one instance's parameters)::

        u = kp*e_min + kd*de_min/dt + ki*integral(e_min dt)   if c < c_min
        u = kd*max(0, de_thr/dt)                              if c_min <= c <= c_thr
        u = 0                                                 if c > c_thr

    with ``c`` the clearance [mm], ``e_min = c_min - c`` [mm], ``derivative`` = de/dt [mm/s]
    (the same for e_min and e_thr) and ``integral`` [mm s]."""
    if c_mm < p[P_C_MIN]:
        return p[P_KP] * (p[P_C_MIN] - c_mm) + p[P_KD] * derivative + p[P_KI] * integral
    if c_mm <= p[P_C_THR]:
        return p[P_KD] * derivative if derivative > 0.0 else 0.0
    return 0.0


@njit("int64(float64[::1], float64[::1], float64[::1], float64[::1], float64[:, ::1])",
      cache=True)
def aan_step(
    clearance: np.ndarray, valid: np.ndarray, phase: np.ndarray, memory: np.ndarray,
    params: np.ndarray,
) -> int:
    """Advance every instance's ``memory`` by one control step; return how many instances'
    output (``memory[M_OUTPUT]``) changed.

    Long: the controller's whole step for every instance in one compiled loop (derivative,
    integral and its reset, the law, the clip in swing, the invalid-clearance policy and the
    slew limit), the one copy of these rules (module docstring).
    """
    changed = 0
    for i in range(clearance.shape[0]):
        p = params[i]
        m = i * MEMORY_SIZE
        previous = memory[m + M_OUTPUT]
        target = memory[m + M_TARGET]
        integral = memory[m + M_INTEGRAL]
        prev_c = memory[m + M_PREV_CLEARANCE]
        deriv = memory[m + M_DERIVATIVE]
        prev_valid = memory[m + M_PREV_VALID]
        prev_swing = memory[m + M_PREV_SWING]
        c_m = clearance[i]
        swing = phase[i] == p[P_SWING_CODE]  # NaN phase -> not swing
        if swing and prev_swing < 0.5 and p[P_RESET_AT_TOE_OFF] != 0.0:
            integral = 0.0
        # NaN fails the comparison; |c| >= 10 m is no toe clearance (and would overflow in mm).
        ok = valid[i] > 0.5 and -MAX_CLEARANCE_M < c_m < MAX_CLEARANCE_M
        if ok:
            c_mm = 1000.0 * c_m
            if prev_valid > 0.5:
                # de/dt = -(dc/dt): backward difference, optionally low-pass filtered.
                deriv += p[P_ALPHA] * ((prev_c - c_mm) / p[P_DT] - deriv)
            else:
                deriv = 0.0
            if c_mm < p[P_C_MIN]:
                if swing:
                    integral += (p[P_C_MIN] - c_mm) * p[P_DT]
            elif p[P_RESET_OUTSIDE_C_MIN] != 0.0:
                integral = 0.0
            if swing:
                u = law(c_mm, deriv, integral, p)
                if u < p[P_U_THR]:
                    target = p[P_U_THR]
                else:  # min(u, u_max), Python's tie rule
                    target = p[P_U_MAX] if p[P_U_MAX] < u else u
            else:
                target = 0.0
            prev_c = c_mm
        elif swing and p[P_HOLD_WHEN_INVALID] != 0.0:
            # min(max(target, u_thr), u_max), Python's tie rules
            held = p[P_U_THR] if p[P_U_THR] > target else target
            target = p[P_U_MAX] if p[P_U_MAX] < held else held
        else:
            target = 0.0
        output = slew_limit(previous, target, p[P_SLEW])
        if output != previous:
            changed += 1
        memory[m + M_OUTPUT] = output
        memory[m + M_TARGET] = target
        memory[m + M_INTEGRAL] = integral
        memory[m + M_PREV_CLEARANCE] = prev_c
        memory[m + M_DERIVATIVE] = deriv
        memory[m + M_PREV_VALID] = 1.0 if ok else 0.0
        memory[m + M_PREV_SWING] = 1.0 if swing else 0.0
    return changed
