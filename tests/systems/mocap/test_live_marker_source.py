"""LiveMarkerSource: newest client frame per period, its arrival time and its age."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from systems.markers import MARKER_PORT_SIZE
from systems.mocap.c3d_stream_client import C3dStreamClient
from systems.mocap.live_marker_source import LiveMarkerSource, LiveMarkerSourceParams
from tests.systems.mocap.c3d_helpers import synthetic_recording as _recording


class FakeClient:
    def __init__(self) -> None:
        self.newest: tuple[np.ndarray, float] | None = None

    def latest(self):
        return self.newest


class FakeClock:
    def __init__(self, now: float = 100.0) -> None:
        self.now = now

    def __call__(self) -> float:
        return self.now


def _step(src, ctx) -> None:
    # the latch is an unrestricted update, also declared as a forced event for this use
    src.ExecuteForcedEvents(ctx, publish=False)


def _out(src, ctx, name: str) -> np.ndarray:
    return src.GetOutputPort(name).Eval(ctx)


def test_before_the_first_frame_markers_are_nan_and_age_is_infinite() -> None:
    client, clock = FakeClient(), FakeClock()
    src = LiveMarkerSource(client, clock=clock)
    ctx = src.CreateDefaultContext()
    _step(src, ctx)
    assert np.isnan(_out(src, ctx, "markers")).all()
    assert _out(src, ctx, "marker_age")[0] == math.inf  # stale: the supervisor faults
    assert math.isnan(_out(src, ctx, "frame_arrival_s")[0])


def test_new_frame_then_no_frame_keeps_the_frame_and_ages_it() -> None:
    client, clock = FakeClient(), FakeClock(100.0)
    src = LiveMarkerSource(client, clock=clock)
    ctx = src.CreateDefaultContext()
    frame = np.linspace(0.0, 2.9, MARKER_PORT_SIZE)
    client.newest = (frame, 99.996)
    _step(src, ctx)
    assert np.array_equal(_out(src, ctx, "markers"), frame)
    assert _out(src, ctx, "frame_arrival_s")[0] == 99.996
    assert _out(src, ctx, "marker_age")[0] == pytest.approx(0.004)
    clock.now = 100.05  # no new frame for 50 ms
    _step(src, ctx)
    assert np.array_equal(_out(src, ctx, "markers"), frame)
    assert _out(src, ctx, "marker_age")[0] == pytest.approx(0.054)
    client.newest = None  # a client that forgets its frame: the block still keeps it
    clock.now = 100.06
    _step(src, ctx)
    assert np.array_equal(_out(src, ctx, "markers"), frame)
    assert _out(src, ctx, "marker_age")[0] == pytest.approx(0.064)


@given(
    events=st.lists(
        st.tuples(st.booleans(), st.floats(0.0, 0.05, allow_nan=False)), min_size=1, max_size=30
    )
)
def test_age_is_always_the_time_since_the_newest_frame(events) -> None:
    # safety: the age never under-reports how old the markers are
    client, clock = FakeClient(), FakeClock(10.0)
    src = LiveMarkerSource(client, clock=clock)
    ctx = src.CreateDefaultContext()
    last_frame, last_arrival = None, None
    for k, (arrives, wait) in enumerate(events):
        if arrives:
            last_frame, last_arrival = np.full(MARKER_PORT_SIZE, float(k)), clock.now
            client.newest = (last_frame, last_arrival)
        clock.now += wait
        _step(src, ctx)
        age = _out(src, ctx, "marker_age")[0]
        if last_frame is None:
            assert age == math.inf
        else:
            assert age == pytest.approx(clock.now - last_arrival)
            assert np.array_equal(_out(src, ctx, "markers"), last_frame)
        clock.now += 1e-3


def test_outputs_do_not_depend_on_time() -> None:
    src = LiveMarkerSource(FakeClient(), clock=FakeClock())
    assert src.num_input_ports() == 0
    ctx = src.CreateDefaultContext()
    a = _out(src, ctx, "marker_age").copy()
    ctx.SetTime(5.0)  # state-backed: no recomputation from time
    assert np.array_equal(_out(src, ctx, "marker_age"), a)


def test_with_the_c3d_stream_client() -> None:
    rec = _recording(20)
    with C3dStreamClient(rec, speed=20.0) as client:
        assert client.wait_until_finished(5.0)
        src = LiveMarkerSource(client)
        ctx = src.CreateDefaultContext()
        _step(src, ctx)
    # the block took the client's newest frame: the recording's last one
    assert np.array_equal(_out(src, ctx, "markers"), rec.markers[-1])
    assert _out(src, ctx, "marker_age")[0] >= 0.0


def test_params_are_validated() -> None:
    with pytest.raises(ValueError, match="period_s"):
        LiveMarkerSourceParams(period_s=-0.01)
