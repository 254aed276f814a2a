"""C3dStreamClient: plays a recording in real time from a background thread, like a live system.

Frame ``k`` is released at ``start + k / (rate * speed)`` on the monotonic clock, through the
same ``latest()`` interface as the LSL and Vicon clients, so a real-time run, a demo or a CI
hardware test can use a C3D file where a camera system would be (``--markers c3d:FILE``).
Played at the recording's own rate by default, or resampled to ``rate_hz``. At the end it stops
publishing (the live source's ``marker_age`` then grows) unless ``loop`` is set.
"""

from __future__ import annotations

import math
import threading
import time
from pathlib import Path

import numpy as np

from systems.mocap.c3d_recording import C3dReadOptions, MarkerRecording, read_c3d
from systems.mocap.marker_client import BackgroundMarkerClient


class C3dStreamClient(BackgroundMarkerClient):
    """Real-time player of a :class:`MarkerRecording` (or a C3D path).

    rate_hz: playback frame rate (None = the recording's own rate; else resampled, e.g. 100).
    speed: wall-clock speed factor (1.0 = real time; tests use more). loop: start again at the
    end (the markers jump back to the first frame; for demos only).
    """

    thread_name = "c3d_stream_client"

    def __init__(
        self,
        recording: MarkerRecording | str | Path,
        *,
        rate_hz: float | None = None,
        speed: float = 1.0,
        loop: bool = False,
        options: C3dReadOptions | None = None,
    ) -> None:
        super().__init__()
        if not (math.isfinite(speed) and speed > 0.0):
            raise ValueError(f"speed: got {speed}, must be > 0")
        if rate_hz is not None and not (math.isfinite(rate_hz) and 1.0 <= rate_hz <= 2000.0):
            raise ValueError(f"rate_hz: got {rate_hz}, must be in [1, 2000] Hz or None")
        if not isinstance(recording, MarkerRecording):
            recording = read_c3d(recording, options or C3dReadOptions())
        if rate_hz is not None:
            recording = recording.resampled(1.0 / rate_hz)
        if recording.num_frames == 0:
            raise ValueError(f"recording: {recording.source} has no frames")
        self.recording = recording
        self._frames_data = np.array(recording.markers, dtype=float)
        self._interval = 1.0 / (recording.rate_hz * speed)
        self._loop = loop
        self._finished = threading.Event()

    @property
    def finished(self) -> bool:
        """True once the last frame was published (never with ``loop``)."""
        return self._finished.is_set()

    def wait_until_finished(self, timeout_s: float) -> bool:
        return self._finished.wait(timeout_s)

    def _connect(self) -> None:
        """Each start plays the recording from its first frame again."""
        self._finished.clear()

    def _run(self, stop_event: threading.Event) -> None:
        n = len(self._frames_data)
        start = time.monotonic()
        k = 0
        while not stop_event.is_set():
            due = start + k * self._interval
            delay = due - time.monotonic()
            if delay > 0.0 and stop_event.wait(delay):
                break
            self._publish(self._frames_data[k % n])
            k += 1
            if k >= n and not self._loop:
                self._finished.set()
                break
