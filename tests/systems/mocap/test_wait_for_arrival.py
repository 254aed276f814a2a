"""BackgroundMarkerClient.wait_for_arrival: the frame-paced runner's trigger."""

from __future__ import annotations

import threading
import time

import numpy as np

from systems.markers import MARKER_PORT_SIZE
from systems.mocap.marker_client import BackgroundMarkerClient


class _Manual(BackgroundMarkerClient):
    """A client whose frames the test publishes by hand (no thread)."""

    def publish(self, arrival: float) -> None:
        self._publish(np.zeros(MARKER_PORT_SIZE), arrival)


def test_returns_none_at_the_deadline_when_no_frame_comes() -> None:
    client = _Manual()
    start = time.monotonic()
    assert client.wait_for_arrival(start, start + 0.02) is None
    # it waited until the deadline, not less (a Condition wait, not a busy poll)
    assert time.monotonic() >= start + 0.02


def test_a_frame_already_newer_than_after_returns_at_once() -> None:
    client = _Manual()
    client.publish(10.0)
    # the newest frame arrived at 10.0 >= after: returned without waiting for the deadline
    assert client.wait_for_arrival(9.0, time.monotonic() + 5.0) == 10.0
    # an older frame does not count: after 10.5 nothing newer exists, so it times out
    assert client.wait_for_arrival(10.5, time.monotonic() + 0.01) is None


def test_wakes_on_a_frame_published_by_another_thread() -> None:
    client = _Manual()
    after = time.monotonic()
    stamp = after + 1.0  # any arrival stamp >= after
    timer = threading.Timer(0.05, client.publish, args=(stamp,))
    timer.start()
    try:
        # the deadline is 5 s away: returning the stamp proves the publish woke the wait
        assert client.wait_for_arrival(after, after + 5.0) == stamp
        assert time.monotonic() < after + 4.0
    finally:
        timer.cancel()
