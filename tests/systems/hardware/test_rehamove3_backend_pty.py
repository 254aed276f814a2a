"""RehaMove3Backend against FakeRehaMove3 over a real pseudo-terminal (threads, real time).

Each injected fault must end with: the device told to stop (where the link allows), a non-zero
DeviceStatus from the backend, and the fake's record showing no stimulation after the fault.
Timing is only used to bound loops, never asserted.
"""

from __future__ import annotations

import threading
import time

import pytest

from systems.gait_codes import DeviceStatus
from systems.hardware.fake_rehamove3 import FakeFault, FakeRehaMove3, FakeRehaMove3Params
from systems.hardware.rehamove3_backend import RehaMove3Backend, RehaMove3Params
from systems.hardware.sciencemode_codec import Command

FAST = RehaMove3Params(keep_alive_s=0.05, max_write_gap_s=0.25)
MA = [25.0, 25.0, 25.0, 25.0]
WATCHDOG_S = 0.3  # the fake's watchdog, shortened from 2 s to keep the test fast


def fake_params(*faults: FakeFault) -> FakeRehaMove3Params:
    return FakeRehaMove3Params(
        watchdog_s=WATCHDOG_S, init_ack_delay_s=0.01, stop_ack_delay_s=0.005, faults=faults
    )


def run_until_fault(backend: RehaMove3Backend, max_steps: int = 300) -> list[int]:
    statuses = []
    for k in range(max_steps):
        pw = 300.0 if (k // 15) % 2 == 0 else 250.0  # changes now and then, keep-alives between
        statuses.append(backend.apply(k * 0.01, [pw, 0.0, 0.0, 200.0], MA).status)
        if statuses[-1] != DeviceStatus.OK:
            break
        time.sleep(0.005)
    return statuses


def test_healthy_session_over_a_pty() -> None:
    with FakeRehaMove3(fake_params()) as fake:
        with RehaMove3Backend(fake.device_path, FAST) as backend:
            statuses = run_until_fault(backend, max_steps=60)
        commands = [c.command for c in fake.commands]
    # 60 healthy steps; first Ml_init, last Ml_stop, and the device confirmed the stop
    assert statuses == [DeviceStatus.OK] * 60
    assert commands[0] == Command.ML_INIT and commands[-1] == Command.ML_STOP
    assert backend.stop_acknowledged is True
    # updates only on change: the first step, 3 changes (every 15 steps), the closing all-off
    assert commands.count(Command.ML_UPDATE) == 5
    assert Command.ML_GET_CURRENT_DATA in commands  # keep-alives between the changes
    assert fake.stimulation[-1].state == "idle"


@pytest.mark.parametrize(
    ("fault", "status"),
    [
        (FakeFault("no_ack", after_commands=3), DeviceStatus.NO_ACK),
        (FakeFault("error_ack", after_commands=3, result=10), DeviceStatus.ERROR_ACK),
        (FakeFault("corrupt", after_commands=3), DeviceStatus.CORRUPT_REPLY),
        (FakeFault("slow_ack", after_commands=3, delay_s=0.3), DeviceStatus.NO_ACK),
    ],
)
def test_fault_stops_the_device(fault: FakeFault, status: DeviceStatus) -> None:
    with FakeRehaMove3(fake_params(fault)) as fake:
        backend = RehaMove3Backend(fake.device_path, FAST)
        backend.open()
        statuses = run_until_fault(backend)
        writes = 1 + sum(backend.sent.values())  # Ml_init + updates, keep-alives, stop pair
        backend.close()
        time.sleep(0.05)  # let the fake process the last bytes before it is stopped
    # the backend reports the fault's own non-zero status ...
    assert statuses[-1] == status and backend.status == status
    commands = fake.commands
    # ... the device was told to stop: the backend's last two packets were the all-off update
    # and Ml_stop, and it wrote nothing after them (not even when closing)
    after = commands[-2:]
    assert [c.command for c in after] == [Command.ML_UPDATE, Command.ML_STOP]
    assert after[0].message.channels == ()  # the all-off update enables no channel
    assert len(commands) == writes and backend.sent["stop"] == 2
    # the device stimulated before the fault and not after the Ml_stop arrived
    assert any(s.stimulating for s in fake.stimulation)
    assert not fake.stimulating_after(after[-1].t_s)
    assert fake.core.state == "idle"


def test_disconnect_reports_and_the_device_watchdog_ends_stimulation() -> None:
    with FakeRehaMove3(fake_params(FakeFault("disconnect", after_commands=3))) as fake:
        backend = RehaMove3Backend(fake.device_path, FAST)
        backend.open()
        statuses = run_until_fault(backend)
        backend.close()  # must not raise on a dead link
        deadline = time.monotonic() + 5.0
        while fake.core.state == "running" and time.monotonic() < deadline:
            time.sleep(0.02)
        cut = fake.core.disconnected_at_s
        commands = fake.commands
        stimulation = fake.stimulation
    assert statuses[-1] == DeviceStatus.DISCONNECTED  # EIO on the pty becomes a status
    assert cut is not None
    # nothing could reach the device after the unplug ...
    assert all(c.t_s <= cut for c in commands)
    # ... so its own watchdog paused the pulses one watchdog period after the last keep-alive
    assert stimulation[-1].state == "paused"
    last_alive = max(c.t_s for c in commands if c.command in (32, 36) and c.t_s < cut)
    assert stimulation[-1].t_s == pytest.approx(last_alive + WATCHDOG_S)
    assert not any(s.stimulating for s in stimulation if s.t_s > last_alive + WATCHDOG_S)


def test_disconnect_at_a_time_with_no_traffic() -> None:
    with FakeRehaMove3(fake_params(FakeFault("disconnect", at_s=0.2))) as fake:
        backend = RehaMove3Backend(fake.device_path, FAST)
        backend.open()
        time.sleep(0.35)
        status = backend.apply(0.0, [300.0, 0.0, 0.0, 0.0], MA).status
        backend.close()
    # the unplug happened while the host was silent; the next step notices it
    assert status == DeviceStatus.DISCONNECTED
    assert not fake.stimulating_after(0.0)  # it never stimulated: the update never arrived


def test_no_threads_are_left_running() -> None:
    before = {t.ident for t in threading.enumerate()}
    with FakeRehaMove3(fake_params()) as fake:
        with RehaMove3Backend(fake.device_path, FAST) as backend:
            backend.apply(0.0, [300.0, 0.0, 0.0, 0.0], MA)
    # the fake's thread was joined on exit and the backend starts none
    assert {t.ident for t in threading.enumerate()} == before
    assert fake.error is None  # the device thread ended cleanly


def test_fake_on_a_given_pyserial_port() -> None:
    """The fake can serve on a pyserial port (e.g. a null-modem cable): here two ptys bridged."""
    import os
    import pty
    import select
    import tty

    import serial

    pairs = [pty.openpty() for _ in range(2)]
    for master, slave in pairs:
        tty.setraw(master)
        tty.setraw(slave)
    (m1, s1), (m2, s2) = pairs
    stop = threading.Event()

    def bridge() -> None:  # a null-modem cable: bytes from one pty master to the other
        while not stop.is_set():
            readable, _, _ = select.select([m1, m2], [], [], 0.02)
            for src, dst in ((m1, m2), (m2, m1)):
                if src in readable:
                    os.write(dst, os.read(src, 4096))

    thread = threading.Thread(target=bridge, daemon=True)
    thread.start()
    port = serial.Serial(os.ttyname(s1), timeout=0.01)
    try:
        with FakeRehaMove3(fake_params(), port=port) as fake:
            with RehaMove3Backend(os.ttyname(s2), FAST) as backend:
                statuses = run_until_fault(backend, max_steps=20)
            time.sleep(0.05)
            commands = [c.command for c in fake.commands]
    finally:
        stop.set()
        thread.join()
        port.close()
        for fd in (m1, s1, m2, s2):
            os.close(fd)
    # a healthy session through the given port: init, updates, stop, all answered
    assert statuses == [DeviceStatus.OK] * 20
    assert commands[0] == Command.ML_INIT and commands[-1] == Command.ML_STOP
    assert backend.stop_acknowledged is True
