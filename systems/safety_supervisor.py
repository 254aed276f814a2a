"""The last block before the stimulator: hard limits, marker watchdog, device-fault stop.

Every command to the stimulator passes through here, in simulation, replay and on hardware.
Per channel it enforces a maximum pulse width, current, charge per pulse and total charge per
run; it zeroes both legs when the marker stream is older than ``stale_time_s`` (MARKERS_STALE)
and one leg's TA and GS when that foot's clearance is invalid, or the markers its gait phase
needs are missing, for longer than ``stale_time_s`` (CLEARANCE_INVALID_LEFT / _RIGHT); it
zeroes everything on a stimulator fault and when a set-up check fails (GROUND_MISMATCH,
MARKER_SWAP, MARKER_SLIP: always latched). Each
intervention sets a :class:`systems.gait_codes.Fault` bit on the ``fault`` port (logged as
``supervisor/fault``).
Latching faults (all kinds by default except a brief clearance dropout) hold every channel at
zero until the operator's ``reset`` has a rising edge; nothing is clipped: an over-limit command
is refused (zeroed), never shortened, because a command over a hard limit means something upstream
is wrong. On every channel the pulse width sent may rise by at most ``max_rise_us_per_step``
above the previous step's output (the paper's slew limit, 50 us per 10 ms step): a faster rise
(e.g. a leg's channels released after an invalid-clearance hold, or a reset) is ramped up at that
rate. Decreases are never limited: a safety stop jumps to 0 at once, by design.

Both outputs are direct feedthrough (computed from this step's inputs and the latched state), so
a new fault zeroes stimulation in the step it appears. The periodic update latches faults and
integrates the charge it let through.
"""

# No ``from __future__ import annotations``: Drake's yaml_load_typed reads the field types of
# SafetySupervisorConfig at run time.

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import (
    BasicVector,
    Context,
    DiscreteValues,
    LeafSystem,
    ValueProducer,
)

from systems.batch import per_instance, shared
from systems.channels import (
    CHANNELS,
    CONTROL_PERIOD_S,
    DEFAULT_FREQUENCY_HZ,
    DEFAULT_SLEW_US_PER_STEP,
    NUM_CHANNELS,
    STIMULATION_PORT_SIZE,
    channel_index,
    leg_channels,
)
from systems.control_stages import check_offset
from systems.gait_codes import Fault
from systems.safety_rules import (
    CFG_LATCH_INVALID,
    CFG_LATCH_MASK,
    CFG_LATCH_STALE,
    CFG_MAX_RISE,
    CFG_MC_PER_US_MA,
    CFG_STALE_STEPS,
    CFG_STALE_TIME,
    CHARGE,
    CONFIG_SIZE,
    FAULT_BITS,
    LATCHED,
    LEG_BIT,
    LEG_GS,
    LEG_TA,
    LIMIT_FAULTS,
    STATE_SIZE,
    STIMULATOR_FAULT,
    apply_rules,
    apply_rules_batch,
)

# Device ceilings (RehaMove3, ScienceMode: 0-130 mA; point duration up to 4095 us), used as the
# allowed range of the limits themselves.
_DEVICE_MAX_CURRENT_MA = 130.0
_DEVICE_MAX_PULSE_WIDTH_US = 4095.0
DEVICE_MAX_PULSE_WIDTH_US = _DEVICE_MAX_PULSE_WIDTH_US
"""The stimulator's longest pulse [us]: as ``max_rise_us_per_step`` it never binds."""

HEALTH_FIELDS: tuple[str, ...] = (
    "marker_age_s",
    "clearance_valid_left",
    "clearance_valid_right",
    "device_fault",
    "ground_mismatch",
    "marker_swap",
    "marker_slip",
    "gait_markers_left",
    "gait_markers_right",
)
"""Layout of the ``health`` input: marker age [s], each leg's clearance validity (0/1), the
stimulator's DeviceStatus code (0 = OK), the set-up checks' flags (0/1): the ground monitor's
mismatch (``systems/ground_monitor.py``) and the marker monitor's swap and slip
(``systems/marker_monitor.py``), and each leg's gait markers seen (0/1, the marker monitor's:
the leg's PP2 and the two ASIS markers its gait phase needs; a leg is valid when both its
clearance and its gait markers are)."""
HEALTH_PORT_SIZE = len(HEALTH_FIELDS)

def _per_channel(name: str, value: float | Sequence[float]) -> tuple[float, ...]:
    if isinstance(value, int | float):
        return (float(value),) * NUM_CHANNELS
    values = tuple(float(v) for v in value)
    if len(values) != NUM_CHANNELS:
        raise ValueError(
            f"{name}: got {len(values)} values, must be one per channel {CHANNELS} or one number"
        )
    return values


@dataclass
class SafetySupervisorConfig:
    """The supervisor's configuration, the same for every channel: the scenario's ``supervisor``
    section, defined here once and embedded by the scenario. :meth:`params` turns it, with the
    participant's calibration, into the block's :class:`SafetySupervisorParams`.

    max_pulse_width_us: null (default) = each muscle's calibrated ``u_max_us`` plus
        ``pulse_width_margin_us`` [us], so no command above a participant's u_max ever reaches
        them; a number = that limit on every channel.
    max_current_ma, max_charge_per_pulse_uc, max_total_charge_mc, stale_time_s, latch_*: see
        :class:`SafetySupervisorParams` (current [mA], charge per pulse [uC], total charge per
        channel and run [mC], stale time [s]). A plain (not frozen) dataclass so that Drake's
        ``yaml_load_typed`` can fill it.
    """

    max_pulse_width_us: float | None = None
    pulse_width_margin_us: float = 0.0
    max_current_ma: float = 40.0
    max_charge_per_pulse_uc: float = 25.0
    max_total_charge_mc: float = 30.0
    stale_time_s: float = 0.05
    latch_limits: bool = True
    latch_stale_markers: bool = True
    latch_invalid_clearance: bool = False
    latch_stimulator: bool = True

    def validate(self) -> None:
        """Raise ``ValueError("<field>: got <value>, must be ...")`` on the first bad field
        (the limits themselves are checked by :class:`SafetySupervisorParams`)."""
        margin = self.pulse_width_margin_us
        if not (isinstance(margin, int | float) and math.isfinite(margin) and 0.0 <= margin):
            raise ValueError(f"pulse_width_margin_us: got {margin!r}, must be a number >= 0 us")
        self.params(u_max_us=None)

    def params(
        self,
        *,
        u_max_us: Sequence[float] | None,
        frequency_hz: float = DEFAULT_FREQUENCY_HZ,
        period_s: float = CONTROL_PERIOD_S,
        offset_s: float = 0.0,
    ) -> "SafetySupervisorParams":
        """The block's parameters: ``u_max_us`` per channel (:data:`CHANNELS` order) is the
        participant's calibration, used when ``max_pulse_width_us`` is null (None: the block's
        own default limit); ``frequency_hz`` the pulse frequency; ``period_s``, ``offset_s``
        the control stage."""
        fields = dataclasses.asdict(self)  # the config's fields are the parameters' names
        margin = fields.pop("pulse_width_margin_us")
        if self.max_pulse_width_us is not None:
            fields["max_pulse_width_us"] = float(self.max_pulse_width_us)
        elif u_max_us is not None:
            fields["max_pulse_width_us"] = tuple(float(u) + margin for u in u_max_us)
        else:
            fields["max_pulse_width_us"] = SafetySupervisorParams.max_pulse_width_us
        return SafetySupervisorParams(
            frequency_hz=frequency_hz, period_s=period_s, offset_s=offset_s, **fields
        )


@dataclass(frozen=True)
class SafetySupervisorParams:
    """Hard limits and watchdog settings (per-channel values in :data:`CHANNELS` order; a single
    number applies to all four channels).

    max_pulse_width_us: default 500 us: the RehaMove3's channel-list-mode maximum and above any
        u_max the paper's calibration (50 us steps until discomfort) is likely to reach.
    max_current_ma: default 40 mA: the paper stimulates at 25 mA; 40 mA leaves room for an
        operator who raises the current for a participant with high thresholds, while stopping a
        unit error (A for mA, a scaled value) long before the device's 130 mA.
    max_charge_per_pulse_uc: default 25 uC (pulse width x current, one phase). At the defaults
        above the product is at most 20 uC, so this binds only if a current or pulse-width limit
        is raised (e.g. 60 mA x 500 us = 30 uC).
    max_total_charge_mc: default 30 mC per channel per run: the paper's protocol (25 mA, ~300 us,
        25 Hz, swing only, 1 cycle in 4, 3 min) uses about 3-4 mC; 30 mC also allows a
        3 min run stimulated every cycle. The check uses the supervisor's own integral of what it
        let through, which never decreases (a reset does not give charge back).
    max_rise_us_per_step: the pulse width sent on a channel may rise by at most this much above
        the previous step's output [us per step]; a faster rise is ramped up at this rate (a
        rate limit, not a refusal: the command itself is in range, only its onset is too
        abrupt). Default 50 us: the paper's slew limit ("50 us per time step (10 ms)"); the
        controllers already respect it, so this binds only where the gate or the supervisor
        itself would release a channel straight to a high command (after an invalid-clearance
        hold or a reset). Decreases are not limited: stopping is always allowed at once.
    frequency_hz: pulse frequency used to integrate charge [Hz] (the paper: 25 Hz).
    stale_time_s: data older or invalid for longer than this stops stimulation (default 0.05 s,
        5 capture frames at 100 Hz).
    period_s: control period [s].
    offset_s: when in each period the update runs [s], in [0, period_s) (the control stage,
        ``systems/control_stages.py``; default 0, the period's start).
    latch_limits: a limit violation latches (default True; False zeroes the offending channel for
        that step only).
    latch_stale_markers: ``marker_age > stale_time_s`` (the capture stream stopped or lags)
        latches both legs (default True: the controllers would act on old data).
    latch_invalid_clearance: a leg's ``clearance_valid == 0`` for longer than ``stale_time_s``
        latches (default False: brief occlusions are normal in motion capture, e.g. a foot hidden
        by the other leg in stance when its TA is not stimulated anyway; the leg's channels are
        held at 0 while it lasts and its CLEARANCE_INVALID_<LEG> bit is set, then stimulation
        resumes).
    latch_stimulator: a non-OK ``device_fault`` latches (default True).
    """

    # The defaults shared with the YAML-facing config are stated once, in SafetySupervisorConfig.
    max_pulse_width_us: tuple[float, ...] | float = 500.0
    max_current_ma: tuple[float, ...] | float = SafetySupervisorConfig.max_current_ma
    max_charge_per_pulse_uc: tuple[float, ...] | float = (
        SafetySupervisorConfig.max_charge_per_pulse_uc
    )
    max_total_charge_mc: tuple[float, ...] | float = SafetySupervisorConfig.max_total_charge_mc
    max_rise_us_per_step: float = DEFAULT_SLEW_US_PER_STEP
    frequency_hz: float = DEFAULT_FREQUENCY_HZ
    stale_time_s: float = SafetySupervisorConfig.stale_time_s
    period_s: float = CONTROL_PERIOD_S
    offset_s: float = 0.0
    latch_limits: bool = SafetySupervisorConfig.latch_limits
    latch_stale_markers: bool = SafetySupervisorConfig.latch_stale_markers
    latch_invalid_clearance: bool = SafetySupervisorConfig.latch_invalid_clearance
    latch_stimulator: bool = SafetySupervisorConfig.latch_stimulator

    def __post_init__(self) -> None:
        ranges = {
            "max_pulse_width_us": (_DEVICE_MAX_PULSE_WIDTH_US, "us"),
            "max_current_ma": (_DEVICE_MAX_CURRENT_MA, "mA"),
            "max_charge_per_pulse_uc": (
                _DEVICE_MAX_PULSE_WIDTH_US * _DEVICE_MAX_CURRENT_MA / 1000.0,
                "uC",
            ),
            "max_total_charge_mc": (1000.0, "mC"),
        }
        for name, (upper, unit) in ranges.items():
            values = _per_channel(name, getattr(self, name))
            for channel, v in zip(CHANNELS, values, strict=True):
                if not (math.isfinite(v) and 0.0 < v <= upper):
                    raise ValueError(
                        f"{name}: got {v} for {channel}, must be in (0, {upper:g}] {unit}"
                    )
            object.__setattr__(self, name, values)
        if not (
            isinstance(self.max_rise_us_per_step, int | float)
            and math.isfinite(self.max_rise_us_per_step)
            and 0.0 < self.max_rise_us_per_step <= _DEVICE_MAX_PULSE_WIDTH_US
        ):
            raise ValueError(
                f"max_rise_us_per_step: got {self.max_rise_us_per_step}, must be in "
                f"(0, {_DEVICE_MAX_PULSE_WIDTH_US:g}] us"
            )
        if not (math.isfinite(self.frequency_hz) and 0.0 < self.frequency_hz <= 100.0):
            raise ValueError(f"frequency_hz: got {self.frequency_hz}, must be in (0, 100] Hz")
        if not (math.isfinite(self.period_s) and 0.0 < self.period_s <= 0.1):
            raise ValueError(f"period_s: got {self.period_s}, must be in (0, 0.1] s")
        if not (math.isfinite(self.stale_time_s) and 0.0 <= self.stale_time_s <= 0.5):
            raise ValueError(f"stale_time_s: got {self.stale_time_s}, must be in [0, 0.5] s")
        check_offset("offset_s", self.offset_s, self.period_s)

    def stale_steps(self) -> int:
        """Invalid for n consecutive steps lasts n periods: "longer than stale_time_s" is
        n > stale_steps() (5 at the defaults, so the 6th invalid step is zeroed)."""
        return int(math.floor(self.stale_time_s / self.period_s + 1e-9))

    def latch_mask(self) -> int:
        """Fault bits that latch whatever their cause (stale-marker bits are decided per cause)."""
        mask = 0
        if self.latch_limits:
            mask |= LIMIT_FAULTS
        if self.latch_stimulator:
            mask |= STIMULATOR_FAULT
        return mask


HEALTHY: tuple[float, ...] = (0.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 1.0)
"""A ``health`` input with nothing wrong (:data:`HEALTH_FIELDS`: fresh markers, both legs'
clearance valid, the stimulator OK, no set-up check failed)."""


class SupervisorRules:
    """The supervisor's rules (:func:`systems.safety_rules.apply_rules`) on the constant arrays
    of one :class:`SafetySupervisorParams`, with a state of their own.

    :class:`SafetySupervisor` takes its arrays from here (its state is the Drake context's).
    A procedure that stimulates outside a diagram steps one itself (``identify --hardware``'s
    bursts, ``fesdiagram/lab/identification.py``), so every command it sends has passed the
    very rules the supervisor applies: one copy of the safety rules.
    """

    def __init__(self, params: SafetySupervisorParams) -> None:
        p = params
        self.params = params
        self.limits = np.array(
            [p.max_pulse_width_us, p.max_current_ma, p.max_charge_per_pulse_uc,
             p.max_total_charge_mc]
        ).T.copy()
        """(4, 4): per channel max pulse width [us], current [mA], charge per pulse [uC],
        total charge [mC]."""
        # charge of one step [mC] = pw [us] * I [mA] * 1e-6 [mC per us*mA] * pulses per step
        config = np.zeros(CONFIG_SIZE)
        config[CFG_MC_PER_US_MA] = 1e-6 * p.frequency_hz * p.period_s
        config[CFG_MAX_RISE] = float(p.max_rise_us_per_step)
        config[CFG_STALE_TIME] = p.stale_time_s
        config[CFG_STALE_STEPS] = float(p.stale_steps())
        config[CFG_LATCH_MASK] = float(p.latch_mask())
        config[CFG_LATCH_STALE] = float(p.latch_stale_markers)
        config[CFG_LATCH_INVALID] = float(p.latch_invalid_clearance)
        self.config = config
        legs = np.zeros((2, 3), dtype=np.int64)
        for row, (leg, bit) in enumerate(
            (("left", Fault.CLEARANCE_INVALID_LEFT), ("right", Fault.CLEARANCE_INVALID_RIGHT))
        ):
            legs[row, LEG_TA], legs[row, LEG_GS] = (channel_index(c) for c in leg_channels(leg))
            legs[row, LEG_BIT] = int(bit)
        self.legs = legs
        self.state = np.zeros(STATE_SIZE)
        """The rules' state at the start of a run (12, ``systems/safety_rules.py``)."""

    def step(
        self, stimulation: Sequence[float], health: Sequence[float] = HEALTHY, reset: float = 0.0
    ) -> tuple[np.ndarray, int, int]:
        """One period: ``(what to send (8), fault flags acting now, latched flags)``, the
        state advanced (the supervisor's output and update of one step)."""
        out = np.empty(STIMULATION_PORT_SIZE)
        faults, latched = apply_rules(
            self.state, np.ascontiguousarray(stimulation, dtype=float),
            np.ascontiguousarray(health, dtype=float), float(reset), self.limits, self.config,
            self.legs, FAULT_BITS, out,
        )
        return out, int(faults), int(latched)

    def copy(self) -> "SupervisorRules":
        """The same rules with a copy of the state (a dry run leaves this one as it is)."""
        other = object.__new__(SupervisorRules)
        other.__dict__.update(self.__dict__)
        other.state = self.state.copy()
        return other

    def delivered_charge_mc(self) -> np.ndarray:
        """Charge let through so far per channel [mC], :data:`CHANNELS` order."""
        return self.state[CHARGE : CHARGE + NUM_CHANNELS].copy()

    def latched_faults(self) -> Fault:
        """Fault flags latched after the last step (Fault.NONE: none)."""
        return Fault(int(self.state[LATCHED]))


class SafetySupervisor(LeafSystem):
    """Limits, watchdog and fault latch on the 8-vector ``stimulation``.

    Inputs: ``stimulation`` (8: pulse width us, then current mA, in :data:`CHANNELS` order),
    ``health`` (9, :data:`HEALTH_FIELDS`: marker age [s], clearance validity left and right
    (0/1), stimulator DeviceStatus (0 = OK), the set-up checks' flags, each leg's gait markers
    seen; gathered into one port so a step costs one Eval),
    ``reset`` (1; a rising edge through 0.5 clears the latch; connect a ConstantVectorSource(0)
    when there is no operator).
    Outputs (direct feedthrough from all inputs and the state): ``stimulation`` (8, zeroed on a
    fault, pulse widths rising by at most ``max_rise_us_per_step`` per step) and ``fault`` (1,
    Fault flags: latched ones plus those acting this step).

    ``batch`` = N supervisors in one block (``systems/batch.py``): every port N times its size,
    instance-major; each instance has its own state (latch, timers, delivered charge), its own
    reset and its own :class:`SafetySupervisorParams` (one for all or one per instance; they
    share ``period_s`` and ``offset_s``), so one instance's fault never touches another's
    stimulation (:func:`systems.safety_rules.apply_rules_batch`).
    """

    def __init__(
        self,
        params: SafetySupervisorParams | Sequence[SafetySupervisorParams] = (
            SafetySupervisorParams()
        ),
        *,
        batch: int = 1,
        name: str = "supervisor",
    ) -> None:
        super().__init__()
        instances = per_instance("params", params, batch, SafetySupervisorParams)
        period = shared("period_s", [p.period_s for p in instances])
        offset = shared("offset_s", [p.offset_s for p in instances])
        self.params = instances[0]
        self.instance_params = tuple(instances)
        self.batch = batch
        self.set_name(name)
        # The rules' constants as the arrays of systems.safety_rules (fixed for the run).
        rules = [SupervisorRules(p) for p in instances]
        # per instance, stacked (the batch kernel's); instance 0's alone
        self._all_limits = np.ascontiguousarray(np.array([r.limits for r in rules]))
        self._all_config = np.ascontiguousarray(np.array([r.config for r in rules]))
        self._limits, self._config = self._all_limits[0], self._all_config[0]
        self._legs = shared("legs", [r.legs for r in rules], key=lambda legs: legs.tolist())

        self._stim = self.DeclareVectorInputPort("stimulation", batch * STIMULATION_PORT_SIZE)
        # The scalar health signals in one port (one Eval per step instead of four);
        # the builder gathers them with a C++ Multiplexer. Layout: HEALTH_FIELDS.
        self._health = self.DeclareVectorInputPort("health", batch * HEALTH_PORT_SIZE)
        self._reset = self.DeclareVectorInputPort("reset", batch)
        self._xd = int(self.DeclareDiscreteState(np.zeros(batch * STATE_SIZE)))  # int: faster
        self.DeclarePeriodicDiscreteUpdateEvent(period, offset, self._update)
        prereqs = {self.all_input_ports_ticket(), self.xd_ticket()}
        # The rules run once per step: both outputs and the update read this cache entry.
        self._result = self.DeclareCacheEntry(
            "supervisor result",
            ValueProducer(allocate=lambda: AbstractValue.Make([None]), calc=self._calc_result),
            prerequisites_of_calc=prereqs,
        )
        prereqs = {self._result.ticket()}
        self.DeclareVectorOutputPort(
            "stimulation",
            batch * STIMULATION_PORT_SIZE,
            self._calc_stimulation,
            prerequisites_of_calc=prereqs,
        )
        self.DeclareVectorOutputPort(
            "fault", batch, self._calc_fault, prerequisites_of_calc=prereqs
        )

    # -- the rules (systems.safety_rules) on this step's inputs --------------------------------

    def _evaluate(self, context: Context) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Apply the rules to this step's inputs.

        Returns (stimulation to send, fault flags acting now per instance, state after this
        step). Shared by both outputs and the update so that what is sent, what is flagged and
        what is integrated can never disagree.
        """
        x = context.get_discrete_state(self._xd).CopyToVector()  # a copy: the next state
        out = np.empty(self.batch * STIMULATION_PORT_SIZE)
        fault = np.empty(self.batch)
        apply_rules_batch(
            x, self._stim.Eval(context), self._health.Eval(context), self._reset.Eval(context),
            self._all_limits, self._all_config, self._legs, FAULT_BITS, out, fault,
        )
        return out, fault, x

    # -- ports and events ----------------------------------------------------------------------

    def _calc_result(self, context: Context, value: AbstractValue) -> None:
        value.get_mutable_value()[0] = self._evaluate(context)  # in place: no deep copy

    def _calc_stimulation(self, context: Context, output: BasicVector) -> None:
        output.get_mutable_value()[:] = self._result.Eval(context)[0][0]

    def _calc_fault(self, context: Context, output: BasicVector) -> None:
        output.get_mutable_value()[:] = self._result.Eval(context)[0][1]

    def _update(self, context: Context, discrete_state: DiscreteValues) -> None:
        discrete_state.get_mutable_value(self._xd)[:] = self._result.Eval(context)[0][2]

    # -- queries for the runner ----------------------------------------------------------------

    def latched_faults(self, context: Context, instance: int = 0) -> Fault:
        """Fault flags latched in ``context`` (the supervisor's own context) for ``instance``,
        Fault.NONE if none.

        Reflects the state after the last update; a fault that appears at a step shows in the
        ``fault`` output at once and here after that step's update.
        """
        x = context.get_discrete_state(self._xd)
        return Fault(int(x.GetAtIndex(STATE_SIZE * instance + LATCHED)))

    def is_latched(self, context: Context, instance: int = 0) -> bool:
        """True while any fault of ``instance`` is latched (stimulation held at zero until
        reset)."""
        return self.latched_faults(context, instance) != Fault.NONE

    def delivered_charge_mc(self, context: Context, instance: int = 0) -> np.ndarray:
        """Charge let through so far per channel [mC], :data:`CHANNELS` order (``instance``)."""
        value = context.get_discrete_state(self._xd).value()
        start = STATE_SIZE * instance + CHARGE
        return np.array(value[start : start + NUM_CHANNELS])
