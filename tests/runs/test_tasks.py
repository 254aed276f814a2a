"""Where a study's tasks run (``fesdiagram/runs/tasks.py``): the pool and Ray, and who replaces
a worker whose finished diagrams' memory is never freed."""

from __future__ import annotations

import importlib.util
import os

import pytest

from fesdiagram.runs.tasks import task_runner


def _pid() -> int:
    return os.getpid()


def test_the_pool_does_not_recycle_its_workers_itself() -> None:
    # the pool is run in rounds of fresh workers instead (batch_size.rounds)
    with task_runner(1) as runner:
        assert runner.recycles_workers is False
        runner.recycle_after(2)  # a no-op
        handles = {runner.submit(_pid): k for k in range(3)}
        pids = {pid for _, pid, died in runner.results(handles) if not died}
    assert len(pids) == 1  # one worker ran all three


@pytest.mark.skipif(importlib.util.find_spec("ray") is None,
                    reason="ray is not installed (the optional extra: pip install '.[cluster]')")
def test_ray_replaces_a_worker_after_the_calls_asked_for() -> None:
    # max_calls 2 on a one-CPU instance: calls one after another run two per worker process, so
    # six calls see three processes (a long study's leak bounded without restarting Ray)
    with task_runner(1, "local") as runner:
        assert runner.recycles_workers is True
        runner.recycle_after(2)
        pids = []
        for k in range(6):
            (_, pid, died), = runner.results({runner.submit(_pid): k})
            assert died == ""
            pids.append(pid)
    assert pids[0] == pids[1] and pids[2] == pids[3] and pids[4] == pids[5]
    assert len(set(pids)) == 3
