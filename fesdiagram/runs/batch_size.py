"""How many recordings a study simulates in one batched diagram by default (``--batch``).

Plain values only, so a command's ``--help`` can show them without importing Drake.
"""

from __future__ import annotations

DEFAULT_BATCH = 36
"""Recordings per batched diagram when a study does not say (``--batch``): where the tick's
cost per recording stops falling (``docs/performance.md``, "Batches": the knee of the cost
against N), a group of the default cohort's protocol (6 participants x 6 recordings of one
condition) in one diagram. ``--batch 1`` is the unbatched run, each recording alone."""


RECORDINGS_PER_WORKER = 144
"""Recordings a worker process simulates before it is replaced by a fresh one. A diagram with
Python LeafSystems is never freed: each block's C++ side holds its Python callbacks (bound
methods), a reference cycle through C++ the garbage collector cannot see, so every recording
leaves about 9-12 MB behind in its worker
(measured: ``run_to_end`` of a 1 s recording in a loop, +9 MB each; a batch of 4, +47 MB).
Replacing the workers after 144 recordings each holds that to about 1.7 GB per worker: a long
study runs its batches in rounds (:func:`rounds`), each round on fresh workers; the default
cohort's protocol (3 batches of 36) is one round. (Not the pool's ``max_tasks_per_child``: on
Python 3.11 a pool whose workers reach it can stop replacing them and hang.) Ray replaces its
own workers after this many (``max_calls``, ``TaskRunner.recycle_after``): one round there."""


def tasks_per_worker(batch: int) -> int:
    """Tasks of ``batch`` recordings each a worker runs before it is replaced
    (:data:`RECORDINGS_PER_WORKER`)."""
    return max(1, RECORDINGS_PER_WORKER // max(1, batch))


def rounds(tasks: list, workers: int, batch: int) -> list[list]:
    """``tasks`` (each of up to ``batch`` recordings, in the order they are handed out) in
    rounds of at most ``workers`` x :func:`tasks_per_worker` tasks, each round for fresh
    workers; one round when they all fit."""
    size = max(1, workers) * tasks_per_worker(batch)
    return [tasks[i : i + size] for i in range(0, len(tasks), size)] or [[]]
