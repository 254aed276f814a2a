"""Many simulated recordings in one diagram: the batch runner of the protocol and the sweeps.

:func:`simulate_batch` builds one diagram of N recordings of one shape
(``fesdiagram/builders/diagram.py`` ``make_batch_diagram``: every block steps the N instances
each tick, so pydrake's price per system and tick is paid once for all N), runs one Drake
Simulator to the longest recording's end, and splits the logger's rows into each recording's
log. Each recording's log is bit-identical to the same recording run alone (``run_to_end``):
every instance computes what its recording computes alone, and a recording that is shorter
than the batch ends where it would alone (the Simulator stops at its duration once, as the solo
run does, and its log keeps the samples taken by then), whatever the others still do.

The log is drained into one preallocated array after every slice of simulated time, so a batch
holds its logs once (about 11 MB per recording of 180 s) and nothing twice. :func:`batch_groups`
says which recordings can share a diagram (``fesdiagram/builders/batch_shape.py``) and cuts each
group into batches of at most a given size, nearly equal in length.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Hashable, Sequence
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np

from fesdiagram.builders.batch_shape import batch_shape
from fesdiagram.runs.batch_size import DEFAULT_BATCH
from fesdiagram.runs.core import PROGRESS_SLICE_S, make_simulator, stop_stimulator
from fesdiagram.scenario.run_setup import RunSetup
from fesdiagram.scenario.schema import Scenario
from systems.channels import CONTROL_PERIOD_S

T = TypeVar("T")


@dataclass
class SimulatedBatch:
    """The logs of one simulated batch, split on demand (:meth:`arrays`), so a caller that saves
    one recording at a time never holds more than the batch's logger rows and one log."""

    built: Any  # BuiltDiagram
    times: np.ndarray
    data: np.ndarray
    samples: list[int]
    """Each instance's number of samples (its own end)."""
    walls: list[float]
    """Wall time from the batch's start to each instance's end [s]."""

    @property
    def batch(self) -> int:
        return len(self.samples)

    def arrays(self, instance: int) -> dict[str, np.ndarray]:
        """The log's time series of ``instance`` (the keys of ``docs/logs.md``)."""
        from fesdiagram.builders.diagram import log_arrays

        n = self.samples[instance]
        return log_arrays(self.built, self.times[:n], self.data[:, :n], instance=instance)


def simulate_batch(
    scenarios: Sequence[Scenario],
    *,
    slice_s: float = PROGRESS_SLICE_S,
    on_slice: Callable[[float], None] | None = None,
) -> SimulatedBatch:
    """Build the batched diagram of ``scenarios`` (simulated recordings of one shape), simulate
    it until every recording has ended, stop the stimulator, and return the logs.

    slice_s: simulated seconds per ``AdvanceTo`` (each slice drains the logger). on_slice:
    called with the simulated time after each slice. Raises ``ValueError`` (from the builder)
    when the recordings do not share a shape."""
    from fesdiagram.builders.diagram import make_batch_diagram

    setup = RunSetup()
    built = make_batch_diagram(scenarios)
    simulator = make_simulator(scenarios[0], built.diagram, setup)
    context = simulator.get_mutable_context()
    durations = [float(setup.duration_of(s)) for s in scenarios]
    log = built.logger.FindMutableLog(context)
    capacity = int(math.ceil(max(durations) / CONTROL_PERIOD_S)) + 2
    data = np.empty((log.get_input_size(), capacity))
    times = np.empty(capacity)
    taken = 0
    ended: dict[float, tuple[int, float]] = {}
    start = time.perf_counter()
    try:
        simulator.Initialize()
        t = 0.0
        for end in sorted(set(durations)):
            while t < end - 1e-12:  # the same slices to ``end`` as a recording alone
                t = min(end, t + slice_s)
                simulator.AdvanceTo(t)
                taken = _drain(log, times, data, taken)
                if on_slice is not None:
                    on_slice(t)
            ended[end] = (taken, time.perf_counter() - start)
    finally:
        stop_stimulator(built.diagram)
    return SimulatedBatch(built, times, data, [ended[d][0] for d in durations],
                          [ended[d][1] for d in durations])


def _drain(log: Any, times: np.ndarray, data: np.ndarray, taken: int) -> int:
    """Move the logger's new samples into ``times``/``data`` from column ``taken``; clear it."""
    k = log.num_samples()
    if k:
        times[taken : taken + k] = log.sample_times()
        data[:, taken : taken + k] = log.data()
        log.Clear()
    return taken + k


def batch_groups(
    items: Sequence[T], shape: Callable[[T], Hashable], batch: int
) -> list[list[T]]:
    """``items`` grouped by ``shape`` (items whose shape is None alone), each group cut into
    ``ceil(len / batch)`` batches of nearly equal size, in order of first appearance; each
    batch keeps its items' order. ``batch = 1``: every item alone."""
    if batch < 1:
        raise ValueError(f"batch: got {batch}, must be >= 1")
    groups: dict[Hashable, list[T]] = {}
    for index, item in enumerate(items):
        key = shape(item)
        groups.setdefault(("alone", index) if key is None else ("shape", key), []).append(item)
    batches: list[list[T]] = []
    for group in groups.values():
        parts = math.ceil(len(group) / batch)
        size, extra = divmod(len(group), parts)
        first = 0
        for part in range(parts):
            last = first + size + (1 if part < extra else 0)
            batches.append(group[first:last])
            first = last
    return batches


__all__ = ["DEFAULT_BATCH", "SimulatedBatch", "batch_groups", "batch_shape", "simulate_batch"]
