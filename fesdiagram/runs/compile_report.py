"""How long a command spent compiling the per-step code (numba), to tell the user why the
first run on a machine is slow.

The compiled kernels (``docs/blocks.md``, "Compiled per-step math") compile once per machine
and are then loaded from the cache; loading emits no compile events. This module imports only
numba's event API, so a command can start timing before it imports any block (the control
kernels compile when their module is imported).
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

REPORT_THRESHOLD_S = 0.5
"""Compile time [s] above which a command says so (below: cache loads and tiny functions)."""


@contextmanager
def compile_timer() -> Iterator[list[float]]:
    """Seconds spent compiling numba functions inside the ``with`` block, in a one-item list
    filled on exit. Nested compiles (a kernel's callees) count once."""
    from numba.core import event

    total = [0.0]
    with event.install_recorder("numba:compile") as recorder:
        yield total
    depth, start = 0, 0.0
    for stamp, ev in recorder.buffer:
        if ev.is_start:
            depth += 1
            if depth == 1:
                start = stamp
        elif ev.is_end and depth > 0:
            depth -= 1
            if depth == 0:
                total[0] += stamp - start


def compile_note(seconds: float) -> str | None:
    """The line a command prints after a run that compiled, or None when it did not."""
    if seconds < REPORT_THRESHOLD_S:
        return None
    return (
        f"  compiling the per-step code took {seconds:.1f} s (first run on this machine only: "
        "it is cached for later runs)"
    )
