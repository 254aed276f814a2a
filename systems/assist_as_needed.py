"""The paper's closed-loop (assist-as-needed) tibialis anterior controller, as a Drake LeafSystem.

The law is written once, in :func:`systems.assist_as_needed_step.law` (compiled with the
controller's step); parameters the paper leaves
open (integral reset, derivative filter, invalid clearance, boundary cases) are named fields of
:class:`AssistAsNeededConfig`. User documentation: ``docs/blocks/assist_as_needed.md``.
"""

# No ``from __future__ import annotations``: Drake's yaml_load_typed reads the field types of
# AssistAsNeededConfig at run time.

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from pydrake.systems.framework import Context, DiscreteValues, LeafSystem

from systems.assist_as_needed_step import (
    M_OUTPUT,
    MEMORY_SIZE,
    P_ALPHA,
    P_C_MIN,
    P_C_THR,
    P_DT,
    P_HOLD_WHEN_INVALID,
    P_KD,
    P_KI,
    P_KP,
    P_RESET_AT_TOE_OFF,
    P_RESET_OUTSIDE_C_MIN,
    P_SLEW,
    P_SWING_CODE,
    P_U_MAX,
    P_U_THR,
    PARAMS_SIZE,
    aan_step,
)
from systems.batch import per_instance, per_instance_float
from systems.channels import CONTROL_PERIOD_S, DEFAULT_SLEW_US_PER_STEP
from systems.control_stages import check_offset
from systems.gait_codes import Phase
from systems.slew import check_slew_step

INTEGRAL_RESETS: tuple[str, ...] = ("toe_off", "leave_c_min", "never")
INVALID_CLEARANCE_POLICIES: tuple[str, ...] = ("hold", "zero")

_SWING = float(Phase.SWING)

MEMORY_FIELDS: tuple[str, ...] = (
    "output_us",
    "target_us",
    "integral_mm_s",
    "prev_clearance_mm",
    "derivative_mm_per_s",
    "prev_valid",
    "prev_swing",
)
"""Layout of the controller's memory (discrete state group 1, per instance), in order."""
assert len(MEMORY_FIELDS) == MEMORY_SIZE


def _check_finite(name: str, value: float) -> None:
    if not math.isfinite(value):
        raise ValueError(f"{name}: got {value!r}, must be a finite number")


def _check_non_negative(name: str, value: float) -> None:
    if not (math.isfinite(value) and value >= 0.0):
        raise ValueError(f"{name}: got {value!r}, must be a finite number >= 0")


@dataclass
class AssistAsNeededConfig:
    """Configuration of :class:`AssistAsNeededController` (paper's values as defaults): the
    scenario's ``assist_as_needed`` section, defined here once and embedded by the scenario.

    The participant's calibration (u_thr, u_max) and the control stage's offset are not part of
    it: they are constructor arguments of the controller.

    c_min_mm, c_thr_mm: clearance below which the full PID acts, and above which no assistance
        is asked [mm] (paper: 10 and 25); ``c_thr_mm > c_min_mm``.
    kp_us_per_mm, kd_us_s_per_mm, ki_us_per_mm_s: gains (paper: 25 us/mm, 0.7 s*us/mm,
        1 us/(mm*s)); each >= 0.
    slew_us_per_step: largest change of the output per control step [us] (paper: 50 per 10 ms).
    integral_reset: when the integral of ``e_min`` returns to 0 (the paper leaves it open):
        ``"toe_off"`` (default: each swing starts from 0, so one swing's trouble does not carry
        into the next), ``"leave_c_min"`` (whenever the clearance is valid and >= c_min, a plain
        per-dip integral) or ``"never"`` (carried from swing to swing; it only accumulates in
        swing, and the output is clipped to u_max whatever it holds).
    derivative_tau_s: time constant of an optional first-order low-pass filter on the
        backward-difference derivative [s]; 0 (default) = raw backward difference, as the paper
        implies. The filter is ``d <- d + a*(d_raw - d)`` with ``a = period/(tau + period)``.
    invalid_clearance: what to do while the clearance is invalid (occluded markers, NaN):
        ``"hold"`` (default) keeps the last command (during swing, clipped to [u_thr, u_max]),
        still slew-limited; ``"zero"`` ramps to 0 through the slew limit. Either way the
        integral, derivative and previous clearance are frozen, so no NaN enters the state.

    A plain (not frozen) dataclass so that Drake's ``yaml_load_typed`` can fill it; the
    controller keeps its own copy, so changing a config after building changes nothing.
    """

    c_min_mm: float = 10.0
    c_thr_mm: float = 25.0
    kp_us_per_mm: float = 25.0
    kd_us_s_per_mm: float = 0.7
    ki_us_per_mm_s: float = 1.0
    slew_us_per_step: float = DEFAULT_SLEW_US_PER_STEP
    integral_reset: str = "toe_off"
    derivative_tau_s: float = 0.0
    invalid_clearance: str = "hold"

    def validate(self) -> None:
        """Raise ``ValueError("<field>: got <value>, must be ...")`` on the first bad field."""
        _check_finite("c_min_mm", self.c_min_mm)
        if not (math.isfinite(self.c_thr_mm) and self.c_thr_mm > self.c_min_mm):
            raise ValueError(
                f"c_thr_mm: got {self.c_thr_mm!r}, must be > c_min_mm ({self.c_min_mm!r})"
            )
        for name in ("kp_us_per_mm", "kd_us_s_per_mm", "ki_us_per_mm_s", "derivative_tau_s"):
            _check_non_negative(name, getattr(self, name))
        check_slew_step("slew_us_per_step", self.slew_us_per_step)
        if self.integral_reset not in INTEGRAL_RESETS:
            raise ValueError(
                f"integral_reset: got {self.integral_reset!r}, allowed values are {INTEGRAL_RESETS}"
            )
        if self.invalid_clearance not in INVALID_CLEARANCE_POLICIES:
            raise ValueError(
                f"invalid_clearance: got {self.invalid_clearance!r}, allowed values are "
                f"{INVALID_CLEARANCE_POLICIES}"
            )


def check_calibration(u_thr_us: float, u_max_us: float) -> None:
    """``0 <= u_thr_us < u_max_us`` (``ValueError`` naming the value otherwise)."""
    _check_non_negative("u_thr_us", u_thr_us)
    if not (math.isfinite(u_max_us) and u_max_us > u_thr_us):
        raise ValueError(f"u_max_us: got {u_max_us!r}, must be > u_thr_us ({u_thr_us!r})")


def calibrated_instances(
    config_type: type, config: Any, u_thr_us: float | Sequence[float],
    u_max_us: float | Sequence[float], batch: int,
) -> tuple[list[Any], list[float], list[float]]:
    """A TA controller's per-instance settings (the assist-as-needed controller's and the
    ILC's): ``batch`` configs (a copy each; None gives ``config_type()``), thresholds and
    maxima [us], each config validated and each calibration checked
    (:func:`check_calibration`); ``ValueError`` naming the field otherwise."""
    configs = [
        config_type() if c is None else dataclasses.replace(c)
        for c in per_instance("config", config, batch, (config_type, type(None)))
    ]
    thresholds = per_instance_float("u_thr_us", u_thr_us, batch)
    maxima = per_instance_float("u_max_us", u_max_us, batch)
    for c, u_thr, u_max in zip(configs, thresholds, maxima, strict=True):
        c.validate()
        check_calibration(u_thr, u_max)
    return configs, thresholds, maxima


class AssistAsNeededController(LeafSystem):
    """Closed-loop TA pulse width from toe clearance (``docs/method.md``, "Controllers").

    The law, with ``c`` the toe clearance [mm], ``e_min = c_min - c`` and ``e_thr = c_thr - c``
    [mm], gains kp [us/mm], kd [us*s/mm], ki [us/(mm*s)], ``u`` in us::

        u = kp*e_min + kd*de_min/dt + ki*integral(e_min dt)   if c < c_min
        u = kd*max(0, de_thr/dt)                              if c_min <= c <= c_thr
        u = 0                                                 if c > c_thr

    then, during swing, ``u_TA = clip(u, u_thr, u_max)`` (a command below threshold is raised to
    u_thr), 0 outside swing, then the slew limit (50 us per 10 ms step).

    Choices where the paper is silent:

    * Boundaries: ``c == c_min`` and ``c == c_thr`` belong to the derivative-only branch. At
      c_min the proportional term is 0 anyway; at c_thr the derivative still assists a foot
      that is falling towards the ground.
    * Derivative: backward difference ``(e_k - e_{k-1})/period``, the same for e_min and e_thr
      (they differ by a constant), optionally low-pass filtered (``derivative_tau_s``). After
      an invalid sample the derivative restarts at 0 rather than differencing across the gap.
    * Integral: forward Euler, ``I_k = I_{k-1} + e_min_k*period`` [mm*s], taken at each step
      while ``c < c_min`` *during swing only* (in stance the foot is on the ground, c < c_min
      always, and integrating there would wind up); ``u_k`` uses ``I_k``. Reset: see
      ``integral_reset`` (default at each toe-off, detected from the phase input entering
      SWING).
    * Invalid clearance (``clearance_valid`` < 0.5, or a clearance that is NaN or beyond
      +/-10 m): see
      ``invalid_clearance`` (default: hold the last command, slew-limited).
    * Swing onset: the clip to [u_thr, u_max] acts on the command *before* the slew limit, as
      the paper orders them, so on entering swing the output ramps from 0 to u_thr in steps of
      ``slew_us_per_step`` (e.g. 150 us takes 3 steps) rather than jumping. Likewise at the end
      of swing it ramps down to 0. So the output invariants are: never above u_max, never below
      0, never changes by more than ``slew_us_per_step`` per step, and it is either 0, or in
      [u_thr, u_max], or on a slew ramp between 0 and u_thr (moving by exactly one slew step
      per control step since the previous output).

    Ports: in ``clearance`` (N, m; NaN when invalid), ``clearance_valid`` (N, 0/1), ``phase``
    (N, :class:`systems.gait_codes.Phase` code); out ``pulse_width_us`` (N, us), read from state
    only (no direct feedthrough). One periodic discrete update at ``period_s``. State: group 0
    is the outputs [us] (for the port); group 1 is the memory, per instance ``[output_us,
    target_us, integral_mm_s, prev_clearance_mm, derivative_mm_per_s, prev_valid, prev_swing]``
    (flags 0/1; the output is repeated there so one state read per step suffices).

    The law is :func:`systems.assist_as_needed_step.law` and the whole step
    :func:`~systems.assist_as_needed_step.aan_step` (compiled, the one copy of these rules).
    ``batch`` = N controllers in one block (``systems/batch.py``): ``config``, ``u_thr_us`` and
    ``u_max_us`` are one value for all or one per instance; they share ``period_s`` and
    ``offset_s`` (one periodic event).
    """

    def __init__(
        self,
        config: AssistAsNeededConfig | Sequence[AssistAsNeededConfig] | None = None,
        *,
        u_thr_us: float | Sequence[float],
        u_max_us: float | Sequence[float],
        period_s: float = CONTROL_PERIOD_S,
        offset_s: float = 0.0,
        batch: int = 1,
        name: str = "assist_as_needed",
    ) -> None:
        """config: the law's settings (None: the defaults; the controller keeps a copy).
        u_thr_us, u_max_us: this TA's calibration [us] (``0 <= u_thr_us < u_max_us``).
        period_s: control period [s] (paper: 10 ms). offset_s: when in each period the update
        runs [s], in [0, period_s) (the control stage, ``systems/control_stages.py``).
        batch: instances in this block; config and calibration per instance or shared.
        Raises ``ValueError`` naming the field on a bad value."""
        super().__init__()
        self.set_name(name)
        configs, thresholds, maxima = calibrated_instances(
            AssistAsNeededConfig, config, u_thr_us, u_max_us, batch
        )
        if not (math.isfinite(period_s) and period_s > 0.0):
            raise ValueError(f"period_s: got {period_s!r}, must be a finite number > 0")
        check_offset("offset_s", offset_s, period_s)
        self.batch = batch
        self._configs = tuple(configs)
        self._calibrations = tuple(zip(thresholds, maxima, strict=True))
        table = np.zeros((batch, PARAMS_SIZE))
        for i, (p, u_thr, u_max) in enumerate(zip(configs, thresholds, maxima, strict=True)):
            table[i, P_C_MIN] = p.c_min_mm
            table[i, P_C_THR] = p.c_thr_mm
            table[i, P_KP] = p.kp_us_per_mm
            table[i, P_KD] = p.kd_us_s_per_mm
            table[i, P_KI] = p.ki_us_per_mm_s
            table[i, P_DT] = period_s
            table[i, P_ALPHA] = period_s / (p.derivative_tau_s + period_s)
            table[i, P_U_THR] = u_thr
            table[i, P_U_MAX] = u_max
            table[i, P_SLEW] = p.slew_us_per_step
            table[i, P_RESET_AT_TOE_OFF] = float(p.integral_reset == "toe_off")
            table[i, P_RESET_OUTSIDE_C_MIN] = float(p.integral_reset == "leave_c_min")
            table[i, P_HOLD_WHEN_INVALID] = float(p.invalid_clearance == "hold")
            table[i, P_SWING_CODE] = _SWING
        self._table = table

        self._clearance = self.DeclareVectorInputPort("clearance", batch)
        self._valid = self.DeclareVectorInputPort("clearance_valid", batch)
        self._phase = self.DeclareVectorInputPort("phase", batch)
        self._out_group = self.DeclareDiscreteState(batch)
        # All zero: not in swing before the first step, so a first swing sample is a toe-off.
        self._mem_group = self.DeclareDiscreteState(batch * MEMORY_SIZE)
        self.DeclareStateOutputPort("pulse_width_us", self._out_group)
        self._out = int(self._out_group)  # plain ints index faster on the hot path
        self._mem = int(self._mem_group)
        self.DeclarePeriodicDiscreteUpdateEvent(period_s, offset_s, self._update)

    @property
    def config(self) -> AssistAsNeededConfig:
        """A copy of the configuration this controller was built with (instance 0's)."""
        return dataclasses.replace(self._configs[0])

    @property
    def calibration(self) -> tuple[float, float]:
        """(u_thr_us, u_max_us) this controller was built with (instance 0's)."""
        return self._calibrations[0]

    def _update(self, context: Context, discrete_state: DiscreteValues) -> None:
        # ``discrete_state`` starts as a copy of the current state: the compiled step advances
        # the memory in place; the outputs are written only when one changed.
        memory = discrete_state.get_mutable_value(self._mem)
        if aan_step(self._clearance.Eval(context), self._valid.Eval(context),
                    self._phase.Eval(context), memory, self._table):
            discrete_state.get_mutable_value(self._out)[:] = memory[M_OUTPUT::MEMORY_SIZE]
