"""The run core: what every runner (simulation, replay, real time) does the same way.

Build the scenario's diagram (``fesdiagram/builders/diagram.py``), run a Drake ``Simulator`` on it,
turn the logger's samples into the keys of ``docs/logs.md``, stop the stimulator, and write the log
with the resolved scenario and participant. :func:`run_to_end` does it for the runners that
advance as fast as possible (``fesdiagram simulate``, ``fesdiagram replay``); the real-time
runner (``fesdiagram/runs/realtime/runner.py``) paces the same Simulator step by step and shares
:func:`stop_stimulator`, :func:`log_metadata` and the operator stop of the log.

Whatever ends a run, the runner sets ``Fault.OPERATOR_STOP`` on the log's last sample (the end
of the run, Ctrl-C, SIGTERM, an exception): after that sample the stimulator was switched off.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from fesdiagram.scenario.loading import dump_scenario
from fesdiagram.scenario.participants import dump_participant
from fesdiagram.scenario.run_setup import RunSetup
from fesdiagram.scenario.schema import C3dReplay, Scenario, resolved_participant

if TYPE_CHECKING:
    from fesdiagram.builders.geometry import SessionGeometry

PROGRESS_SLICE_S: float = 0.5
"""Simulated seconds between progress-bar updates."""
LIVE_VIEW_REALTIME_RATE: float = 1.0
"""Simulated seconds per wall-clock second while Meshcat shows a run (real time)."""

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


def stop_stimulator(diagram: Any, *, close: bool = False) -> None:
    """Switch the station's stimulator off: its backend's ``stop()`` (every channel to 0; for a
    RehaMove3 an all-off update then Ml_stop), then with ``close`` its ``close()``. Each is
    tried even when the other fails, errors go to stderr: this runs in every runner's cleanup,
    whatever ended the run, and must not hide why it ended. A station without a stimulator
    sink: nothing to stop."""
    try:
        sink = diagram.GetSubsystemByName("station").GetSubsystemByName("stimulator_sink")
    except Exception:  # a station without a sink of that name
        return
    backend = getattr(sink, "backend", None)
    if backend is None:
        return
    actions = (backend.stop, backend.close) if close else (backend.stop,)
    for action in actions:
        try:
            action()
        except Exception as exc:  # noqa: BLE001 - keep cleaning up
            print(f"stimulator cleanup: {exc!r}", file=sys.stderr)


def make_simulator(scenario: Scenario, diagram: Any, setup: RunSetup | None = None) -> Any:
    """A Drake ``Simulator`` of ``diagram`` with the scenario's ``simulator`` settings
    (``ApplySimulatorConfig``; not yet initialised); ``setup``: the run's (its station)."""
    from pydrake.systems.analysis import ApplySimulatorConfig, Simulator

    config = scenario.simulator.to_drake()
    station = (setup or RunSetup()).station_of(scenario)
    if isinstance(station, C3dReplay) and station.realtime and not config.target_realtime_rate:
        config.target_realtime_rate = 1.0  # ``realtime: true``: shorthand for a rate of 1
    simulator = Simulator(diagram)
    ApplySimulatorConfig(config, simulator)
    return simulator


def log_metadata(scenario: Scenario, setup: RunSetup | None = None) -> dict[str, str]:
    """The log's ``scenario_yaml`` (the scenario as the run of ``setup`` ran it) and
    ``participant_yaml`` (keyword arguments of :func:`fesdiagram.logs.save` and
    :class:`fesdiagram.logs.LogWriter`)."""
    return {
        "scenario_yaml": dump_scenario(scenario, setup),
        "participant_yaml": dump_participant(resolved_participant(scenario)),
    }


def run_to_end(
    scenario: Scenario,
    *,
    setup: RunSetup | None = None,
    geometry: SessionGeometry | None = None,
    slice_s: float | None = PROGRESS_SLICE_S,
    progress: bool = False,
    desc: str | None = None,
    meshcat: Any = None,
) -> tuple[dict[str, np.ndarray], float]:
    """Build ``scenario``'s diagram, simulate it to ``duration_s``, stop the stimulator, and
    return the log's time series and the wall time [s].

    setup: what the run sets beside the scenario (its station, length, name, stages:
    ``fesdiagram/scenario/run_setup.py``); None = the scenario's own.
    geometry: see ``fesdiagram/builders/diagram.py``. slice_s: simulated seconds per
    ``AdvanceTo`` (the progress bar's updates); None = one ``AdvanceTo`` to the end. The
    Simulator's settings are the scenario's ``simulator`` section (:func:`make_simulator`).
    meshcat: draw the walk into this ``pydrake.geometry.Meshcat`` while it runs, paced to real
    time (the Simulator's target real-time rate 1: a person watches it; ``docs/view.md``)."""
    from fesdiagram.builders.diagram import log_arrays, make_diagram

    setup = setup if setup is not None else RunSetup()
    built = make_diagram(scenario, setup=setup, geometry=geometry, meshcat=meshcat)
    simulator = make_simulator(scenario, built.diagram, setup)
    if meshcat is not None:
        simulator.set_target_realtime_rate(LIVE_VIEW_REALTIME_RATE)
    context = simulator.get_mutable_context()
    duration = setup.duration_of(scenario)
    bar = _progress_bar(duration, desc or setup.name_of(scenario), enabled=progress)
    on_slice = _bar_updater(bar)
    start = time.perf_counter()
    try:
        simulator.Initialize()
        t = 0.0
        while t < duration - 1e-12:
            t = min(duration, t + slice_s) if slice_s else duration
            simulator.AdvanceTo(t)
            on_slice(t, time.perf_counter() - start)
    finally:
        wall = time.perf_counter() - start
        if bar is not None:
            bar.close()
        stop_stimulator(built.diagram)
    log = built.logger.FindLog(context)
    return log_arrays(built, log.sample_times().copy(), log.data().copy()), wall


def save_run(
    out: str | Path,
    scenario: Scenario,
    arrays: Mapping[str, np.ndarray],
    *,
    setup: RunSetup | None = None,
    extra: Mapping[str, Any] | None = None,
) -> Path:
    """Write a finished run's log (atomically), the runner's stop on its last sample; the log's
    scenario is ``scenario`` as the run of ``setup`` ran it."""
    from fesdiagram import logs

    return logs.save(out, arrays, extra=extra, operator_stop=True,
                     **log_metadata(scenario, setup))


def _bar_updater(bar: Any) -> Callable[[float, float], None]:
    if bar is None:
        return lambda t, wall: None

    def update(t: float, wall: float) -> None:
        bar.set_postfix_str(f"{t / wall if wall > 0 else 0.0:.0f}x real time", refresh=False)
        bar.update(round(t - bar.n, 6))  # redraws at most every mininterval

    return update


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
