"""The whole protocol: participants x the 18 protocol scenarios, in parallel processes.

Each run is one scenario file of ``scenarios/protocol/`` with ``--participant`` applied and
``duration_s`` scaled; it writes ``<out>/<participant>/<scenario>.npz``. Runs go to the process
pool of ``fesdiagram/runs/pool.py`` (``forkserver`` context where available, else ``spawn``;
each worker builds its own diagram, nothing Drake crosses a process boundary). Resumable: a run
whose log :func:`fesdiagram.logs.is_complete` is skipped. One failed run does not stop the
others: its error is collected and reported at the end.

Every scenario is loaded and validated for every participant first, so a bad file stops the
protocol before anything runs (exit code 2), not half-way through. Validating a simulated walker
fits its swing to the participant's targets at each speed and slope (0.4-2 s per participant,
speed and slope: 36 fits for the default cohort, unless the swing-fit cache on disk has them),
so the validation runs in the pool too, one task per participant and walking speed (the fits
one speed needs: level ground, then each slope from it; :func:`validation_groups`), and each
participant's fits go with that participant's runs (:func:`run_one`): no worker fits again what
another fitted, and the fit is deterministic (same inputs, same fit, same log wherever it was
made). The runs are then handed to the pool longest first (:func:`expected_cost`), so the last
ones to finish are short and no core waits long for the other at the end; the outcomes are
reported in protocol order.
"""

from __future__ import annotations

import os
import sys
import time
import traceback
from collections.abc import Hashable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fesdiagram.errors import UserInputError
from fesdiagram.scenario.loading import load_scenario
from fesdiagram.scenario.participants import resolve_participants
from fesdiagram.scenario.schema import protocol_files


@dataclass(frozen=True)
class RunSpec:
    """One recording of the protocol."""

    participant: str
    scenario_path: Path
    out_path: Path
    duration_scale: float

    @property
    def label(self) -> str:
        return f"{Path(self.participant).stem}/{self.scenario_path.stem}"


@dataclass(frozen=True)
class RunOutcome:
    """What happened to one run: ``status`` is ``done``, ``skipped`` or ``failed``."""

    spec: RunSpec
    status: str
    wall_s: float = 0.0
    simulated_s: float = 0.0
    error: str = ""


@dataclass(frozen=True)
class ProtocolResult:
    """All outcomes, in protocol order."""

    outcomes: list[RunOutcome]
    wall_s: float

    @property
    def failed(self) -> list[RunOutcome]:
        return [o for o in self.outcomes if o.status == "failed"]

    def count(self, status: str) -> int:
        return sum(o.status == status for o in self.outcomes)


def _people(participants: Sequence[str] | None) -> list[str]:
    """Names, files and folders of participants (``--participants``) -> one entry each."""
    return resolve_participants(participants)


def plan_runs(
    out: Path,
    participants: Sequence[str] | None = None,
    *,
    duration_scale: float = 1.0,
    scenarios: Sequence[Path] | None = None,
    validate: bool = True,
) -> list[RunSpec]:
    """Every run of the protocol. With ``validate`` (default) each scenario is loaded and
    validated for each participant here, in this process (raises :class:`UserInputError` before
    anything runs); :func:`run_protocol` validates in its pool instead (``validate=False``)."""
    people = _people(participants)
    files = list(scenarios) if scenarios is not None else protocol_files()
    specs: list[RunSpec] = []
    for person in people:
        if validate:
            error = validate_participant_runs(person, files, duration_scale)[0]
            if error is not None:
                raise UserInputError(error)
        for file in files:
            name = Path(file).stem
            folder = out / Path(person).stem  # a participant given as a file: its file name
            specs.append(RunSpec(person, Path(file), folder / f"{name}.npz", duration_scale))
    return specs


def validate_participant_runs(
    participant: str, files: Sequence[Path], duration_scale: float
) -> tuple[str | None, dict[tuple, object]]:
    """Load and validate every scenario file for one participant (in a worker process, or
    here); ``(the first bad-input message or None, the swing fits this process holds)``.

    Bad input comes back as its message (the :class:`UserInputError` text, naming file, field,
    value and range), so the parent raises it as the same error, in protocol order."""
    _, error, fits, _ = validate_files(participant, files, duration_scale)
    return error, fits


def validate_files(
    participant: str, files: Sequence[Path], duration_scale: float
) -> tuple[int | None, str | None, dict[tuple, object], list[Hashable]]:
    """:func:`validate_participant_runs` that also says where and what: ``(index in files of
    the first bad one or None, its message or None, the swing fits this process holds, each
    file's batch shape)`` (``fesdiagram/builders/batch_shape.py``: which recordings can share a
    batched diagram; None for one that cannot)."""
    from fesdiagram.runs.batch import batch_shape
    from systems.plant.swing_calibration import fit_cache

    shapes: list[Hashable] = []
    for index, file in enumerate(files):
        try:
            scenario = load_scenario(file, participant=participant,
                                     duration_scale=duration_scale)
        except UserInputError as exc:
            return index, str(exc), {}, []
        shapes.append(batch_shape(scenario))
    return None, None, fit_cache(), shapes


def _scenario_fields(file: Path) -> dict[str, Any]:
    """The top-level fields of a scenario file as written ({} when it cannot be read: its
    validation then reports why)."""
    from fesdiagram.yaml_reading import parse_yaml

    try:
        tree = parse_yaml(Path(file).read_text(), what=str(file))
    except (OSError, UserInputError):
        return {}
    return tree if isinstance(tree, dict) else {}


def validation_groups(files: Sequence[Path]) -> list[list[int]]:
    """Indices into ``files`` grouped by walking speed (``speed_m_s``; a file that does not set
    it, or cannot be read, is a group of its own), groups in the order of their first file.

    One validation task per participant and group: the swing fits of one speed (level ground,
    and each slope, blended from it) are made by one task, so none is made twice, and a
    participant's validation is split over as many cores as the protocol has speeds."""
    groups: dict[Any, list[int]] = {}
    for index, file in enumerate(files):
        speed = _scenario_fields(file).get("speed_m_s")
        key = ("speed", float(speed)) if isinstance(speed, int | float) else ("file", index)
        groups.setdefault(key, []).append(index)
    return list(groups.values())


CONDITION_COST: dict[str, float] = {"fes_off": 0.55, "fd": 0.82, "ol_cl": 1.0}
"""Simulation cost per simulated second of each condition relative to ``ol_cl`` (measured on one
core: 113, 170 and 207 us per 10 ms tick; issue 15). Only orders the runs (longest first)."""


def expected_cost(file: Path, duration_scale: float) -> float:
    """Relative simulation cost of one run of ``file``: its duration x :data:`CONDITION_COST`
    (a file that cannot be read counts as 180 s of ``ol_cl``; it fails at once anyway)."""
    fields = _scenario_fields(file)
    duration = fields.get("duration_s", 180.0)
    if not isinstance(duration, int | float):
        duration = 180.0
    return float(duration) * duration_scale * CONDITION_COST.get(
        str(fields.get("condition", "ol_cl")), 1.0
    )


def run_one(spec: RunSpec, fits: dict[tuple, object] | None = None) -> RunOutcome:
    """Run one recording (in a worker process); never raises. ``fits``: swing fits made while
    validating (:func:`validate_participant_runs`), added to this process's cache first."""
    start = time.perf_counter()
    try:
        from fesdiagram.runs.simulate import run_simulation
        from systems.plant.swing_calibration import seed_fit_cache

        if fits:
            seed_fit_cache(fits)  # type: ignore[arg-type]

        scenario = load_scenario(
            spec.scenario_path, participant=spec.participant, duration_scale=spec.duration_scale
        )
        spec.out_path.parent.mkdir(parents=True, exist_ok=True)
        result = run_simulation(scenario, spec.out_path, progress=False)
        return RunOutcome(spec, "done", time.perf_counter() - start, result.simulated_s)
    except Exception as exc:  # noqa: BLE001 (report every failure, keep the others going)
        return _failed(spec, exc, time.perf_counter() - start)


def _failed(spec: RunSpec, exc: BaseException, wall_s: float) -> RunOutcome:
    """The outcome of a run that raised ``exc``: its message (with where, unless bad input)."""
    detail = "".join(traceback.format_exception_only(type(exc), exc)).strip()
    if not isinstance(exc, UserInputError):
        detail += "\n" + "".join(traceback.format_tb(exc.__traceback__)[-3:])
    return RunOutcome(spec, "failed", wall_s, error=detail)


def run_batch(
    specs: Sequence[RunSpec], fits: dict[tuple, object] | None = None
) -> list[RunOutcome]:
    """Run recordings of one batch shape in one batched diagram (in a worker process or a Ray
    task; ``fesdiagram/runs/batch.py``); never raises. Each log is the one the recording gives
    alone (:func:`run_one`). A recording whose scenario does not load fails alone; if the batch
    itself fails, each recording is run alone, so one bad recording never takes others with it.
    ``fits``: swing fits made while validating, added to this process's cache first."""
    if len(specs) == 1:
        return [run_one(specs[0], fits)]
    from fesdiagram.runs.batch import simulate_batch
    from fesdiagram.runs.core import save_run
    from systems.plant.swing_calibration import seed_fit_cache

    start = time.perf_counter()
    if fits:
        seed_fit_cache(fits)  # type: ignore[arg-type]
    outcomes: dict[RunSpec, RunOutcome] = {}
    loaded: list[tuple[RunSpec, Any]] = []
    for spec in specs:
        try:
            loaded.append((spec, load_scenario(spec.scenario_path, participant=spec.participant,
                                               duration_scale=spec.duration_scale)))
        except Exception as exc:  # noqa: BLE001 (this recording fails, the others go on)
            outcomes[spec] = _failed(spec, exc, time.perf_counter() - start)
    try:
        batch = simulate_batch([scenario for _, scenario in loaded]) if loaded else None
    except Exception:  # noqa: BLE001 (run them one at a time: a bad one fails alone)
        return [outcomes.get(spec) or run_one(spec, fits) for spec in specs]
    for i, (spec, scenario) in enumerate(loaded):
        try:
            spec.out_path.parent.mkdir(parents=True, exist_ok=True)
            save_run(spec.out_path, scenario, batch.arrays(i))  # type: ignore[union-attr]
            outcomes[spec] = RunOutcome(spec, "done", batch.walls[i],  # type: ignore[union-attr]
                                        float(scenario.duration_s))
        except Exception as exc:  # noqa: BLE001 (report every failure, keep the others going)
            outcomes[spec] = _failed(spec, exc, time.perf_counter() - start)
    return [outcomes[spec] for spec in specs]


def run_protocol(
    out: str | Path,
    participants: Sequence[str] | None = None,
    *,
    jobs: int | None = None,
    duration_scale: float = 1.0,
    scenarios: Sequence[Path] | None = None,
    progress: bool = True,
    batch: int | None = None,
    ray_address: str | None = None,
) -> ProtocolResult:
    """Run the protocol into ``out``; skip complete logs; collect failures.

    batch: recordings per batched diagram (None: :data:`~fesdiagram.runs.batch.DEFAULT_BATCH`;
    1: each recording alone). ray_address: run the tasks on Ray (``auto``, ``HOST:PORT`` or
    ``local``; the output folder must be one every node writes to) instead of the process pool.

    Long: the protocol's schedule in one place: validation tasks first (the first bad input in
    protocol order stops it), then the batches of each shape, longest first, as tasks.
    """
    from fesdiagram.logs import is_complete
    from fesdiagram.runs.batch import DEFAULT_BATCH, batch_groups
    from fesdiagram.runs.batch_size import rounds, tasks_per_worker
    from fesdiagram.runs.tasks import task_runner

    out_dir = Path(out)
    start = time.perf_counter()
    workers = jobs if jobs is not None else (os.cpu_count() or 1)
    if workers < 1:
        raise UserInputError(f"--jobs: got {workers}, must be >= 1")
    per_batch = DEFAULT_BATCH if batch is None else batch
    if per_batch < 1:
        raise UserInputError(f"--batch: got {per_batch}, must be >= 1")
    people = _people(participants)
    files = list(scenarios) if scenarios is not None else protocol_files()
    specs = plan_runs(out_dir, people, duration_scale=duration_scale, scenarios=files,
                      validate=False)
    outcomes: dict[RunSpec, RunOutcome] = {}
    todo: list[RunSpec] = []
    for spec in specs:
        if is_complete(spec.out_path):
            outcomes[spec] = RunOutcome(spec, "skipped")
        else:
            todo.append(spec)

    groups = validation_groups(files)
    runner_jobs = min(workers, max(len(todo), len(people) * len(groups)))
    with task_runner(runner_jobs, ray_address) as runner:
        # Validate every participant's runs in the pool before anything runs, one task per
        # participant and speed; the first bad input in protocol order stops the protocol
        # (exit code 2), as when validated here. The tasks also say each recording's shape.
        checks = {
            runner.submit(validate_files, person, [files[i] for i in group], duration_scale):
            (person, tuple(group))
            for person in people for group in groups
        }
        fits: dict[str, dict[tuple, object]] = {person: {} for person in people}
        shapes: dict[tuple[str, Path], Hashable] = {}
        first_bad: tuple[int, int, str] | None = None  # (participant, file index, message)
        for (person, group), result, died in runner.results(checks):
            if result is None:
                raise RuntimeError(f"protocol: a validation task died: {died}")
            bad, error, made, found = result
            if bad is not None and error is not None:
                where = (people.index(person), group[bad], error)
                first_bad = where if first_bad is None else min(first_bad, where)
            fits[person].update(made)
            # (a bad file's task stops at it and reports no shapes: the protocol stops anyway)
            shapes.update({(person, Path(files[i])): shape
                           for i, shape in zip(group, found, strict=False)})
        if first_bad is not None:
            raise UserInputError(first_bad[2])
        cost = {Path(f): expected_cost(Path(f), 1.0) for f in files}  # each file read once
        batches = batch_groups(
            todo, lambda spec: shapes.get((spec.participant, spec.scenario_path)), per_batch
        )
        batches.sort(key=lambda b: -sum(cost[s.scenario_path] * s.duration_scale for s in b))
        # longest first (stable: equal costs stay in protocol order); many of them run in
        # rounds, each on fresh workers (a finished diagram's memory is never freed)
        # (Ray replaces its own workers: one round on the one instance)
        runner.recycle_after(tasks_per_worker(per_batch))
        parts = [batches] if runner.recycles_workers else rounds(batches, runner_jobs, per_batch)
        bar = _progress(progress, specs, todo)
        if len(parts) == 1:
            try:
                _run_batches(runner, parts[0], fits, outcomes, bar)
            finally:
                _close(bar)
    if len(parts) > 1:
        try:
            for part in parts:
                with task_runner(min(workers, len(part)), ray_address) as runner:
                    _run_batches(runner, part, fits, outcomes, bar)
        finally:
            _close(bar)
    ordered = [outcomes[spec] for spec in specs]
    return ProtocolResult(ordered, time.perf_counter() - start)


def _progress(progress: bool, specs: Sequence[RunSpec], todo: Sequence[RunSpec]) -> Any:
    """The protocol's progress bar (tqdm, counting recordings), or None."""
    if not progress:
        return None
    from tqdm import tqdm

    return tqdm(total=len(specs), initial=len(specs) - len(todo), desc="protocol", unit="run",
                file=sys.stderr)


def _close(bar: Any) -> None:
    if bar is not None:
        bar.close()


def _run_batches(runner: Any, batches: list[list[RunSpec]], fits: dict[str, dict[tuple, object]],
                 outcomes: dict[RunSpec, RunOutcome], bar: Any) -> None:
    """Every batch as one task of ``runner``; each recording's outcome into ``outcomes`` as its
    batch completes, the progress ``bar`` (or None) counting recordings."""
    handles = {runner.submit(run_batch, b, _fits_of(fits, b)): tuple(b) for b in batches}
    for done, result, died in runner.results(handles):
        for i, spec in enumerate(done):
            outcomes[spec] = (result[i] if result is not None else
                              RunOutcome(spec, "failed", error=f"worker died: {died}"))
        if bar is not None:
            failed = sum(outcomes[spec].status == "failed" for spec in done)
            bar.set_postfix_str(f"{done[-1].label}" + (f" {failed} failed" if failed
                                                       else " done"))
            bar.update(len(done))


def _fits_of(fits: dict[str, dict[tuple, object]], specs: Sequence[RunSpec]) -> dict:
    """The swing fits of the participants of ``specs``, in one dict (keys are the fits' own)."""
    merged: dict[tuple, object] = {}
    for person in dict.fromkeys(spec.participant for spec in specs):
        merged.update(fits[person])
    return merged
