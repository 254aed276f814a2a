"""One run's headline figures, to compare a rehearsal against its offline simulation: per leg
the mean MTC of its cycles, the TA charge delivered, the share of samples with a valid
clearance; and the run's missed deadlines (hardware logs).

MTC is from the estimated clearance (what a hardware log has) on the detected gait events, as
``fesdiagram analyze`` computes it (``cycles.segment_runs``, ``metrics.cycle_metrics``).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np

from fesdiagram.analysis.cycles import load_run, segment_runs
from fesdiagram.analysis.metrics import cycle_metrics

LEGS: tuple[str, str] = ("left", "right")
"""The log's legs, in the order of the summary's pairs (the logs' ``<leg>/...`` keys)."""


@dataclass(frozen=True)
class RunSummary:
    """mtc_m, ta_charge_mc, valid_share, cycles: per leg (left, right). missed_deadlines:
    steps with ``timing/deadline_met == 0`` (None in a log without timing: a simulation)."""

    mtc_m: tuple[float, float]
    ta_charge_mc: tuple[float, float]
    valid_share: tuple[float, float]
    cycles: tuple[int, int]
    missed_deadlines: int | None
    duration_s: float


def summarize_run(path: str | os.PathLike[str]) -> RunSummary:
    """The :class:`RunSummary` of one log file."""
    run = load_run(path)
    log = run.log
    cycles = segment_runs([run])
    metrics = cycle_metrics(cycles)
    mtc, charge, valid, count = [], [], [], []
    for leg in LEGS:
        rows = cycles.leg == leg
        values = metrics.mtc_m[rows]
        values = values[np.isfinite(values)]
        mtc.append(float(values.mean()) if values.size else math.nan)
        cumulative = np.asarray(log[f"ta_{leg}/charge_mc"], dtype=float)
        finite = cumulative[np.isfinite(cumulative)]
        charge.append(float(finite[-1] - finite[0]) if finite.size else math.nan)
        v = np.asarray(log[f"{leg}/clearance_valid"], dtype=float)
        valid.append(float(np.mean(v > 0.5)))
        count.append(int(values.size))
    missed = None
    if "timing/deadline_met" in log.keys():
        met = np.asarray(log["timing/deadline_met"], dtype=float)
        missed = int(np.sum(met[np.isfinite(met)] == 0))
    t = np.asarray(log.t, dtype=float)
    return RunSummary(tuple(mtc), tuple(charge), tuple(valid), tuple(count), missed,
                      float(t[-1] - t[0]) if t.size else 0.0)
