"""The frame-paced runner's step windows (``fesdiagram.runs.realtime._FramePacer``)."""

from __future__ import annotations

import math
import threading
import time

import numpy as np

from fesdiagram.runs.realtime.pacer import FramePacer as _FramePacer
from fesdiagram.runs.realtime.timing import timing_for_steps as _timing_for_steps
from systems.markers import MARKER_PORT_SIZE
from systems.mocap.marker_client import BackgroundMarkerClient

PERIOD_S = 0.01


class _Stream(BackgroundMarkerClient):
    """Publishes a frame every ``interval_s`` until stopped (a live system at that rate)."""

    def __init__(self, interval_s: float, frames: int) -> None:
        super().__init__()
        self.interval_s, self.frames = interval_s, frames

    def _run(self, stop_event: threading.Event) -> None:
        start = time.monotonic()
        for k in range(self.frames):
            due = start + k * self.interval_s
            if stop_event.wait(max(0.0, due - time.monotonic())):
                return
            self._publish(np.zeros(MARKER_PORT_SIZE))


def test_each_step_is_triggered_by_its_own_new_frame() -> None:
    with _Stream(PERIOD_S, frames=40) as stream:
        pacer = _FramePacer(stream, PERIOD_S)
        triggers = [pacer.wait(k) for k in range(1, 31)]
    assert stream.error is None  # the stream published every frame (the layout's size)
    # one distinct frame per step, in order: no frame triggers two steps
    assert all(b > a for a, b in zip(triggers, triggers[1:], strict=False))
    # paced by the stream: 30 steps of a 100 Hz stream span about 29 periods of wall time
    assert 0.2 < triggers[-1] - triggers[0] < 0.6


def test_a_stopped_stream_still_steps_at_each_window_end() -> None:
    with _Stream(PERIOD_S, frames=5) as stream:
        pacer = _FramePacer(stream, PERIOD_S)
        first = pacer.wait(1)
        # the stream has ended (all 5 published: on a loaded machine its thread can run late):
        # no new frame from now on; the steps asked for start two windows after now
        deadline = time.monotonic() + 5.0
        while stream.frames_received < 5 and time.monotonic() < deadline:
            time.sleep(0.005)
        k0 = math.ceil((time.monotonic() - first) / PERIOD_S) + 3
        later = [pacer.wait(k) for k in range(k0, k0 + 4)]
    assert stream.error is None
    # no frame: each step starts at its window's end, one period apart, on the anchored grid
    np.testing.assert_allclose(np.diff(later), PERIOD_S, atol=1e-9)
    np.testing.assert_allclose(later[0], first + (k0 - 1) * PERIOD_S + 0.5 * PERIOD_S, atol=1e-9)


def test_timing_uses_the_frame_latched_by_the_same_step() -> None:
    # Two steps: step 0 (delivery at t = 0, no latch: primed frame) and step 1 (latched at
    # 1.00 s wall, delivered at t = 0.01 s). Rows: backend (t, entry, exit, wrote, status),
    # client (called, arrival); triggers per step.
    backend = np.array([[0.0, 0.990, 0.9902, 0.9901, 0.0], [0.01, 1.0005, 1.0008, 1.0007, 0.0]])
    client = np.array([[0.9899, 0.9895], [1.0000, 0.9998]])
    triggers = np.array([0.9899, 0.9998])
    out = _timing_for_steps(backend, client, triggers, np.arange(2), [np.inf], 0.0005)
    # step 0 latched no frame: no frame-to-bytes (its trigger-to-bytes still counts)
    assert np.isnan(out["timing/frame_to_write_s"][0])
    np.testing.assert_allclose(out["timing/trigger_to_write_s"][0], 0.0002, atol=1e-12)
    # step 1: bytes at 1.0007 from the frame that arrived at 0.9998 (the one it latched)
    np.testing.assert_allclose(out["timing/frame_to_write_s"][1], 0.0009, atol=1e-12)
    np.testing.assert_allclose(out["timing/trigger_to_write_s"][1], 0.0009, atol=1e-12)
    np.testing.assert_allclose(out["timing/step_to_write_s"][1], 0.0007, atol=1e-12)
    np.testing.assert_allclose(out["timing/step_lateness_s"][1], 0.0002, atol=1e-12)
    assert out["timing/deadline_met"].tolist() == [1, 1]
    # a step whose trigger was 12 ms before its bytes misses the 10 ms deadline
    late = backend.copy()
    late[1, 3] = late[1, 2] = 0.9998 + 0.012
    out = _timing_for_steps(late, client, triggers, np.arange(2), [np.inf], 0.0005)
    assert out["timing/deadline_met"].tolist() == [1, 0]
