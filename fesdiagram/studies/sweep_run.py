"""Running a sweep's points: in the protocol's process pool, or on a Ray cluster.

Each point (``fesdiagram/studies/sweep.py``) is one simulated recording, run by :func:`run_point`
in a worker (a local process, or a Ray task on any node): it loads the point's resolved scenario,
simulates it, reduces the log to the point's results (``analysis/run_outcomes.py``) and returns
them, with the log's bytes (compressed ``.npz``) when the driver keeps logs. The driver writes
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
        from fesdiagram.analysis.run_outcomes import run_outcomes
        from fesdiagram.logs import save
        from fesdiagram.runs.core import log_metadata
        from fesdiagram.runs.simulate import simulate_arrays
        from fesdiagram.scenario.loading import load_scenario

        scenario = load_scenario(text=point.scenario_yaml, path=f"<sweep run {point.run_id}>")
        arrays, _ = simulate_arrays(scenario)
        with tempfile.TemporaryDirectory(prefix="fesdiagram-sweep-") as tmp:
            path = save(Path(tmp) / f"{point.run_id}.npz", arrays, operator_stop=True,
                        compress=keep_log, **log_metadata(scenario))
            outcomes = run_outcomes(path, leg=point.leg, c_min_mm=point.c_min_mm,
                                    stimulated_only=point.stimulated_only)
            data = path.read_bytes() if keep_log else None
        return PointResult(point, "done", outcomes.values, outcomes.timeline,
                           time.perf_counter() - start, float(scenario.duration_s),
                           log_bytes=data)
    except Exception as exc:  # noqa: BLE001 (report every failure, keep the others going)
        detail = "".join(traceback.format_exception_only(type(exc), exc)).strip()
        if not isinstance(exc, UserInputError):
            detail += "\n" + "".join(traceback.format_tb(exc.__traceback__)[-3:])
        return PointResult(point, "failed", wall_s=time.perf_counter() - start, error=detail)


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


def _run_local(todo: Sequence[SweepPoint], keep_logs: bool, jobs: int, sink: Sink,
               bar: Any) -> None:
    from fesdiagram.runs.pool import drain, worker_pool

    with worker_pool(min(jobs, len(todo))) as pool:
        futures = {pool.submit(run_point, point, keep_logs): point for point in todo}
        for point, result, died in drain(futures, bar):
            sink(result if result is not None
                 else PointResult(point, "failed", error=f"worker died: {died}"))


def _ray_init(address: str, jobs: int) -> Any:
    try:
        import ray
    except ImportError:
        raise UserInputError(
            "--ray: Ray is not installed; install the cluster extra: "
            "pip install 'fesdiagram[cluster]'"
        ) from None
    from fesdiagram.runs.pool import WORKER_THREAD_ENV

    runtime_env = {"env_vars": dict(WORKER_THREAD_ENV)}
    if ray.is_initialized():
        return ray
    try:
        if address == "local":  # a private instance on this machine (tests, one workstation)
            ray.init(num_cpus=jobs, include_dashboard=False, runtime_env=runtime_env,
                     log_to_driver=False, configure_logging=False)
        else:
            ray.init(address=address, runtime_env=runtime_env, log_to_driver=False)
    except (ConnectionError, RuntimeError, ValueError) as exc:
        raise UserInputError(f"--ray: got {address!r}, cannot connect: {exc} (allowed: auto, "
                             "HOST:PORT of a running cluster's head, or local)") from None
    return ray


def _run_ray(todo: Sequence[SweepPoint], keep_logs: bool, address: str, jobs: int, sink: Sink,
             bar: Any) -> None:
    ray = _ray_init(address, jobs)
    started_here = address == "local"
    try:
        task = ray.remote(num_cpus=1, max_retries=1)(run_point)
        pending = {task.remote(point, keep_logs): point for point in todo}
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            ref = ready[0]
            point = pending.pop(ref)
            try:
                result = ray.get(ref)
            except Exception as exc:  # noqa: BLE001 (a worker or node died)
                result = PointResult(point, "failed", error=f"ray task died: {exc!r}")
            sink(result)
            if bar is not None:
                bar.set_postfix_str(f"{point.label} {result.status}")
                bar.update(1)
    finally:
        if started_here:
            ray.shutdown()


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
) -> SweepRunResult:
    """Run every point not yet done into ``out`` (process pool, or Ray with ``ray_address``
    ``auto``, ``HOST:PORT`` or ``local``); results in plan order."""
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
            if ray_address is not None:
                _run_ray(todo, keep_logs, ray_address, workers, sink, bar)
            else:
                _run_local(todo, keep_logs, workers, sink, bar)
    finally:
        if bar is not None:
            bar.close()
    return SweepRunResult([results[p.run_id] for p in points], time.perf_counter() - start)
