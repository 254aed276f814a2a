"""The process pool of many runs (the protocol, a sweep): one worker process per core.

:func:`worker_pool` starts the workers with one BLAS thread each (:data:`WORKER_THREAD_ENV`) and
drops queued work on an exception; :func:`drain` yields every result as it completes, a worker
that died reported rather than raised. ``fesdiagram/studies/protocol.py`` and
``fesdiagram/studies/sweep_run.py`` run through it (a Ray cluster reuses the environment).
"""

from __future__ import annotations

import multiprocessing
import multiprocessing.context
import os
from collections.abc import Iterator
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from contextlib import contextmanager
from typing import Any, TypeVar

T = TypeVar("T")


WORKER_THREAD_ENV: dict[str, str] = {
    "OPENBLAS_NUM_THREADS": "1",
    "OMP_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
}
"""One BLAS thread per protocol worker: the pool already runs one process per core, and the
small matrix products of a diagram build (the muscle model's matrix exponentials) spun up to 4x
slower with two BLAS threads per worker on a loaded 2-core machine (issue 15). Set in the
environment the workers start with (OpenBLAS reads it when it loads); the parent's own
environment is restored after the pool."""


def _restore_env(saved: dict[str, str | None]) -> None:
    for name, value in saved.items():
        if value is None:
            os.environ.pop(name, None)
        else:
            os.environ[name] = value


def _context() -> multiprocessing.context.BaseContext:
    methods = multiprocessing.get_all_start_methods()
    return multiprocessing.get_context("forkserver" if "forkserver" in methods else "spawn")


@contextmanager
def worker_pool(workers: int) -> Iterator[ProcessPoolExecutor]:
    """The process pool of the protocol and the sweep: ``workers`` processes from the
    :func:`_context` start method, each starting with :data:`WORKER_THREAD_ENV` (the parent's
    environment is restored when the pool closes). On any exception (bad input, Ctrl-C) queued
    tasks are dropped and the pool is not waited for; finished logs are complete, running ones
    never leave a file that looks complete (atomic save), so a rerun resumes."""
    pool = ProcessPoolExecutor(max_workers=max(1, workers), mp_context=_context())
    saved_env = {name: os.environ.get(name) for name in WORKER_THREAD_ENV}
    os.environ.update(WORKER_THREAD_ENV)  # read by the workers' BLAS when they start
    try:
        yield pool
    except BaseException:
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    else:
        pool.shutdown(wait=True)
    finally:
        _restore_env(saved_env)


def drain(futures: dict[Future, T], bar: Any = None) -> Iterator[tuple[T, Any, str]]:
    """``(key, result, died)`` of every future as it completes (``result`` None and ``died``
    the exception's repr when the worker died, else ""), advancing the progress ``bar`` (tqdm
    or None) with the key's label and the result's status."""
    for future in as_completed(futures):
        key = futures[future]
        died = ""
        try:
            result = future.result()
        except Exception as exc:  # noqa: BLE001 (a worker died: its key is reported as failed)
            result, died = None, repr(exc)
        if bar is not None:
            status = getattr(result, "status", "failed")
            bar.set_postfix_str(f"{getattr(key, 'label', key)} {status}")
            bar.update(1)
        yield key, result, died
