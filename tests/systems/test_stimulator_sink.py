"""StimulatorSink and RecordingBackend: charge count, backend calls, status, sanitising."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from systems.channels import CHANNELS
from systems.gait_codes import DeviceStatus
from systems.stimulator_backend import ApplyResult, StimulatorBackend
from systems.stimulator_sink import RecordingBackend, StimulatorSink, StimulatorSinkParams


def step(sink: StimulatorSink, ctx, stimulation) -> None:
    sink.GetInputPort("stimulation").FixValue(ctx, stimulation)
    ctx.get_mutable_discrete_state().SetFrom(sink.EvalUniquePeriodicDiscreteUpdate(ctx))


def test_one_step_charge_per_channel_is_current_times_width_times_pulses() -> None:
    backend = RecordingBackend()
    sink = StimulatorSink(backend)
    ctx = sink.CreateDefaultContext()
    step(sink, ctx, [300.0, 200.0, 0.0, 100.0, 25.0, 25.0, 25.0, 0.0])
    # 25 Hz x 10 ms = 0.25 pulses per step; 25 mA x 300 us = 7.5 uC per pulse ->
    # 1.875 uC = 1.875e-3 mC. Pulse width 0 or current 0: no charge.
    expected = np.array([25 * 300, 25 * 200, 0.0, 0.0]) * 0.25 * 1e-6
    np.testing.assert_allclose(sink.GetOutputPort("charge_mc").Eval(ctx), expected, rtol=1e-12)
    assert sink.GetOutputPort("device_fault").Eval(ctx)[0] == DeviceStatus.OK
    # The backend got exactly the step's command.
    assert backend.num_rows == 1
    np.testing.assert_array_equal(backend.pulse_width_us[0], [300.0, 200.0, 0.0, 100.0])
    np.testing.assert_array_equal(backend.current_ma[0], [25.0, 25.0, 25.0, 0.0])


def test_one_second_at_the_paper_settings_is_25_pulses() -> None:
    builder = DiagramBuilder()
    backend = RecordingBackend()
    sink = builder.AddSystem(StimulatorSink(backend))
    src = builder.AddSystem(ConstantVectorSource([300.0, 0, 0, 0, 25.0, 25.0, 25.0, 25.0]))
    builder.Connect(src.get_output_port(), sink.GetInputPort("stimulation"))
    diagram = builder.Build()
    sim = Simulator(diagram)
    sim.AdvanceTo(1.0)
    ctx = sink.GetMyContextFromRoot(sim.get_context())
    # 100 steps (t = 0 .. 0.99) = 1 s = 25 pulses of 25 mA x 300 us = 25 x 7.5 uC = 0.1875 mC.
    assert sink.GetOutputPort("charge_mc").Eval(ctx)[0] == pytest.approx(0.1875, rel=1e-12)
    assert backend.num_rows == 100
    np.testing.assert_allclose(backend.times, np.arange(100) * 0.01, atol=1e-12)


def test_invalid_commands_are_sent_and_counted_as_zero() -> None:
    backend = RecordingBackend()
    sink = StimulatorSink(backend)
    ctx = sink.CreateDefaultContext()
    nan = float("nan")
    step(sink, ctx, [nan, -100.0, 200.0, float("inf"), 25.0, 25.0, nan, 25.0])
    # No NaN, negative or infinite value reaches the device; nothing is counted for them.
    np.testing.assert_array_equal(backend.pulse_width_us[0], [0.0, 0.0, 200.0, 0.0])
    np.testing.assert_array_equal(backend.current_ma[0], [25.0, 25.0, 0.0, 25.0])
    np.testing.assert_array_equal(sink.GetOutputPort("charge_mc").Eval(ctx), [0, 0, 0, 0])


class FailingBackend:
    """A backend that reports no acknowledgement and counts stops."""

    channels = CHANNELS

    def __init__(self) -> None:
        self.stops = 0

    def open(self) -> None: ...

    def apply(self, t, pulse_width_us, current_ma) -> ApplyResult:
        return ApplyResult(int(DeviceStatus.NO_ACK))

    def stop(self) -> None:
        self.stops += 1

    def close(self) -> None: ...


def test_device_status_is_stored_and_stop_reaches_the_backend() -> None:
    backend = FailingBackend()
    assert isinstance(backend, StimulatorBackend)
    sink = StimulatorSink(backend, name="stim")
    assert sink.get_name() == "stim" and sink.backend is backend
    ctx = sink.CreateDefaultContext()
    step(sink, ctx, [100.0] * 4 + [25.0] * 4)
    assert sink.GetOutputPort("device_fault").Eval(ctx)[0] == DeviceStatus.NO_ACK
    # Charge counts the commanded charge even on a fault (safe side for the charge limit).
    assert sink.GetOutputPort("charge_mc").Eval(ctx)[0] == pytest.approx(25 * 100 * 0.25e-6)
    sink.stop()
    sink.stop()
    assert backend.stops == 2


def test_ports_and_no_feedthrough() -> None:
    sink = StimulatorSink(RecordingBackend())
    assert sink.get_name() == "stimulator_sink"
    assert sink.get_input_port(0).get_name() == "stimulation"
    assert sink.get_input_port(0).size() == 8
    assert sink.GetOutputPort("charge_mc").size() == 4
    assert sink.GetOutputPort("device_fault").size() == 1
    assert not sink.HasDirectFeedthrough(0, 0) and not sink.HasDirectFeedthrough(0, 1)


def test_subset_of_channels_and_mismatch_errors() -> None:
    params = StimulatorSinkParams(channels=("ta_right",))
    sink = StimulatorSink(RecordingBackend(("ta_right",)), params)
    assert sink.get_input_port(0).size() == 2 and sink.GetOutputPort("charge_mc").size() == 1
    with pytest.raises(ValueError, match=r"backend.channels: got \('ta_left', 'ta_right', "):
        StimulatorSink(RecordingBackend(), params)
    with pytest.raises(ValueError, match=r"channel: got 'ta_middle'"):
        StimulatorSinkParams(channels=("ta_middle",))
    with pytest.raises(ValueError, match=r"frequency_hz: got 0.0, must be a finite number > 0"):
        StimulatorSinkParams(frequency_hz=0.0)
    with pytest.raises(ValueError, match=r"names must not repeat"):
        StimulatorSinkParams(channels=("ta_left", "ta_left"))


def test_recording_backend_grows_and_clears() -> None:
    b = RecordingBackend(capacity=2)
    for k in range(5):
        assert b.apply(0.01 * k, [k, 0, 0, 0], [25, 25, 25, 25]).status == DeviceStatus.OK
    assert b.num_rows == 5  # grew past the initial capacity of 2 without losing rows
    np.testing.assert_array_equal(b.pulse_width_us[:, 0], [0, 1, 2, 3, 4])
    b.clear()
    assert b.num_rows == 0 and b.times.shape == (0,)


# Off (0) or a real setting: >= 1 us and >= 1 mA (stimulators have 1 us / 0.5 mA resolution;
# a 1e-125 mA "current" would vanish in the cumulative sum's rounding).
_width = st.one_of(st.just(0.0), st.floats(1.0, 1000.0))
_current = st.one_of(st.just(0.0), st.floats(1.0, 100.0))


@given(
    commands=st.lists(
        st.tuples(st.lists(_width, min_size=4, max_size=4),
                  st.lists(_current, min_size=4, max_size=4)),
        min_size=1, max_size=30)
)
def test_charge_is_the_running_sum_and_never_decreases(commands) -> None:
    sink = StimulatorSink(RecordingBackend())
    ctx = sink.CreateDefaultContext()
    expected = np.zeros(4)
    previous = np.zeros(4)
    for pw, ma in commands:
        step(sink, ctx, pw + ma)
        expected += np.array(pw) * np.array(ma) * 25.0 * 0.01 * 1e-6
        charge = sink.GetOutputPort("charge_mc").Eval(ctx)
        np.testing.assert_allclose(charge, expected, rtol=1e-9, atol=1e-15)
        assert np.all(charge >= previous)  # cumulative
        # It rises on a channel exactly when that channel stimulated.
        assert list(charge > previous) == [w * a > 0 for w, a in zip(pw, ma, strict=True)]
        previous = charge
