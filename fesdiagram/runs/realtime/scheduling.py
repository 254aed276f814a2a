"""Real-time scheduling of a real-time run's control thread (``docs/hardware.md``, "Scheduling").

The step loop runs in the runner's (main) thread. On a shared or busy machine the kernel may
give the core to another process just as a marker frame arrives, and the step then starts late
by a scheduler time slice. :func:`request_realtime_priority` asks Linux for ``SCHED_FIFO`` for
the calling thread, so a woken control step preempts ordinary processes; threads it starts
afterwards (the marker client, which stamps each frame's arrival) inherit the policy. The
log writer, started before, is lifted to ``SCHED_FIFO`` at a lower priority
(:func:`lift_helper_thread`): it never preempts a step, but it holds Python's interpreter lock
while it works, and a normal-policy thread that ordinary processes preempt while holding the
lock would stall the control thread behind it (priority inversion: 50-300 ms stalls measured
under a load of 6-7 on 2 cores).

Where the operating system refuses (not root, no ``CAP_SYS_NICE``, no ``rtprio`` limit, or a
system without ``sched_setscheduler``), the run goes on at the normal policy: the refusal is a
note (status line and the log's ``run/scheduling``), never an error.

:func:`freeze_heap` moves the objects that exist after the build out of the garbage collector's
reach (:func:`gc.freeze`): a full collection walks every object of pydrake, numba and numpy
(about 70 ms measured, every few tens of seconds), which would stall the step it falls in;
what the steps allocate is still collected, in young generations that take microseconds.
"""

from __future__ import annotations

import gc
import os
from dataclasses import dataclass

REALTIME_PRIORITY: int = 50
"""``SCHED_FIFO`` priority asked for the control thread (1-99; 50 is the usual default of
PREEMPT_RT threaded interrupts, so device interrupts still run ahead of the step)."""

HELPER_PRIORITY: int = 10
"""``SCHED_FIFO`` priority of the run's helper threads (the log writer): above every ordinary
process, below the control thread."""


@dataclass
class SchedulingGrant:
    """What the operating system granted for the run's control thread.

    granted: True when ``SCHED_FIFO`` was set. note: one line for the status and the log
    (``run/scheduling``), e.g. ``SCHED_FIFO priority 50`` or why it was refused.
    """

    granted: bool
    note: str
    _previous: tuple[int, int] | None = None

    def restore(self) -> None:
        """Back to the policy before the run."""
        if self._previous is not None:
            policy, priority = self._previous
            try:
                os.sched_setscheduler(0, policy, os.sched_param(priority))
            except OSError:
                pass  # lowering one's own priority is always allowed; nothing to do otherwise
            self._previous = None


def request_realtime_priority(priority: int = REALTIME_PRIORITY) -> SchedulingGrant:
    """Ask for ``SCHED_FIFO`` at ``priority`` for the calling thread. Never raises for a
    refusal: the grant's note says what happened and why."""
    setter = getattr(os, "sched_setscheduler", None)
    fifo = getattr(os, "SCHED_FIFO", None)
    if setter is None or fifo is None:
        return SchedulingGrant(
            False, "normal scheduling (this system has no sched_setscheduler)", None
        )
    previous = (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)
    try:
        setter(0, fifo, os.sched_param(priority))
    except PermissionError as exc:
        return SchedulingGrant(
            False,
            f"normal scheduling: SCHED_FIFO refused ({exc.strerror or exc}; needs root, "
            "CAP_SYS_NICE or an rtprio limit, see docs/hardware.md 'Scheduling')",
            None,
        )
    except OSError as exc:
        return SchedulingGrant(
            False, f"normal scheduling: SCHED_FIFO refused ({exc.strerror or exc})", None
        )
    return SchedulingGrant(True, f"SCHED_FIFO priority {priority}", previous)


def lift_helper_thread(native_id: int | None, priority: int = HELPER_PRIORITY) -> bool:
    """Put the thread ``native_id`` (``threading.Thread.native_id``) under ``SCHED_FIFO`` at
    ``priority``; False where the system refuses or has no such call (nothing else changes).
    The thread keeps the policy until it ends (a run's helper threads end with the run)."""
    setter = getattr(os, "sched_setscheduler", None)
    fifo = getattr(os, "SCHED_FIFO", None)
    if setter is None or fifo is None or native_id is None:
        return False
    try:
        setter(native_id, fifo, os.sched_param(priority))
    except OSError:
        return False
    return True


def freeze_heap() -> None:
    """Collect once, then keep every object alive now out of later collections (the run's
    start; :func:`thaw_heap` at its end)."""
    gc.collect()
    gc.freeze()


def thaw_heap() -> None:
    """Undo :func:`freeze_heap` (the frozen objects are collectable again)."""
    gc.unfreeze()
