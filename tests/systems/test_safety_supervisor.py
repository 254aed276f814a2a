"""SafetySupervisor: limits, watchdog, device faults, latch and reset; alone and in a diagram."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import (
    Context,
    DiagramBuilder,
    DiscreteValues,
    LeafSystem,
)
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput, Multiplexer

from systems.channels import CHANNELS, channel_index
from systems.gait_codes import DeviceStatus, Fault
from systems.safety_supervisor import (
    HEALTH_FIELDS,
    HEALTHY,
    SafetySupervisor,
    SafetySupervisorParams,
    SupervisorRules,
)

TA_L, TA_R, GS_L, GS_R = (channel_index(c) for c in CHANNELS)
OK_CMD = [300.0, 250.0, 200.0, 150.0, 25.0, 25.0, 25.0, 25.0]  # within every default limit
# The device's pulse-width ceiling as the rise limit: it never binds, so the tests of the other
# rules see commands pass (or resume) in one step; the rise limit has its own tests below.
NO_RISE_LIMIT = 4095.0


def no_rise_params(**kwargs: object) -> SafetySupervisorParams:
    """SafetySupervisorParams with the rise limit out of the way (unless given)."""
    return SafetySupervisorParams(**{"max_rise_us_per_step": NO_RISE_LIMIT, **kwargs})


class Bench:
    """One supervisor with every input fixed; ``step`` runs one periodic update."""

    def __init__(self, params: SafetySupervisorParams | None = None) -> None:
        self.sup = SafetySupervisor(params or no_rise_params())
        self.ctx = self.sup.CreateDefaultContext()
        self.health = list(HEALTHY)  # HEALTH_FIELDS, nothing wrong
        self.set(stim=[0.0] * 8, age=0.0, valid=(1.0, 1.0), device=0.0, reset=0.0)

    def set(self, **inputs: object) -> None:
        for key, value in inputs.items():
            if key == "valid":
                left, right = value  # type: ignore[misc]
                self.health[HEALTH_FIELDS.index("clearance_valid_left")] = left
                self.health[HEALTH_FIELDS.index("clearance_valid_right")] = right
            elif key in HEALTH_KEYS:
                self.health[HEALTH_FIELDS.index(HEALTH_KEYS[key])] = value  # type: ignore
            else:
                v = value if isinstance(value, list) else [value]
                self.sup.GetInputPort({"stim": "stimulation", "reset": "reset"}[key]).FixValue(
                    self.ctx, v
                )
        self.sup.GetInputPort("health").FixValue(self.ctx, self.health)

    def out(self) -> list[float]:
        return list(self.sup.GetOutputPort("stimulation").Eval(self.ctx))

    def fault(self) -> int:
        return int(self.sup.GetOutputPort("fault").Eval(self.ctx)[0])

    def step(self) -> tuple[list[float], int]:
        """Outputs at this step, then the update (as the Simulator does at each period)."""
        out, fault = self.out(), self.fault()
        xd = self.sup.EvalUniquePeriodicDiscreteUpdate(self.ctx).get_vector().value()
        self.ctx.SetDiscreteState(xd)
        self.ctx.SetTime(self.ctx.get_time() + 0.01)
        return out, fault


HEALTH_KEYS = {"age": "marker_age_s", "device": "device_fault", "ground": "ground_mismatch",
               "swap": "marker_swap", "slip": "marker_slip", "gait_left": "gait_markers_left",
               "gait_right": "gait_markers_right"}
"""The benches' keyword for each scalar health field."""


class RulesBench(Bench):
    """The same bench on :class:`SupervisorRules` stepped alone, as ``identify --hardware``
    steps them outside a diagram: one copy of the rules, held to the same properties."""

    def __init__(self, params: SafetySupervisorParams | None = None) -> None:
        self.rules = SupervisorRules(params or no_rise_params())
        self.stim, self.reset = [0.0] * 8, 0.0
        self.health = list(HEALTHY)
        self.set(stim=[0.0] * 8, age=0.0, valid=(1.0, 1.0), device=0.0, reset=0.0)
        self.sup = self  # is_latched and delivered_charge_mc below, with a context argument
        self.ctx = None

    def set(self, **inputs: object) -> None:
        for key, value in inputs.items():
            if key == "stim":
                self.stim = list(value)  # type: ignore[call-overload]
            elif key == "reset":
                self.reset = float(value)  # type: ignore[arg-type]
            elif key == "valid":
                left, right = value  # type: ignore[misc]
                self.health[1], self.health[2] = left, right
            else:
                self.health[HEALTH_FIELDS.index(HEALTH_KEYS[key])] = value  # type: ignore

    def step(self) -> tuple[list[float], int]:
        out, faults, _ = self.rules.step(self.stim, self.health, self.reset)
        return list(out), faults

    def is_latched(self, _ctx: object) -> bool:
        return self.rules.latched_faults() != Fault.NONE

    def delivered_charge_mc(self, _ctx: object) -> np.ndarray:
        return self.rules.delivered_charge_mc()


def test_the_rules_alone_are_the_supervisors_rules() -> None:
    # the block takes its rule arrays from SupervisorRules: the same arrays, and the same
    # step-by-step outputs for the same inputs (here: a ramp, a fault, the latch)
    p = SafetySupervisorParams(max_total_charge_mc=0.002, max_rise_us_per_step=NO_RISE_LIMIT)
    block, alone = Bench(p), RulesBench(p)
    rules = SupervisorRules(p)
    for a, b in ((block.sup._limits, rules.limits), (block.sup._config, rules.config),
                 (block.sup._legs, rules.legs)):
        assert np.array_equal(a, b)
    for pw in (100.0, 200.0, 300.0, 300.0, 300.0, 0.0, 100.0):
        for bench in (block, alone):
            bench.set(stim=with_channel([0.0] * 8, TA_L, pw, 25.0))
        assert block.step() == alone.step()
    assert alone.sup.is_latched(None)  # the total charge limit latched both alike


def with_channel(cmd: list[float], channel: int, pw: float, ma: float) -> list[float]:
    cmd = list(cmd)
    cmd[channel], cmd[4 + channel] = pw, ma
    return cmd


def test_commands_within_limits_pass_unchanged() -> None:
    b = Bench()
    b.set(stim=OK_CMD)
    for _ in range(10):
        assert b.step() == (OK_CMD, 0)  # healthy: the supervisor is transparent
    assert not b.sup.is_latched(b.ctx)
    # 10 steps x 300 us x 25 mA x 25 Hz x 0.01 s = 18.75 uC on ta_left
    assert b.sup.delivered_charge_mc(b.ctx)[TA_L] == pytest.approx(10 * 300 * 25 * 1e-6 * 0.25)


@pytest.mark.parametrize(
    "pw, ma, params, bit",
    [
        (501.0, 25.0, {}, Fault.PULSE_WIDTH_LIMIT),  # just over 500 us
        (-1.0, 25.0, {}, Fault.PULSE_WIDTH_LIMIT),  # negative is out of range too
        (math.nan, 25.0, {}, Fault.PULSE_WIDTH_LIMIT),  # NaN never passes
        (300.0, 40.5, {}, Fault.CURRENT_LIMIT),  # just over 40 mA
        (300.0, math.nan, {}, Fault.CURRENT_LIMIT),
        # 500 us x 60 mA = 30 uC > 25 uC once the current limit is raised to 60 mA
        (500.0, 60.0, {"max_current_ma": 60.0}, Fault.CHARGE_PER_PULSE_LIMIT),
    ],
)
def test_limit_violation_zeroes_all_in_the_same_step_and_latches(
    pw: float, ma: float, params: dict, bit: Fault
) -> None:
    b = Bench(no_rise_params(**params))
    b.set(stim=with_channel(OK_CMD, TA_R, pw, ma))
    out, fault = b.step()
    assert out == [0.0] * 8  # refused, not clipped, and latched at once: everything off
    assert fault == bit
    assert b.sup.latched_faults(b.ctx) == bit
    b.set(stim=OK_CMD)  # a good command does not unlatch
    assert b.step() == ([0.0] * 8, int(bit))


def test_reset_rising_edge_clears_the_latch() -> None:
    b = Bench()
    b.set(stim=with_channel(OK_CMD, GS_L, 600.0, 25.0))
    b.step()
    b.set(stim=OK_CMD, reset=1.0)
    assert b.step() == (OK_CMD, 0)  # rising edge: cleared in the same step
    b.set(stim=with_channel(OK_CMD, GS_L, 600.0, 25.0))
    assert b.step()[0] == [0.0] * 8  # a new violation latches again
    b.set(stim=OK_CMD)  # reset still held high: no new edge, stays latched
    assert b.step() == ([0.0] * 8, int(Fault.PULSE_WIDTH_LIMIT))
    b.set(reset=0.0)
    b.step()
    b.set(reset=1.0)
    assert b.step() == (OK_CMD, 0)


def test_reset_does_not_clear_a_fault_that_persists() -> None:
    b = Bench()
    b.set(stim=OK_CMD, device=float(DeviceStatus.NO_ACK))
    b.step()
    b.set(reset=1.0)
    # the device is still failing: re-latched in the very step of the reset
    assert b.step() == ([0.0] * 8, int(Fault.STIMULATOR))


@pytest.mark.parametrize("bench_type", [Bench, RulesBench], ids=["block", "rules_alone"])
@pytest.mark.parametrize(
    "key, bit",
    [("ground", Fault.GROUND_MISMATCH), ("swap", Fault.MARKER_SWAP), ("slip", Fault.MARKER_SLIP)],
)
def test_a_failed_set_up_check_zeroes_everything_in_its_step_and_latches(
    bench_type: type, key: str, bit: Fault
) -> None:
    b = bench_type(no_rise_params(latch_limits=False, latch_stimulator=False))
    b.set(stim=OK_CMD)
    assert b.step() == (OK_CMD, 0)
    b.set(**{key: 1.0})
    # the monitor's flag zeroes all four channels in the step it arrives, whatever the other
    # latches are set to: a set-up that does not match stays wrong
    assert b.step() == ([0.0] * 8, int(bit))
    assert b.sup.is_latched(b.ctx)
    b.set(**{key: 1.0}, reset=1.0)  # a reset while the monitor still says so: latched again
    assert b.step() == ([0.0] * 8, int(bit))
    b.set(**{key: math.nan}, reset=0.0)  # NaN is no pass either
    assert b.step()[0] == [0.0] * 8


@pytest.mark.parametrize("bench_type", [Bench, RulesBench], ids=["block", "rules_alone"])
def test_missing_gait_markers_hold_that_leg_like_an_invalid_clearance(bench_type: type) -> None:
    b = bench_type()
    b.set(stim=OK_CMD)
    b.step()
    b.set(gait_right=0.0)  # RPP2 or the pelvis gone: the right leg's gait phase holds
    for _ in range(5):  # tolerated for stale_time_s (5 steps)
        assert b.step()[0][TA_R] == OK_CMD[TA_R]
    out, fault = b.step()
    # from the 6th step the right TA and GS are 0, the left goes on; nothing latched
    assert out[TA_R] == out[GS_R] == 0.0 and out[TA_L] == OK_CMD[TA_L]
    assert fault == Fault.CLEARANCE_INVALID_RIGHT and not b.sup.is_latched(b.ctx)
    b.set(gait_right=1.0)
    assert b.step()[0][TA_R] > 0.0  # back (ramping at the rise limit)


def test_unlatched_limits_zero_only_the_offending_channel() -> None:
    b = Bench(no_rise_params(latch_limits=False))
    b.set(stim=with_channel(OK_CMD, TA_R, 700.0, 25.0))
    out, fault = b.step()
    assert out == with_channel(OK_CMD, TA_R, 0.0, 0.0)  # others unaffected
    assert fault == Fault.PULSE_WIDTH_LIMIT
    b.set(stim=OK_CMD)
    assert b.step() == (OK_CMD, 0)  # nothing latched


def test_total_charge_is_never_exceeded() -> None:
    # per step: 300 us x 25 mA x 25 Hz x 0.01 s = 1.875e-3 mC; 0.01 mC allows 5 steps
    limit = 0.01
    b = Bench(no_rise_params(max_total_charge_mc=limit))
    b.set(stim=OK_CMD)
    for _ in range(5):
        assert b.step() == (OK_CMD, 0)
    out, fault = b.step()  # the 6th step would bring ta_left to 0.01125 mC
    assert out == [0.0] * 8 and fault & Fault.TOTAL_CHARGE_LIMIT
    assert b.sup.delivered_charge_mc(b.ctx)[TA_L] == pytest.approx(5 * 1.875e-3)
    assert b.sup.delivered_charge_mc(b.ctx)[TA_L] <= limit
    b.set(reset=1.0)
    out, fault = b.step()  # a reset gives no charge back: ta_left's command is still refused
    assert out == [0.0] * 8 and fault == Fault.TOTAL_CHARGE_LIMIT


def test_stale_marker_stream_zeroes_both_legs_and_latches() -> None:
    b = Bench()
    b.set(stim=OK_CMD, age=0.05)
    assert b.step() == (OK_CMD, 0)  # 50 ms old is not "longer than" 50 ms
    b.set(age=0.06)
    # the stream's own bit: no foot's clearance is blamed (both are valid here)
    stale = int(Fault.MARKERS_STALE)
    assert b.step() == ([0.0] * 8, stale)  # zero within the same control step
    b.set(age=0.0)
    assert b.step() == ([0.0] * 8, stale)  # latched until reset
    b.set(age=math.nan)
    assert b.fault() == stale  # an unknown age counts as stale


def test_invalid_clearance_zeroes_that_leg_after_stale_time_without_latching() -> None:
    b = Bench()
    b.set(stim=OK_CMD, valid=(0.0, 1.0))
    for _ in range(5):  # invalid for 10 .. 50 ms: a brief occlusion, keep stimulating
        assert b.step() == (OK_CMD, 0)
    left_off = with_channel(with_channel(OK_CMD, TA_L, 0.0, 0.0), GS_L, 0.0, 0.0)
    for _ in range(3):  # 60 ms and longer: the left leg's TA and GS are held at zero
        assert b.step() == (left_off, int(Fault.CLEARANCE_INVALID_LEFT))
    assert not b.sup.is_latched(b.ctx)  # default: clearance dropouts do not latch
    b.set(valid=(1.0, 1.0))
    assert b.step() == (OK_CMD, 0)  # resumes as soon as the clearance is valid


def test_first_command_ramps_up_at_the_rise_limit() -> None:
    b = Bench(SafetySupervisorParams())  # default rise limit: 50 us per step (the paper's slew)
    b.set(stim=OK_CMD)
    # from 0 us: 50, 100, ... up to each channel's command (300, 250, 200, 150 us); currents are
    # not rate limited (the pulse width carries the ramp)
    for k in range(1, 8):
        want = [min(50.0 * k, OK_CMD[c]) for c in range(4)] + OK_CMD[4:]
        assert b.step() == (want, 0)
    assert b.step() == (OK_CMD, 0)  # reached: transparent again
    # the rise limit integrates what was actually sent: 50 us x 25 mA x 0.25 pulses per step...
    sent_ta_left = sum(min(50.0 * k, 300.0) for k in range(1, 9))
    assert b.sup.delivered_charge_mc(b.ctx)[TA_L] == pytest.approx(
        sent_ta_left * 25 * 1e-6 * 0.25
    )


def test_decreases_are_not_rate_limited_and_a_stop_is_immediate() -> None:
    b = Bench(SafetySupervisorParams())
    b.set(stim=OK_CMD)
    for _ in range(7):
        b.step()
    assert b.step()[0] == OK_CMD
    b.set(stim=with_channel(OK_CMD, TA_L, 20.0, 25.0))
    assert b.step()[0] == with_channel(OK_CMD, TA_L, 20.0, 25.0)  # 300 -> 20 us in one step
    b.set(device=float(DeviceStatus.NO_ACK))
    assert b.step() == ([0.0] * 8, int(Fault.STIMULATOR))  # a safety stop jumps to 0 by design


def test_clearance_release_ramps_back_up_instead_of_jumping() -> None:
    b = Bench(SafetySupervisorParams())
    b.set(stim=OK_CMD)
    for _ in range(8):
        b.step()
    b.set(valid=(0.0, 1.0))
    for _ in range(6):  # the 6th invalid step holds the left leg at 0
        out, _ = b.step()
    assert out == with_channel(with_channel(OK_CMD, TA_L, 0.0, 0.0), GS_L, 0.0, 0.0)
    b.set(valid=(1.0, 1.0))
    # released: the left TA (300 us) and GS (200 us) come back at 50 us per step, not at once
    for k in range(1, 7):
        out, fault = b.step()
        assert (out[TA_L], out[GS_L]) == (min(50.0 * k, 300.0), min(50.0 * k, 200.0))
        assert (out[TA_R], out[GS_R]) == (OK_CMD[TA_R], OK_CMD[GS_R])  # right leg unaffected
        assert fault == 0  # a rate limit, not a fault
    assert b.step()[0] == OK_CMD


def test_reset_ramps_up_from_zero() -> None:
    b = Bench(SafetySupervisorParams())
    b.set(stim=with_channel(OK_CMD, GS_L, 600.0, 25.0))
    assert b.step()[0] == [0.0] * 8  # latched
    b.set(stim=OK_CMD, reset=1.0)
    # cleared in the same step, but the output restarts from the 0 us it sent last step
    assert b.step() == ([50.0] * 4 + OK_CMD[4:], 0)


def test_invalid_clearance_latches_when_asked() -> None:
    b = Bench(no_rise_params(latch_invalid_clearance=True))
    b.set(stim=OK_CMD, valid=(1.0, 0.0))
    for _ in range(5):
        b.step()
    assert b.step() == ([0.0] * 8, int(Fault.CLEARANCE_INVALID_RIGHT))
    b.set(valid=(1.0, 1.0))
    assert b.step() == ([0.0] * 8, int(Fault.CLEARANCE_INVALID_RIGHT))  # latched


@pytest.mark.parametrize("status", [float(s) for s in DeviceStatus if s != 0] + [math.nan])
def test_any_device_fault_zeroes_everything_and_latches(status: float) -> None:
    b = Bench()
    b.set(stim=OK_CMD, device=status)
    assert b.step() == ([0.0] * 8, int(Fault.STIMULATOR))
    b.set(device=0.0)
    assert b.step() == ([0.0] * 8, int(Fault.STIMULATOR))
    assert b.sup.latched_faults(b.ctx) == Fault.STIMULATOR


def test_both_outputs_are_feedthrough_from_every_input() -> None:
    sup = SafetySupervisor()
    # a new fault must zero the command in the same step: outputs depend on this step's inputs
    for i in range(sup.num_input_ports()):
        for o in range(sup.num_output_ports()):
            assert sup.HasDirectFeedthrough(i, o), (i, o)
    assert sup.get_name() == "supervisor"


@pytest.mark.parametrize(
    "kwargs, words",
    [
        ({"max_pulse_width_us": 0.0}, ["max_pulse_width_us", "0.0", "ta_left", "(0, 4095]"]),
        ({"max_current_ma": (40.0, 40.0, 200.0, 40.0)}, ["max_current_ma", "200.0", "gs_left"]),
        ({"max_current_ma": (40.0, 40.0)}, ["max_current_ma", "2 values", "one per channel"]),
        ({"stale_time_s": 2.0}, ["stale_time_s", "2.0", "[0, 0.5]"]),
        ({"max_total_charge_mc": math.inf}, ["max_total_charge_mc", "inf", "(0, 1000]"]),
        ({"frequency_hz": -25.0}, ["frequency_hz", "-25.0", "(0, 100]"]),
        ({"max_rise_us_per_step": 0.0}, ["max_rise_us_per_step", "0.0", "(0, 4095]"]),
        ({"max_rise_us_per_step": math.nan}, ["max_rise_us_per_step", "nan", "(0, 4095]"]),
    ],
)
def test_bad_params(kwargs: dict, words: list[str]) -> None:
    with pytest.raises(ValueError) as err:
        SafetySupervisorParams(**kwargs)
    for w in words:
        assert w in str(err.value)


# -- in a diagram -------------------------------------------------------------------------------


class FakeDevice(LeafSystem):
    """Stands in for the sink: state-backed device_fault that fails from ``fail_at`` on."""

    def __init__(self, fail_at: float) -> None:
        super().__init__()
        self.DeclareVectorInputPort("stimulation", 8)
        self._xd = self.DeclareDiscreteState(1)
        self._fail_at = fail_at
        self.DeclarePeriodicDiscreteUpdateEvent(0.01, 0.0, self._update)
        self.DeclareStateOutputPort("device_fault", self._xd)

    def _update(self, context: Context, xd: DiscreteValues) -> None:
        self.get_input_port(0).Eval(context)  # pulls the supervisor like the sink does
        failed = context.get_time() >= self._fail_at - 1e-9
        xd.get_mutable_vector(0).SetAtIndex(0, float(DeviceStatus.NO_ACK if failed else 0))


def test_in_a_closed_loop_diagram_a_device_fault_stops_stimulation_next_step() -> None:
    builder = DiagramBuilder()
    sup = builder.AddSystem(SafetySupervisor(no_rise_params()))
    dev = builder.AddSystem(FakeDevice(fail_at=0.5))
    builder.Connect(
        builder.AddSystem(ConstantVectorSource(OK_CMD)).get_output_port(),
        sup.GetInputPort("stimulation"),
    )
    # the health port gathered as the controller does: age 0, both legs valid, the device
    health = builder.AddSystem(Multiplexer([1] * len(HEALTH_FIELDS)))
    builder.Connect(health.get_output_port(0), sup.GetInputPort("health"))
    for name, value in zip(HEALTH_FIELDS, HEALTHY, strict=True):
        if name == "device_fault":
            continue
        src = builder.AddSystem(ConstantVectorSource([value]))
        builder.Connect(src.get_output_port(), health.get_input_port(HEALTH_FIELDS.index(name)))
    reset = builder.AddSystem(ConstantVectorSource([0.0]))
    builder.Connect(reset.get_output_port(), sup.GetInputPort("reset"))
    # the loop supervisor -> device -> supervisor builds because device_fault is state-backed
    builder.Connect(sup.GetOutputPort("stimulation"), dev.get_input_port(0))
    builder.Connect(
        dev.GetOutputPort("device_fault"),
        health.get_input_port(HEALTH_FIELDS.index("device_fault")),
    )
    stim_log = LogVectorOutput(sup.GetOutputPort("stimulation"), builder, 0.01)
    fault_log = LogVectorOutput(sup.GetOutputPort("fault"), builder, 0.01)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(1.0)
    ctx = simulator.get_context()
    t = stim_log.FindLog(ctx).sample_times()
    pw = stim_log.FindLog(ctx).data()
    fault = fault_log.FindLog(ctx).data()[0]
    # the device's update at 0.5 reports NO_ACK; its state shows from 0.51 on, and the supervisor
    # zeroes that very sample
    before, after = t < 0.51 - 1e-9, t >= 0.51 - 1e-9
    assert np.all(pw[:, before] == np.array(OK_CMD)[:, None])
    assert np.all(pw[:, after] == 0.0) and np.all(fault[after] == Fault.STIMULATOR)
    assert np.all(fault[before] == 0)
    assert sup.is_latched(sup.GetMyContextFromRoot(ctx))
    # charge integrated over the 51 healthy samples (t = 0 .. 0.50), ta_left 300 us x 25 mA
    q = sup.delivered_charge_mc(sup.GetMyContextFromRoot(ctx))[TA_L]
    assert q == pytest.approx(51 * 300 * 25 * 1e-6 * 0.25)


# -- property: nothing over the limits, nothing while latched -----------------------------------

# ranges straddle every limit; boundary values (500 us, 60 mA, 500 x 50 = 25 uC) are drawn often
_value = st.one_of(
    st.floats(-50.0, 700.0), st.just(math.nan), st.sampled_from([0.0, 300.0, 450.0, 500.0])
)
_current = st.one_of(
    st.floats(-5.0, 70.0), st.just(math.nan), st.sampled_from([0.0, 25.0, 50.0, 55.0, 60.0])
)
_step = st.fixed_dictionaries(
    {
        "pw": st.lists(_value, min_size=4, max_size=4),
        "ma": st.lists(_current, min_size=4, max_size=4),
        "age": st.sampled_from([0.0] * 8 + [0.01, 0.05, 0.06, 1.0, math.nan]),
        "valid": st.tuples(st.sampled_from([0.0, 1.0]), st.sampled_from([0.0, 1.0, 1.0])),
        "device": st.sampled_from([0.0] * 12 + [1.0, 4.0, 7.0, math.nan]),
        "set_up": st.sampled_from([(0.0, 0.0, 0.0)] * 20 + [(1.0, 0.0, 0.0), (0.0, 1.0, 0.0),
                                                             (0.0, 0.0, 1.0), (math.nan, 0, 0)]),
        "reset": st.sampled_from([0.0, 0.0, 1.0]),
    }
)
# 0.01 mC: a few steps of stimulation reach the total-charge limit
_PROP_PARAMS = SafetySupervisorParams(max_total_charge_mc=0.01, max_current_ma=60.0)


@pytest.mark.parametrize("bench_type", [Bench, RulesBench], ids=["block", "rules_alone"])
@given(
    steps=st.lists(_step, min_size=1, max_size=40),
    latch_limits=st.booleans(),
    latch_invalid=st.booleans(),
    max_rise=st.sampled_from([50.0, 50.0, 10.0, 200.0]),
)
def test_property_limits_hold_and_nothing_is_sent_while_latched(
    bench_type: type, steps: list[dict], latch_limits: bool, latch_invalid: bool, max_rise: float
) -> None:
    p = SafetySupervisorParams(
        max_total_charge_mc=_PROP_PARAMS.max_total_charge_mc,
        max_current_ma=_PROP_PARAMS.max_current_ma,
        max_rise_us_per_step=max_rise,
        latch_limits=latch_limits,
        latch_invalid_clearance=latch_invalid,
    )
    b = bench_type(p)
    prev_reset = 0.0
    prev_pw = [0.0] * 4  # the supervisor starts from 0 us on every channel
    for s in steps:
        latched_before = b.sup.is_latched(b.ctx)
        ground, swap, slip = s["set_up"]
        b.set(stim=s["pw"] + s["ma"], age=s["age"], valid=s["valid"], device=s["device"],
              ground=ground, swap=swap, slip=slip)
        b.set(reset=s["reset"])
        out, fault = b.step()
        rising = s["reset"] > 0.5 and prev_reset <= 0.5
        prev_reset = s["reset"]
        for c in range(4):
            pw, ma = out[c], out[4 + c]
            # every channel within its hard limits (NaN would fail these comparisons)
            assert 0.0 <= pw <= p.max_pulse_width_us[c]
            assert 0.0 <= ma <= p.max_current_ma[c]
            assert pw * ma * 1e-3 <= p.max_charge_per_pulse_uc[c] + 1e-9
            # no channel ever rises by more than the limit in one step (decreases are free)
            assert pw - prev_pw[c] <= p.max_rise_us_per_step + 1e-9
        prev_pw = out[:4]
        # the run's charge never exceeds its limit
        assert np.all(b.sup.delivered_charge_mc(b.ctx) <= np.array(p.max_total_charge_mc) + 1e-12)
        # nothing is sent while a fault is latched (before this step, or latched by it)
        if (latched_before and not rising) or b.sup.is_latched(b.ctx):
            assert out == [0.0] * 8
            assert fault != 0  # and the reason is on the fault port
        # a device fault, a stale stream or a failed set-up check always zeroes everything in
        # its own step
        if not s["device"] == 0.0 or not s["age"] <= 0.05 or s["set_up"] != (0.0, 0.0, 0.0):
            assert out == [0.0] * 8
