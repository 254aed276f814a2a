"""The marker client of a run without motion capture: empty frames on the IMU stream's clock.

``fesdiagram run --imu lsl:NAME`` without a marker stream (``!NoMarkers``) runs the gait phase
and the clearance on the foot-worn IMUs (``docs/blocks/imu_gait_events.md``). The runner and the
station still read a marker client; this one publishes an all-NaN frame each time a sample of
the IMU stream arrives, stamped with that arrival. So a frame-paced run steps with the IMU
stream, and the ``marker_age`` the supervisor watches is the IMU stream's age: a stream that
stops ages and stops stimulation (the stale-stream fault), as a marker stream does. The blocks
that read only markers (the marker clearance, the marker and ground monitors) see an empty lab
and hold.
"""

from __future__ import annotations

import math
import threading
import time
from typing import Any

import numpy as np

from systems.markers import MARKER_PORT_SIZE
from systems.mocap.marker_client import BackgroundMarkerClient

POLL_S = 0.1
"""How long the thread waits for an IMU sample before it looks at its stop flag again [s]."""


class NoMarkersClient(BackgroundMarkerClient):
    """Empty (NaN) frames at the arrivals of ``clock``'s samples (the run's IMU client, a
    ``BackgroundMarkerClient``: ``start``, ``wait_for_arrival``). Starting this client starts
    ``clock`` (a started client's ``start`` does nothing, so the runner's own start of it is
    harmless); stopping it leaves ``clock`` to its owner."""

    thread_name = "no_markers_client"

    def __init__(self, clock: Any) -> None:
        super().__init__()
        self.clock = clock
        self._empty = np.full(MARKER_PORT_SIZE, np.nan)

    def _connect(self) -> None:
        self.clock.start()

    def _run(self, stop_event: threading.Event) -> None:
        last = -math.inf
        while not stop_event.is_set():
            now = time.monotonic()
            arrival = self.clock.wait_for_arrival(math.nextafter(last, math.inf), now + POLL_S)
            if arrival is not None:
                last = arrival
                self._publish(self._empty, arrival)

    def verify_sides(self, timeout_s: float = 2.0) -> float:
        """No markers, no side check: ``ValueError`` (the runner skips it for this client)."""
        raise ValueError("no markers: the sides cannot be checked (the IMU channels are "
                         "labelled left_ and right_)")
