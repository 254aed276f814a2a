"""The simulation runner: build the diagram of a scenario, simulate it, write one log.

``run_simulation(scenario, out)`` advances a Drake Simulator as fast as possible in slices of
simulated time, showing a tqdm bar with the simulated time and the real-time factor, then turns
the logger's samples into the keys of ``docs/logs.md`` and writes them with
:func:`fesdiagram.logs.save` (atomically: ``<name>.npz.tmp`` then rename, so an interrupted run
never leaves a file that looks complete). The log carries the resolved scenario
(``scenario_yaml``) and participant (``participant_yaml``); running that scenario again gives
the same log (every random stream is seeded from it).
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fesdiagram.participants import dump_participant
from fesdiagram.scenario import Scenario, resolved_participant
from fesdiagram.scenario_loading import dump_scenario

PROGRESS_SLICE_S: float = 0.5
"""Simulated seconds between progress-bar updates."""


@dataclass(frozen=True)
class RunResult:
    """What one run produced."""

    log_path: Path
    simulated_s: float
    wall_s: float

    @property
    def realtime_factor(self) -> float:
        """Simulated seconds per wall-clock second."""
        return self.simulated_s / self.wall_s if self.wall_s > 0 else math.inf


def simulate_arrays(
    scenario: Scenario, *, progress: bool = False, desc: str | None = None
) -> tuple[dict[str, np.ndarray], float]:
    """Build and simulate ``scenario``; return the log's time series and the wall time [s]."""
    from pydrake.systems.analysis import Simulator

    from fesdiagram.diagram import log_arrays, make_diagram

    built = make_diagram(scenario)
    simulator = Simulator(built.diagram)
    context = simulator.get_mutable_context()
    duration = float(scenario.duration_s)
    bar = _progress_bar(duration, desc or scenario.name, enabled=progress)
    start = time.perf_counter()
    try:
        simulator.Initialize()
        t = 0.0
        while t < duration - 1e-12:
            t = min(duration, t + PROGRESS_SLICE_S)
            simulator.AdvanceTo(t)
            if bar is not None:
                wall = time.perf_counter() - start
                bar.set_postfix_str(
                    f"{t / wall if wall > 0 else 0.0:.0f}x real time", refresh=False
                )
                bar.update(round(t - bar.n, 6))  # redraws at most every mininterval
    finally:
        wall = time.perf_counter() - start
        if bar is not None:
            bar.close()
        _stop_stimulator(built.diagram)
    log = built.logger.FindLog(context)
    arrays = log_arrays(built, log.sample_times().copy(), log.data().copy())
    return arrays, wall


def _stop_stimulator(diagram: Any) -> None:
    """Switch the station's stimulator off (recording backend: bookkeeping only)."""
    try:
        sink = diagram.GetSubsystemByName("station").GetSubsystemByName("stimulator_sink")
    except Exception:  # a station without a sink of that name
        return
    stop = getattr(sink, "stop", None)
    if callable(stop):
        stop()


def _progress_bar(total: float, desc: str, *, enabled: bool) -> Any:
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(
        total=total,
        desc=desc,
        unit="s sim",
        bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.1f}/{total:.1f} s simulated "
        "[{elapsed}<{remaining}{postfix}]",
        file=sys.stderr,
        leave=True,
        mininterval=0.2,
    )


def run_simulation(
    scenario: Scenario, out: str | Path, *, progress: bool = False, desc: str | None = None
) -> RunResult:
    """Simulate ``scenario`` and write its log to ``out`` (a ``.npz`` path); return the result."""
    from fesdiagram import logs

    arrays, wall = simulate_arrays(scenario, progress=progress, desc=desc)
    path = logs.save(
        out,
        arrays,
        scenario_yaml=dump_scenario(scenario),
        participant_yaml=dump_participant(resolved_participant(scenario)),
    )
    return RunResult(path, float(scenario.duration_s), wall)
