"""ScienceMode3/4 mid-level packets for the Hasomed RehaMove3: framing, stuffing, CRC, messages.

Pure functions and small frozen dataclasses, no I/O. The wire format (reference:
``stimulator-protocols.md`` §2.2-2.5, identical for ScienceMode3 and ScienceMode4 for these
commands)::

    F0 | 81 L1 81 L0 | 81 C1 81 C0 | stuffed(prefix P1 P0 + payload) | 0F

- start 0xF0, stop 0x0F; in the data part every 0xF0, 0x0F, 0x81 is sent as ``0x81, byte ^ 0x55``;
- length L (2 bytes, MSB first) = the whole stuffed packet including start and stop bytes; the
  checksum C (2 bytes, MSB first) = CRC-16/XMODEM over the *stuffed* data part. Both are always
  sent as ``0x81, byte ^ 0x55``, so a raw 0x0F/0xF0/0x81 may follow a 0x81 in the header;
- command prefix: ``P1 = packet_number << 2 | command >> 8``, ``P0 = command & 0xFF``; the packet
  number is 6 bits (0-63) and the device echoes it in the ack (command + 1).

CRC: the standard library's :func:`binascii.crc_hqx` with initial value 0 *is* CRC-16/XMODEM
(polynomial 0x1021, init 0, no reflection, no final XOR; ``crc_hqx(b"123456789", 0) == 0x31C3``),
so no third-party CRC package is used.

Multi-byte fields are big endian (the reference's worked examples and the C library; the PDF's
"little endian" sentence contradicts its own examples).

Errors: building a message with values the device cannot represent raises ``ValueError`` naming
the field; :func:`decode_message` raises :class:`CodecError` (a ``ValueError``) for a well-framed
packet whose payload is not a valid message. :class:`StreamDecoder` never raises: it counts what
it had to discard.
"""

from __future__ import annotations

import binascii
import math
from dataclasses import dataclass
from enum import IntEnum

START_BYTE: int = 0xF0
STOP_BYTE: int = 0x0F
STUFFING_BYTE: int = 0x81
STUFFING_KEY: int = 0x55
HEADER_SIZE: int = 9
"""Start byte + stuffed length (4) + stuffed checksum (4)."""
MIN_PACKET_SIZE: int = 12
"""Smallest packet on the wire: header, 2-byte command prefix, stop byte."""
MAX_PACKET_SIZE: int = 1200
"""Largest packet the protocol allows (stuffed, including start and stop)."""
NUM_PACKET_NUMBERS: int = 64
"""Packet numbers are 6 bits: 0..63, then wrap to 0."""

REHAMOVE3_NUM_CHANNELS: int = 4
"""Channels 0 red, 1 blue, 2 black, 3 white."""
MAX_POINTS: int = 16
MAX_RAMP: int = 15
MAX_POINT_DURATION_US: int = 4095
MAX_CURRENT_CODE: int = 600
"""Current code C = 2 * I[mA] + 300, 0..600 (-150..+150 mA in 0.5 mA steps)."""
MAX_PERIOD_CODE: int = 32767
"""Period code P = 2 * period[ms], 1..32767 (0.5..16383.5 ms)."""
CURRENT_DATA_STIMULATION: int = 0x02
"""Ml_get_current_data selection "stimulation data" (RehaMove3)."""

_SPECIAL = frozenset((START_BYTE, STOP_BYTE, STUFFING_BYTE))


class Command(IntEnum):
    """ScienceMode command numbers used here (requests even, acks = request + 1)."""

    ML_INIT = 30
    ML_INIT_ACK = 31
    ML_UPDATE = 32
    ML_UPDATE_ACK = 33
    ML_STOP = 34
    ML_STOP_ACK = 35
    ML_GET_CURRENT_DATA = 36
    ML_GET_CURRENT_DATA_ACK = 37
    GENERAL_ERROR = 66
    UNKNOWN_COMMAND = 67


class Result(IntEnum):
    """Result byte of an ack (RehaMove3 protocol §6); other values may occur and are kept as int."""

    OK = 0
    TRANSFER_ERROR = 1
    PARAMETER_ERROR = 2
    STIMULATION_TIMEOUT = 4
    NOT_INITIALIZED = 7
    ELECTRODE_ERROR = 10
    UNKNOWN_COMMAND = 11


class CodecError(ValueError):
    """A correctly framed packet (CRC valid) whose payload is not a valid message."""


def crc16_xmodem(data: bytes) -> int:
    """CRC-16/XMODEM (poly 0x1021, init 0) via the standard library's ``binascii.crc_hqx``."""
    return binascii.crc_hqx(data, 0)


def stuff(data: bytes) -> bytes:
    """Escape 0xF0, 0x0F and 0x81 as ``0x81, byte ^ 0x55`` (0x55 itself is not escaped)."""
    if not (START_BYTE in data or STOP_BYTE in data or STUFFING_BYTE in data):
        return bytes(data)
    out = bytearray()
    for b in data:
        if b in _SPECIAL:
            out.append(STUFFING_BYTE)
            out.append(b ^ STUFFING_KEY)
        else:
            out.append(b)
    return bytes(out)


def unstuff(data: bytes) -> bytes:
    """Undo :func:`stuff`: the byte after each 0x81 is XOR-ed with 0x55 (whatever its value).

    Raises :class:`CodecError` when the data ends in a lone 0x81.
    """
    if STUFFING_BYTE not in data:
        return bytes(data)
    out = bytearray()
    i, n = 0, len(data)
    while i < n:
        b = data[i]
        if b == STUFFING_BYTE:
            if i + 1 >= n:
                raise CodecError("stuffed data ends with a lone 0x81")
            out.append(data[i + 1] ^ STUFFING_KEY)
            i += 2
        else:
            out.append(b)
            i += 1
    return bytes(out)


def _check_int(name: str, value: int, low: int, high: int) -> None:
    if not isinstance(value, int) or isinstance(value, bool) or not low <= value <= high:
        raise ValueError(f"{name}: got {value!r}, must be an integer in [{low}, {high}]")


@dataclass(frozen=True)
class Packet:
    """One decoded frame: command number, packet number (0-63) and unstuffed payload."""

    command: int
    packet_number: int
    payload: bytes = b""

    def __post_init__(self) -> None:
        _check_int("command", self.command, 0, 1023)
        _check_int("packet_number", self.packet_number, 0, NUM_PACKET_NUMBERS - 1)


def encode_packet(command: int, packet_number: int, payload: bytes = b"") -> bytes:
    """Frame a command: prefix, stuffing, length, CRC-16/XMODEM, start and stop bytes."""
    _check_int("command", command, 0, 1023)
    _check_int("packet_number", packet_number, 0, NUM_PACKET_NUMBERS - 1)
    data = stuff(bytes(((packet_number << 2) | (command >> 8), command & 0xFF)) + bytes(payload))
    length = len(data) + HEADER_SIZE + 1
    if length > MAX_PACKET_SIZE:
        raise ValueError(f"packet length: got {length} bytes, must be <= {MAX_PACKET_SIZE}")
    crc = crc16_xmodem(data)
    k = STUFFING_KEY
    header = bytes(
        (
            START_BYTE,
            STUFFING_BYTE, (length >> 8) ^ k, STUFFING_BYTE, (length & 0xFF) ^ k,
            STUFFING_BYTE, (crc >> 8) ^ k, STUFFING_BYTE, (crc & 0xFF) ^ k,
        )
    )  # fmt: skip
    return header + data + b"\x0f"


class PacketNumbers:
    """Packet-number generator: returns the current number, then advances modulo 64."""

    def __init__(self, first: int = 0) -> None:
        _check_int("first", first, 0, NUM_PACKET_NUMBERS - 1)
        self._next = first

    def next(self) -> int:
        """The number for the next packet (0, 1, ..., 63, 0, ...)."""
        n = self._next
        self._next = (n + 1) % NUM_PACKET_NUMBERS
        return n


# --------------------------------------------------------------------------------------------
# Messages


@dataclass(frozen=True)
class Point:
    """One point of a mid-level pulse: ``duration_us`` [us, 0-4095] at ``current_ma`` [mA].

    Current in 0.5 mA steps, -150..+150 mA (the RehaMove3 executes +-130 mA). Durations below
    10 us are executed as 10 us: a duration of 0 does NOT switch a channel off.
    """

    duration_us: int
    current_ma: float

    def __post_init__(self) -> None:
        _check_int("duration_us", self.duration_us, 0, MAX_POINT_DURATION_US)
        c = self.current_ma
        if not (math.isfinite(c) and -150.0 <= c <= 150.0 and 2.0 * c == round(2.0 * c)):
            raise ValueError(
                f"current_ma: got {c!r}, must be a multiple of 0.5 mA in [-150.0, 150.0]"
            )

    @property
    def current_code(self) -> int:
        """Wire code ``2 * I + 300``."""
        return round(2.0 * self.current_ma) + 300


@dataclass(frozen=True)
class ChannelConfig:
    """One enabled channel of an Ml_update: device channel 0-3, period [ms], ramp, points."""

    channel: int
    period_ms: float
    points: tuple[Point, ...]
    ramp: int = 0

    def __post_init__(self) -> None:
        _check_int("channel", self.channel, 0, REHAMOVE3_NUM_CHANNELS - 1)
        _check_int("ramp", self.ramp, 0, MAX_RAMP)
        if not 1 <= len(self.points) <= MAX_POINTS:
            raise ValueError(f"points: got {len(self.points)} points, must be 1..{MAX_POINTS}")
        p = self.period_ms
        if not (math.isfinite(p) and 2.0 * p == round(2.0 * p) and 1 <= 2.0 * p <= MAX_PERIOD_CODE):
            raise ValueError(
                f"period_ms: got {p!r}, must be a multiple of 0.5 ms "
                f"in [0.5, {MAX_PERIOD_CODE / 2}]"
            )

    @property
    def period_code(self) -> int:
        """Wire code ``2 * period_ms``."""
        return round(2.0 * self.period_ms)


@dataclass(frozen=True)
class MlInit:
    """Ml_init (30): enter mid level, switch the high voltage on (the device needs ~80 ms).

    ``reserved``: the single payload byte; ScienceMode3 says "reserved, should be 0".
    """

    reserved: int = 0
    COMMAND = Command.ML_INIT

    def __post_init__(self) -> None:
        _check_int("reserved", self.reserved, 0, 255)

    def payload(self) -> bytes:
        return bytes((self.reserved,))

    @classmethod
    def from_payload(cls, payload: bytes) -> MlInit:
        _expect_length(cls, payload, 1)
        return cls(payload[0])


@dataclass(frozen=True)
class MlUpdate:
    """Ml_update (32): start or update mid-level stimulation.

    ``channels``: the enabled channels in ascending device-channel order; a channel not listed is
    off. An empty tuple is an update with enable mask 0 (no channel stimulates).
    """

    channels: tuple[ChannelConfig, ...] = ()
    COMMAND = Command.ML_UPDATE

    def __post_init__(self) -> None:
        numbers = [c.channel for c in self.channels]
        if numbers != sorted(set(numbers)):
            raise ValueError(
                f"channels: got device channels {numbers}, must be unique and ascending"
            )

    @property
    def enable_mask(self) -> int:
        """Bit i set = device channel i enabled."""
        mask = 0
        for c in self.channels:
            mask |= 1 << c.channel
        return mask

    def payload(self) -> bytes:
        out = bytearray((self.enable_mask,))
        for c in self.channels:
            period = c.period_code << 1  # bit 0 reserved (0)
            out.append(((len(c.points) - 1) << 4) | c.ramp)
            out.append(period >> 8)
            out.append(period & 0xFF)
            for p in c.points:
                word = (p.duration_us << 20) | (p.current_code << 10)
                out += word.to_bytes(4, "big")
        return bytes(out)

    @classmethod
    def from_payload(cls, payload: bytes) -> MlUpdate:
        if len(payload) < 1:
            raise CodecError("Ml_update: empty payload, expected at least the enable mask")
        mask = payload[0]
        if mask >> REHAMOVE3_NUM_CHANNELS:
            raise CodecError(f"Ml_update: enable mask 0x{mask:02X} has bits above channel 3")
        channels: list[ChannelConfig] = []
        i = 1
        for channel in range(REHAMOVE3_NUM_CHANNELS):
            if not mask & (1 << channel):
                continue
            if i + 3 > len(payload):
                raise CodecError(f"Ml_update: payload ends inside channel {channel}'s header")
            n_points = (payload[i] >> 4) + 1
            ramp = payload[i] & 0x0F
            period = (payload[i + 1] << 8) | payload[i + 2]
            if period & 1:
                raise CodecError("Ml_update: period bit 0 (SM4 0.25 ms flag) is set")
            i += 3
            if i + 4 * n_points > len(payload):
                raise CodecError(f"Ml_update: payload ends inside channel {channel}'s points")
            points = []
            for _ in range(n_points):
                word = int.from_bytes(payload[i : i + 4], "big")
                code = (word >> 10) & 0x3FF
                if code > MAX_CURRENT_CODE or word & 0x3FF:
                    raise CodecError(f"Ml_update: invalid point word 0x{word:08X}")
                points.append(Point(word >> 20, (code - 300) / 2.0))
                i += 4
            try:
                channels.append(ChannelConfig(channel, (period >> 1) / 2.0, tuple(points), ramp))
            except ValueError as exc:
                raise CodecError(f"Ml_update: {exc}") from None
        if i != len(payload):
            raise CodecError(f"Ml_update: {len(payload) - i} trailing payload bytes")
        return cls(tuple(channels))


@dataclass(frozen=True)
class MlStop:
    """Ml_stop (34): stop stimulation and switch the high voltage off (~40 ms)."""

    COMMAND = Command.ML_STOP

    def payload(self) -> bytes:
        return b""

    @classmethod
    def from_payload(cls, payload: bytes) -> MlStop:
        _expect_length(cls, payload, 0)
        return cls()


@dataclass(frozen=True)
class MlGetCurrentData:
    """Ml_get_current_data (36): keep-alive and status poll; RehaMove3 selection 0x02."""

    selection: int = CURRENT_DATA_STIMULATION
    COMMAND = Command.ML_GET_CURRENT_DATA

    def __post_init__(self) -> None:
        _check_int("selection", self.selection, 0, 255)

    def payload(self) -> bytes:
        return bytes((self.selection,))

    @classmethod
    def from_payload(cls, payload: bytes) -> MlGetCurrentData:
        _expect_length(cls, payload, 1)
        return cls(payload[0])


_RESULT_ACKS = frozenset(
    (
        Command.ML_INIT_ACK,
        Command.ML_UPDATE_ACK,
        Command.ML_STOP_ACK,
        Command.GENERAL_ERROR,
        Command.UNKNOWN_COMMAND,
    )
)


@dataclass(frozen=True)
class ResultAck:
    """An answer carrying one result byte: Ml_init/update/stop acks, General_error,
    Unknown_cmd. ``result`` 0 = no error (see :class:`Result`)."""

    command: Command
    result: int = Result.OK

    def __post_init__(self) -> None:
        if self.command not in _RESULT_ACKS:
            raise ValueError(
                f"command: got {self.command!r}, must be one of {sorted(_RESULT_ACKS)}"
            )
        _check_int("result", self.result, 0, 255)

    @property
    def COMMAND(self) -> Command:  # noqa: N802 (same attribute as the other messages)
        return self.command

    def payload(self) -> bytes:
        return bytes((self.result,))

    @classmethod
    def from_payload_for(cls, command: Command, payload: bytes) -> ResultAck:
        if len(payload) != 1:
            raise CodecError(f"{command.name}: payload of {len(payload)} bytes, expected 1")
        return cls(command, payload[0])


@dataclass(frozen=True)
class CurrentDataAck:
    """Ml_get_current_data_ack (37) for selection 0x02: result, running flag, electrode errors.

    ``stimulation_running``: status bit 4; ``electrode_errors``: bits 0-3, bit i = channel i.
    """

    result: int = Result.OK
    stimulation_running: bool = False
    electrode_errors: int = 0
    selection: int = CURRENT_DATA_STIMULATION
    COMMAND = Command.ML_GET_CURRENT_DATA_ACK

    def __post_init__(self) -> None:
        _check_int("result", self.result, 0, 255)
        _check_int("electrode_errors", self.electrode_errors, 0, 15)
        if self.selection != CURRENT_DATA_STIMULATION:
            raise ValueError(f"selection: got {self.selection}, only 0x02 is supported")

    def payload(self) -> bytes:
        status = (0x10 if self.stimulation_running else 0) | self.electrode_errors
        return bytes((self.result, self.selection, status))

    @classmethod
    def from_payload(cls, payload: bytes) -> CurrentDataAck:
        _expect_length(cls, payload, 3)
        if payload[1] != CURRENT_DATA_STIMULATION:
            raise CodecError(f"Ml_get_current_data_ack: selection {payload[1]} is not 0x02")
        status = payload[2]
        if status & 0xE0:
            raise CodecError(
                f"Ml_get_current_data_ack: status byte 0x{status:02X} has unknown bits"
            )
        return cls(payload[0], bool(status & 0x10), status & 0x0F)


Message = MlInit | MlUpdate | MlStop | MlGetCurrentData | ResultAck | CurrentDataAck

_DECODERS = {
    Command.ML_INIT: MlInit.from_payload,
    Command.ML_UPDATE: MlUpdate.from_payload,
    Command.ML_STOP: MlStop.from_payload,
    Command.ML_GET_CURRENT_DATA: MlGetCurrentData.from_payload,
    Command.ML_GET_CURRENT_DATA_ACK: CurrentDataAck.from_payload,
}


def _expect_length(cls: type, payload: bytes, n: int) -> None:
    if len(payload) != n:
        raise CodecError(f"{cls.__name__}: payload of {len(payload)} bytes, expected {n}")


def encode(message: Message, packet_number: int) -> bytes:
    """The wire bytes of ``message`` with the given packet number (0-63)."""
    return encode_packet(int(message.COMMAND), packet_number, message.payload())


def decode_message(packet: Packet) -> Message:
    """The message a framed packet carries; :class:`CodecError` if it is not a valid one."""
    try:
        command = Command(packet.command)
    except ValueError:
        raise CodecError(f"unsupported command number {packet.command}") from None
    if command in _RESULT_ACKS:
        return ResultAck.from_payload_for(command, packet.payload)
    return _DECODERS[command](packet.payload)


# --------------------------------------------------------------------------------------------
# Streaming decoder


class StreamDecoder:
    """Turns a byte stream into :class:`Packet` s; resynchronises after garbage, never raises.

    A frame starts at 0xF0 and ends at the first 0x0F that does not follow a 0x81 (the byte
    after a 0x81 is always data, in the header and in the body, so a packet is never split on
    an escaped byte). A frame is accepted only if its header has the four 0x81 escapes, its
    length field equals its size, its CRC matches and its data part holds a command prefix.
    A rejected candidate discards only its start byte and the search resumes at the next 0xF0,
    so a valid packet that follows (or is swallowed by) garbage is still found.

    Counters: ``discarded_bytes`` (bytes dropped), ``errors`` (rejected candidates and runs of
    garbage between frames), ``packets`` (frames accepted).
    """

    def __init__(self) -> None:
        self._buf = bytearray()
        self.discarded_bytes = 0
        self.errors = 0
        self.packets = 0

    @property
    def pending_bytes(self) -> int:
        """Bytes held while waiting for the rest of a frame."""
        return len(self._buf)

    def reset(self) -> None:
        """Forget any partial frame (counters are kept)."""
        self._buf.clear()

    def feed(self, data: bytes) -> list[Packet]:
        """Add bytes; return the packets completed by them, in order."""
        buf = self._buf
        buf += data
        out: list[Packet] = []
        while buf:
            if buf[0] != START_BYTE:
                start = buf.find(START_BYTE)
                drop = len(buf) if start < 0 else start
                del buf[:drop]
                self.discarded_bytes += drop
                self.errors += 1
                continue
            status, end = self._frame_end(buf)
            if status == _NEED_MORE:
                break
            if status == _OK:
                packet = self._parse(buf, end)
                if packet is not None:
                    out.append(packet)
                    self.packets += 1
                    del buf[: end + 1]
                    continue
            # reject this candidate: drop its start byte, resume at the next 0xF0
            nxt = buf.find(START_BYTE, 1)
            drop = len(buf) if nxt < 0 else nxt
            del buf[:drop]
            self.discarded_bytes += drop
            self.errors += 1
        return out

    @staticmethod
    def _frame_end(buf: bytearray) -> tuple[int, int]:
        n = len(buf)
        for k in (1, 3, 5, 7):
            if k >= n:
                return _NEED_MORE, -1
            if buf[k] != STUFFING_BYTE:
                return _BAD, -1
        if n < HEADER_SIZE:
            return _NEED_MORE, -1
        length = ((buf[2] ^ STUFFING_KEY) << 8) | (buf[4] ^ STUFFING_KEY)
        if not MIN_PACKET_SIZE <= length <= MAX_PACKET_SIZE:
            return _BAD, -1
        i = HEADER_SIZE
        limit = min(n, length)
        while i < limit:
            b = buf[i]
            if b == STUFFING_BYTE:
                i += 2
                continue
            if b == STOP_BYTE:
                return (_OK if i == length - 1 else _BAD), i
            if b == START_BYTE:
                return _BAD, -1
            i += 1
        if i >= length:  # passed the announced end without a stop byte
            return _BAD, -1
        return _NEED_MORE, -1

    @staticmethod
    def _parse(buf: bytearray, end: int) -> Packet | None:
        data = bytes(buf[HEADER_SIZE:end])
        crc = ((buf[6] ^ STUFFING_KEY) << 8) | (buf[8] ^ STUFFING_KEY)
        if crc16_xmodem(data) != crc:
            return None
        try:
            raw = unstuff(data)
        except CodecError:
            return None
        if len(raw) < 2:
            return None
        return Packet(((raw[0] & 0x03) << 8) | raw[1], raw[0] >> 2, raw[2:])


_OK, _BAD, _NEED_MORE = 0, 1, 2
