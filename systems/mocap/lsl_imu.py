"""LslImuClient: a foot-worn IMU per shoe from a Lab Streaming Layer stream (``!LslImu {name}``).

The stream has :data:`IMU_STREAM_CHANNELS` (12) channels: per foot (left, then right) the
specific force x, y, z then the angular velocity x, y, z, in the sensor frame. The channels
are mapped from the stream description when it labels them (``desc/channels/channel/label``:
:data:`IMU_CHANNEL_LABELS`, e.g. ``left_accel_x``, any order, any case; ``<unit>`` ``m/s^2``
or ``g`` for the accelerometer, ``rad/s`` or ``deg/s`` for the gyroscope), or, without labels,
taken in that order in SI units.

**When a sample was measured.** Every sample is placed at its capture time on this host's
``time.monotonic()`` clock from its LSL time stamp, as the identification's force client does
(``fesdiagram/lab/identification.py``, ``LslForce``): the stamp made local with the offset
LSL measures between the sender's clock and this host's (``inlet.time_correction()``, at
connect and again every :data:`CLOCK_REFRESH_S`), turned into an age on LSL's clock and
subtracted from the pull's monotonic time (a negative age, clock skew, counts as none). The
marker clients stamp frames with their arrival instead (they keep only the newest frame; an
IMU's every sample is integrated, so its spacing matters). Samples whose stamps go backwards
are dropped (counted in ``stats``).

**Resampled to the estimator's grid** (:class:`ImuResampler`): the raw samples, at whatever
rate the stream has (50-400 Hz: :data:`STREAM_RATES_HZ`; e.g. a 120 Hz Movella DOT, 128 Hz),
are kept by capture time for :data:`KEEP_S`, and :meth:`LslImuClient.resample` gives their
values at any requested times by **linear interpolation** between the two samples around each
time (exact for a signal linear in time; it low-passes a sampled signal by at most the
triangle kernel of one input period, under -1 dB below 0.3 of the stream's rate). A time whose
two neighbours are more than ``max_gap_s`` apart (default :data:`GAP_PERIODS` nominal periods:
one lost sample or more) gets NaN, never an invented sample; so does a time after the newest
arrived sample (not arrived yet: counted ``not_arrived``) or before the oldest kept. The
control loop's grid and latency are the source's (``systems/imu/live_source.py``).

The staleness rule is the markers': ``newest_arrival`` is the monotonic time at which the
newest sample arrived; the source's ``imu_age`` grows while none arrives.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from systems.markers import LEGS
from systems.mocap.lsl_library import check_inlet_args
from systems.mocap.marker_client import BackgroundMarkerClient

IMU_CHANNEL_LABELS: tuple[str, ...] = tuple(
    f"{leg}_{kind}_{axis}" for leg in LEGS for kind in ("accel", "gyro") for axis in "xyz"
)
"""The stream's channels in order: ``left_accel_x`` ... ``right_gyro_z``."""
IMU_STREAM_CHANNELS: int = len(IMU_CHANNEL_LABELS)
STANDARD_GRAVITY_M_S2 = 9.80665
STREAM_RATES_HZ: tuple[float, float] = (50.0, 400.0)
"""The stream rates the client resamples from [Hz] (wireless foot IMUs stream at 60-120 Hz,
research IMUs at 100-400 Hz)."""
GAP_PERIODS: float = 1.5
"""Two neighbouring samples further apart than this many nominal periods bound a gap (at
least one sample lost): the times between them get NaN."""
KEEP_S: float = 2.0
"""Raw samples kept at least [s]: longer than any latency and than a recording's look back
(``fesdiagram/runs/realtime/imu_start.py`` asks every 0.1 s)."""
CLOCK_REFRESH_S: float = 1.0
"""How often the thread asks LSL for the sender's clock offset again [s]."""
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


def _desc(info: Any) -> tuple[list[str], list[str]]:
    """Channel labels and units of an LSL stream's description (empty when it has none)."""
    labels: list[str] = []
    units: list[str] = []
    ch = info.desc().child("channels").child("channel")
    while not ch.empty():
        labels.append(ch.child_value("label"))
        units.append(ch.child_value("unit"))
        ch = ch.next_sibling()
    return labels, units


def check_stream_rate(rate_hz: float, where: str = "LSL IMU stream") -> float:
    """``rate_hz`` as a float; ``ValueError`` naming ``where`` outside :data:`STREAM_RATES_HZ`."""
    low, high = STREAM_RATES_HZ
    if not (math.isfinite(rate_hz) and low <= rate_hz <= high):
        raise ValueError(f"{where}: rate {rate_hz!r} Hz, allowed {low:g}-{high:g} Hz (give "
                         "the stream's nominal rate when it declares none)")
    return float(rate_hz)


@dataclass
class ResampleStats:
    """Counts since the client started: ``samples`` received, ``out_of_order`` dropped (a
    stamp not after the previous one), ``late`` (arrived after a time it brackets had been
    asked for and given NaN), and the NaN times given: ``gap`` (neighbours further apart than
    ``max_gap_s``, or before the oldest kept) and ``not_arrived`` (after the newest sample)."""

    samples: int = 0
    out_of_order: int = 0
    late: int = 0
    gap: int = 0
    not_arrived: int = 0


class ImuResampler:
    """Raw samples by capture time and their linear interpolation (module docstring); not
    thread-safe (the client locks it).

    nominal_rate_hz: the stream's rate (the gap bound's unit). max_gap_s: the longest spacing
    interpolated across [s] (default :data:`GAP_PERIODS` periods). keep_s: how long samples are
    kept [s]."""

    def __init__(self, nominal_rate_hz: float, *, max_gap_s: float | None = None,
                 keep_s: float = KEEP_S) -> None:
        rate = check_stream_rate(nominal_rate_hz)
        self.max_gap_s = GAP_PERIODS / rate if max_gap_s is None else float(max_gap_s)
        if not (math.isfinite(self.max_gap_s) and self.max_gap_s > 0.0):
            raise ValueError(f"max_gap_s: got {max_gap_s!r}, must be > 0 s")
        self.keep_s = float(keep_s)
        self._t = np.empty(1024)  # capture times, the first _n in use (amortised appends)
        self._x = np.empty((1024, IMU_STREAM_CHANNELS))
        self._n = 0
        self._asked_until = -math.inf  # the newest time given NaN as not arrived
        self.stats = ResampleStats()

    def add(self, t: np.ndarray, samples: np.ndarray) -> None:
        """Append samples (n, 12) captured at ``t`` (n,) [monotonic s], oldest first."""
        t = np.asarray(t, dtype=float).reshape(-1)
        x = np.asarray(samples, dtype=float).reshape(len(t), IMU_STREAM_CHANNELS)
        last = self._t[self._n - 1] if self._n else -math.inf
        keep = np.empty(len(t), dtype=bool)
        for i, ti in enumerate(t):  # strictly increasing stamps only
            keep[i] = ti > last
            last = ti if keep[i] else last
        self.stats.samples += len(t)
        self.stats.out_of_order += int((~keep).sum())
        t, x = t[keep], x[keep]
        # late: a sample after a time already given NaN as not arrived (it would have served it)
        before = np.concatenate([[self._t[self._n - 1] if self._n else -math.inf], t[:-1]])
        self.stats.late += int((before < self._asked_until).sum())
        m = len(t)
        if self._n + m > len(self._t):  # full: drop what is older than keep_s, or grow
            newest = t[-1] if m else self._t[self._n - 1]
            cut = int(np.searchsorted(self._t[:self._n], newest - self.keep_s))
            kept = self._n - cut
            size = max(len(self._t), 2 * (kept + m))
            ts, xs = np.empty(size), np.empty((size, IMU_STREAM_CHANNELS))
            ts[:kept], xs[:kept] = self._t[cut:self._n], self._x[cut:self._n]
            self._t, self._x, self._n = ts, xs, kept
        self._t[self._n:self._n + m] = t
        self._x[self._n:self._n + m] = x
        self._n += m

    def raw(self) -> tuple[np.ndarray, np.ndarray]:
        """Copies of the kept capture times (S,) and samples (S, 12)."""
        return self._t[:self._n].copy(), self._x[:self._n].copy()

    @property
    def newest_t(self) -> float:
        """The newest sample's capture time [monotonic s] (NaN before the first)."""
        return float(self._t[self._n - 1]) if self._n else math.nan

    def at(self, times: np.ndarray) -> np.ndarray:
        """The samples' values at ``times`` (K,) [monotonic s], increasing: (K, 12), NaN where
        no two neighbours within ``max_gap_s`` bracket the time (module docstring)."""
        times = np.asarray(times, dtype=float).reshape(-1)
        out = np.full((len(times), IMU_STREAM_CHANNELS), np.nan)
        n = self._n
        ts = self._t[:n]
        for j, tj in enumerate(times):
            i = int(np.searchsorted(ts, tj, side="right"))  # ts[i-1] <= tj < ts[i]
            if i > 0 and ts[i - 1] == tj:
                out[j] = self._x[i - 1]
            elif i >= n:
                self.stats.not_arrived += 1
                self._asked_until = max(self._asked_until, tj)
            elif i == 0 or ts[i] - ts[i - 1] > self.max_gap_s:
                self.stats.gap += 1
            else:
                w = (tj - ts[i - 1]) / (ts[i] - ts[i - 1])
                out[j] = self._x[i - 1] + w * (self._x[i] - self._x[i - 1])
        return out


class LslImuClient(BackgroundMarkerClient):
    """The samples of the LSL IMU stream ``stream_name`` (module docstring), by capture time.

    rate_hz: the stream's nominal rate when it declares none (``nominal_srate`` 0); a
    declared rate wins; either must be in :data:`STREAM_RATES_HZ`. max_gap_s: the longest
    spacing interpolated across (None: :data:`GAP_PERIODS` periods). resolve_timeout_s: how
    long ``start()`` looks for the stream (``TimeoutError`` after). ``inlet``: a ready
    ``(inlet, info)`` pair instead of resolving (tests: a fake inlet); ``lsl_clock``: LSL's
    ``local_clock`` (tests: a fake one); ``clock``: the monotonic clock.
    """

    thread_name = "lsl_imu_client"

    def __init__(self, stream_name: str, *, rate_hz: float | None = None,
                 max_gap_s: float | None = None, resolve_timeout_s: float = 5.0,
                 poll_timeout_s: float = 0.02, inlet: tuple[Any, Any] | None = None,
                 lsl_clock: Callable[[], float] | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        super().__init__()
        check_inlet_args(stream_name, resolve_timeout_s)
        self.stream_name = stream_name
        self.rate_hz = float("nan") if rate_hz is None else check_stream_rate(
            rate_hz, "rate_hz")
        self._max_gap_s = max_gap_s
        self._resolve_timeout = resolve_timeout_s
        self._poll_timeout = poll_timeout_s
        self._given_inlet = inlet
        self._lsl_clock = lsl_clock
        self._clock = clock
        self._inlet: Any = None
        self._offset_s = 0.0
        self._resampler: ImuResampler | None = None
        self._newest_arrival = float("nan")
        self._index = np.arange(IMU_STREAM_CHANNELS)
        self._scale = np.ones(IMU_STREAM_CHANNELS)

    def _connect(self) -> None:
        if self._given_inlet is not None:
            self._inlet, info = self._given_inlet
        else:
            from systems.mocap.lsl_library import open_inlet

            self._inlet, info = open_inlet(self.stream_name, self._resolve_timeout)
        if self._lsl_clock is None:
            from systems.mocap.lsl_library import pylsl

            self._lsl_clock = pylsl().local_clock
        n = info.channel_count()
        labels, units = _desc(info)
        if any(labels):
            self._index, self._scale = channel_map(labels, units)
        elif n != IMU_STREAM_CHANNELS:
            raise ValueError(
                f"LSL stream {self.stream_name!r}: {n} channels and no channel labels; an IMU "
                f"stream has {IMU_STREAM_CHANNELS} ({', '.join(IMU_CHANNEL_LABELS)})"
            )
        declared = float(info.nominal_srate())
        if declared > 0:
            self.rate_hz = check_stream_rate(declared, f"LSL stream {self.stream_name!r}")
        elif not math.isfinite(self.rate_hz):
            raise ValueError(f"LSL stream {self.stream_name!r} declares no rate: give its "
                             "nominal rate (rate_hz)")
        # the sender's clock minus this host's LSL clock (0 on one host; a network's offset)
        self._offset_s = float(self._inlet.time_correction(self._resolve_timeout))
        with self._lock:
            self._resampler = ImuResampler(self.rate_hz, max_gap_s=self._max_gap_s)
            self._newest_arrival = float("nan")

    def _disconnect(self) -> None:
        if self._inlet is not None:
            self._inlet.close_stream()
            self._inlet = None

    def _refresh_offset(self) -> None:
        try:
            self._offset_s = float(self._inlet.time_correction(0.0))
        except Exception:  # noqa: BLE001 (no new estimate yet: keep the last one)
            pass

    def _run(self, stop_event: threading.Event) -> None:
        inlet, lsl_clock = self._inlet, self._lsl_clock
        assert inlet is not None and lsl_clock is not None and self._resampler is not None
        refresh = self._clock() + CLOCK_REFRESH_S
        while not stop_event.is_set():
            first, stamp = inlet.pull_sample(timeout=self._poll_timeout)
            if first is None:
                continue
            rest, stamps = inlet.pull_chunk(timeout=0.0)
            now, lsl_now = self._clock(), lsl_clock()
            rows = np.asarray([first, *rest], dtype=float)[:, self._index] * self._scale
            ages = np.maximum(0.0, lsl_now - (np.asarray([stamp, *stamps], dtype=float)
                                              + self._offset_s))
            with self._arrived:
                self._resampler.add(now - ages, rows)
                self._newest_arrival = now
                self._frames += len(rows)
                self._newest = (rows[-1].copy(), now)
                self._arrived.notify_all()
            self._have_frame.set()
            if now >= refresh:
                self._refresh_offset()
                refresh = now + CLOCK_REFRESH_S

    def resample(self, times: np.ndarray) -> tuple[np.ndarray, float, ResampleStats]:
        """The samples' values at ``times`` (K,) [monotonic s, increasing] (K, 12), NaN where
        not known (module docstring); the newest sample's arrival (``time.monotonic()``; NaN
        before the first) and a copy of the counts."""
        with self._lock:
            if self._resampler is None:
                return (np.full((len(times), IMU_STREAM_CHANNELS), np.nan), math.nan,
                        ResampleStats())
            values = self._resampler.at(times)
            stats = ResampleStats(**self._resampler.stats.__dict__)
            return values, self._newest_arrival, stats

    def raw(self) -> tuple[np.ndarray, np.ndarray]:
        """The kept samples as they came: capture times (S,) [monotonic s] and values (S, 12)
        (at least the last :data:`KEEP_S`; for checks and offline use)."""
        with self._lock:
            if self._resampler is None:
                return np.empty(0), np.empty((0, IMU_STREAM_CHANNELS))
            return self._resampler.raw()

    def newest_capture(self) -> float:
        """The newest sample's capture time [monotonic s] (NaN before the first)."""
        with self._lock:
            return math.nan if self._resampler is None else self._resampler.newest_t
