"""RehaMove3Backend: drives a Hasomed RehaMove3 in ScienceMode mid level over pyserial.

Implements :class:`systems.stimulator_backend.StimulatorBackend` for the StimulatorSink. Policy
(``docs/hardware.md`` has the user-facing version):

- **Open**: the port with the device's settings (3 000 000 baud, 8 data bits, no parity, 2 stop
  bits, RTS/CTS), non-blocking reads; flush; Ml_init and wait for its ack (the only blocking
  step; the high voltage takes about 80 ms). No ack or an error ack -> :class:`RehaMove3Error`.
- **apply** (once per control step, never blocks, never raises): read the bytes waiting, decode
  them, match acks to the commands sent by (command + 1, packet number), check result codes,
  electrode errors and ack deadlines; then quantise the command (pulse width to 1 us, current to
  0.5 mA) and send an Ml_update only when a channel's quantised command changed, otherwise an
  Ml_get_current_data keep-alive once ``keep_alive_s`` (0.5 s) has passed since the last write.
  The keep-alive is sent from the control loop only, never from a background thread: if the
  control loop stops, the device's own 2 s watchdog stops the pulses.
- A channel whose pulse width or current rounds to 0 (or is negative or not finite) is left out
  of the enable mask: on this device a pulse width of 0 still gives a 10 us pulse; a channel is
  off only at 0 mA or when left out. All channels off -> an Ml_update with enable mask 0 (stops
  the pulses, keeps the high voltage on so the next swing can start within one control step;
  Ml_stop would switch the high voltage off and need an ~80 ms Ml_init to restart).
- **Faults** (missing ack after ``ack_timeout_s``, error result, electrode error, unexpected or
  corrupt bytes, serial exception or a stalled write, a >= 2 s gap between writes while
  stimulating, a command the device would refuse): send an enable-mask-0 Ml_update and Ml_stop
  (best effort, not waiting), latch a non-zero :class:`systems.gait_codes.DeviceStatus`, and send
  nothing more (no updates, no keep-alives) until the backend is closed and opened again.
- **stop / close**: ``stop()`` writes the same two packets; ``close()`` stops, waits up to
  ``stop_timeout_s`` for the Ml_stop ack and releases the port. An ``atexit`` hook closes a
  backend left open; the owner (runner) must call ``close()`` in ``finally`` (Ctrl-C arrives as
  KeyboardInterrupt), or use the backend as a context manager.
"""

from __future__ import annotations

import atexit
import math
import os
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import serial

from systems.channels import CHANNELS, DEFAULT_FREQUENCY_HZ
from systems.gait_codes import DeviceStatus
from systems.hardware.sciencemode_codec import (
    REHAMOVE3_NUM_CHANNELS,
    ChannelConfig,
    Command,
    CurrentDataAck,
    MlGetCurrentData,
    MlInit,
    MlStop,
    MlUpdate,
    PacketNumbers,
    Point,
    Result,
    StreamDecoder,
    decode_message,
    encode_packet,
)
from systems.stimulator_backend import ApplyResult

BAUD_RATE: int = 3_000_000
"""RehaMove3 serial settings: 3 Mbaud, 8 data bits, no parity, 2 stop bits, RTS/CTS."""
DEVICE_WATCHDOG_S: float = 2.0
"""The device pauses mid-level stimulation after this long without Ml_update/get_current_data."""
MAX_CURRENT_MA: float = 130.0
"""Largest current the RehaMove3 executes [mA]."""
DEFAULT_CHANNEL_MAP: tuple[tuple[str, int], ...] = (
    ("ta_left", 0),  # red
    ("ta_right", 1),  # blue
    ("gs_left", 2),  # black
    ("gs_right", 3),  # white
)
"""Channel name -> device channel (0 red, 1 blue, 2 black, 3 white)."""


_READ_CHUNK = 4096
_PAYLOAD_CACHE_SIZE = 4096
"""Ml_update payloads kept (a key is the per-channel pulse width and current; cleared when
full)."""
"""Bytes read per call: acks are 13 bytes, so one read takes a whole step's answers."""

class RehaMove3Error(RuntimeError):
    """The device could not be opened or initialised (raised by :meth:`RehaMove3Backend.open`)."""


@dataclass(frozen=True)
class RehaMove3Params:
    """Settings of the RehaMove3 backend.

    channel_map: (channel name, device channel 0-3) pairs; their order is the order of the
        ``pulse_width_us``/``current_ma`` sequences given to ``apply`` (the ``channels`` tuple).
    period_ms: pulse period [ms], 0.5 ms steps (default 40 ms = the paper's 25 Hz).
    inter_phase_gap_us: 0 (default) = biphasic pulse of two points, +I for pw then -I for pw
        (charge balanced); > 0 inserts a 0 mA point of this length between them.
    ramp: device ramp (0-15 pulses of rising current when a channel is enabled); 0 = none.
    ack_timeout_s: an ack older than this is missing -> NO_ACK (100 ms, RehaStim2's documented
        maximum response time; the RehaMove3 answers in about 1 ms).
    init_timeout_s: deadline of the Ml_init ack in ``open`` (device needs about 80 ms).
    stop_timeout_s: how long ``close`` waits for the Ml_stop ack (device needs about 40 ms).
    keep_alive_s: send Ml_get_current_data after this long without a write (well inside the
        device's 2 s watchdog).
    max_write_gap_s: a gap between writes this long while stimulating means the device may
        have paused on its watchdog -> WATCHDOG_EXPIRED (never resume silently).
    write_timeout_s: for ports without a POSIX file descriptor (Windows, URL handlers): longest
        a write may wait for the link (RTS/CTS) before it counts as DISCONNECTED [s]. POSIX ports
        are written with one non-blocking write; a packet that does not fit is a stalled link.
    """

    channel_map: tuple[tuple[str, int], ...] = DEFAULT_CHANNEL_MAP
    period_ms: float = 1000.0 / DEFAULT_FREQUENCY_HZ
    inter_phase_gap_us: int = 0
    ramp: int = 0
    ack_timeout_s: float = 0.1
    init_timeout_s: float = 0.5
    stop_timeout_s: float = 0.2
    keep_alive_s: float = 0.5
    max_write_gap_s: float = DEVICE_WATCHDOG_S
    write_timeout_s: float = 0.005

    def __post_init__(self) -> None:
        names = [n for n, _ in self.channel_map]
        devices = [d for _, d in self.channel_map]
        if not names:
            raise ValueError("channel_map: got no channels, need at least one")
        for n in names:
            if n not in CHANNELS:
                raise ValueError(f"channel_map: got channel {n!r}, allowed channels {CHANNELS}")
        if len(set(names)) != len(names) or len(set(devices)) != len(devices):
            raise ValueError(
                f"channel_map: got {self.channel_map}, names and devices must be unique"
            )
        for d in devices:
            if not isinstance(d, int) or not 0 <= d < REHAMOVE3_NUM_CHANNELS:
                raise ValueError(f"channel_map: got device channel {d!r}, must be 0..3")
        p = self.period_ms
        if not (math.isfinite(p) and 2 * p == round(2 * p) and 0.5 <= p <= 16383.5):
            raise ValueError(f"period_ms: got {p}, must be a multiple of 0.5 in [0.5, 16383.5]")
        if not isinstance(self.inter_phase_gap_us, int) or not 0 <= self.inter_phase_gap_us <= 4095:
            raise ValueError(f"inter_phase_gap_us: got {self.inter_phase_gap_us}, must be 0..4095")
        if not isinstance(self.ramp, int) or not 0 <= self.ramp <= 15:
            raise ValueError(f"ramp: got {self.ramp}, must be an integer 0..15")
        if not 0.0 < self.write_timeout_s <= 0.05:
            raise ValueError(f"write_timeout_s: got {self.write_timeout_s}, must be in (0, 0.05] s")
        for name in ("ack_timeout_s", "init_timeout_s", "stop_timeout_s"):
            value = getattr(self, name)
            if not 0.0 < value <= 10.0:
                raise ValueError(f"{name}: got {value}, must be in (0, 10] s")
        if not 0.0 < self.keep_alive_s <= 1.5:
            raise ValueError(
                f"keep_alive_s: got {self.keep_alive_s}, must be in (0, 1.5] s "
                f"(inside the device's {DEVICE_WATCHDOG_S} s watchdog)"
            )
        if not self.keep_alive_s < self.max_write_gap_s <= DEVICE_WATCHDOG_S:
            raise ValueError(
                f"max_write_gap_s: got {self.max_write_gap_s}, must be in "
                f"(keep_alive_s ({self.keep_alive_s}), {DEVICE_WATCHDOG_S}] s"
            )

    @property
    def max_pulse_width_us(self) -> int:
        """Largest phase duration a point can carry [us]."""
        return 4095


_Key = tuple[tuple[int, int, int], ...]
"""Quantised command: (device channel, pulse width us, current in 0.5 mA) per enabled channel."""


class RehaMove3Backend:
    """A StimulatorBackend for the Hasomed RehaMove3 (ScienceMode3 mid level) over pyserial.

    port: a device path (``/dev/ttyUSB0``, a pty from :class:`FakeRehaMove3`) or any pyserial
        URL (``serial_for_url``).
    serial_factory: what opens the port (default ``serial.serial_for_url``); tests may pass a
        stand-in. clock: monotonic seconds (default ``time.monotonic``).

    Attributes for the runner and the log: ``status`` (DeviceStatus, latched), ``last_error``
    (why), ``fault_at_s`` (clock time the fault latched), ``stop_acknowledged`` (did the device
    confirm the last Ml_stop), ``sent`` (counts of commands written by kind).
    """

    def __init__(
        self,
        port: str,
        params: RehaMove3Params = RehaMove3Params(),
        *,
        serial_factory: Callable[..., Any] = serial.serial_for_url,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.port = port
        self.params = params
        self.channels: tuple[str, ...] = tuple(n for n, _ in params.channel_map)
        self._devices = tuple(d for _, d in params.channel_map)
        self._order = sorted(range(len(self._devices)), key=lambda i: self._devices[i])
        self._serial_factory = serial_factory
        self._clock = clock
        self._lock = threading.RLock()
        self._ser: Any = None
        self._fd: int | None = None
        self._payload_cache: dict[_Key, bytes] = {}
        self._atexit_registered = False
        self._reset_link_state()
        self.status: int = int(DeviceStatus.NOT_OPEN)
        self.last_error: str = "not open"
        self.stop_acknowledged: bool | None = None
        self.fault_at_s: float | None = None

    def _reset_link_state(self) -> None:
        self._numbers = PacketNumbers()
        self._decoder = StreamDecoder()
        # packet number -> (command, sent time, stimulation expected when sent)
        self._pending: dict[int, tuple[int, float, bool]] = {}
        self._last_key: _Key | None = None
        self._last_write_s = -math.inf
        self._expect_running = False
        self._stop_pn: int | None = None
        self.sent: dict[str, int] = {"update": 0, "keep_alive": 0, "stop": 0}

    # -- context manager / lifetime ---------------------------------------------------------
    def __enter__(self) -> RehaMove3Backend:
        self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def is_open(self) -> bool:
        return self._ser is not None

    def open(self) -> None:
        """Open the port, flush, send Ml_init and wait for its ack (blocks <= init_timeout_s)."""
        with self._lock:
            if self._ser is not None:
                self.close()
            self._reset_link_state()
            self.stop_acknowledged = None
            self.fault_at_s = None
            try:
                self._ser = self._serial_factory(
                    self.port,
                    baudrate=BAUD_RATE,
                    bytesize=serial.EIGHTBITS,
                    parity=serial.PARITY_NONE,
                    stopbits=serial.STOPBITS_TWO,
                    rtscts=True,
                    timeout=0,
                    write_timeout=self.params.write_timeout_s,
                )
            except (serial.SerialException, OSError, ValueError) as exc:
                self._ser = None
                self.status, self.last_error = int(DeviceStatus.NOT_OPEN), f"open failed: {exc}"
                raise RehaMove3Error(f"cannot open stimulator port {self.port!r}: {exc}") from exc
            fd = getattr(self._ser, "fd", None)
            posix = isinstance(self._ser, serial.Serial) and isinstance(fd, int)
            self._fd = fd if posix else None  # pyserial's POSIX ports are opened O_NONBLOCK
            if not self._atexit_registered:
                atexit.register(self.close)
                self._atexit_registered = True
            try:
                set_low_latency = getattr(self._ser, "set_low_latency_mode", None)
                if set_low_latency is not None:
                    try:
                        set_low_latency(True)  # FTDI latency; not supported by ptys
                    except (OSError, ValueError, serial.SerialException):
                        pass
                self._ser.reset_input_buffer()
                self.status, self.last_error = int(DeviceStatus.OK), ""
                pn = self._send(MlInit(), "init")
                deadline = self._clock() + self.params.init_timeout_s
                # Bounded by wall time too: an injected clock that does not advance must never
                # make open() hang.
                wall_deadline = time.monotonic() + self.params.init_timeout_s
                while pn in self._pending and self.status == DeviceStatus.OK:
                    if self._clock() > deadline or time.monotonic() > wall_deadline:
                        self._fault(DeviceStatus.NO_ACK, "no Ml_init ack")
                        break
                    self._read_input(check_deadlines=False)
                    time.sleep(0.001)
            except (serial.SerialException, OSError) as exc:
                self._fault(DeviceStatus.DISCONNECTED, f"serial error during init: {exc}")
            if self.status != DeviceStatus.OK:
                reason = self.last_error
                self.close()
                self.status = int(DeviceStatus.NOT_OPEN)
                self.last_error = f"init failed: {reason}"
                raise RehaMove3Error(f"stimulator on {self.port!r} did not initialise: {reason}")

    def close(self) -> None:
        """Stop the device (waiting up to stop_timeout_s for its ack) and release the port."""
        with self._lock:
            if self._atexit_registered:
                atexit.unregister(self.close)
                self._atexit_registered = False
            if self._ser is None:
                return
            self.stop()
            if self._stop_pn is not None and self._stop_pn >= 0:
                deadline = self._clock() + self.params.stop_timeout_s
                # Bounded by wall time too: close() runs from atexit and must never hang, even
                # with an injected clock that does not advance.
                wall_deadline = time.monotonic() + self.params.stop_timeout_s
                while (
                    self.stop_acknowledged is None
                    and self._clock() < deadline
                    and time.monotonic() < wall_deadline
                ):
                    try:
                        self._read_input(check_deadlines=False)
                    except (serial.SerialException, OSError):
                        break
                    time.sleep(0.001)
            try:
                self._ser.close()
            except (serial.SerialException, OSError):
                pass
            self._ser, self._fd = None, None
            if self.status == DeviceStatus.OK:
                self.status = int(DeviceStatus.NOT_OPEN)

    def stop(self) -> None:
        """Best effort: write an enable-mask-0 Ml_update and Ml_stop; never raises, never waits.

        After a stop the backend refuses to stimulate (status STOPPED unless already a fault)
        until it is opened again (Ml_stop switches the high voltage off).
        """
        with self._lock:
            if self.status == DeviceStatus.OK:
                self.status, self.last_error = int(DeviceStatus.STOPPED), "stopped"
            self._write_stop()

    # -- the control step -------------------------------------------------------------------
    def apply(
        self, t: float, pulse_width_us: Sequence[float], current_ma: Sequence[float]
    ) -> ApplyResult:
        """Send this step's command if it changed (or a keep-alive when due); never raises."""
        with self._lock:
            if self.status != DeviceStatus.OK:
                return ApplyResult(self.status)
            try:
                self._read_input(check_deadlines=True)
                if self.status != DeviceStatus.OK:
                    return ApplyResult(self.status)
                now = self._clock()
                if self._expect_running and now - self._last_write_s >= self.params.max_write_gap_s:
                    self._fault(
                        DeviceStatus.WATCHDOG_EXPIRED,
                        f"{now - self._last_write_s:.3f} s without a write while stimulating",
                    )
                    return ApplyResult(self.status)
                key = self._quantise(pulse_width_us, current_ma)
                if key is None:
                    return ApplyResult(self.status)
                if key != self._last_key:
                    self._expect_running = bool(key)
                    self._send_payload(Command.ML_UPDATE, self._update_payload(key), "update")
                    self._last_key = key
                elif now - self._last_write_s >= self.params.keep_alive_s:
                    self._send(MlGetCurrentData(), "keep_alive")
                else:
                    return ApplyResult(self.status)
                return ApplyResult(self.status, self._last_write_s)
            except (serial.SerialException, OSError) as exc:
                self._fault(DeviceStatus.DISCONNECTED, f"serial error: {exc}")
                return ApplyResult(self.status)
            except Exception as exc:  # noqa: BLE001 - apply must never raise; report it
                self._fault(DeviceStatus.STOPPED, f"backend error: {exc!r}")
                return ApplyResult(self.status)

    def _quantise(
        self, pulse_width_us: Sequence[float], current_ma: Sequence[float]
    ) -> _Key | None:
        n = len(self._devices)
        if len(pulse_width_us) != n or len(current_ma) != n:
            self._fault(
                DeviceStatus.STOPPED,
                f"apply: got {len(pulse_width_us)} pulse widths and {len(current_ma)} currents, "
                f"expected {n} ({self.channels})",
            )
            return None
        key = []
        busy_us = 0.0
        gap = self.params.inter_phase_gap_us
        for i in self._order:
            pw, ma = float(pulse_width_us[i]), float(current_ma[i])
            if not (math.isfinite(pw) and math.isfinite(ma)):
                continue  # no valid command -> off
            pw_us, half_ma = round(pw), round(2.0 * ma)
            if pw_us <= 0 or half_ma <= 0:
                continue  # off: left out of the enable mask
            if pw_us > self.params.max_pulse_width_us or half_ma > 2 * MAX_CURRENT_MA:
                self._fault(
                    DeviceStatus.ERROR_ACK,
                    f"{self.channels[i]}: {pw_us} us / {half_ma / 2} mA is outside the device's "
                    f"range (<= 4095 us, <= {MAX_CURRENT_MA} mA): refused before sending",
                )
                return None
            busy_us += 2 * max(pw_us, 10) + (max(gap, 10) if gap else 0) + 60
            key.append((self._devices[i], pw_us, half_ma))
        if busy_us >= 1000.0 * self.params.period_ms:
            self._fault(
                DeviceStatus.ERROR_ACK,
                f"pulses ({busy_us:.0f} us incl. 60 us per channel) do not fit in the "
                f"{self.params.period_ms} ms period: refused before sending",
            )
            return None
        return tuple(key)

    def _update_for(self, key: _Key) -> MlUpdate:
        p = self.params
        configs = []
        for device, pw_us, half_ma in key:
            ma = half_ma / 2.0
            points = [Point(pw_us, ma)]
            if p.inter_phase_gap_us:
                points.append(Point(p.inter_phase_gap_us, 0.0))
            points.append(Point(pw_us, -ma))
            configs.append(ChannelConfig(device, p.period_ms, tuple(points), p.ramp))
        return MlUpdate(tuple(configs))

    # -- I/O --------------------------------------------------------------------------------
    def _update_payload(self, key: _Key) -> bytes:
        """The Ml_update payload of ``key``, from a bounded cache: the same command recurs
        every gait cycle (ramps, plateaus), and building it costs more than writing it."""
        payload = self._payload_cache.get(key)
        if payload is None:
            if len(self._payload_cache) >= _PAYLOAD_CACHE_SIZE:
                self._payload_cache.clear()
            payload = self._payload_cache[key] = self._update_for(key).payload()
        return payload

    def _send(self, message: Any, kind: str) -> int:
        """Write one message (raises serial errors to the caller); returns its packet number."""
        return self._send_payload(int(message.COMMAND), message.payload(), kind)

    def _send_payload(self, command: int, payload: bytes, kind: str) -> int:
        """Write one packet (raises serial errors to the caller); returns its packet number."""
        pn = self._numbers.next()
        data = encode_packet(int(command), pn, payload)
        if self._fd is not None:
            # one non-blocking write(2): pyserial's write would select() for writability after
            # writing, which on a loaded machine can stall a pty for milliseconds
            try:
                n = os.write(self._fd, data)
            except BlockingIOError:
                n = 0
        else:
            n = self._ser.write(data)
        now = self._clock()
        if n is not None and n != len(data):
            raise serial.SerialTimeoutException(f"wrote {n} of {len(data)} bytes (link stalled)")
        self._pending[pn] = (int(command), now, self._expect_running)
        self._last_write_s = now
        if kind in self.sent:
            self.sent[kind] += 1
        return pn

    def _read_available(self) -> bytes:
        """The bytes the device has sent so far, without waiting (raises serial errors).

        On a POSIX port one non-blocking ``read(2)`` (pyserial's ``in_waiting`` + ``read``
        cost an ioctl and a ``select`` on top, on the control step's path before its write).
        The port is in raw mode with VMIN = VTIME = 0, so an empty read means no data; a
        vanished device fails the read or the next write with EIO (``OSError``: DISCONNECTED),
        and a silent one trips the ack timeout (NO_ACK)."""
        if self._fd is not None:
            try:
                return os.read(self._fd, _READ_CHUNK)
            except BlockingIOError:
                return b""
        waiting = self._ser.in_waiting
        return self._ser.read(waiting) if waiting else b""

    def _read_input(self, *, check_deadlines: bool) -> None:
        data = self._read_available()
        if data:
            errors = self._decoder.errors
            for packet in self._decoder.feed(data):
                self._handle(packet)
            if self._decoder.errors != errors and self.status == DeviceStatus.OK:
                self._fault(DeviceStatus.CORRUPT_REPLY, "corrupt bytes from the device")
        if check_deadlines and self._pending and self.status == DeviceStatus.OK:
            now = self._clock()
            for pn, (command, sent_s, _) in self._pending.items():
                if now - sent_s > self.params.ack_timeout_s:
                    self._fault(
                        DeviceStatus.NO_ACK,
                        f"no ack for {Command(command).name} (packet {pn}) after "
                        f"{now - sent_s:.3f} s",
                    )
                    return

    def _handle(self, packet: Any) -> None:
        try:
            message = decode_message(packet)
        except ValueError as exc:
            self._fault(DeviceStatus.CORRUPT_REPLY, f"invalid reply: {exc}")
            return
        if packet.command in (Command.GENERAL_ERROR, Command.UNKNOWN_COMMAND):
            self._fault(
                DeviceStatus.ERROR_ACK,
                f"device sent {Command(packet.command).name} (result {message.result})",
            )
            return
        sent = self._pending.get(packet.packet_number)
        if sent is None or packet.command != sent[0] + 1:
            self._fault(
                DeviceStatus.CORRUPT_REPLY,
                f"unexpected {Command(packet.command).name} with packet number "
                f"{packet.packet_number}",
            )
            return
        del self._pending[packet.packet_number]
        if packet.packet_number == self._stop_pn:
            self.stop_acknowledged = message.result == Result.OK
            return
        if message.result != Result.OK:
            self._fault(
                DeviceStatus.ERROR_ACK,
                f"{Command(packet.command).name} result {_result_name(message.result)}",
            )
        elif isinstance(message, CurrentDataAck):
            if message.electrode_errors:
                self._fault(
                    DeviceStatus.ERROR_ACK,
                    f"electrode error on device channels mask 0b{message.electrode_errors:04b}",
                )
            elif sent[2] and not message.stimulation_running:
                self._fault(DeviceStatus.WATCHDOG_EXPIRED, "device reports stimulation stopped")

    def _fault(self, status: DeviceStatus, reason: str) -> None:
        """Latch the first fault, then stop the device (best effort, no waiting)."""
        if self.status == DeviceStatus.OK:
            self.status, self.last_error = int(status), reason
            self.fault_at_s = self._clock()
        self._write_stop()

    def _write_stop(self) -> None:
        if self._ser is None or self._stop_pn is not None:
            return
        self._pending.clear()  # answers to earlier commands no longer matter
        self._expect_running = False
        try:
            self._send(MlUpdate(()), "stop")
            self._stop_pn = self._send(MlStop(), "stop")
        except (serial.SerialException, OSError, ValueError):
            self._stop_pn = -1  # link gone: nothing more can be sent
        self._last_key = None


def _result_name(result: int) -> str:
    try:
        return f"{result} ({Result(result).name})"
    except ValueError:
        return str(result)
