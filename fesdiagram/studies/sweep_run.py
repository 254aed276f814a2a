"""Running a sweep's points: in the protocol's process pool, or on a Ray cluster.

Each point (``fesdiagram/studies/sweep.py``) is one simulated recording. The points of one batch
shape (one controller variant) go in batches of at most ``batch`` to one task each
(:func:`run_points_batch`, in a local worker process or a Ray task on any node:
``fesdiagram/runs/tasks.py``), which simulates them together in one batched diagram
(``fesdiagram/runs/batch.py``; each log is the one the point gives alone, :func:`run_point`),
reduces each log to the point's results (``analysis/run_outcomes.py``) and returns them, with
the log's bytes (compressed ``.npz``) when the driver keeps logs. The driver writes
everything (``<out>/runs/<run_id>.json``, ``<out>/logs/<run_id>.npz``), so logs land where the
driver asks whatever node ran them. Resumable: a point whose ``runs/<run_id>.json`` exists (and,
with ``keep_logs``, whose log is complete) is skipped. One failed run does not stop the others.
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
import time
import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fesdiagram.errors import UserInputError
from fesdiagram.studies.sweep import SweepPoint


@dataclass(frozen=True)
class PointResult:
    """What one point gave: ``status`` ``done``, ``skipped`` or ``failed``."""

    point: SweepPoint
    status: str
    values: dict[str, float] = field(default_factory=dict)
    timeline: dict[str, list[float]] = field(default_factory=dict)
    wall_s: float = 0.0
    simulated_s: float = 0.0
    error: str = ""
    log_bytes: bytes | None = None


def run_point(point: SweepPoint, keep_log: bool) -> PointResult:
    """Simulate one point and reduce its log (in a worker); never raises."""
    start = time.perf_counter()
    try:
        from fesdiagram.runs.simulate import simulate_arrays
        from fesdiagram.scenario.loading import load_scenario

        scenario = load_scenario(text=point.scenario_yaml, path=f"<sweep run {point.run_id}>")
        arrays, _ = simulate_arrays(scenario)
        return _reduce(point, scenario, arrays, keep_log, time.perf_counter() - start)
    except Exception as exc:  # noqa: BLE001 (report every failure, keep the others going)
        return _failed(point, exc, time.perf_counter() - start)


def run_points_batch(points: Sequence[SweepPoint], keep_log: bool) -> list[PointResult]:
    """Simulate points of one batch shape in one batched diagram (``fesdiagram/runs/batch.py``)
    and reduce each log (in a worker or a Ray task); never raises. Each point's log and results
    are those it gives alone (:func:`run_point`); a point whose scenario does not load fails
    alone, and if the batch itself fails each point is run alone."""
    if len(points) == 1:
        return [run_point(points[0], keep_log)]
    from fesdiagram.runs.batch import simulate_batch
    from fesdiagram.scenario.loading import load_scenario

    start = time.perf_counter()
    results: dict[str, PointResult] = {}
    loaded = []
    for point in points:
        try:
            loaded.append((point, load_scenario(text=point.scenario_yaml,
                                                path=f"<sweep run {point.run_id}>")))
        except Exception as exc:  # noqa: BLE001 (this point fails, the others go on)
            results[point.run_id] = _failed(point, exc, time.perf_counter() - start)
    try:
        batch = simulate_batch([scenario for _, scenario in loaded]) if loaded else None
    except Exception:  # noqa: BLE001 (run them one at a time: a bad one fails alone)
        return [results.get(p.run_id) or run_point(p, keep_log) for p in points]
    for i, (point, scenario) in enumerate(loaded):
        try:
            results[point.run_id] = _reduce(point, scenario, batch.arrays(i),  # type: ignore
                                            keep_log, batch.walls[i])  # type: ignore[union-attr]
        except Exception as exc:  # noqa: BLE001 (report every failure, keep the others going)
            results[point.run_id] = _failed(point, exc, time.perf_counter() - start)
    return [results[p.run_id] for p in points]


def _reduce(point: SweepPoint, scenario: Any, arrays: dict, keep_log: bool,
            wall_s: float) -> PointResult:
    """A simulated point's results (``analysis/run_outcomes.py``) from its log, with the log's
    bytes (compressed ``.npz``) when the driver keeps logs."""
    from fesdiagram.analysis.run_outcomes import run_outcomes
    from fesdiagram.logs import save
    from fesdiagram.runs.core import log_metadata

    with tempfile.TemporaryDirectory(prefix="fesdiagram-sweep-") as tmp:
        path = save(Path(tmp) / f"{point.run_id}.npz", arrays, operator_stop=True,
                    compress=keep_log, **log_metadata(scenario))
        outcomes = run_outcomes(path, leg=point.leg, c_min_mm=point.c_min_mm,
                                stimulated_only=point.stimulated_only)
        data = path.read_bytes() if keep_log else None
    return PointResult(point, "done", outcomes.values, outcomes.timeline, wall_s,
                       float(scenario.duration_s), log_bytes=data)


def _failed(point: SweepPoint, exc: BaseException, wall_s: float) -> PointResult:
    """The result of a point that raised ``exc``: its message (with where, unless bad input)."""
    detail = "".join(traceback.format_exception_only(type(exc), exc)).strip()
    if not isinstance(exc, UserInputError):
        detail += "\n" + "".join(traceback.format_tb(exc.__traceback__)[-3:])
    return PointResult(point, "failed", wall_s=wall_s, error=detail)


def result_path(out: Path, point: SweepPoint) -> Path:
    return out / "runs" / f"{point.run_id}.json"


def log_file(out: Path, point: SweepPoint) -> Path:
    return out / "logs" / f"{point.run_id}.npz"


def _write_atomic(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def store(out: Path, result: PointResult) -> None:
    """Write a finished point: its log first (when kept), then its result file (the marker
    that the point is done)."""
    if result.log_bytes is not None:
        _write_atomic(log_file(out, result.point), result.log_bytes)
    record = {"run_id": result.point.run_id, "participant": result.point.participant,
              "params": result.point.params, "controller": result.point.controller,
              "values": result.values, "timeline": result.timeline, "wall_s": result.wall_s,
              "simulated_s": result.simulated_s}
    _write_atomic(result_path(out, result.point), json.dumps(record, indent=1).encode())


def load_stored(out: Path, point: SweepPoint) -> PointResult:
    record = json.loads(result_path(out, point).read_text())
    return PointResult(point, "skipped", record["values"], record["timeline"],
                       record.get("wall_s", 0.0), record.get("simulated_s", 0.0))


def is_done(out: Path, point: SweepPoint, keep_logs: bool) -> bool:
    from fesdiagram.logs import is_complete

    if not result_path(out, point).is_file():
        return False
    return is_complete(log_file(out, point)) if keep_logs else True


Sink = Callable[[PointResult], None]


def _run_tasks(todo: Sequence[SweepPoint], keep_logs: bool, jobs: int, ray_address: str | None,
               batch: int, sink: Sink, bar: Any) -> None:
    """Every point of ``todo`` in batches of one shape (at most ``batch`` points each), one task
    per batch, on the process pool or on Ray; each result to ``sink`` as its batch completes."""
    from fesdiagram.runs.batch import batch_groups
    from fesdiagram.runs.batch_size import rounds, tasks_per_worker
    from fesdiagram.runs.tasks import task_runner

    batches = batch_groups(todo, lambda point: point.shape, batch)
    # many batches run in rounds, each on fresh workers (a finished diagram's memory is never
    # freed: fesdiagram/runs/batch_size.py); Ray replaces its own workers, so one round there
    parts = ([batches] if ray_address is not None
             else rounds(batches, min(jobs, len(batches)), batch))
    for part in parts:
        with task_runner(min(jobs, len(part)), ray_address) as runner:
            runner.recycle_after(tasks_per_worker(batch))
            handles = {runner.submit(run_points_batch, b, keep_logs): tuple(b) for b in part}
            for points, results, died in runner.results(handles):
                for i, point in enumerate(points):
                    sink(results[i] if results is not None else
                         PointResult(point, "failed", error=f"task died: {died}"))
                if bar is not None:
                    failed = sum(results is None or r.status == "failed"
                                 for r in results or points)
                    bar.set_postfix_str(f"{points[-1].label}" + (f" {failed} failed" if failed
                                                                 else " done"))
                    bar.update(len(points))


@dataclass(frozen=True)
class SweepRunResult:
    results: list[PointResult]
    wall_s: float

    def count(self, status: str) -> int:
        return sum(r.status == status for r in self.results)

    @property
    def failed(self) -> list[PointResult]:
        return [r for r in self.results if r.status == "failed"]


def run_points(
    points: Sequence[SweepPoint],
    out: str | Path,
    *,
    jobs: int | None = None,
    ray_address: str | None = None,
    keep_logs: bool = False,
    progress: bool = True,
    batch: int | None = None,
) -> SweepRunResult:
    """Run every point not yet done into ``out`` (process pool, or Ray with ``ray_address``
    ``auto``, ``HOST:PORT`` or ``local``); results in plan order. ``batch``: points per batched
    diagram (None: :data:`~fesdiagram.runs.batch_size.DEFAULT_BATCH`; 1: each point alone)."""
    from fesdiagram.runs.batch_size import DEFAULT_BATCH

    per_batch = DEFAULT_BATCH if batch is None else batch
    if per_batch < 1:
        raise UserInputError(f"--batch: got {per_batch}, must be >= 1")
    out_dir = Path(out)
    start = time.perf_counter()
    workers = jobs if jobs is not None else (os.cpu_count() or 1)
    if workers < 1:
        raise UserInputError(f"--jobs: got {workers}, must be >= 1")
    results: dict[str, PointResult] = {}
    todo: list[SweepPoint] = []
    for point in points:
        if is_done(out_dir, point, keep_logs):
            results[point.run_id] = load_stored(out_dir, point)
        else:
            todo.append(point)

    def sink(result: PointResult) -> None:
        if result.status == "done":
            store(out_dir, result)
            result = PointResult(result.point, "done", result.values, result.timeline,
                                 result.wall_s, result.simulated_s)  # drop the bytes
        results[result.point.run_id] = result

    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(points), initial=len(points) - len(todo), desc="sweep",
                   unit="run", file=sys.stderr)
    try:
        if todo:
            _run_tasks(todo, keep_logs, workers, ray_address, per_batch, sink, bar)
    finally:
        if bar is not None:
            bar.close()
    return SweepRunResult([results[p.run_id] for p in points], time.perf_counter() - start)
