"""RehaMove3Backend against the fake device core (deterministic, manual clock).

The fault tests over a real pseudo-terminal are in test_rehamove3_backend_pty.py.
"""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from systems.gait_codes import DeviceStatus
from systems.hardware.fake_rehamove3 import FakeFault, FakeRehaMove3Params
from systems.hardware.rehamove3_backend import (
    BAUD_RATE,
    RehaMove3Backend,
    RehaMove3Error,
    RehaMove3Params,
)
from systems.hardware.sciencemode_codec import (
    ChannelConfig,
    Command,
    MlGetCurrentData,
    MlInit,
    MlStop,
    MlUpdate,
    Point,
    encode,
)
from systems.stimulator_backend import StimulatorBackend
from tests.systems.hardware.core_serial import CoreSerial, ManualClock

OFF = [0.0, 0.0, 0.0, 0.0]
MA = [25.0, 25.0, 25.0, 25.0]


def make(params: RehaMove3Params | None = None, fake: FakeRehaMove3Params | None = None):
    clock = ManualClock()
    port = CoreSerial(clock, fake)
    backend = RehaMove3Backend(
        "fake://", params or RehaMove3Params(), serial_factory=port.factory, clock=clock
    )
    return backend, port, clock


def biphasic(channel: int, pw: int, ma: float = 25.0) -> ChannelConfig:
    return ChannelConfig(channel, 40.0, (Point(pw, ma), Point(pw, -ma)))


def test_is_a_stimulator_backend_with_the_default_channels() -> None:
    backend, _, _ = make()
    # satisfies the sink's protocol; channels in CHANNELS order by default
    assert isinstance(backend, StimulatorBackend)
    assert backend.channels == ("ta_left", "ta_right", "gs_left", "gs_right")


def test_open_uses_the_device_serial_settings_and_initialises() -> None:
    backend, port, _ = make()
    backend.open()
    # RehaMove3 link: 3 Mbaud, 8N2, RTS/CTS; non-blocking reads
    assert port.settings["baudrate"] == BAUD_RATE == 3_000_000
    assert (port.settings["bytesize"], port.settings["parity"], port.settings["stopbits"]) == (
        8, "N", 2,
    )  # fmt: skip
    assert port.settings["rtscts"] is True and port.settings["timeout"] == 0
    # first and only command so far: Ml_init, acknowledged -> healthy, device initialised
    assert port.sent_messages() == [MlInit()]
    assert backend.status == DeviceStatus.OK and port.core.state == "initialized"


def test_channel_map_and_pulse_shape() -> None:
    backend, port, _ = make()
    backend.open()
    result = backend.apply(0.0, [100.0, 200.0, 300.0, 400.0], [10.0, 20.0, 30.0, 40.5])
    # default map ta_left->0 red, ta_right->1 blue, gs_left->2 black, gs_right->3 white;
    # each pulse +I for pw then -I for pw, 40 ms period (25 Hz)
    assert port.sent_messages()[-1] == MlUpdate(
        (biphasic(0, 100, 10.0), biphasic(1, 200, 20.0), biphasic(2, 300, 30.0),
         biphasic(3, 400, 40.5))
    )  # fmt: skip
    assert result.status == DeviceStatus.OK and math.isfinite(result.wrote_at_s)


def test_custom_map_gap_and_quantisation() -> None:
    params = RehaMove3Params(channel_map=(("ta_right", 2), ("ta_left", 0)), inter_phase_gap_us=100)
    backend, port, _ = make(params)
    backend.open()
    backend.apply(0.0, [250.4, 99.6], [25.2, 24.8])
    three = ChannelConfig(0, 40.0, (Point(100, 25.0), Point(100, 0.0), Point(100, -25.0)))
    # channels sent in device order; pw rounded to 1 us, current to 0.5 mA; 0 mA gap point
    assert port.sent_messages()[-1] == MlUpdate(
        (three, ChannelConfig(2, 40.0, (Point(250, 25.0), Point(100, 0.0), Point(250, -25.0))))
    )


def test_zero_pulse_width_or_current_leaves_the_channel_out() -> None:
    backend, port, _ = make()
    backend.open()
    backend.apply(0.0, [0.0, 300.0, 300.0, float("nan")], [25.0, 0.0, 25.0, 25.0])
    # pw 0 would still give a 10 us pulse: a channel is off only when left out of the mask
    assert port.sent_messages()[-1] == MlUpdate((biphasic(2, 300),))
    backend.apply(0.01, OFF, MA)
    # all off: an update with enable mask 0 (high voltage stays on for the next swing)
    assert port.sent_messages()[-1] == MlUpdate(())
    assert port.core.stimulation[-1].stimulating is False


def test_update_only_on_change_and_keep_alive_when_idle() -> None:
    backend, port, clock = make(RehaMove3Params(keep_alive_s=0.5))
    backend.open()
    pw = [300.0, 0.0, 0.0, 0.0]
    results = []
    for _ in range(120):  # 1.2 s at 10 ms
        results.append(backend.apply(clock(), pw, MA))
        clock.advance(0.01)
    sent = port.sent_messages()[1:]
    # one update, then keep-alives every 0.5 s while the command does not change
    assert sent == [MlUpdate((biphasic(0, 300),)), MlGetCurrentData(), MlGetCurrentData()]
    written = [r for r in results if not math.isnan(r.wrote_at_s)]
    assert len(written) == 3  # wrote_at_s set exactly when bytes went out
    assert all(r.status == DeviceStatus.OK for r in results)  # every ack arrived and was ok
    backend.apply(clock(), [350.0, 0.0, 0.0, 0.0], MA)
    assert port.sent_messages()[-1] == MlUpdate((biphasic(0, 350),))  # a change is sent at once


def test_stimulation_never_lapses_while_healthy() -> None:
    backend, port, clock = make()
    backend.open()
    for _ in range(1000):  # 10 s of steady stimulation
        backend.apply(clock(), [300.0, 0.0, 0.0, 0.0], MA)
        clock.advance(0.01)
    # keep-alives kept the device's 2 s watchdog from ever pausing stimulation
    assert [s.state for s in port.core.stimulation] == ["idle", "initialized", "running"]
    assert backend.status == DeviceStatus.OK


def test_close_stops_the_device_and_waits_for_the_ack() -> None:
    backend, port, clock = make()
    backend.open()
    backend.apply(0.0, [300.0, 0.0, 0.0, 0.0], MA)
    backend.close()
    # close sends an all-off update and Ml_stop; the device confirms and is idle
    assert port.sent_messages()[-2:] == [MlUpdate(()), MlStop()]
    assert backend.stop_acknowledged is True and port.core.state == "idle"
    assert not port.is_open and not backend.is_open
    backend.close()  # idempotent
    assert backend.apply(1.0, [300.0] * 4, MA).status == DeviceStatus.STOPPED  # refuses


def test_context_manager_stops_on_exception() -> None:
    backend, port, _ = make()
    with pytest.raises(RuntimeError, match="boom"):
        with backend:
            backend.apply(0.0, [300.0, 0.0, 0.0, 0.0], MA)
            raise RuntimeError("boom")
    # the exception still ended with Ml_stop at the device
    assert port.sent_messages()[-1] == MlStop() and port.core.state == "idle"


def test_open_registers_an_atexit_stop(monkeypatch: pytest.MonkeyPatch) -> None:
    registered, unregistered = [], []
    monkeypatch.setattr("atexit.register", registered.append)
    monkeypatch.setattr("atexit.unregister", unregistered.append)
    backend, _, _ = make()
    backend.open()
    # a backend left open at interpreter exit is closed (hence stopped) by atexit
    assert registered == [backend.close]
    backend.close()
    assert unregistered == [backend.close]


def test_no_ack_is_a_fault_and_nothing_more_is_sent() -> None:
    fake = FakeRehaMove3Params(
        init_ack_delay_s=0.0, stop_ack_delay_s=0.0, faults=(FakeFault("no_ack", after_commands=1),)
    )  # Ml_init is answered, the first update is not
    backend, port, clock = make(fake=fake)
    backend.open()
    statuses = []
    for _ in range(30):
        statuses.append(backend.apply(clock(), [300.0, 0.0, 0.0, 0.0], MA).status)
        clock.advance(0.01)
    # healthy until the update's ack is 100 ms overdue (ack_timeout_s), then NO_ACK
    assert statuses[:10] == [DeviceStatus.OK] * 10
    assert statuses[-1] == DeviceStatus.NO_ACK
    n = len(port.written)
    for _ in range(100):
        backend.apply(clock(), [400.0, 0.0, 0.0, 0.0], MA)
        clock.advance(0.05)
    # after the fault: the stop went out, then nothing (no updates, no keep-alives)
    assert port.sent_messages()[-2:] == [MlUpdate(()), MlStop()]
    assert len(port.written) == n
    assert backend.status == DeviceStatus.NO_ACK  # latched


@pytest.mark.parametrize(
    ("fault", "status"),
    [
        (FakeFault("error_ack", after_commands=2, result=2), DeviceStatus.ERROR_ACK),
        (FakeFault("error_ack", after_commands=2, result=10, command=36), DeviceStatus.ERROR_ACK),
        (FakeFault("corrupt", after_commands=2), DeviceStatus.CORRUPT_REPLY),
        (FakeFault("slow_ack", after_commands=2, delay_s=0.3), DeviceStatus.NO_ACK),
        (FakeFault("disconnect", after_commands=2), DeviceStatus.DISCONNECTED),
    ],
)
def test_each_fault_gives_its_status_and_stops(fault: FakeFault, status: DeviceStatus) -> None:
    # Ml_init and the first update are answered normally; the fault hits the first keep-alive
    fake = FakeRehaMove3Params(init_ack_delay_s=0.0, stop_ack_delay_s=0.0, faults=(fault,))
    backend, port, clock = make(fake=fake)
    backend.open()
    backend.apply(clock(), [300.0, 0.0, 0.0, 0.0], MA)
    assert port.core.stimulation[-1].stimulating  # the device was stimulating before the fault
    for _ in range(200):
        backend.apply(clock(), [300.0, 0.0, 0.0, 0.0], MA)
        clock.advance(0.01)
    assert backend.status == status  # the fault's own DeviceStatus, latched
    if fault.kind != "disconnect":
        # the device was told to stop and nothing was commanded after that
        assert port.sent_messages()[-1] == MlStop() and port.core.state == "idle"
    else:
        clock.advance(2.0)
        port.core.poll(clock())
        # unplugged: the device's own watchdog ended the pulses
        assert port.core.state == "paused"
    assert not port.core.stimulating_after(clock())


def test_garbage_and_unexpected_acks_are_corrupt_replies() -> None:
    backend, port, clock = make()
    backend.open()
    port.inject = encode(MlStop(), 0)[:-1] + b"\x00\x0f"  # valid start, damaged body
    backend.apply(clock(), [300.0, 0.0, 0.0, 0.0], MA)
    assert backend.status == DeviceStatus.CORRUPT_REPLY  # garbage on the line is a fault

    backend, port, clock = make()
    backend.open()
    from systems.hardware.sciencemode_codec import ResultAck

    port.inject = encode(ResultAck(Command.ML_UPDATE_ACK), 40)  # an ack nobody asked for
    backend.apply(clock(), [300.0, 0.0, 0.0, 0.0], MA)
    assert backend.status == DeviceStatus.CORRUPT_REPLY


def test_write_failure_is_a_disconnect() -> None:
    backend, port, clock = make()
    backend.open()
    port.fail_writes = True
    result = backend.apply(clock(), [300.0, 0.0, 0.0, 0.0], MA)
    # a serial exception becomes a status, never an exception out of apply
    assert result.status == DeviceStatus.DISCONNECTED and math.isnan(result.wrote_at_s)


def test_a_long_gap_while_stimulating_is_a_watchdog_fault() -> None:
    backend, port, clock = make()
    backend.open()
    backend.apply(clock(), [300.0, 0.0, 0.0, 0.0], MA)
    clock.advance(2.5)  # the control loop stalled: the device paused on its own watchdog
    result = backend.apply(clock(), [300.0, 0.0, 0.0, 0.0], MA)
    # never resume silently after the device may have paused
    assert result.status == DeviceStatus.WATCHDOG_EXPIRED
    assert port.sent_messages()[-1] == MlStop()


def test_out_of_range_command_is_refused_before_sending() -> None:
    backend, port, clock = make()
    backend.open()
    result = backend.apply(clock(), [5000.0, 0.0, 0.0, 0.0], MA)
    # the device would answer parameter error: refuse locally, with the same status, and stop
    assert result.status == DeviceStatus.ERROR_ACK
    assert port.sent_messages() == [MlInit(), MlUpdate(()), MlStop()]


def test_wrong_vector_length_is_a_fault_not_an_exception() -> None:
    backend, _, clock = make()
    backend.open()
    assert backend.apply(clock(), [300.0], [25.0]).status == DeviceStatus.STOPPED


def test_apply_before_open_reports_not_open() -> None:
    backend, port, _ = make()
    assert backend.apply(0.0, [300.0] * 4, MA).status == DeviceStatus.NOT_OPEN
    assert port.written == []  # nothing written to a port that was never opened


def test_open_fails_cleanly_without_a_device() -> None:
    # loop:// echoes our own Ml_init: not an ack -> init fails, port released
    with pytest.raises(RehaMove3Error, match="did not initialise"):
        RehaMove3Backend("loop://").open()
    with pytest.raises(RehaMove3Error, match="cannot open"):
        RehaMove3Backend("/nonexistent/ttyUSB9").open()
    clock = ManualClock(auto_step=0.01)
    fake = FakeRehaMove3Params(faults=(FakeFault("no_ack"),))
    port = CoreSerial(clock, fake)
    backend = RehaMove3Backend("fake://", serial_factory=port.factory, clock=clock)
    with pytest.raises(RehaMove3Error, match="no Ml_init ack"):
        backend.open()
    assert backend.status == DeviceStatus.NOT_OPEN and not port.is_open


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"channel_map": (("ta_left", 4),)}, "channel_map"),
        ({"channel_map": (("calf", 0),)}, "channel_map"),
        ({"channel_map": (("ta_left", 0), ("ta_right", 0))}, "channel_map"),
        ({"period_ms": 40.2}, "period_ms"),
        ({"keep_alive_s": 2.0}, "keep_alive_s"),
        ({"ack_timeout_s": 0.0}, "ack_timeout_s"),
        ({"ramp": 16}, "ramp"),
    ],
)
def test_bad_params_name_the_field(kwargs: dict, field: str) -> None:
    with pytest.raises(ValueError, match=field):
        RehaMove3Params(**kwargs)


step = st.tuples(
    st.sampled_from([0.001, 0.01, 0.01, 0.03, 0.2]),
    st.lists(st.sampled_from([0.0, 0.3, 49.6, 150.0, 300.0, 500.0]), min_size=4, max_size=4),
    st.lists(st.sampled_from([0.0, 0.2, 10.0, 25.0]), min_size=4, max_size=4),
)


@given(st.lists(step, min_size=1, max_size=120))
def test_device_always_executes_exactly_the_commanded_channels(steps) -> None:
    backend, port, clock = make()
    backend.open()
    for dt, pw, ma in steps:
        clock.advance(dt)
        assert backend.apply(clock(), pw, ma).status == DeviceStatus.OK  # healthy link
        on = tuple(ch for ch in range(4) if round(pw[ch]) > 0 and round(2 * ma[ch]) > 0)
        executed = port.core.stimulation[-1]
        # the device runs exactly the channels with non-zero pulse width and current ...
        assert executed.state == "running"
        assert tuple(c.channel for c in executed.channels) == on
        # ... with the commanded (rounded) pulse width and current
        for c in executed.channels:
            assert c.points[0] == Point(round(pw[c.channel]), round(2 * ma[c.channel]) / 2)
    # and an update went out only when the command changed
    updates = [m for m in port.sent_messages() if isinstance(m, MlUpdate)]
    assert all(a != b for a, b in zip(updates, updates[1:], strict=False))


def test_update_payload_cache_is_bounded_and_exact(monkeypatch: pytest.MonkeyPatch) -> None:
    import systems.hardware.rehamove3_backend as module

    monkeypatch.setattr(module, "_PAYLOAD_CACHE_SIZE", 2)
    backend, port, clock = make()
    backend.open()
    commands = [[100.0, 0, 0, 0], [120.0, 0, 0, 0], [140.0, 0, 0, 0], [100.0, 0, 0, 0]]
    for pw in commands:
        clock.advance(0.01)
        assert backend.apply(clock(), pw, MA).status == DeviceStatus.OK
        # the device runs what was commanded, whether the payload was built or cached
        executed = port.core.stimulation[-1]
        assert [c.points[0].duration_us for c in executed.channels] == [round(pw[0])]
        # never more entries than the bound (the third command cleared the full cache)
        assert len(backend._payload_cache) <= 2
