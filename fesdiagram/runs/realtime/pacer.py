"""When each control step of a frame-paced real-time run starts (``docs/hardware.md``, "Pacing")."""

from __future__ import annotations

import math
import time
from typing import Any

FIRST_FRAME_TIMEOUT_S: float = 5.0
"""How long the runner waits for the first marker frame before refusing to start [s]."""


class FramePacer:
    """When each step of a frame-paced run starts.

    ``wait(k)`` blocks until a frame arrives in step k's window ``[nominal_k - period/2,
    nominal_k + period/2)`` and returns its arrival, or returns the window's end when none
    arrives. The first call anchors ``nominal`` on the first frame arriving from then on, so a
    stream at the control rate triggers each step in the middle of its window.
    """

    def __init__(self, client: Any, period_s: float) -> None:
        self._client = client
        self._period = period_s
        self._anchor: float | None = None
        self._last_arrival = -math.inf

    def wait(self, k: int) -> float:
        """Block until step k may start; return the time that triggered it (monotonic s)."""
        half = 0.5 * self._period
        if self._anchor is None:
            now = time.monotonic()
            first = self._client.wait_for_arrival(now, now + FIRST_FRAME_TIMEOUT_S)
            self._anchor = (now if first is None else first) - k * self._period
        nominal = self._anchor + k * self._period
        after = max(nominal - half, math.nextafter(self._last_arrival, math.inf))
        arrival = self._client.wait_for_arrival(after, nominal + half)
        if arrival is None:
            return nominal + half
        self._last_arrival = arrival
        return arrival
