"""RecordingImuSource: plays precomputed IMU samples at the control rate (a replay's IMU).

A C3D replay has no IMU; ``fesdiagram/builders/imu.py`` synthesises one per shoe from the
recording's shoe markers (:func:`~systems.imu.from_markers.imu_from_markers`) and this block
plays it, with the timing of :class:`~systems.mocap.recording_marker_source.RecordingMarkerSource`:
the events at ``t = n * period`` see tick ``n``'s K samples (the initial state holds tick 0's,
the update at ``n * period`` loads tick ``n + 1``'s); after the last tick the samples are NaN
(the estimator's dropout). A step counter in discrete state indexes a constant table, so a
copied or reset context replays exactly.

**Batch.** ``samples`` (N, T, 2 K 6): per instance and tick the two feet's samples (left then
right, each its K samples oldest first), the ``imu`` port of the simulated station's sensors
(N x 2 x K x 6).
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import Context, DiscreteValues, LeafSystem

from systems.channels import CONTROL_PERIOD_S
from systems.control_stages import check_offset


class RecordingImuSource(LeafSystem):
    """IMU samples from a table, one tick per period (module docstring). Output (state)
    ``imu`` (N * 2 * K * 6)."""

    def __init__(self, samples: np.ndarray, *, batch: int = 1,
                 period_s: float = CONTROL_PERIOD_S, offset_s: float = 0.0,
                 name: str = "recording_imu_source") -> None:
        super().__init__()
        table = np.asarray(samples, dtype=float)
        if table.ndim == 2:
            table = table[None]
        if table.ndim != 3 or table.shape[0] != batch or table.shape[1] < 1 \
                or table.shape[2] % 12:
            raise ValueError(f"samples: got shape {np.shape(samples)}, must be ({batch}, T, "
                             "2 K 6) with T >= 1")
        check_offset("offset_s", offset_s, period_s)
        self.set_name(name)
        self.batch = batch
        self.samples_per_tick = table.shape[2] // 12
        data = np.ascontiguousarray(table.transpose(1, 0, 2).reshape(table.shape[1], -1))
        data.setflags(write=False)
        self._data = data
        self._nan = np.full(data.shape[1], np.nan)
        self._imu = self.DeclareDiscreteState(data[0].copy())
        self._step = self.DeclareDiscreteState(np.ones(1))  # the next tick to load
        self.DeclarePeriodicDiscreteUpdateEvent(period_s, offset_s, self._update)
        self.DeclareStateOutputPort("imu", self._imu)

    @property
    def ticks(self) -> int:
        """Ticks in the table."""
        return len(self._data)

    def _update(self, context: Context, discrete_state: DiscreteValues) -> None:
        k = int(context.get_discrete_state(self._step).GetAtIndex(0))
        row = self._data[k] if k < len(self._data) else self._nan
        discrete_state.get_mutable_vector(self._imu).SetFromVector(row)
        discrete_state.get_mutable_vector(self._step).SetAtIndex(0, float(k + 1))
