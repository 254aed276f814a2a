"""The simulation runner: build the diagram of a scenario, simulate it, write one log.

``run_simulation(scenario, out)`` advances a Drake Simulator as fast as possible in slices of
simulated time, showing a tqdm bar with the simulated time and the real-time factor, then writes
the keys of ``docs/logs.md`` with :func:`fesdiagram.logs.save` (atomically: ``<name>.npz.tmp``
then rename, so an interrupted run never leaves a file that looks complete). The log carries the
resolved scenario (``scenario_yaml``) and participant (``participant_yaml``); running that
scenario again gives the same log (every random stream is seeded from it). The steps shared
with replay and the real-time run are in ``fesdiagram/runs/core.py``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from fesdiagram.runs.core import PROGRESS_SLICE_S, RunResult, run_to_end, save_run
from fesdiagram.scenario.schema import Scenario

__all__ = ["PROGRESS_SLICE_S", "RunResult", "run_simulation", "simulate_arrays"]


def simulate_arrays(
    scenario: Scenario, *, progress: bool = False, desc: str | None = None, meshcat: Any = None
) -> tuple[dict[str, np.ndarray], float]:
    """Build and simulate ``scenario``; return the log's time series and the wall time [s].
    ``meshcat``: draw the walk live, paced to real time (``run_core.run_to_end``)."""
    return run_to_end(
        scenario, slice_s=PROGRESS_SLICE_S, progress=progress, desc=desc, meshcat=meshcat
    )


def run_simulation(
    scenario: Scenario,
    out: str | Path,
    *,
    progress: bool = False,
    desc: str | None = None,
    meshcat: Any = None,
) -> RunResult:
    """Simulate ``scenario`` and write its log to ``out`` (a ``.npz`` path); return the result."""
    arrays, wall = simulate_arrays(scenario, progress=progress, desc=desc, meshcat=meshcat)
    path = save_run(out, scenario, arrays)
    return RunResult(path, float(scenario.duration_s), wall)
