"""Property: supervisor + sink + RehaMove3 backend + fake device, any commands and faults.

For any sequence of commanded stimulation, marker ages, clearance validity and one injected
device fault, (1) no Ml_update the device receives carries a pulse width or current above that
channel's supervisor limit, and (2) from the step at which the supervisor holds a latched fault
on, every Ml_update the device receives switches all channels off. The device is the fake's
state machine behind an in-process serial stand-in with a manual clock (no pty, no sleeping).
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Multiplexer

from systems.channels import CHANNELS, CONTROL_PERIOD_S
from systems.hardware.fake_rehamove3 import FakeFault, FakeRehaMove3Params
from systems.hardware.rehamove3_backend import DEFAULT_CHANNEL_MAP, RehaMove3Backend
from systems.hardware.sciencemode_codec import MlUpdate
from systems.safety_supervisor import HEALTH_FIELDS, SafetySupervisor, SafetySupervisorParams
from systems.stimulator_sink import StimulatorSink
from tests.systems.hardware.core_serial import CoreSerial, ManualClock

LIMITS = SafetySupervisorParams(
    max_pulse_width_us=(300.0, 350.0, 250.0, 400.0),
    max_current_ma=30.0,
    max_charge_per_pulse_uc=9.0,
    max_total_charge_mc=0.5,
)
DEVICE_TO_CHANNEL = {device: CHANNELS.index(name) for name, device in DEFAULT_CHANNEL_MAP}

channel_pw = st.one_of(st.floats(-50.0, 600.0), st.just(math.nan), st.just(0.0))
channel_ma = st.one_of(st.floats(-5.0, 45.0), st.just(25.0), st.just(0.0))
step = st.tuples(
    st.lists(channel_pw, min_size=4, max_size=4),
    st.lists(channel_ma, min_size=4, max_size=4),
    st.one_of(st.just(0.0), st.floats(0.0, 0.12)),  # marker age [s]
    st.booleans(),  # left clearance valid
    st.booleans(),  # right clearance valid
)
fault = st.one_of(
    st.none(),
    st.builds(
        FakeFault,
        kind=st.sampled_from(["no_ack", "error_ack", "corrupt", "disconnect"]),
        after_commands=st.integers(1, 15),  # Ml_init (command 0) answered
    ),
)


def _bench(device_fault: FakeFault | None) -> tuple:
    clock = ManualClock()
    params = FakeRehaMove3Params(
        init_ack_delay_s=0.0,
        stop_ack_delay_s=0.0,
        faults=() if device_fault is None else (device_fault,),
    )
    link = CoreSerial(clock, params)
    backend = RehaMove3Backend("fake", serial_factory=link.factory, clock=clock)
    builder = DiagramBuilder()
    supervisor = builder.AddSystem(SafetySupervisor(LIMITS))
    sink = builder.AddSystem(StimulatorSink(backend))
    health = builder.AddSystem(Multiplexer([1] * len(HEALTH_FIELDS)))
    builder.Connect(supervisor.GetOutputPort("stimulation"), sink.GetInputPort("stimulation"))
    builder.Connect(sink.GetOutputPort("device_fault"), health.get_input_port(3))
    builder.Connect(health.get_output_port(0), supervisor.GetInputPort("health"))
    builder.ExportInput(supervisor.GetInputPort("stimulation"), "stimulation")
    for i, name in enumerate(HEALTH_FIELDS):
        if name != "device_fault":
            builder.ExportInput(health.get_input_port(i), name)
    builder.ExportInput(supervisor.GetInputPort("reset"), "reset")
    diagram = builder.Build()
    simulator = Simulator(diagram)
    root = simulator.get_mutable_context()
    diagram.GetInputPort("reset").FixValue(root, [0.0])
    for name in ("ground_mismatch", "marker_swap", "marker_slip"):
        diagram.GetInputPort(name).FixValue(root, [0.0])  # the set-up checks pass
    for name in ("gait_markers_left", "gait_markers_right"):
        diagram.GetInputPort(name).FixValue(root, [1.0])  # the gait markers are there
    return clock, link, backend, diagram, supervisor, simulator, root


@settings(max_examples=40)
@given(steps=st.lists(step, min_size=1, max_size=40), device_fault=fault)
def test_limits_hold_and_nothing_is_sent_while_latched(steps, device_fault) -> None:
    clock, link, backend, diagram, supervisor, simulator, root = _bench(device_fault)
    backend.open()
    sup_ctx = supervisor.GetMyContextFromRoot(root)
    latched_at: float | None = None
    for k, (pw, ma, age, valid_left, valid_right) in enumerate(steps):
        clock.advance(CONTROL_PERIOD_S)
        before = clock.now
        diagram.GetInputPort("stimulation").FixValue(root, np.array(pw + ma))
        diagram.GetInputPort("marker_age_s").FixValue(root, [age])
        diagram.GetInputPort("clearance_valid_left").FixValue(root, [float(valid_left)])
        diagram.GetInputPort("clearance_valid_right").FixValue(root, [float(valid_right)])
        simulator.AdvanceTo((k + 1) * CONTROL_PERIOD_S)  # runs the step at k * 10 ms
        if latched_at is None and supervisor.is_latched(sup_ctx):
            latched_at = before  # the step that latched already sent a zero command
    backend.stop()  # (close() would wait for an ack on the manual clock)
    for record in link.core.commands:
        if not isinstance(record.message, MlUpdate):
            continue
        for config in record.message.channels:
            c = DEVICE_TO_CHANNEL[config.channel]
            for point in config.points:
                # (1) never above the channel's limits (the supervisor refuses, never clips)
                assert abs(point.current_ma) <= LIMITS.max_current_ma[c]
                if point.current_ma != 0.0:
                    assert point.duration_us <= LIMITS.max_pulse_width_us[c]
        if latched_at is not None and record.t_s >= latched_at:
            # (2) while latched, every update switches every channel off
            assert record.message.channels == ()
