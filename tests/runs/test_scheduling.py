"""The real-time run's scheduling request: granted, refused (EPERM) or absent, never an error."""

from __future__ import annotations

import errno
import gc
import os

import pytest

from fesdiagram.runs.realtime import scheduling
from fesdiagram.runs.realtime.scheduling import (
    REALTIME_PRIORITY,
    freeze_heap,
    request_realtime_priority,
    thaw_heap,
)

linux_only = pytest.mark.skipif(
    not hasattr(os, "sched_setscheduler"), reason="no sched_setscheduler on this system"
)


@linux_only
def test_a_refused_request_is_a_note_and_changes_nothing(monkeypatch: pytest.MonkeyPatch) -> None:
    before = os.sched_getscheduler(0)

    def refuse(pid: int, policy: int, param: object) -> None:
        raise PermissionError(errno.EPERM, "Operation not permitted")

    monkeypatch.setattr(scheduling.os, "sched_setscheduler", refuse)
    grant = request_realtime_priority()
    # not root and no CAP_SYS_NICE: the run goes on at the normal policy and says why
    assert not grant.granted
    assert grant.note.startswith("normal scheduling: SCHED_FIFO refused")
    assert "Operation not permitted" in grant.note and "docs/hardware.md" in grant.note
    grant.restore()  # nothing to restore: must not raise
    assert os.sched_getscheduler(0) == before


def test_a_system_without_the_call_gets_a_note(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delattr(scheduling.os, "sched_setscheduler", raising=False)
    grant = request_realtime_priority()
    assert not grant.granted
    assert "no sched_setscheduler" in grant.note


@linux_only
def test_a_granted_request_is_fifo_until_restored() -> None:
    before = os.sched_getscheduler(0)
    grant = request_realtime_priority()
    try:
        if not grant.granted:  # an unprivileged machine: the refusal is the documented note
            assert grant.note.startswith("normal scheduling: SCHED_FIFO refused")
            assert os.sched_getscheduler(0) == before
            return
        assert os.sched_getscheduler(0) == os.SCHED_FIFO
        assert os.sched_getparam(0).sched_priority == REALTIME_PRIORITY
        assert grant.note == f"SCHED_FIFO priority {REALTIME_PRIORITY}"
    finally:
        grant.restore()
    # back to what the thread had: a test process must not stay real-time
    assert os.sched_getscheduler(0) == before


def test_frozen_heap_is_kept_out_of_collections_until_thawed() -> None:
    freeze_heap()
    try:
        # everything alive at the freeze is in the permanent generation, not collected
        assert gc.get_freeze_count() > 0
    finally:
        thaw_heap()
    assert gc.get_freeze_count() == 0
