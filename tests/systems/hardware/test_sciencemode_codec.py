"""ScienceMode codec: worked examples byte for byte, round trips, and the streaming decoder.

Expected bytes are the worked examples of ``stimulator-protocols.md`` §2.8 (Hasomed's own
RehaMove3 PDF examples, plus vectors the reference reproduced with three independent encoders),
and the science_mode_4 package (an independent implementation) as a second oracle.
"""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from systems.hardware.sciencemode_codec import (
    ChannelConfig,
    CodecError,
    Command,
    CurrentDataAck,
    MlGetCurrentData,
    MlInit,
    MlStop,
    MlUpdate,
    Packet,
    PacketNumbers,
    Point,
    Result,
    ResultAck,
    StreamDecoder,
    crc16_xmodem,
    decode_message,
    encode,
    encode_packet,
    stuff,
    unstuff,
)


def h(text: str) -> bytes:
    return bytes.fromhex(text)


def biphasic(channel: int, pw: int, ma: float, period_ms: float = 40.0, ramp: int = 0):
    return ChannelConfig(channel, period_ms, (Point(pw, ma), Point(pw, -ma)), ramp)


def decode_one(data: bytes) -> Packet:
    packets = StreamDecoder().feed(data)
    assert len(packets) == 1  # exactly the one packet the bytes hold
    return packets[0]


# -- worked examples -------------------------------------------------------------------------

HASOMED_UPDATE = MlUpdate(
    (
        ChannelConfig(0, 20.0, (Point(200, 20.0), Point(100, 0.0), Point(200, -20.0)), 3),
        ChannelConfig(1, 10.0, (Point(100, 10.0), Point(100, 0.0), Point(100, -10.0)), 3),
    )
)

# (message, packet number, wire bytes) from reference §2.8
EXAMPLES = [
    (MlInit(), 0, "F0 81 55 81 58 81 75 81 29 00 1E 00 0F"),
    (
        HASOMED_UPDATE,
        1,
        "F0 81 55 81 7E 81 5D 81 42 04 20 03 23 00 50 0C 85 50 00 06 44 B0 00 0C 84 10 00 23 00 "
        "28 06 45 00 00 06 44 B0 00 06 44 60 00 0F",
    ),
    (MlGetCurrentData(), 2, "F0 81 55 81 58 81 16 81 94 08 24 02 0F"),
    (MlStop(), 3, "F0 81 55 81 59 81 14 81 18 0C 22 0F"),
    # foot-drop table: pn 1, channel 0, 40 ms, +-25 mA, pw 0..500
    (MlUpdate((biphasic(0, 0, 25.0),)), 1,
     "F0 81 55 81 4D 81 3A 81 AC 04 20 01 10 00 A0 00 05 78 00 00 03 E8 00 0F"),
    (MlUpdate((biphasic(0, 50, 25.0),)), 1,
     "F0 81 55 81 4D 81 81 81 35 04 20 01 10 00 A0 03 25 78 00 03 23 E8 00 0F"),
    (MlUpdate((biphasic(0, 100, 25.0),)), 1,
     "F0 81 55 81 4D 81 5D 81 BF 04 20 01 10 00 A0 06 45 78 00 06 43 E8 00 0F"),
    (MlUpdate((biphasic(0, 150, 25.0),)), 1,
     "F0 81 55 81 4D 81 B8 81 A3 04 20 01 10 00 A0 09 65 78 00 09 63 E8 00 0F"),
    (MlUpdate((biphasic(0, 200, 25.0),)), 1,
     "F0 81 55 81 4D 81 F4 81 8A 04 20 01 10 00 A0 0C 85 78 00 0C 83 E8 00 0F"),
    (MlUpdate((biphasic(0, 250, 25.0),)), 1,
     "F0 81 55 81 4F 81 5F 81 05 04 20 01 10 00 A0 81 5A A5 78 00 81 5A A3 E8 00 0F"),
    (MlUpdate((biphasic(0, 300, 25.0),)), 1,
     "F0 81 55 81 4D 81 2E 81 93 04 20 01 10 00 A0 12 C5 78 00 12 C3 E8 00 0F"),
    (MlUpdate((biphasic(0, 350, 25.0),)), 1,
     "F0 81 55 81 4D 81 50 81 96 04 20 01 10 00 A0 15 E5 78 00 15 E3 E8 00 0F"),
    (MlUpdate((biphasic(0, 400, 25.0),)), 1,
     "F0 81 55 81 4D 81 B6 81 C1 04 20 01 10 00 A0 19 05 78 00 19 03 E8 00 0F"),
    (MlUpdate((biphasic(0, 450, 25.0),)), 1,
     "F0 81 55 81 4D 81 AA 81 0A 04 20 01 10 00 A0 1C 25 78 00 1C 23 E8 00 0F"),
    (MlUpdate((biphasic(0, 500, 25.0),)), 1,
     "F0 81 55 81 4D 81 D1 81 D2 04 20 01 10 00 A0 1F 45 78 00 1F 43 E8 00 0F"),
    # more vectors
    (MlUpdate((ChannelConfig(0, 40.0, (Point(300, 25.0), Point(100, 0.0), Point(300, -25.0))),)),
     1, "F0 81 55 81 49 81 A3 81 37 04 20 01 20 00 A0 12 C5 78 00 06 44 B0 00 12 C3 E8 00 0F"),
    (MlUpdate((ChannelConfig(0, 40.0, (Point(300, 25.0), Point(100, 0.0), Point(300, -25.0)),
                             3),)),
     1, "F0 81 55 81 49 81 40 81 12 04 20 01 23 00 A0 12 C5 78 00 06 44 B0 00 12 C3 E8 00 0F"),
    (MlUpdate((biphasic(1, 300, 25.0),)), 1,
     "F0 81 55 81 4D 81 2B 81 0C 04 20 02 10 00 A0 12 C5 78 00 12 C3 E8 00 0F"),
    (MlUpdate((biphasic(0, 300, 25.5),)), 1,
     "F0 81 55 81 4D 81 6D 81 5F 04 20 01 10 00 A0 12 C5 7C 00 12 C3 E4 00 0F"),
    # packet number 60: prefix F0 20 stuffed as 81 A5 20
    (MlUpdate((biphasic(0, 250, 25.0),)), 60,
     "F0 81 55 81 4E 81 59 81 AE 81 A5 20 01 10 00 A0 81 5A A5 78 00 81 5A A3 E8 00 0F"),
    # header-stuffing traps: a raw 0F / F0 / 81 right after a 0x81 in the header
    (MlUpdate((biphasic(0, 750, 25.0),)), 0,
     "F0 81 55 81 4D 81 0F 81 B6 00 20 01 10 00 A0 2E E5 78 00 2E E3 E8 00 0F"),
    (MlUpdate((biphasic(0, 520, 25.0),)), 2,
     "F0 81 55 81 4D 81 F0 81 E7 08 20 01 10 00 A0 20 85 78 00 20 83 E8 00 0F"),
    # acks for a fake device
    (ResultAck(Command.ML_INIT_ACK), 0, "F0 81 55 81 58 81 46 81 18 00 1F 00 0F"),
    (ResultAck(Command.ML_UPDATE_ACK), 1, "F0 81 55 81 58 81 BC 81 42 04 21 00 0F"),
    (ResultAck(Command.ML_UPDATE_ACK, Result.PARAMETER_ERROR), 1,
     "F0 81 55 81 58 81 9C 81 00 04 21 02 0F"),
    (ResultAck(Command.ML_STOP_ACK), 3, "F0 81 55 81 58 81 73 81 81 0C 23 00 0F"),
    (CurrentDataAck(Result.OK, stimulation_running=True), 2,
     "F0 81 55 81 5A 81 A8 81 20 08 25 00 02 10 0F"),
    (CurrentDataAck(Result.OK, stimulation_running=True, electrode_errors=1), 2,
     "F0 81 55 81 5A 81 B8 81 01 08 25 00 02 11 0F"),
]  # fmt: skip


@pytest.mark.parametrize(("message", "pn", "wire"), EXAMPLES)
def test_worked_examples_encode_byte_for_byte(message, pn: int, wire: str) -> None:
    # the reference's bytes, reproduced by Hasomed's PDF / three independent encoders
    assert encode(message, pn) == h(wire)


@pytest.mark.parametrize(("message", "pn", "wire"), EXAMPLES)
def test_worked_examples_decode(message, pn: int, wire: str) -> None:
    packet = decode_one(h(wire))
    # the decoder recovers the same packet number and message the bytes were built from
    assert packet.packet_number == pn
    assert decode_message(packet) == message


@pytest.mark.parametrize(
    ("command", "pn", "payload", "wire"),
    [
        # low-level examples of the PDF exercise the framing with other commands and stuffing
        (0, 0, "00", "F0 81 55 81 58 81 55 81 55 00 00 00 0F"),
        (2, 1, "82 0F A5 50 00 06 44 B0 00 0F A4 10 00",
         "F0 81 55 81 4E 81 D3 81 AF 04 02 82 81 5A A5 50 00 06 44 B0 00 81 5A A4 10 00 0F"),
        (4, 2, "", "F0 81 55 81 59 81 9C 81 78 08 04 0F"),
        (62, 0, "", "F0 81 55 81 59 81 82 81 C8 00 3E 0F"),
        (50, 0, "", "F0 81 55 81 59 81 43 81 44 00 32 0F"),
    ],
)  # fmt: skip
def test_framing_of_other_pdf_examples(command: int, pn: int, payload: str, wire: str) -> None:
    # framing is command-independent: the PDF's low-level and general examples match too
    assert encode_packet(command, pn, h(payload)) == h(wire)
    assert decode_one(h(wire)) == Packet(command, pn, h(payload))


def test_crc_is_xmodem_check_value() -> None:
    # CRC-16/XMODEM check value of ASCII "123456789" is 0x31C3 (reference §2.2)
    assert crc16_xmodem(b"123456789") == 0x31C3


def test_stuffing_escapes_only_the_three_special_bytes() -> None:
    # F0 -> 81 A5, 0F -> 81 5A, 81 -> 81 D4; 0x55 is not escaped
    assert stuff(bytes([0xF0, 0x0F, 0x81, 0x55, 0x00])) == h("81 A5 81 5A 81 D4 55 00")
    assert unstuff(h("81 A5 81 5A 81 D4 55 00")) == bytes([0xF0, 0x0F, 0x81, 0x55, 0x00])
    with pytest.raises(CodecError):
        unstuff(h("00 81"))  # a lone escape at the end cannot be undone


def test_packet_numbers_wrap_after_63() -> None:
    numbers = PacketNumbers(first=62)
    # 6-bit packet numbers: 62, 63, then back to 0 (C library's generator)
    assert [numbers.next() for _ in range(4)] == [62, 63, 0, 1]


def test_packet_number_63_prefix() -> None:
    # pn 63, command 32: prefix FC 20 (reference §2.8 "packet-number wrap")
    assert encode(MlStop(), 63)[9:11] == h("FC 22")
    with pytest.raises(ValueError, match="packet_number"):
        encode(MlStop(), 64)


@pytest.mark.parametrize(
    ("build", "field"),
    [
        (lambda: Point(4096, 0.0), "duration_us"),
        (lambda: Point(100, 0.25), "current_ma"),
        (lambda: Point(100, 151.0), "current_ma"),
        (lambda: ChannelConfig(4, 40.0, (Point(1, 1.0),)), "channel"),
        (lambda: ChannelConfig(0, 40.25, (Point(1, 1.0),)), "period_ms"),
        (lambda: ChannelConfig(0, 40.0, ()), "points"),
        (lambda: ChannelConfig(0, 40.0, (Point(1, 1.0),), ramp=16), "ramp"),
        (lambda: MlUpdate((biphasic(1, 1, 1.0), biphasic(0, 1, 1.0))), "channels"),
    ],
)
def test_unrepresentable_values_raise_naming_the_field(build, field: str) -> None:
    # values the wire format cannot carry are refused before anything is sent
    with pytest.raises(ValueError, match=field):
        build()


def test_empty_update_is_enable_mask_zero() -> None:
    # all channels off = Ml_update with enable mask 0 and nothing else (13-byte packet)
    wire = encode(MlUpdate(()), 5)
    assert decode_one(wire).payload == b"\x00"
    assert len(wire) == 13


# -- round trips -----------------------------------------------------------------------------

points = st.builds(
    Point,
    st.integers(0, 4095),
    st.integers(0, 600).map(lambda c: (c - 300) / 2.0),
)
channel_configs = st.builds(
    lambda ch, period, pts, ramp: ChannelConfig(ch, period / 2.0, tuple(pts), ramp),
    st.integers(0, 3),
    st.integers(1, 32767),
    st.lists(points, min_size=1, max_size=16),
    st.integers(0, 15),
)
updates = st.lists(channel_configs, max_size=4, unique_by=lambda c: c.channel).map(
    lambda cs: MlUpdate(tuple(sorted(cs, key=lambda c: c.channel)))
)
result_acks = st.builds(
    ResultAck,
    st.sampled_from(
        [Command.ML_INIT_ACK, Command.ML_UPDATE_ACK, Command.ML_STOP_ACK,
         Command.GENERAL_ERROR, Command.UNKNOWN_COMMAND]
    ),
    st.integers(0, 255),
)  # fmt: skip
messages = st.one_of(
    st.builds(MlInit, st.integers(0, 255)),
    updates,
    st.just(MlStop()),
    st.builds(MlGetCurrentData, st.integers(0, 255)),
    result_acks,
    st.builds(CurrentDataAck, st.integers(0, 255), st.booleans(), st.integers(0, 15)),
)


@given(messages, st.integers(0, 63))
def test_round_trip_every_command(message, pn: int) -> None:
    packet = decode_one(encode(message, pn))
    # decode(encode(m)) == m for every message and packet number
    assert (packet.packet_number, decode_message(packet)) == (pn, message)


@given(st.lists(st.tuples(messages, st.integers(0, 63)), min_size=1, max_size=6), st.data())
def test_stream_split_anywhere_yields_the_same_packets(items, data) -> None:
    stream = b"".join(encode(m, pn) for m, pn in items)
    cuts = sorted(data.draw(st.lists(st.integers(0, len(stream)), max_size=8)))
    decoder = StreamDecoder()
    got = []
    for a, b in zip([0, *cuts], [*cuts, len(stream)], strict=True):
        got += decoder.feed(stream[a:b])
    # arbitrary chunking (also right after an escape byte) never changes or splits a packet
    assert [(p.packet_number, decode_message(p)) for p in got] == [(pn, m) for m, pn in items]
    assert decoder.errors == 0  # a clean stream has nothing to discard


def test_byte_by_byte_feed_through_header_traps() -> None:
    # traps: raw 0F, F0 and 81 right after a 0x81 in the header (reference §2.2 pitfall)
    wires = [h(w) for m, pn, w in EXAMPLES if "81 0F 81" in w or "81 F0 81" in w or "81 81" in w]
    assert len(wires) == 4  # 750 us (81 0F), 520 us (81 F0), 50 us and Ml_stop_ack (81 81)
    decoder = StreamDecoder()
    got = [p for wire in wires for byte in wire for p in decoder.feed(bytes([byte]))]
    assert len(got) == 4 and decoder.errors == 0  # every trap packet found whole


# -- decoder robustness ----------------------------------------------------------------------


@given(st.binary(max_size=400))
def test_decoder_survives_random_bytes(garbage: bytes) -> None:
    decoder = StreamDecoder()
    decoder.feed(garbage)  # never raises
    marker = encode(MlStop(), 7)
    # after any garbage, a valid packet is still recovered (possibly after garbage errors)
    got = decoder.feed(marker) + decoder.feed(marker)
    assert Packet(Command.ML_STOP, 7) in got
    assert got[-1] == Packet(Command.ML_STOP, 7)


@given(st.lists(st.tuples(messages, st.integers(0, 63)), min_size=2, max_size=5), st.data())
def test_decoder_recovers_after_random_corruption(items, data) -> None:
    wires = [encode(m, pn) for m, pn in items]
    k = data.draw(st.integers(0, len(wires) - 2), label="corrupted packet")
    bad = bytearray(wires[k])
    kind = data.draw(st.sampled_from(["flip", "drop", "insert", "truncate"]))
    i = data.draw(st.integers(0, len(bad) - 1))
    if kind == "flip":
        bad[i] ^= data.draw(st.integers(1, 255))
    elif kind == "drop":
        del bad[i]
    elif kind == "insert":
        bad.insert(i, data.draw(st.integers(0, 255)))
    else:
        del bad[i:]
    stream = b"".join(wires[:k]) + bytes(bad) + b"".join(wires[k + 1 :])
    got = StreamDecoder().feed(stream)
    decoded = [(p.packet_number, p.command, p.payload) for p in got]
    expected_tail = [decode_one(w) for w in wires[k + 1 :]]
    # the packets after the damaged one all come through, in order, at the end of the output
    tail = decoded[len(decoded) - len(expected_tail) :]
    assert tail == [(p.packet_number, p.command, p.payload) for p in expected_tail]
    # and the packets before it come first, unchanged
    assert decoded[:k] == [
        (p.packet_number, p.command, p.payload) for p in (decode_one(w) for w in wires[:k])
    ]
    for p in got:  # messages either decode or raise the codec's own error
        try:
            decode_message(p)
        except CodecError:
            pass


@given(st.integers(0, 1023), st.integers(0, 63), st.binary(max_size=40))
def test_decode_message_raises_only_codec_error(command: int, pn: int, payload: bytes) -> None:
    # arbitrary well-framed packets: a message or CodecError, nothing else
    try:
        decode_message(Packet(command, pn, payload))
    except CodecError:
        pass


def test_decoder_counts_bad_crc_and_keeps_going() -> None:
    good = encode(MlStop(), 1)
    bad = bytearray(good)
    bad[9] ^= 0x04  # damage the command prefix: CRC no longer matches
    decoder = StreamDecoder()
    got = decoder.feed(bytes(bad) + good)
    # the damaged frame is discarded (one error), the good one after it is returned
    assert got == [Packet(Command.ML_STOP, 1)]
    assert decoder.errors == 1
