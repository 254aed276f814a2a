"""The codec against an independent implementation: PyPI ``science_mode_4`` (test-only dependency).

science_mode_4 builds ScienceMode4 packets; for device channels 0-3, integer periods and the
SM3 fields used here its mid-level packets are byte-identical to the RehaMove3's (reference §2.9).
"""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from systems.hardware.sciencemode_codec import (
    ChannelConfig,
    Command,
    CurrentDataAck,
    MlGetCurrentData,
    MlInit,
    MlStop,
    MlUpdate,
    Point,
    ResultAck,
    StreamDecoder,
    decode_message,
    encode,
)

sm4 = pytest.importorskip("science_mode_4")
from science_mode_4.mid_level.mid_level_current_data import (  # noqa: E402
    PacketMidLevelGetCurrentData,
)
from science_mode_4.mid_level.mid_level_init import PacketMidLevelInit  # noqa: E402
from science_mode_4.mid_level.mid_level_stop import PacketMidLevelStop  # noqa: E402
from science_mode_4.mid_level.mid_level_types import MidLevelChannelConfiguration  # noqa: E402
from science_mode_4.mid_level.mid_level_update import PacketMidLevelUpdate  # noqa: E402
from science_mode_4.protocol.channel_point import ChannelPoint  # noqa: E402
from science_mode_4.protocol.protocol import Protocol  # noqa: E402
from science_mode_4.utils.logger import logger  # noqa: E402

logger().disabled = True


def sm4_bytes(packet, pn: int) -> bytes:
    packet.number = pn
    return Protocol.packet_to_bytes(packet)


point_args = st.tuples(st.integers(0, 4095), st.integers(0, 600).map(lambda c: (c - 300) / 2.0))
channel_args = st.tuples(
    st.integers(0, 3),
    st.integers(1, 16383),  # science_mode_4 takes whole milliseconds
    st.lists(point_args, min_size=1, max_size=16),
    st.integers(0, 15),
)


@given(st.lists(channel_args, max_size=4, unique_by=lambda c: c[0]), st.integers(0, 63))
def test_ml_update_matches_science_mode_4(channels, pn: int) -> None:
    channels = sorted(channels)
    ours = MlUpdate(
        tuple(
            ChannelConfig(ch, float(period), tuple(Point(d, i) for d, i in pts), ramp)
            for ch, period, pts, ramp in channels
        )
    )
    theirs = PacketMidLevelUpdate()
    config: list = [None] * 4
    for ch, period, pts, ramp in channels:
        config[ch] = MidLevelChannelConfiguration(
            True, ramp, period, [ChannelPoint(d, i) for d, i in pts]
        )
    theirs.channel_configuration = config
    # an independent encoder produces the same bytes for every update
    assert encode(ours, pn) == sm4_bytes(theirs, pn)


@given(st.integers(0, 63))
def test_init_stop_current_data_match_science_mode_4(pn: int) -> None:
    init = PacketMidLevelInit()
    init.do_stop_on_all_errors = False
    # Ml_init (stop-on-error 0 = SM3's reserved 0) and Ml_stop are identical
    assert encode(MlInit(), pn) == sm4_bytes(init, pn)
    assert encode(MlStop(), pn) == sm4_bytes(PacketMidLevelStop(), pn)
    # science_mode_4 always asks for selection 4 (SM4 full state); same framing for ours at 4
    assert encode(MlGetCurrentData(4), pn) == sm4_bytes(PacketMidLevelGetCurrentData(), pn)


answers = st.one_of(
    st.builds(
        ResultAck,
        st.sampled_from([Command.ML_INIT_ACK, Command.ML_UPDATE_ACK, Command.ML_STOP_ACK]),
        st.integers(0, 255),
    ),
    st.builds(CurrentDataAck, st.integers(0, 255), st.booleans(), st.integers(0, 15)),
)


@given(answers, st.integers(0, 63))
def test_science_mode_4_decodes_our_acks(answer, pn: int) -> None:
    wire = encode(answer, pn)
    span = Protocol.find_packet_in_buffer(wire)
    # the independent decoder finds the whole packet, CRC valid ...
    assert span == (0, len(wire) - 1)
    command, number, payload = Protocol.extract_packet_data(wire)
    # ... with our command, packet number and payload
    assert (command, number, payload) == (int(answer.COMMAND), pn, answer.payload())


@given(st.lists(channel_args, min_size=1, max_size=4, unique_by=lambda c: c[0]), st.integers(0, 63))
def test_we_decode_science_mode_4_updates(channels, pn: int) -> None:
    channels = sorted(channels)
    theirs = PacketMidLevelUpdate()
    config: list = [None] * 4
    for ch, period, pts, ramp in channels:
        config[ch] = MidLevelChannelConfiguration(
            True, ramp, period, [ChannelPoint(d, i) for d, i in pts]
        )
    theirs.channel_configuration = config
    (packet,) = StreamDecoder().feed(sm4_bytes(theirs, pn))
    message = decode_message(packet)
    # our decoder reads their packet back into the same channels, periods and points
    assert packet.packet_number == pn
    assert [(c.channel, c.period_ms, c.ramp) for c in message.channels] == [
        (ch, float(period), ramp) for ch, period, _, ramp in channels
    ]
    assert [[(p.duration_us, p.current_ma) for p in c.points] for c in message.channels] == [
        pts for _, _, pts, _ in channels
    ]
