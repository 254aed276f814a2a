"""Where a study's tasks run: the local process pool, or a Ray cluster (one interface).

The protocol (``fesdiagram/studies/protocol.py``) and the sweeps (``studies/sweep_run.py``) hand
their work out as tasks (one task = one batch of recordings, ``fesdiagram/runs/batch.py``) to
:func:`task_runner`: the process pool of ``fesdiagram/runs/pool.py`` (one worker per core,
one BLAS thread each), or, with a Ray address, Ray tasks of one CPU each on any node of a
cluster (``auto``, ``HOST:PORT``, or ``local``: a private instance on this machine with
``jobs`` CPUs). Either way :meth:`TaskRunner.submit` queues a call and :meth:`TaskRunner.results`
yields every result as it completes, a task that died reported rather than raised.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any, Protocol, TypeVar

from fesdiagram.errors import UserInputError
from fesdiagram.runs.pool import WORKER_THREAD_ENV, drain, worker_pool

K = TypeVar("K")


class TaskRunner(Protocol):
    """Queues calls and yields their results as they complete.

    ``recycles_workers``: whether the runner itself replaces a worker after
    :meth:`recycle_after` calls (Ray's ``max_calls``); a runner that does not (the process
    pool) is run in rounds of fresh workers instead (``fesdiagram/runs/batch_size.py``)."""

    recycles_workers: bool

    def recycle_after(self, calls: int) -> None:
        """Replace each worker after ``calls`` calls of a function not yet submitted (a no-op
        where :attr:`recycles_workers` is False)."""

    def submit(self, fn: Callable[..., Any], *args: Any) -> Any:
        """Queue ``fn(*args)`` (in a worker process or a Ray task); a handle of the call."""

    def results(self, handles: dict[Any, K]) -> Iterator[tuple[K, Any, str]]:
        """``(key, result, died)`` of every handle as it completes (``result`` None and
        ``died`` the error's repr when the task died, else "")."""


class _Pool:
    recycles_workers = False

    def __init__(self, pool: Any) -> None:
        self.pool = pool

    def recycle_after(self, calls: int) -> None:
        """The pool is run in rounds instead (``max_tasks_per_child`` can hang on 3.11)."""

    def submit(self, fn: Callable[..., Any], *args: Any) -> Any:
        return self.pool.submit(fn, *args)

    def results(self, handles: dict[Any, K]) -> Iterator[tuple[K, Any, str]]:
        yield from drain(handles)


class _Ray:
    recycles_workers = True

    def __init__(self, ray: Any) -> None:
        self.ray = ray
        self._remote: dict[Callable[..., Any], Any] = {}
        self._max_calls = 0  # Ray's default: a worker is never replaced

    def recycle_after(self, calls: int) -> None:
        """Ray's ``max_calls``: a worker exits after ``calls`` calls of a function and Ray
        starts a fresh one, on every node of a cluster alike (a finished diagram's memory is
        never freed; ``fesdiagram/runs/batch_size.py``), without restarting the instance."""
        self._max_calls = max(1, int(calls))

    def submit(self, fn: Callable[..., Any], *args: Any) -> Any:
        if fn not in self._remote:
            self._remote[fn] = self.ray.remote(num_cpus=1, max_retries=1,
                                               max_calls=self._max_calls)(fn)
        return self._remote[fn].remote(*args)

    def results(self, handles: dict[Any, K]) -> Iterator[tuple[K, Any, str]]:
        pending = dict(handles)
        while pending:
            ready, _ = self.ray.wait(list(pending), num_returns=1)
            key = pending.pop(ready[0])
            try:
                yield key, self.ray.get(ready[0]), ""
            except Exception as exc:  # noqa: BLE001 (a worker or node died)
                yield key, None, f"ray task died: {exc!r}"


def ray_init(address: str, jobs: int) -> Any:
    """The ``ray`` module connected to ``address`` (``auto``, ``HOST:PORT`` of a running
    cluster's head, or ``local``: a private instance of ``jobs`` CPUs), its workers with
    :data:`WORKER_THREAD_ENV`; :class:`UserInputError` when Ray is missing or unreachable."""
    try:
        import ray
    except ImportError:
        raise UserInputError(
            "--ray: Ray is not installed; install the cluster extra: "
            "pip install 'fesdiagram[cluster]'"
        ) from None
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


@contextmanager
def task_runner(jobs: int, ray_address: str | None = None) -> Iterator[TaskRunner]:
    """A :class:`TaskRunner` on the process pool of ``jobs`` workers, or on Ray at
    ``ray_address`` (a ``local`` instance is started here and shut down afterwards)."""
    if ray_address is None:
        with worker_pool(jobs) as pool:
            yield _Pool(pool)
        return
    ray = ray_init(ray_address, jobs)
    try:
        yield _Ray(ray)
    finally:
        if ray_address == "local":
            ray.shutdown()
