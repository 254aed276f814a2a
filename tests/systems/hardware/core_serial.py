"""A synchronous, in-process stand-in for a serial port wired to a FakeRehaMove3Core.

The device answers as soon as the clock says so; time is a manual clock the test advances, so
backend tests are deterministic and need no pty, no thread and no sleeping.
"""

from __future__ import annotations

import serial

from systems.hardware.fake_rehamove3 import FakeRehaMove3Core, FakeRehaMove3Params
from systems.hardware.sciencemode_codec import StreamDecoder, decode_message


class ManualClock:
    """Monotonic seconds that move when the test says so (or by ``auto_step`` per reading)."""

    def __init__(self, start: float = 100.0, auto_step: float = 0.0) -> None:
        self.now = start
        self.auto_step = auto_step

    def __call__(self) -> float:
        self.now += self.auto_step
        return self.now

    def advance(self, dt: float) -> None:
        self.now += dt


class CoreSerial:
    """What ``serial_for_url`` would return, with the fake device core behind it."""

    def __init__(self, clock: ManualClock, params: FakeRehaMove3Params | None = None) -> None:
        self.clock = clock
        self.core = FakeRehaMove3Core(
            params or FakeRehaMove3Params(init_ack_delay_s=0.0, stop_ack_delay_s=0.0),
            start_s=clock(),
        )
        self.settings: dict = {}
        self.rx = bytearray()  # device -> host
        self.written: list[bytes] = []
        self.is_open = True
        self.inject = b""  # extra bytes the test wants the host to read next
        self.fail_writes = False

    def factory(self, port: str, **settings) -> CoreSerial:
        self.settings = {"port": port, **settings}
        return self

    @property
    def in_waiting(self) -> int:
        if not self.is_open:
            raise serial.PortNotOpenError()
        if self.core.disconnected_at_s is not None:
            raise OSError(5, "Input/output error")
        self.rx += self.core.poll(self.clock()) + self.inject
        self.inject = b""
        return len(self.rx)

    def read(self, n: int) -> bytes:
        data = bytes(self.rx[:n])
        del self.rx[:n]
        return data

    def write(self, data: bytes) -> int:
        if self.fail_writes or self.core.disconnected_at_s is not None:
            raise serial.SerialException("write failed: [Errno 5] Input/output error")
        self.written.append(bytes(data))
        self.rx += self.core.receive(bytes(data), self.clock())
        return len(data)

    def reset_input_buffer(self) -> None:
        self.rx.clear()

    def close(self) -> None:
        self.is_open = False

    def sent_messages(self) -> list:
        """Every message the host wrote, decoded."""
        decoder = StreamDecoder()
        return [decode_message(p) for chunk in self.written for p in decoder.feed(chunk)]
