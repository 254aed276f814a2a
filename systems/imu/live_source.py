"""LiveImuSource: the two feet's IMU samples of a live stream, on the estimator's grid each tick.

The live counterpart of the simulated :class:`~systems.imu.sensor.ImuSensor` (batch 2: left
then right foot), with the same ``imu`` port: each 10 ms tick the block asks its client
(``systems/mocap/lsl_imu.py``) for the stream's values, resampled by their capture times, at
the K times of the tick's window on a regular grid at the estimator's rate (K = 1 at 100 Hz,
2 at 200 Hz; grid point ``n`` at ``n / rate`` s of ``time.monotonic()``).

**Latency, bounded.** Each foot's window is the K grid points after its last one: the
stream's samples reach the estimator contiguous, never skipped or repeated while the foot
moves (the strapdown integrates them). The newest point is due at ``now - latency_s``
(default: one period of the stream plus :data:`LATENCY_MARGIN_S`, so the sample after it has
arrived: 25 ms for a 100 Hz stream, 23 ms at 120 Hz, 35 ms at 50 Hz). A window further than
:data:`REGRID_S` from that (the ticks were late, a stall, bunched ticks after it) moves back one
point per tick while its foot is still (a still foot's sample skipped or repeated: the strapdown
of a foot at rest does not change), i.e. within a foot flat, counted in ``window_moves``. Still
means every sample the move touches: the last window and, for a skip, the skipped sample itself
(angular speed below :data:`STILL_RAD_S`, specific force within :data:`STILL_ACCEL_M_S2` of g):
a foot still in one sample can be pushing off in the next, and a push-off sample skipped is
lost to the strapdown (10-30 m/s^2 for 10 ms: 0.1-0.3 m/s of velocity, enough for the next
stance to be refused); one further behind than
:data:`MAX_BEHIND_S` jumps (``regrids`` counted). So the newest point's age is within
``latency_s +- REGRID_S`` once a foot flat has passed, and never more than ``latency_s +
MAX_BEHIND_S``: nothing is queued, no backlog can build up and stay. A time whose samples
have not arrived reads NaN (counted ``not_arrived`` by the client; the samples, once there,
``late``), and so does a time inside a gap (the client's ``max_gap_s``). The estimator bridges
up to its ``max_gap_s`` of NaN and flags longer runs.

The staleness rule is the markers' (:class:`~systems.mocap.live_marker_source.
LiveMarkerSource`): ``imu_age`` is the wall time since the newest sample arrived, growing while
none arrives (infinite before the first). ``imu_timing`` logs the rest (:data:`TIMING_FIELDS`).
The same unrestricted periodic latch as the markers' (so a discrete update of the same instant
sees the new samples), also a forced event (the runner primes it; a second latch at the same
simulated instant re-emits the same window). Meant for real-time runs only: it reads the wall
clock.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any, Protocol

import numpy as np
from pydrake.systems.framework import Context, LeafSystem, State

from systems.channels import CONTROL_PERIOD_S
from systems.control_stages import check_offset
from systems.imu.kinematics import IMU_SIZE
from systems.imu.spec import GRAVITY_M_S2
from systems.markers import LEGS

LATENCY_MARGIN_S = 0.015
"""Added to one stream period in the default latency [s]: transport and scheduling of the
newest sample plus :data:`REGRID_S` of tick jitter (one host: under 1 ms; a wireless link's
10-30 ms need a longer ``latency_s``)."""
REGRID_S = 0.01
"""A foot's window further than this from ``now - latency_s`` [s] moves back to it while the
foot is still."""
MAX_BEHIND_S = 0.2
"""A window further behind than this [s] (the loop stalled) jumps to ``now - latency_s``
(counted in ``regrids``)."""
STILL_RAD_S = 0.5
"""A sample is still when its angular speed is below this [rad/s] (the estimator's stance
detector's tolerance, ``zupt_gyro_tol_rad_s``: a foot flat turns at 0.1-0.3 rad/s)."""
STILL_ACCEL_M_S2 = 0.5
"""... and its specific force's norm within this of g [m/s^2] (the estimator's
``zupt_accel_tol_m_s2``): a skipped still sample loses at most 5 mm/s at 100 Hz."""
TIMING_FIELDS: tuple[str, ...] = ("latency_s", "missing_points", "late_samples", "regrids",
                                  "window_moves")
"""``imu_timing``: the newest emitted point's age at the latch [s]; the counts since the start
of the run of points given NaN (not arrived or in a gap; both feet's), of samples that arrived
after their time was emitted, of windows that jumped (:data:`MAX_BEHIND_S`) and of windows
moved back by one point within a foot flat (a still sample skipped or repeated; both feet's)."""


def _still(samples: np.ndarray) -> bool:
    """Whether every sample (K, 6) is still (:data:`STILL_RAD_S`, :data:`STILL_ACCEL_M_S2`);
    a NaN sample is not."""
    gyro = np.linalg.norm(samples[:, 3:], axis=1)
    force = np.abs(np.linalg.norm(samples[:, :3], axis=1) - GRAVITY_M_S2)
    return bool(np.all(gyro < STILL_RAD_S) and np.all(force < STILL_ACCEL_M_S2))


class ImuClient(Protocol):
    """What the source needs from a client (``systems.mocap.lsl_imu.LslImuClient``), never
    blocking: ``resample(times)`` -> ``(values (K, 12), newest arrival, stats)`` and
    ``rate_hz`` (the stream's nominal rate)."""

    rate_hz: float

    def resample(self, times: np.ndarray) -> tuple[np.ndarray, float, Any]: ...


class LiveImuSource(LeafSystem):
    """Samples a live IMU client each period on a regular grid (module docstring).

    Outputs (state-backed): ``imu`` (2 * K * 6: per foot, left then right, its K samples
    ``[f (3) m/s^2, w (3) rad/s]`` oldest first; NaN = not known), ``imu_age`` (1, s: wall
    time since the newest sample arrived, at the last latch; inf before the first),
    ``imu_timing`` (5: :data:`TIMING_FIELDS`). ``samples_per_tick`` K: the estimator's rate is
    ``K / period_s``. ``latency_s``: the newest point's age (None: the module default,
    from the client's ``rate_hz``). ``batch`` must be 1 (one person: the hardware path is not
    batched); ``clock``: the wall clock (tests inject a fake one).
    """

    def __init__(self, client: ImuClient, samples_per_tick: int, *, batch: int = 1,
                 period_s: float = CONTROL_PERIOD_S, offset_s: float = 0.0,
                 latency_s: float | None = None,
                 clock: Callable[[], float] = time.monotonic,
                 name: str = "live_imu_source") -> None:
        super().__init__()
        if batch != 1:
            raise ValueError(f"batch: got {batch!r}, a live source serves one person (1)")
        if not (isinstance(samples_per_tick, int) and 1 <= samples_per_tick <= 4):
            raise ValueError(f"samples_per_tick: got {samples_per_tick!r}, must be 1-4")
        if latency_s is not None and not (math.isfinite(latency_s) and 0.0 < latency_s <= 0.5):
            raise ValueError(f"latency_s: got {latency_s!r}, must be in (0, 0.5] s")
        check_offset("offset_s", offset_s, period_s)
        self.set_name(name)
        self.batch = batch
        self.samples_per_tick = samples_per_tick
        self.period_s = float(period_s)
        self.rate_hz = samples_per_tick / self.period_s
        self._latency = latency_s
        self._client = client
        self._clock = clock
        size = len(LEGS) * samples_per_tick * IMU_SIZE
        self._imu = self.DeclareDiscreteState(np.full(size, np.nan))
        self._age = self.DeclareDiscreteState(np.array([math.inf]))
        self._timing = self.DeclareDiscreteState(np.array([math.nan, 0.0, 0.0, 0.0, 0.0]))
        # per foot the first grid index of its last window (NaN: none yet); then the simulated
        # time of the last latch
        self._grid = self.DeclareDiscreteState(np.array([math.nan] * len(LEGS) + [-math.inf]))
        self.DeclarePeriodicUnrestrictedUpdateEvent(period_s, offset_s, self._latch)
        self.DeclareForcedUnrestrictedUpdateEvent(self._latch)
        self.DeclareStateOutputPort("imu", self._imu)
        self.DeclareStateOutputPort("imu_age", self._age)
        self.DeclareStateOutputPort("imu_timing", self._timing)

    @property
    def client(self) -> ImuClient:
        return self._client

    def window_start(self, context: Context) -> int | None:
        """The grid index of the first point of the earliest foot's last window (None before
        the first latch): where the estimators' samples from this source begin."""
        grid = context.get_discrete_state(self._grid).value()[:len(LEGS)]
        return None if np.isnan(grid).any() else int(grid.min())

    def latency_s(self) -> float:
        """The newest point's nominal age [s] (module docstring)."""
        if self._latency is not None:
            return self._latency
        rate = float(getattr(self._client, "rate_hz", math.nan))
        return (1.0 / rate if math.isfinite(rate) and rate > 0 else self.period_s) \
            + LATENCY_MARGIN_S

    def _latch(self, context: Context, state: State) -> None:
        now = self._clock()
        k = self.samples_per_tick
        step = 1.0 / self.rate_hz
        values = state.get_mutable_discrete_state()
        grid = context.get_discrete_state(self._grid).value().copy()
        regrids = context.get_discrete_state(self._timing).GetAtIndex(3)
        moves = context.get_discrete_state(self._timing).GetAtIndex(4)
        previous = context.get_discrete_state(self._imu).value().reshape(len(LEGS), k, IMU_SIZE)
        due = math.floor((now - self.latency_s()) * self.rate_hz)  # the newest point's index
        again = context.get_time() == grid[-1]  # primed, then periodic: the same window
        out = np.full((len(LEGS), k, IMU_SIZE), np.nan)
        newest_t = -math.inf
        arrival, stats = math.nan, None
        for i in range(len(LEGS)):
            first = grid[i]
            catch_up = False  # the window behind its time: its first sample may be skipped
            if first != first:
                start = due - k + 1
            elif again:
                start = first
            else:
                start = first + k
                lag = (due - (start + k - 1)) * step  # > 0: the window is behind its time
                still = _still(previous[i])
                if lag > MAX_BEHIND_S:
                    regrids += 1.0
                    start = due - k + 1
                elif still and lag < -REGRID_S:
                    start -= 1  # a still foot's last sample repeated: waiting
                    moves += 1.0
                else:
                    catch_up = still and lag > REGRID_S
            # catching up, one point more (it has arrived: the window is behind its time)
            n = k + 1 if catch_up else k
            samples, arrival, stats = self._client.resample((start + np.arange(n)) * step)
            feet = np.asarray(samples, dtype=float).reshape(n, len(LEGS), IMU_SIZE)[:, i]
            if catch_up and _still(feet[:1]):  # the skipped sample is still too
                feet, start, moves = feet[1:], start + 1, moves + 1.0
            out[i] = feet[:k]
            grid[i] = start
            newest_t = max(newest_t, (start + k - 1) * step)
        grid[-1] = context.get_time()
        values.get_mutable_vector(self._imu).SetFromVector(out.ravel())
        values.get_mutable_vector(self._grid).SetFromVector(grid)
        missing = float(getattr(stats, "not_arrived", 0) + getattr(stats, "gap", 0))
        values.get_mutable_vector(self._timing).SetFromVector(
            [now - newest_t, missing, float(getattr(stats, "late", 0)), regrids, moves])
        if arrival == arrival:  # not NaN: a sample has arrived
            values.get_mutable_vector(self._age).SetAtIndex(0, now - arrival)
