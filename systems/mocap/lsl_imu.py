"""LslImuClient: a foot-worn IMU per shoe from a Lab Streaming Layer stream (``!LslImu {name}``).

The stream has :data:`IMU_STREAM_CHANNELS` (12) channels: per foot (left, then right) the
specific force x, y, z then the angular velocity x, y, z, in the sensor frame. The channels
are mapped from the stream description when it labels them (``desc/channels/channel/label``:
:data:`IMU_CHANNEL_LABELS`, e.g. ``left_accel_x``, any order, any case; ``<unit>`` ``m/s^2``
or ``g`` for the accelerometer, ``rad/s`` or ``deg/s`` for the gyroscope), or, without labels,
taken in that order in SI units. Stream time stamps are not used: samples are taken in arrival
order.

Unlike the marker clients, which keep only the newest frame, an IMU's every sample matters (the
strapdown integrates them), so the thread queues them: :meth:`LslImuClient.take` hands the
control loop the K oldest queued samples each tick (K per 10 ms at the stream's rate). A tick
that finds fewer than K gets NaN for the missing ones (the estimator bridges gaps of up to
``max_gap_s`` and flags longer ones); a queue longer than ``max_backlog_s`` (the loop fell
behind, or a burst after a network stall) drops its oldest samples, so the latency stays
bounded. The staleness rule is the markers': the age of the newest sample grows while none
arrives (``imu_age`` of :class:`~systems.imu.live_source.LiveImuSource`).
"""

from __future__ import annotations

import threading
import time
from collections import deque

import numpy as np

from systems.markers import LEGS
from systems.mocap.marker_client import BackgroundMarkerClient

IMU_CHANNEL_LABELS: tuple[str, ...] = tuple(
    f"{leg}_{kind}_{axis}" for leg in LEGS for kind in ("accel", "gyro") for axis in "xyz"
)
"""The stream's channels in order: ``left_accel_x`` ... ``right_gyro_z``."""
IMU_STREAM_CHANNELS: int = len(IMU_CHANNEL_LABELS)
STANDARD_GRAVITY_M_S2 = 9.80665
_ACCEL_UNITS = {"m/s^2": 1.0, "m/s2": 1.0, "m s-2": 1.0, "mps2": 1.0,
                "g": STANDARD_GRAVITY_M_S2}
_GYRO_UNITS = {"rad/s": 1.0, "rad s-1": 1.0, "deg/s": np.pi / 180.0, "dps": np.pi / 180.0}


def channel_map(labels: list[str], units: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """``(index (12,), scale (12,))``: stream channel and SI factor of each of
    :data:`IMU_CHANNEL_LABELS`, from the stream's channel labels and units (``""`` where it
    gives none: SI). ``ValueError`` naming the missing label or the unknown unit."""
    where = {label.strip().lower(): i for i, label in enumerate(labels)}
    index = np.empty(IMU_STREAM_CHANNELS, dtype=int)
    scale = np.empty(IMU_STREAM_CHANNELS)
    for j, label in enumerate(IMU_CHANNEL_LABELS):
        if label not in where:
            raise ValueError(f"LSL IMU stream: no channel labelled {label!r} (labels "
                             f"{list(labels)}; allowed {', '.join(IMU_CHANNEL_LABELS)})")
        i = where[label]
        unit = units[i].strip().lower() if i < len(units) else ""
        table = _ACCEL_UNITS if "_accel_" in label else _GYRO_UNITS
        if unit and unit not in table:
            raise ValueError(f"LSL IMU stream: channel {labels[i]!r} has unit {units[i]!r}, "
                             f"allowed {', '.join(table)}")
        index[j], scale[j] = i, table.get(unit, 1.0)
    return index, scale


def _desc(info) -> tuple[list[str], list[str]]:
    """Channel labels and units of an LSL stream's description (empty when it has none)."""
    labels: list[str] = []
    units: list[str] = []
    ch = info.desc().child("channels").child("channel")
    while not ch.empty():
        labels.append(ch.child_value("label"))
        units.append(ch.child_value("unit"))
        ch = ch.next_sibling()
    return labels, units


class LslImuClient(BackgroundMarkerClient):
    """The samples of the LSL IMU stream ``stream_name`` (module docstring), queued.

    resolve_timeout_s: how long ``start()`` looks for the stream (``TimeoutError`` after).
    max_backlog_s: the longest queue kept [s of samples at ``rate_hz``]; older samples are
    dropped (counted in ``dropped``). rate_hz: the stream's nominal rate (the stream's own
    when it declares one).
    """

    thread_name = "lsl_imu_client"

    def __init__(self, stream_name: str, *, rate_hz: float = 100.0,
                 resolve_timeout_s: float = 5.0, poll_timeout_s: float = 0.02,
                 max_backlog_s: float = 0.05) -> None:
        super().__init__()
        if not stream_name:
            raise ValueError("stream_name: got an empty name")
        if not resolve_timeout_s > 0.0:
            raise ValueError(f"resolve_timeout_s: got {resolve_timeout_s}, must be > 0")
        if not 0.0 < max_backlog_s <= 1.0:
            raise ValueError(f"max_backlog_s: got {max_backlog_s}, must be in (0, 1] s")
        self.stream_name = stream_name
        self.rate_hz = float(rate_hz)
        self._resolve_timeout = resolve_timeout_s
        self._poll_timeout = poll_timeout_s
        self._max_backlog_s = max_backlog_s
        self._queue: deque[np.ndarray] = deque()
        self._newest_arrival = float("nan")
        self.dropped = 0
        self._inlet = None
        self._index = np.arange(IMU_STREAM_CHANNELS)
        self._scale = np.ones(IMU_STREAM_CHANNELS)

    def _connect(self) -> None:
        from systems.mocap.lsl_library import open_inlet

        self._inlet, info = open_inlet(self.stream_name, self._resolve_timeout)
        n = info.channel_count()
        labels, units = _desc(info)
        if any(labels):
            self._index, self._scale = channel_map(labels, units)
        elif n != IMU_STREAM_CHANNELS:
            raise ValueError(
                f"LSL stream {self.stream_name!r}: {n} channels and no channel labels; an IMU "
                f"stream has {IMU_STREAM_CHANNELS} ({', '.join(IMU_CHANNEL_LABELS)})"
            )
        if info.nominal_srate() > 0:
            self.rate_hz = float(info.nominal_srate())
        with self._lock:
            self._queue.clear()
            self._newest_arrival = float("nan")
            self.dropped = 0

    def _disconnect(self) -> None:
        if self._inlet is not None:
            self._inlet.close_stream()
            self._inlet = None

    def _run(self, stop_event: threading.Event) -> None:
        inlet = self._inlet
        assert inlet is not None
        limit = max(1, int(round(self._max_backlog_s * self.rate_hz)))
        while not stop_event.is_set():
            first, _ = inlet.pull_sample(timeout=self._poll_timeout)
            if first is None:
                continue
            rest, _ = inlet.pull_chunk(timeout=0.0)
            now = time.monotonic()
            rows = [first, *rest]
            with self._arrived:
                for row in rows:
                    sample = np.asarray(row, dtype=float)[self._index] * self._scale
                    self._queue.append(sample)
                while len(self._queue) > limit:
                    self._queue.popleft()
                    self.dropped += 1
                self._newest_arrival = now
                self._frames += len(rows)
                self._newest = (self._queue[-1].copy(), now)
                self._arrived.notify_all()
            self._have_frame.set()

    def take(self, k: int) -> tuple[np.ndarray, float]:
        """The ``k`` oldest queued samples ``(k, 12)`` (oldest first; NaN rows at the end
        where fewer than ``k`` were queued) and the newest sample's arrival
        (``time.monotonic()``; NaN before the first)."""
        out = np.full((k, IMU_STREAM_CHANNELS), np.nan)
        with self._lock:
            for j in range(min(k, len(self._queue))):
                out[j] = self._queue.popleft()
            return out, self._newest_arrival
