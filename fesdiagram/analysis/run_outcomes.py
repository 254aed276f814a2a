"""One run's headline numbers for a sweep: MTC, toe contacts, TA charge, low swings, fitness.

``run_outcomes(path, leg=..., c_min_mm=...)`` cuts one log into cycles (``cycles.py``) and
reduces the studied leg to the numbers a sweep's ``results.csv`` holds (``docs/studies.md``):

- the **cycles** counted: the leg's kept cycles that were stimulated (the gate's draw) when the
  leg's TA is driven, else all of its kept cycles (``stimulated_only``);
- **MTC** mean and 5th percentile [mm] over those cycles that have an MTC (``metrics.py``);
- **toe contacts**: cycles whose swing touched the belt (a scuff) and their share [%];
- **below c_min** [%]: share of those cycles whose lowest clearance in the MTC window (20-80 %
  of swing) is under ``c_min_mm``: the swings the closed loop exists to rescue;
- **TA charge** [mC]: the leg's TA channel's logged cumulative charge at the end of the run;
- **TA fitness** at the end (Riener fitness, 1 fresh; NaN when the log has none);
- a **timeline** of ``num_bins`` equal time bins (cycles by start time): MTC 5th percentile,
  toe contacts and TA fitness at the bin's end, for studies over time (fatigue).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np

from fesdiagram.analysis.cycles import load_run, segment_runs
from fesdiagram.analysis.metrics import MetricOptions, cycle_metrics, swing_mask

OUTCOME_FIELDS: tuple[str, ...] = (
    "cycles",
    "mtc_mean_mm",
    "mtc_p5_mm",
    "toe_contacts",
    "toe_contact_pct",
    "below_c_min_pct",
    "ta_charge_mc",
    "ta_fitness_end",
)
"""The columns of a sweep's results.csv that come from the log, in order."""


@dataclass(frozen=True)
class RunOutcomes:
    """The headline numbers of one run's studied leg (see the module docstring)."""

    values: dict[str, float]
    timeline: dict[str, list[float]]


def _p5(x: np.ndarray) -> float:
    x = x[np.isfinite(x)]
    return float(np.percentile(x, 5.0)) if x.size else math.nan


def _window_min(curves: np.ndarray, toe_off_pct: np.ndarray, window: tuple[float, float]
                ) -> np.ndarray:
    """Lowest clearance of each cycle inside the MTC window of its swing, (n,)."""
    if curves.shape[0] == 0:
        return np.zeros(0)
    pct = np.linspace(0.0, 100.0, curves.shape[1])
    to = np.asarray(toe_off_pct, dtype=float)[:, None]
    inside = (pct[None, :] >= to + window[0] * (100.0 - to)) & (
        pct[None, :] <= to + window[1] * (100.0 - to)) & swing_mask(toe_off_pct, curves.shape[1])
    masked = np.where(inside & np.isfinite(curves), curves, np.inf)
    low = masked.min(axis=1)
    return np.where(np.isfinite(low), low, np.nan)


def run_outcomes(
    path: str | os.PathLike[str],
    *,
    leg: str,
    c_min_mm: float,
    stimulated_only: bool,
    num_bins: int = 10,
    options: MetricOptions | None = None,
) -> RunOutcomes:
    """The headline numbers of ``leg`` in the log at ``path`` (module docstring)."""
    options = options if options is not None else MetricOptions()
    run = load_run(path)
    cycles = segment_runs([run])
    metrics = cycle_metrics(cycles, options)
    keep = cycles.leg == leg
    if stimulated_only:
        keep &= cycles.stimulated
    mtc_mm = 1000.0 * metrics.mtc_m[keep]
    low_mm = 1000.0 * _window_min(cycles.curves["clearance_m"], cycles.toe_off_pct,
                                  options.mtc_window)[keep]
    contact = cycles.toe_contact[keep]
    n = int(keep.sum())
    finite_mtc = mtc_mm[np.isfinite(mtc_mm)]
    channel = run.log.channel(f"ta_{leg}")
    charge = np.nan_to_num(np.asarray(channel.charge_mc, dtype=float))
    fitness = (np.asarray(channel.fatigue, dtype=float) if channel.fatigue is not None
               else np.full(run.log.num_samples, np.nan))
    values = {
        "cycles": float(n),
        "mtc_mean_mm": float(finite_mtc.mean()) if finite_mtc.size else math.nan,
        "mtc_p5_mm": _p5(mtc_mm),
        "toe_contacts": float(contact.sum()),
        "toe_contact_pct": 100.0 * float(contact.mean()) if n else math.nan,
        "below_c_min_pct": 100.0 * float(np.mean(low_mm < c_min_mm)) if n else math.nan,
        "ta_charge_mc": float(charge[-1]) if charge.size else 0.0,
        "ta_fitness_end": float(fitness[-1]) if fitness.size else math.nan,
    }
    t = np.asarray(run.log.t, dtype=float)
    end = float(t[-1]) if t.size else 0.0
    edges = np.linspace(0.0, end, num_bins + 1)
    start = cycles.start_s[keep]
    timeline: dict[str, list[float]] = {"t_end_s": [], "mtc_p5_mm": [], "toe_contacts": [],
                                        "ta_fitness": []}
    for k in range(num_bins):
        inside = (start >= edges[k]) & (start < edges[k + 1])
        timeline["t_end_s"].append(float(edges[k + 1]))
        timeline["mtc_p5_mm"].append(_p5(mtc_mm[inside]))
        timeline["toe_contacts"].append(float(contact[inside].sum()))
        i = min(int(np.searchsorted(t, edges[k + 1])), t.size - 1) if t.size else 0
        timeline["ta_fitness"].append(float(fitness[i]) if fitness.size else math.nan)
    return RunOutcomes(values, timeline)
