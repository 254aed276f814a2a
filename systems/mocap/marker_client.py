"""Base of the live marker clients: a background thread that keeps only the newest frame.

Subclasses implement :meth:`BackgroundMarkerClient._run`, which loops until ``stop_event`` is
set and hands each received frame (3M,) in the layout frame to :meth:`_publish`. ``latest()``
returns the newest frame and its ``time.monotonic()`` arrival time under a lock and never
blocks on the network. Use as a context manager (``with client:``) or call ``start()`` and
``stop()``; ``stop()`` joins the thread. An exception in the thread stops it and is kept in
``error`` (the frames then stop, the age grows, the supervisor faults).
"""

from __future__ import annotations

import threading
import time

import numpy as np

from systems.markers import MARKER_PORT_SIZE, marker_index


class BackgroundMarkerClient:
    """Thread, lock and newest-frame slot shared by the LSL, Vicon and C3D stream clients."""

    thread_name = "marker_client"

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._arrived = threading.Condition(self._lock)  # notified on every new frame
        self._newest: tuple[np.ndarray, float] | None = None
        self._frames = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._have_frame = threading.Event()
        self.error: BaseException | None = None

    # -- used by the block ---------------------------------------------------------------
    def latest(self) -> tuple[np.ndarray, float] | None:
        """Newest ``(markers (3M,), arrival monotonic s)`` or None before the first frame."""
        with self._lock:
            return self._newest

    # -- life cycle ----------------------------------------------------------------------
    def start(self) -> BackgroundMarkerClient:
        """Connect (in the caller's thread, so errors surface here) and start the thread.

        A client started again after :meth:`stop` begins as a new one (no frame, no error):
        a recording's pre-flight and its run share one client."""
        if self._thread is not None:
            return self
        with self._lock:
            self._newest = None
            self._frames = 0
        self._have_frame.clear()
        self.error = None
        self._connect()
        self._stop.clear()
        self._thread = threading.Thread(target=self._main, name=self.thread_name, daemon=True)
        self._thread.start()
        return self

    def stop(self, timeout_s: float = 2.0) -> None:
        """Ask the thread to stop, join it, and release the connection."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout_s)
            self._thread = None
        self._disconnect()

    def __enter__(self) -> BackgroundMarkerClient:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    @property
    def frames_received(self) -> int:
        with self._lock:
            return self._frames

    def wait_for_frame(self, timeout_s: float) -> bool:
        """Block until the first frame arrived (True) or ``timeout_s`` passed (False)."""
        return self._have_frame.wait(timeout_s)

    def wait_for_arrival(self, after_s: float, until_s: float) -> float | None:
        """Block until a frame that arrived at or after ``after_s`` is the newest, or until
        ``until_s`` (both ``time.monotonic()`` seconds); return that frame's arrival time, or
        None at ``until_s``. Woken by each new frame, so the frame-paced runner starts a
        control step within microseconds of the frame's arrival."""
        with self._arrived:
            while True:
                newest = self._newest
                if newest is not None and newest[1] >= after_s:
                    return newest[1]
                remaining = until_s - time.monotonic()
                if remaining <= 0.0:
                    return None
                self._arrived.wait(remaining)

    def verify_sides(self, timeout_s: float = 2.0) -> float:
        """Check, before walking starts, that LASI is to the left (+Y) of RASI in the layout.

        Waits up to ``timeout_s`` for a frame with both ASIS visible and returns LASI-minus-RASI
        Y [m]. Raises ``ValueError`` when it is <= 0 (swapped L/R labels, a mirrored lab or a
        wrong ``progression``: the wrong leg would be stimulated) and ``TimeoutError`` when no
        such frame arrives. Call it with the participant standing facing the walking direction
        (not while turning around overground).
        """
        ly, ry = 3 * marker_index("LASI") + 1, 3 * marker_index("RASI") + 1
        end = time.monotonic() + timeout_s
        while True:
            newest = self.latest()
            if newest is not None and np.isfinite(newest[0][[ly, ry]]).all():
                dy = float(newest[0][ly] - newest[0][ry])
                if dy <= 0.0:
                    raise ValueError(
                        f"LASI is {-dy:.3f} m to the RIGHT of RASI: swapped L/R labels, a "
                        "mirrored lab frame or a wrong progression option"
                    )
                return dy
            if time.monotonic() >= end:
                raise TimeoutError(f"no frame with both ASIS markers within {timeout_s} s")
            self._stop.wait(0.005)

    # -- for subclasses ------------------------------------------------------------------
    def _publish(self, frame: np.ndarray, arrival: float | None = None) -> None:
        """Store ``frame`` (3M,) as the newest, stamped with ``arrival`` (default: now)."""
        stamp = time.monotonic() if arrival is None else arrival
        frame = np.array(frame, dtype=float, copy=True).reshape(MARKER_PORT_SIZE)
        with self._arrived:
            self._newest = (frame, stamp)
            self._frames += 1
            self._arrived.notify_all()
        self._have_frame.set()

    def _main(self) -> None:
        try:
            self._run(self._stop)
        except BaseException as e:  # kept for the runner; the thread ends
            self.error = e

    def _connect(self) -> None:
        """Open the connection (override); called by ``start()`` in the caller's thread."""

    def _disconnect(self) -> None:
        """Close the connection (override); called by ``stop()`` after the join."""

    def _run(self, stop_event: threading.Event) -> None:
        raise NotImplementedError
