"""A fake Hasomed RehaMove3 that speaks ScienceMode mid level, for tests and bench checks.

:class:`FakeRehaMove3Core` is the device: a state machine that takes bytes and the time and
returns the answers to send, enforces the 2 s mid-level watchdog, records every command and the
stimulation state over time, and injects faults. :class:`FakeRehaMove3` runs a core on a thread
behind the master side of a pseudo-terminal (``device_path`` is the slave, open it with pyserial)
or behind a given pyserial port. ``fesdiagram fake-stimulator`` serves one from the command line.

Device model (RehaMove3 protocol §5, reference §7.2 "Fake-device state machines"):

- ``idle`` (high voltage off) --Ml_init--> ``initialized`` (ack after ``init_ack_delay_s``);
- Ml_update in ``initialized``/``running``/``paused`` -> ``running`` with the listed channels (an
  update with no channel is accepted and stimulates nothing); a bad parameter -> result 2 and the
  update is not executed; Ml_update or Ml_get_current_data in ``idle`` -> result 7;
- Ml_update and Ml_get_current_data feed the watchdog; ``watchdog_s`` (2 s) without either while
  running -> ``paused`` (no pulses) until the next Ml_update;
- Ml_stop -> ``idle`` from any state (ack after ``stop_ack_delay_s``);
- an unknown command -> Unknown_cmd (67) with result 11; a frame with a bad CRC is ignored.

Faults (:class:`FakeFault`), each from a command count or a time on:

- ``no_ack``: commands are executed but never answered;
- ``error_ack``: every answer carries ``result`` (default 2, parameter error) and Ml_init,
  Ml_update and Ml_get_current_data are not executed (the device keeps its previous output;
  Ml_stop is always executed, as the device's stop is what a fault leads to);
- ``corrupt``: answers are sent with one byte flipped (CRC fails at the receiver);
- ``slow_ack``: answers are sent ``delay_s`` late;
- ``disconnect``: the link is cut (the pty master is closed); the device keeps its output until
  its watchdog pauses it, exactly what an unplugged cable does.

Times are ``time.monotonic()`` seconds, the clock the backend uses, so records line up.
"""

from __future__ import annotations

import json
import os
import pty
import select
import threading
import time
import tty
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from systems.hardware.sciencemode_codec import (
    Command,
    CurrentDataAck,
    Message,
    MlGetCurrentData,
    MlInit,
    MlStop,
    MlUpdate,
    Packet,
    Result,
    ResultAck,
    StreamDecoder,
    decode_message,
    encode,
)

FAULT_KINDS: tuple[str, ...] = (
    "none", "no_ack", "error_ack", "corrupt", "slow_ack", "disconnect",
)  # fmt: skip
WATCHDOG_S: float = 2.0
"""RehaMove3 mid-level timeout [s]: no Ml_update / Ml_get_current_data for this long pauses."""


@dataclass(frozen=True)
class FakeFault:
    """A fault the fake injects from a trigger on (it then stays on).

    kind: one of :data:`FAULT_KINDS`.
    after_commands: trigger once this many commands were received (the next one is affected).
    at_s: trigger this many seconds after the device started. Neither given: from the start.
    result: result code of ``error_ack`` answers (2 parameter error, 10 electrode error, ...).
    delay_s: how late ``slow_ack`` answers are [s].
    command: restrict the fault to answers to this command number (None: every command).
    """

    kind: str
    after_commands: int | None = None
    at_s: float | None = None
    result: int = int(Result.PARAMETER_ERROR)
    delay_s: float = 0.3
    command: int | None = None

    def __post_init__(self) -> None:
        if self.kind not in FAULT_KINDS:
            raise ValueError(f"kind: got {self.kind!r}, allowed kinds are {FAULT_KINDS}")
        if self.after_commands is not None and self.after_commands < 0:
            raise ValueError(f"after_commands: got {self.after_commands}, must be >= 0")
        if self.at_s is not None and not self.at_s >= 0.0:
            raise ValueError(f"at_s: got {self.at_s}, must be >= 0")
        if not 1 <= self.result <= 255:
            raise ValueError(f"result: got {self.result}, must be in [1, 255] (0 is no error)")
        if not self.delay_s >= 0.0:
            raise ValueError(f"delay_s: got {self.delay_s}, must be >= 0")


def parse_fault(spec: str) -> FakeFault:
    """Parse ``KIND[:key=value,...]``, keys ``after``, ``at``, ``result``, ``delay``, ``command``.

    Examples: ``no_ack:after=20``, ``disconnect:at=5``, ``error_ack:after=3,result=10``,
    ``slow_ack:delay=0.5``. Raises ``ValueError`` with the allowed syntax on bad input.
    """
    kind, _, rest = spec.strip().partition(":")
    keys = {"after": "after_commands", "at": "at_s", "result": "result", "delay": "delay_s",
            "command": "command"}  # fmt: skip
    kwargs: dict[str, Any] = {}
    for item in filter(None, (s.strip() for s in rest.split(","))):
        key, eq, value = item.partition("=")
        if not eq or key not in keys:
            raise ValueError(
                f"fault {spec!r}: bad option {item!r}; syntax KIND[:key=value,...] with keys "
                f"{sorted(keys)}, e.g. 'no_ack:after=20' or 'disconnect:at=5'"
            )
        try:
            kwargs[keys[key]] = float(value) if key in ("at", "delay") else int(value)
        except ValueError:
            raise ValueError(f"fault {spec!r}: {key}={value!r} is not a number") from None
    return FakeFault(kind, **kwargs)


@dataclass(frozen=True)
class FakeRehaMove3Params:
    """Timing and faults of the fake device.

    watchdog_s: mid-level timeout [s] (device: 2.0).
    init_ack_delay_s: Ml_init answer delay [s] (device: about 2 x 40 ms for the high voltage).
    stop_ack_delay_s: Ml_stop answer delay [s] (device: about 40 ms).
    ack_delay_s: answer delay of the other commands [s] (device: about 1 ms).
    faults: faults to inject.
    """

    watchdog_s: float = WATCHDOG_S
    init_ack_delay_s: float = 0.08
    stop_ack_delay_s: float = 0.04
    ack_delay_s: float = 0.0
    faults: tuple[FakeFault, ...] = ()

    def __post_init__(self) -> None:
        for name in ("watchdog_s", "init_ack_delay_s", "stop_ack_delay_s", "ack_delay_s"):
            value = getattr(self, name)
            low_ok = value > 0.0 if name == "watchdog_s" else value >= 0.0
            if not low_ok or value > 60.0:
                raise ValueError(f"{name}: got {value}, must be in [0, 60] s (watchdog > 0)")


@dataclass(frozen=True)
class CommandRecord:
    """One command as the fake received it.

    t_s: monotonic arrival time [s]; command: command number; packet_number: 0-63;
    message: the decoded message (None if the payload was invalid); note: what the fake did.
    """

    t_s: float
    command: int
    packet_number: int
    message: Message | None
    note: str = ""


@dataclass(frozen=True)
class StimulationRecord:
    """The device's output from ``t_s`` on: ``channels`` are the configs being executed
    (empty = no pulses); ``state`` is idle / initialized / running / paused."""

    t_s: float
    state: str
    channels: tuple = ()

    @property
    def stimulating(self) -> bool:
        """True when pulses are delivered: running with at least one channel of non-zero current."""
        return self.state == "running" and any(
            any(p.current_ma != 0.0 for p in c.points) for c in self.channels
        )


@dataclass
class _Pending:
    due_s: float
    data: bytes


class FakeRehaMove3Core:
    """The device state machine, without I/O: ``receive(data, now)`` -> bytes to send now or later.

    Call :meth:`poll` regularly (it runs the watchdog, time-triggered faults and delayed answers)
    and send what it returns. Thread-safe.
    """

    def __init__(self, params: FakeRehaMove3Params = FakeRehaMove3Params(), *,
                 start_s: float | None = None) -> None:  # fmt: skip
        self.params = params
        self.start_s = time.monotonic() if start_s is None else start_s
        self._lock = threading.RLock()
        self._decoder = StreamDecoder()
        self._state = "idle"
        self._channels: tuple = ()
        self._last_alive_s = self.start_s
        self._outbox: list[_Pending] = []
        self._commands: list[CommandRecord] = []
        self._stimulation: list[StimulationRecord] = [StimulationRecord(self.start_s, "idle")]
        self.disconnected_at_s: float | None = None
        self.garbage_frames = 0
        self._faults: list[FakeFault] = list(params.faults)

    # -- faults injected while it runs (sim-lab's console) ---------------------------------
    def inject(self, fault: FakeFault) -> None:
        """Add ``fault`` now (its ``at_s`` counts from the device's start, like the
        parameters' faults; None: from now on)."""
        with self._lock:
            self._faults.append(fault)

    def clear_faults(self) -> None:
        """Remove every fault (the parameters' too); a cut link stays cut (a new pty is a new
        device: :meth:`FakeRehaMove3.replug`)."""
        with self._lock:
            self._faults.clear()

    # -- public views ----------------------------------------------------------------------
    @property
    def state(self) -> str:
        with self._lock:
            return self._state

    @property
    def commands(self) -> list[CommandRecord]:
        """Every command received so far, in order (a copy)."""
        with self._lock:
            return list(self._commands)

    @property
    def stimulation(self) -> list[StimulationRecord]:
        """The device output over time: one record per change (a copy)."""
        with self._lock:
            return list(self._stimulation)

    @property
    def output(self) -> StimulationRecord:
        """The device's output now (the last record; the watchdog is applied by :meth:`poll`)."""
        with self._lock:
            return self._stimulation[-1]

    def stimulating_after(self, t_s: float) -> bool:
        """True if pulses were delivered at any time after ``t_s`` (monotonic seconds)."""
        records = self.stimulation
        for i, r in enumerate(records):
            end = records[i + 1].t_s if i + 1 < len(records) else float("inf")
            if r.stimulating and end > t_s:
                return True
        return False

    def next_due_s(self) -> float:
        """When :meth:`poll` has something to do next (monotonic seconds)."""
        with self._lock:
            due = [p.due_s for p in self._outbox]
            if self._state == "running":
                due.append(self._last_alive_s + self.params.watchdog_s)
            for f in self._faults:
                if f.at_s is not None and not self._fault_on(f):
                    due.append(self.start_s + f.at_s)
            return min(due, default=float("inf"))

    # -- input -----------------------------------------------------------------------------
    def receive(self, data: bytes, now: float) -> bytes:
        """Process bytes from the host; return bytes to send immediately."""
        with self._lock:
            if self.disconnected_at_s is not None:
                return b""
            errors = self._decoder.errors
            for packet in self._decoder.feed(data):
                if self.disconnected_at_s is not None:
                    break
                self._handle(packet, now)
            self.garbage_frames += self._decoder.errors - errors
            return self._take_due(now)

    def poll(self, now: float) -> bytes:
        """Run the watchdog and time-triggered faults; return answers now due."""
        with self._lock:
            self._check_watchdog(now)
            if self.disconnected_at_s is None and any(
                f.kind == "disconnect" and f.after_commands is None and self._fault_on(f, now)
                for f in self._faults
            ):  # time-triggered unplug; count-triggered ones cut the link on the next command
                self._disconnect(now)
            return self._take_due(now)

    def _take_due(self, now: float) -> bytes:
        if self.disconnected_at_s is not None:
            self._outbox.clear()
            return b""
        due = [p for p in self._outbox if p.due_s <= now]
        if not due:
            return b""
        self._outbox = [p for p in self._outbox if p.due_s > now]
        return b"".join(p.data for p in due)

    # -- the state machine -----------------------------------------------------------------
    def _handle(self, packet: Packet, now: float) -> None:
        self._check_watchdog(now)
        # faults are decided once per command, before it is counted
        faults = {k: self._active(k, packet.command, now) for k in FAULT_KINDS[1:]}
        if faults["disconnect"]:
            self._record(now, packet, None, "disconnected on receipt")
            self._disconnect(now)
            return
        try:
            message = decode_message(packet)
        except ValueError:
            message = None
        error = faults["error_ack"]
        ack: Message
        note = ""
        if isinstance(message, MlStop):
            self._set_state(now, "idle", ())
            ack, delay = ResultAck(Command.ML_STOP_ACK), self.params.stop_ack_delay_s
        elif error is not None and packet.command in (30, 32, 36):
            ack, delay, note = self._error_answer(packet.command, error.result), 0.0, "refused"
        elif isinstance(message, MlInit):
            if self._state == "idle":
                self._set_state(now, "initialized", ())
            ack, delay = ResultAck(Command.ML_INIT_ACK), self.params.init_ack_delay_s
        elif isinstance(message, MlUpdate) or packet.command == Command.ML_UPDATE:
            ack, delay, note = self._update(message, now)
        elif isinstance(message, MlGetCurrentData):
            ack, delay = self._current_data(now), self.params.ack_delay_s
        elif packet.command in (30, 34, 36):  # known request, invalid payload
            ack, delay, note = (
                self._error_answer(packet.command, Result.PARAMETER_ERROR),
                0.0,
                "bad payload",
            )
        else:
            ack = ResultAck(Command.UNKNOWN_COMMAND, Result.UNKNOWN_COMMAND)
            delay, note = self.params.ack_delay_s, "unknown command"
        if error is not None and isinstance(message, MlStop):
            ack = ResultAck(Command.ML_STOP_ACK, error.result)
        self._record(now, packet, message, note)
        self._answer(ack, packet, delay, now, faults)

    def _update(self, message: Message | None, now: float) -> tuple[Message, float, str]:
        delay = self.params.ack_delay_s
        if message is None:
            return ResultAck(Command.ML_UPDATE_ACK, Result.PARAMETER_ERROR), delay, "bad payload"
        if self._state == "idle":
            return (
                ResultAck(Command.ML_UPDATE_ACK, Result.NOT_INITIALIZED),
                delay,
                "not initialized",
            )
        assert isinstance(message, MlUpdate)
        busy_us = 0.0
        for c in message.channels:
            if any(abs(p.current_ma) > 130.0 for p in c.points):
                return ResultAck(Command.ML_UPDATE_ACK, Result.PARAMETER_ERROR), delay, "> 130 mA"
            busy_us += (sum(max(p.duration_us, 10) for p in c.points) + 60.0) / c.period_ms
        if busy_us >= 1000.0:  # sum of (pulse + 60 us) / period must stay below 100 %
            return ResultAck(Command.ML_UPDATE_ACK, Result.PARAMETER_ERROR), delay, "occupancy"
        self._last_alive_s = now
        self._set_state(now, "running", message.channels)
        return ResultAck(Command.ML_UPDATE_ACK), delay, ""

    def _current_data(self, now: float) -> Message:
        if self._state == "idle":
            return CurrentDataAck(Result.NOT_INITIALIZED)
        if self._state == "running":
            self._last_alive_s = now
        return CurrentDataAck(Result.OK, stimulation_running=self._state == "running")

    @staticmethod
    def _error_answer(command: int, result: int) -> Message:
        if command == Command.ML_GET_CURRENT_DATA:
            return CurrentDataAck(result)
        return ResultAck(Command(command + 1), result)

    def _answer(self, ack: Message, packet: Packet, delay: float, now: float,
                faults: dict[str, FakeFault | None]) -> None:  # fmt: skip
        if faults["no_ack"]:
            return
        data = encode(ack, packet.packet_number)
        if faults["corrupt"]:
            i = len(data) // 2
            data = data[:i] + bytes((data[i] ^ 0x01,)) + data[i + 1 :]
        slow = faults["slow_ack"]
        if slow is not None:
            delay += slow.delay_s
        self._outbox.append(_Pending(now + delay, data))

    def _check_watchdog(self, now: float) -> None:
        if self._state == "running" and now - self._last_alive_s >= self.params.watchdog_s:
            self._set_state(self._last_alive_s + self.params.watchdog_s, "paused", ())

    def _set_state(self, t_s: float, state: str, channels: tuple) -> None:
        self._state, self._channels = state, channels
        last = self._stimulation[-1]
        if (last.state, last.channels) != (state, channels):
            self._stimulation.append(StimulationRecord(t_s, state, channels))

    def _record(self, now: float, packet: Packet, message: Message | None, note: str) -> None:
        self._commands.append(
            CommandRecord(now, packet.command, packet.packet_number, message, note)
        )

    def _fault_on(self, f: FakeFault, now: float | None = None) -> bool:
        if f.after_commands is not None and len(self._commands) < f.after_commands:
            return False
        if f.at_s is not None:
            t = time.monotonic() if now is None else now
            if t < self.start_s + f.at_s:
                return False
        return f.kind != "none"

    def _active(self, kind: str, command: int | None, now: float) -> FakeFault | None:
        for f in self._faults:
            if f.kind != kind or (f.command is not None and command != f.command):
                continue
            if self._fault_on(f, now):
                return f
        return None

    def _disconnect(self, now: float) -> None:
        self.disconnected_at_s = now
        self._outbox.clear()

    # -- export ----------------------------------------------------------------------------
    def record_dict(self) -> dict[str, Any]:
        """The command and stimulation record as JSON-ready data (times relative to start)."""
        with self._lock:

            def msg(m: Message | None) -> Any:
                return None if m is None else {"type": type(m).__name__, **_jsonable(asdict(m))}

            return {
                "device": "fake RehaMove3 (ScienceMode mid level)",
                "start_monotonic_s": self.start_s,
                "params": _jsonable(asdict(self.params)),
                "disconnected_at_s": None if self.disconnected_at_s is None
                else self.disconnected_at_s - self.start_s,
                "garbage_frames": self.garbage_frames,
                "commands": [
                    {"t_s": c.t_s - self.start_s, "command": c.command,
                     "name": _command_name(c.command), "packet_number": c.packet_number,
                     "message": msg(c.message), "note": c.note}
                    for c in self._commands
                ],
                "stimulation": [
                    {"t_s": s.t_s - self.start_s, "state": s.state, "stimulating": s.stimulating,
                     "channels": _jsonable([asdict(c) for c in s.channels])}
                    for s in self._stimulation
                ],
            }  # fmt: skip


def _command_name(command: int) -> str:
    try:
        return Command(command).name
    except ValueError:
        return f"UNKNOWN_{command}"


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, bytes):
        return value.hex(" ")
    return int(value) if isinstance(value, Command) else value


class FakeRehaMove3:
    """A fake RehaMove3 on a thread: on a new pseudo-terminal (default) or a given pyserial port.

    Use as a context manager; ``device_path`` is what a backend opens::

        params = FakeRehaMove3Params(faults=(FakeFault("no_ack", after_commands=5),))
        with FakeRehaMove3(params) as fake:
            backend = RehaMove3Backend(fake.device_path)

    ``stop()`` joins the thread; no thread outlives the context.
    """

    def __init__(self, params: FakeRehaMove3Params = FakeRehaMove3Params(), *,
                 port: Any = None, name: str = "fake-rehamove3") -> None:  # fmt: skip
        self.params = params
        self.name = name
        self._port = port
        self._core: FakeRehaMove3Core | None = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._master: int | None = None
        self._slave: int | None = None
        self._wake_r, self._wake_w = -1, -1
        self.device_path: str = ""
        self.error: BaseException | None = None
        """An unexpected exception that ended the device thread (None when healthy)."""

    @property
    def core(self) -> FakeRehaMove3Core:
        """The device state machine and its records (after :meth:`start`)."""
        if self._core is None:
            raise RuntimeError("FakeRehaMove3: not started")
        return self._core

    def start(self) -> FakeRehaMove3:
        """Create the pty (unless a port was given) and start serving."""
        if self._thread is not None:
            return self
        self._stop.clear()
        self._core = FakeRehaMove3Core(self.params)
        if self._port is None:
            self._master, self._slave = pty.openpty()
            tty.setraw(self._slave)
            tty.setraw(self._master)
            os.set_blocking(self._master, False)
            self.device_path = os.ttyname(self._slave)
            self._wake_r, self._wake_w = os.pipe()
            target: Callable[[], None] = self._serve_pty
        else:
            self.device_path = str(getattr(self._port, "port", "") or "")
            target = self._serve_port
        self._thread = threading.Thread(target=self._run, args=(target,), name=self.name,
                                        daemon=True)  # fmt: skip
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop serving, join the thread and close the pty (idempotent)."""
        self._stop.set()
        if self._wake_w >= 0:
            try:
                os.write(self._wake_w, b"x")
            except OSError:
                pass
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None
        for fd_name in ("_master", "_slave"):
            fd = getattr(self, fd_name)
            if fd is not None:
                try:
                    os.close(fd)
                except OSError:
                    pass
                setattr(self, fd_name, None)
        for fd in (self._wake_r, self._wake_w):
            if fd >= 0:
                os.close(fd)
        self._wake_r, self._wake_w = -1, -1

    def replug(self) -> str:
        """The cable back in after an unplug: the device served again, on a new pseudo-terminal
        (its path, also ``device_path``); its records start anew."""
        self.stop()
        self.start()
        return self.device_path

    def __enter__(self) -> FakeRehaMove3:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # shortcuts to the core's records
    @property
    def commands(self) -> list[CommandRecord]:
        return self.core.commands

    @property
    def stimulation(self) -> list[StimulationRecord]:
        return self.core.stimulation

    def stimulating_after(self, t_s: float) -> bool:
        return self.core.stimulating_after(t_s)

    def write_record(self, path: str | Path) -> Path:
        """Write :meth:`FakeRehaMove3Core.record_dict` as JSON; returns the path."""
        path = Path(path)
        path.write_text(json.dumps(self.core.record_dict(), indent=1) + "\n")
        return path

    # -- threads ---------------------------------------------------------------------------
    def _run(self, target: Callable[[], None]) -> None:
        try:
            target()
        except BaseException as exc:  # noqa: BLE001 - kept for the test to inspect
            self.error = exc

    def _serve_pty(self) -> None:
        core = self.core
        assert self._master is not None
        master = self._master
        while not self._stop.is_set():
            now = time.monotonic()
            timeout = max(0.0, min(core.next_due_s() - now, 0.25))
            fds = [self._wake_r] if master < 0 else [master, self._wake_r]
            readable, _, _ = select.select(fds, [], [], timeout)
            now = time.monotonic()
            out = b""
            if master >= 0 and master in readable:
                try:
                    data = os.read(master, 4096)
                except (BlockingIOError, InterruptedError):
                    data = b""
                except OSError:  # EIO: no slave open right now; wait for the next one
                    data = b""
                    time.sleep(0.005)
                out += core.receive(data, now) if data else b""
            out += core.poll(now)
            if master >= 0 and core.disconnected_at_s is not None:
                os.close(master)  # the unplug: the host's port now fails with EIO
                self._master = master = -1
                if self._slave is not None:
                    os.close(self._slave)
                    self._slave = None
                continue
            if out and master >= 0:
                _write_all(master, out, self._stop)

    def _serve_port(self) -> None:
        core = self.core
        port = self._port
        port.timeout = 0.005  # read granularity: answers and the watchdog run to within ~5 ms
        while not self._stop.is_set():
            if core.disconnected_at_s is None:
                data = port.read(4096)
                now = time.monotonic()
                out = core.receive(data, now) if data else b""
                out += core.poll(now)
                if core.disconnected_at_s is not None:
                    port.close()
                elif out:
                    port.write(out)
            else:
                core.poll(time.monotonic())
                self._stop.wait(0.02)


def _write_all(fd: int, data: bytes, stop: threading.Event) -> None:
    """Write ``data`` to the non-blocking ``fd``, waiting while it is full, until written or
    ``stop`` is set (a host that stopped reading never holds the serving thread past stop)."""
    while data and not stop.is_set():
        try:
            n = os.write(fd, data)
        except BlockingIOError:
            select.select([], [fd], [], 0.05)
            continue
        data = data[n:]
