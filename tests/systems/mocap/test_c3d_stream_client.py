"""C3dStreamClient: a recording played from a background thread through ``latest()``."""

from __future__ import annotations

import numpy as np
import pytest

from systems.mocap.c3d_stream_client import C3dStreamClient
from tests.systems.mocap.c3d_helpers import synthetic_recording as _recording


def test_plays_every_frame_and_ends_on_the_last() -> None:
    rec = _recording(30)
    client = C3dStreamClient(rec, speed=30.0)  # 0.3 s recording in about 10 ms
    assert client.latest() is None  # nothing before start
    with client:
        assert client.wait_until_finished(5.0)
        frame, arrival = client.latest()
    assert client.frames_received == 30
    assert np.array_equal(frame, rec.markers[-1])
    assert arrival > 0.0
    assert not client.running  # the context manager joined the thread


def test_started_again_it_plays_from_the_first_frame_as_a_new_client() -> None:
    # a recording's pre-flight and its run share one client (fesdiagram/lab/recording.py):
    # started again after stop() it must begin as a new one, not with the pre-flight's frames
    rec = _recording(30)
    client = C3dStreamClient(rec, speed=30.0)
    with client:
        assert client.wait_until_finished(5.0)
    assert client.finished and client.latest() is not None
    client.start()
    try:
        assert not client.finished  # playing again
        assert client.wait_for_frame(5.0)
        assert client.wait_until_finished(5.0)
        # every frame once more from the start, counted from zero
        assert client.frames_received == 30
        assert np.array_equal(client.latest()[0], rec.markers[-1])
    finally:
        client.stop()
    # and before its first frame a restarted client has none (no stale frame to step on)
    client._connect = lambda: None  # connect without playing: the slot as start() leaves it
    client._run = lambda stop: stop.wait(5.0)
    client.start()
    try:
        assert client.latest() is None and client.frames_received == 0
        assert not client.wait_for_frame(0.01)
    finally:
        client.stop()


def test_latest_returns_a_copy_the_caller_cannot_corrupt() -> None:
    rec = _recording(3)
    with C3dStreamClient(rec, speed=100.0) as client:
        client.wait_until_finished(5.0)
        frame, _ = client.latest()
    frame[:] = -1.0
    assert np.array_equal(rec.markers[-1], _recording(3).markers[-1])


def test_loop_runs_until_stopped(real_data) -> None:
    client = C3dStreamClient(
        real_data / "c3d-qualisys-fm1fm5/Qualisys.c3d", rate_hz=100.0, speed=50.0, loop=True
    )
    assert client.recording.rate_hz == 100.0  # resampled from 200 Hz
    client.start()
    assert client.wait_for_frame(5.0)
    client.stop()
    assert not client.running
    assert not client.finished  # a loop never finishes by itself
    assert client.error is None


def test_bad_arguments_raise() -> None:
    with pytest.raises(ValueError, match="speed"):
        C3dStreamClient(_recording(), speed=0.0)
    with pytest.raises(ValueError, match="rate_hz"):
        C3dStreamClient(_recording(), rate_hz=0.1)
