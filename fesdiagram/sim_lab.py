"""A simulated lab to rehearse a session against (first part: the treadmill with the shoes).

Built so far: the treadmill console (``slope DEG``, ``speed V``) and the unloaded shoes lying
on the belt (``shoes``, for ``fesdiagram calibrate ground``), published as an LSL marker stream
in the layout (100 Hz, metres, channel labels ``LMTP1_X`` ...), beside a fake RehaMove3 served
on a pseudo-terminal. Not built yet: ``walk``, ``stand`` and ``dyno`` (the simulated walker in
real time, driven by the decoded stimulation; the dynamometer); they answer so.

The belt is the simulated walker's: the plane :meth:`GroundPlane.from_slope` gives, tilting
about the lab Y axis through the origin. The shoes are the participant's shoe model (its scan
or the default shoe), standing flat on it, with seeded Gaussian capture noise on every marker.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from systems.markers import LEGS, NUM_MARKERS, foot_marker_indices

SHOE_PLACES: dict[str, tuple[float, float, float]] = {
    "left": (0.10, 0.12, 3.0),
    "right": (-0.05, -0.12, -2.0),
}
"""Where the shoes lie on the level belt: x, y [m] of the shoe-frame origin, yaw [deg]."""


@dataclass(frozen=True)
class SimLabParams:
    """rate_hz: marker stream rate (100 Hz, the control rate). noise_m: standard deviation of
    the capture noise on each coordinate [m] (0.3 mm, optical motion capture). seed: the
    noise's seed (printed on start, so a rehearsal is reproducible)."""

    rate_hz: float = 100.0
    noise_m: float = 0.0003
    seed: int = 0


def shoes_frame(shoes: dict[str, Any], slope_deg: float, rng: np.random.Generator,
                noise_m: float) -> np.ndarray:
    """One marker frame (30,) [m]: the unloaded shoes flat on the belt at ``slope_deg``
    (uphill along +X: the level belt turned by -slope about +Y through the origin); pelvis NaN
    (nobody on the treadmill)."""
    a = math.radians(-slope_deg)
    belt = np.array([[math.cos(a), 0.0, math.sin(a)], [0.0, 1.0, 0.0],
                     [-math.sin(a), 0.0, math.cos(a)]])
    frame = np.full((NUM_MARKERS, 3), np.nan)
    for leg in LEGS:
        x, y, yaw = SHOE_PLACES[leg]
        c, s = math.cos(math.radians(yaw)), math.sin(math.radians(yaw))
        rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        level = shoes[leg].markers_in_lab(rot, np.array([x, y, 0.0]))
        frame[list(foot_marker_indices(leg))] = level @ belt.T
    frame[:8] += rng.normal(0.0, noise_m, size=(8, 3))
    return frame.reshape(3 * NUM_MARKERS)


class SimLab:
    """The console state and the LSL publisher thread (``start()``/``stop()``)."""

    def __init__(self, shoes: dict[str, Any], lsl_name: str, params: SimLabParams) -> None:
        import pylsl

        from systems.mocap.lsl_client import layout_channel_labels

        self.shoes = shoes
        self.params = params
        self.slope_deg = 0.0
        self.speed_m_s = 0.0
        self.mode = "shoes"
        self._rng = np.random.default_rng(params.seed)
        self._lock = threading.Lock()
        self._stop = threading.Event()
        info = pylsl.StreamInfo(lsl_name, "Mocap", 3 * NUM_MARKERS, params.rate_hz,
                                pylsl.cf_float32, f"fesdiagram-sim-lab-{lsl_name}")
        channels = info.desc().append_child("channels")
        for label in layout_channel_labels():
            ch = channels.append_child("channel")
            ch.append_child_value("label", label)
            ch.append_child_value("unit", "meters")
        self._outlet = pylsl.StreamOutlet(info)
        self._thread = threading.Thread(target=self._publish, name="sim_lab_lsl", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(2.0)

    def _publish(self) -> None:
        period = 1.0 / self.params.rate_hz
        start = time.monotonic()
        k = 0
        while not self._stop.is_set():
            with self._lock:
                frame = shoes_frame(self.shoes, self.slope_deg, self._rng, self.params.noise_m)
            self._outlet.push_sample(frame.astype(np.float32).tolist())
            k += 1
            self._stop.wait(max(0.0, start + k * period - time.monotonic()))

    def command(self, line: str) -> tuple[str, bool]:
        """Apply one console line; ``(answer, keep_serving)``."""
        words = line.split()
        if not words:
            return "", True
        verb, args = words[0].lower(), words[1:]
        if verb == "quit":
            return "ok quit", False
        if verb in ("slope", "speed"):
            low, high = (-15.0, 15.0) if verb == "slope" else (0.0, 3.0)
            try:
                value = float(args[0])
                if len(args) != 1 or not (low <= value <= high):
                    raise ValueError
            except (IndexError, ValueError):
                return f"error: {verb}: got {' '.join(args)!r}, must be one number in " \
                       f"[{low:g}, {high:g}]", True
            with self._lock:
                if verb == "slope":
                    self.slope_deg = value
                else:
                    self.speed_m_s = value
            return f"ok {verb} {value:g}", True
        if verb == "shoes":
            with self._lock:
                self.mode = "shoes"
            return "ok shoes", True
        if verb in ("walk", "stand", "dyno"):
            return f"error: {verb}: not built yet (issue 13: the simulated walker in real time)", \
                True
        return (f"error: unknown command {verb!r}; allowed: speed V, slope DEG, walk, stand, "
                "shoes, dyno CHANNEL, quit"), True
