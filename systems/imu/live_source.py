"""LiveImuSource: the two feet's IMU samples of a live stream, latched each 10 ms tick.

The live counterpart of the simulated :class:`~systems.imu.sensor.ImuSensor` (batch 2: left
then right foot), with the same ``imu`` port: each tick the block takes the K oldest queued
samples of its client (``systems/mocap/lsl_imu.py``: K = 1 at 100 Hz, 2 at 200 Hz), NaN where
fewer arrived, and the age of the newest sample (wall clock), as
:class:`~systems.mocap.live_marker_source.LiveMarkerSource` does for markers: the same
unrestricted periodic latch (so a discrete update of the same instant sees the new samples),
also a forced event (the runner primes it), and ``imu_age`` grows while nothing arrives
(infinite before the first sample). Meant for real-time runs only: it reads the wall clock.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Protocol

import numpy as np
from pydrake.systems.framework import Context, LeafSystem, State

from systems.channels import CONTROL_PERIOD_S
from systems.control_stages import check_offset
from systems.imu.kinematics import IMU_SIZE
from systems.markers import LEGS


class ImuClient(Protocol):
    """What the source needs from a client: ``take(k)`` -> ``(samples (k, 12), newest
    arrival)`` (``systems.mocap.lsl_imu.LslImuClient.take``), never blocking."""

    def take(self, k: int) -> tuple[np.ndarray, float]: ...


class LiveImuSource(LeafSystem):
    """Samples a live IMU client each period (module docstring).

    Outputs (state-backed): ``imu`` (2 * K * 6: per foot, left then right, its K samples
    ``[f (3) m/s^2, w (3) rad/s]`` oldest first; NaN = not arrived), ``imu_age`` (1, s: wall
    time since the newest sample arrived, at the last latch; inf before the first).
    ``batch`` must be 1 (one person: the hardware path is not batched); ``clock``: the wall
    clock (tests inject a fake one).
    """

    def __init__(self, client: ImuClient, samples_per_tick: int, *, batch: int = 1,
                 period_s: float = CONTROL_PERIOD_S, offset_s: float = 0.0,
                 clock: Callable[[], float] = time.monotonic,
                 name: str = "live_imu_source") -> None:
        super().__init__()
        if batch != 1:
            raise ValueError(f"batch: got {batch!r}, a live source serves one person (1)")
        if not (isinstance(samples_per_tick, int) and 1 <= samples_per_tick <= 4):
            raise ValueError(f"samples_per_tick: got {samples_per_tick!r}, must be 1-4")
        check_offset("offset_s", offset_s, period_s)
        self.set_name(name)
        self.batch = batch
        self.samples_per_tick = samples_per_tick
        self._client = client
        self._clock = clock
        size = len(LEGS) * samples_per_tick * IMU_SIZE
        self._imu = self.DeclareDiscreteState(np.full(size, np.nan))
        self._age = self.DeclareDiscreteState(np.array([math.inf]))
        self.DeclarePeriodicUnrestrictedUpdateEvent(period_s, offset_s, self._latch)
        self.DeclareForcedUnrestrictedUpdateEvent(self._latch)
        self.DeclareStateOutputPort("imu", self._imu)
        self.DeclareStateOutputPort("imu_age", self._age)

    @property
    def client(self) -> ImuClient:
        return self._client

    def _latch(self, context: Context, state: State) -> None:
        samples, arrival = self._client.take(self.samples_per_tick)
        now = self._clock()
        k = self.samples_per_tick
        per_leg = np.asarray(samples, dtype=float).reshape(k, len(LEGS), IMU_SIZE)
        values = state.get_mutable_discrete_state()
        values.get_mutable_vector(self._imu).SetFromVector(per_leg.transpose(1, 0, 2).ravel())
        if arrival == arrival:  # not NaN: a sample has arrived
            values.get_mutable_vector(self._age).SetAtIndex(0, now - arrival)
