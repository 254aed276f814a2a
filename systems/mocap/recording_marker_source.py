"""RecordingMarkerSource: plays a marker recording at the control rate, as fast as possible.

The recording is resampled once, at construction, onto the block's period. The periodic update
indexes that array by a step counter kept in discrete state, so the block has no hidden Python
cursor: a context copied or reset replays exactly. Timing: the events at ``t = n * period``
(estimators, controllers, loggers) see the recording sample taken at ``t = n * period`` (the
initial state holds sample 0 and the update at ``n * period`` loads sample ``n + 1``).

After the last sample the markers are NaN and ``marker_age`` grows (time since the last sample),
so the safety supervisor treats the end of a recording like a lost camera stream.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import Context, DiscreteValues, LeafSystem

from systems.channels import CONTROL_PERIOD_S
from systems.control_stages import check_offset
from systems.markers import MARKER_PORT_SIZE
from systems.mocap.c3d_recording import MarkerRecording


@dataclass(frozen=True)
class RecordingMarkerSourceParams:
    """period_s: update and output period [s] (control period, 10 ms).
    offset_s: when in each period the next sample is loaded [s] (default 0, the delivery
    instant: the block preloads sample k + 1 there, so every stage of step k + 1, staged or not
    (``systems/control_stages.py``), sees the sample of its own time).
    max_gap_fill_frames: gaps of at most this many recorded frames are bridged linearly when
    resampling (default 1; 0 = never bridge)."""

    period_s: float = CONTROL_PERIOD_S
    offset_s: float = 0.0
    max_gap_fill_frames: int = 1

    def __post_init__(self) -> None:
        if not (math.isfinite(self.period_s) and 0.0 < self.period_s <= 0.1):
            raise ValueError(f"period_s: got {self.period_s}, must be in (0, 0.1] s")
        if not (isinstance(self.max_gap_fill_frames, int) and 0 <= self.max_gap_fill_frames <= 5):
            raise ValueError(
                f"max_gap_fill_frames: got {self.max_gap_fill_frames}, must be an int in [0, 5]"
            )
        check_offset("offset_s", self.offset_s, self.period_s)


class RecordingMarkerSource(LeafSystem):
    """Markers from a :class:`MarkerRecording`, one resampled frame per period.

    Outputs (state-backed): ``markers`` (3M, m, layout frame, NaN = gap or after the end),
    ``marker_age`` (1, s: 0 while the recording plays, time since its last sample after it).
    Attribute ``recording``: the resampled recording the block plays (t, label map, events).
    """

    def __init__(
        self,
        recording: MarkerRecording,
        params: RecordingMarkerSourceParams = RecordingMarkerSourceParams(),
        *,
        name: str = "recording_marker_source",
    ) -> None:
        super().__init__()
        self.set_name(name)
        self.params = params
        if recording.num_frames == 0:
            raise ValueError(f"recording: {recording.source} has no frames")
        self.recording = recording.resampled(
            params.period_s, max_gap_fill_frames=params.max_gap_fill_frames
        )
        data = np.ascontiguousarray(self.recording.markers, dtype=float)
        data.setflags(write=False)  # constant table, indexed by the state counter
        self._data = data
        self._num = len(data)
        self._period = params.period_s
        self._t_last = float(self.recording.t[-1])
        self._nan = np.full(MARKER_PORT_SIZE, np.nan)

        self._markers_index = self.DeclareDiscreteState(data[0].copy())
        self._age_index = self.DeclareDiscreteState(np.zeros(1))
        self._step_index = self.DeclareDiscreteState(np.ones(1))  # next sample to load
        self.DeclarePeriodicDiscreteUpdateEvent(params.period_s, params.offset_s, self._update)
        self.DeclareStateOutputPort("markers", self._markers_index)
        self.DeclareStateOutputPort("marker_age", self._age_index)

    @property
    def duration_s(self) -> float:
        """Time of the last resampled sample [s]."""
        return self._t_last

    def _update(self, context: Context, discrete_state: DiscreteValues) -> None:
        k = int(context.get_discrete_state(self._step_index).GetAtIndex(0))
        if k < self._num:
            discrete_state.get_mutable_vector(self._markers_index).SetFromVector(self._data[k])
        else:
            if k == self._num:
                discrete_state.get_mutable_vector(self._markers_index).SetFromVector(self._nan)
            # the update at t loads what is shown after t, i.e. the sample for t + period
            age = context.get_time() + self._period - self._t_last
            discrete_state.get_mutable_vector(self._age_index).SetAtIndex(0, age)
        discrete_state.get_mutable_vector(self._step_index).SetAtIndex(0, float(k + 1))
