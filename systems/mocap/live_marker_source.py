"""LiveMarkerSource: the newest frame of a live motion-capture client, sampled each period.

A client (LSL, Vicon DataStream, or C3D played in real time) receives frames in its own
background thread and keeps only the newest, behind a lock. This block's periodic latch asks
it for that frame without blocking (``client.latest()``), stores the frame and its arrival time
in discrete state, and computes the frame's age from the wall clock.

The latch is an *unrestricted* update event (as Drake's own message receivers, e.g.
``LcmSubscriberSystem``, store what arrived): at one instant Drake applies unrestricted updates
before discrete ones, so blocks whose discrete update shares the latch's time (the gait phase,
in a staged step: ``systems/control_stages.py``) already see the new frame. The same latch is
declared as a forced event, so a runner can prime the block before the first step
(``ExecuteForcedEvents``).

This block reads wall time (``time.monotonic()``) in its update, on purpose: the age of a
frame is a real-time quantity. It is meant for real-time runs only (hardware and paced demos);
replay and simulation use :class:`RecordingMarkerSource` or the simulated walker. If no new
frame arrives the markers stay the last frame and ``marker_age`` grows, which the safety
supervisor watches (stale after 0.05 s by default). Before the first frame the markers are NaN
and the age is infinite.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from pydrake.systems.framework import Context, LeafSystem, State

from systems.channels import CONTROL_PERIOD_S
from systems.control_stages import check_offset
from systems.markers import MARKER_PORT_SIZE


class MarkerClient(Protocol):
    """What a live source needs from a client: the newest frame, never blocking.

    ``latest()`` returns ``(markers (3M,) layout frame metres NaN = occluded, arrival)`` with
    ``arrival`` the ``time.monotonic()`` at which the frame arrived, or None before the first
    frame. Calling it must not consume the frame.
    """

    def latest(self) -> tuple[np.ndarray, float] | None: ...


@dataclass(frozen=True)
class LiveMarkerSourceParams:
    """period_s: update period [s] (control period, 10 ms). offset_s: when in each period the
    frame is latched [s] (the ``markers`` stage of ``systems/control_stages.py``; default 0)."""

    period_s: float = CONTROL_PERIOD_S
    offset_s: float = 0.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.period_s) and 0.0 < self.period_s <= 0.1):
            raise ValueError(f"period_s: got {self.period_s}, must be in (0, 0.1] s")
        check_offset("offset_s", self.offset_s, self.period_s)


class LiveMarkerSource(LeafSystem):
    """Samples a live marker client each period.

    Outputs (state-backed): ``markers`` (3M, m), ``marker_age`` (1, s: wall time since the
    frame arrived, at the last update; inf before the first frame), ``frame_arrival_s`` (1, s:
    ``time.monotonic()`` of that frame's arrival, NaN before the first frame; for latency logs).
    ``clock`` is the wall clock (tests inject a fake one).
    """

    def __init__(
        self,
        client: MarkerClient,
        params: LiveMarkerSourceParams = LiveMarkerSourceParams(),
        *,
        clock: Callable[[], float] = time.monotonic,
        name: str = "live_marker_source",
    ) -> None:
        super().__init__()
        self.set_name(name)
        self.params = params
        self._client = client
        self._clock = clock
        self._markers_index = self.DeclareDiscreteState(np.full(MARKER_PORT_SIZE, np.nan))
        self._age_index = self.DeclareDiscreteState(np.array([math.inf]))
        self._arrival_index = self.DeclareDiscreteState(np.array([math.nan]))
        self.DeclarePeriodicUnrestrictedUpdateEvent(params.period_s, params.offset_s, self._latch)
        self.DeclareForcedUnrestrictedUpdateEvent(self._latch)
        self.DeclareStateOutputPort("markers", self._markers_index)
        self.DeclareStateOutputPort("marker_age", self._age_index)
        self.DeclareStateOutputPort("frame_arrival_s", self._arrival_index)

    @property
    def client(self) -> MarkerClient:
        return self._client

    def _latch(self, context: Context, state: State) -> None:
        newest = self._client.latest()
        now = self._clock()  # read after latest(): now >= arrival, the age is never negative
        discrete_state = state.get_mutable_discrete_state()
        arrival = context.get_discrete_state(self._arrival_index).GetAtIndex(0)
        if newest is not None and newest[1] != arrival:
            frame, arrival = newest
            discrete_state.get_mutable_vector(self._markers_index).SetFromVector(frame)
            discrete_state.get_mutable_vector(self._arrival_index).SetAtIndex(0, arrival)
        if arrival == arrival:  # not NaN: a frame has arrived
            discrete_state.get_mutable_vector(self._age_index).SetAtIndex(0, now - arrival)
