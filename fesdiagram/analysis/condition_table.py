"""The protocol's four conditions side by side: what each does to the simulated person.

From a folder of protocol logs (``fesdiagram protocol --out DIR``, or ``fesdiagram validate``'s
``logs/``), per walking speed and slope and per condition (``cycles.leg_group``: FES OFF both
legs; FD the stimulated cycles of the ``fd`` runs; OL the left leg and CL the right leg of the
stimulated cycles of the ``ol_cl`` runs), over the cohort's cycles cut at the walker's *true*
events (its own heel strikes and toe lifts, so the detector's accuracy does not enter):

- **MTC** [mm]: mean minimum toe clearance of the true clearance (``metrics.py``);
- **within-swing SD** [mm]: mean over cycles of the SD of the true clearance over the swing;
- **mean swing hip / knee / ankle** [deg]: each cycle's mean over its swing, then the mean;
- **TA charge** [mC per stimulated cycle]: the leg's TA channel (OL left, CL right; 0 else);
- **toe contacts** [% of cycles]: swings that touched the belt.

No band: how the conditions compare is what the simulation is for (issue 23, item 6).
``fesdiagram conditions DIR`` prints :func:`table_lines`; ``fesdiagram validate`` adds it to its
report.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from fesdiagram.analysis.cycles import CONDITIONS, CycleOptions, load_runs, segment_runs
from fesdiagram.analysis.metrics import cycle_metrics, swing_mask
from fesdiagram.errors import UserInputError

COLUMNS: tuple[tuple[str, str], ...] = (
    ("mtc_mm", "MTC [mm]"),
    ("swing_sd_mm", "within-swing SD [mm]"),
    ("hip_deg", "swing hip [deg]"),
    ("knee_deg", "swing knee [deg]"),
    ("ankle_deg", "swing ankle [deg]"),
    ("ta_charge_mc", "TA charge [mC/cycle]"),
    ("toe_contact_pct", "toe contacts [%]"),
)
"""The table's values, in column order, with their headers."""


@dataclass(frozen=True)
class ConditionRow:
    """One condition in one walking scenario (or over all of them: NaN speed and slope)."""

    speed_m_s: float
    slope_deg: float
    condition: str
    cycles: int
    values: dict[str, float]


def _mean(x: np.ndarray) -> float:
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    return float(x.mean()) if x.size else math.nan


def condition_rows(folder: str | os.PathLike[str]) -> list[ConditionRow]:
    """Every (speed, slope, condition) of the logs under ``folder`` with its values, then per
    condition the mean over the scenarios (speed and slope NaN)."""
    runs, _ = load_runs(folder)
    if not runs:
        raise UserInputError(f"{os.fspath(folder)!r}: no complete logs found")
    cycles = segment_runs(runs, CycleOptions(events="true"))
    metrics = cycle_metrics(cycles)
    swing = swing_mask(cycles.toe_off_pct, cycles.curves["hip_deg"].shape[1])
    angles = {
        j: np.where(swing, cycles.curves[f"{j}_deg"], np.nan) for j in ("hip", "knee", "ankle")
    }
    with np.errstate(invalid="ignore"):
        per_cycle = {
            "mtc_mm": 1000.0 * metrics.mtc_true_m,
            "swing_sd_mm": 1000.0 * metrics.swing_sd_true_m,
            **{f"{j}_deg": np.nanmean(a, axis=1) for j, a in angles.items()},
            "ta_charge_mc": cycles.ta_charge_mc,
            "toe_contact_pct": 100.0 * cycles.toe_contact.astype(float),
        }
    rows: list[ConditionRow] = []
    for speed, slope in cycles.scenarios():
        for condition in CONDITIONS:
            m = cycles.mask(group=condition, speed_m_s=speed, slope_deg=slope)
            if m.any():
                values = {k: _mean(v[m]) for k, v in per_cycle.items()}
                rows.append(ConditionRow(speed, slope, condition, int(m.sum()), values))
    for condition in CONDITIONS:
        mine = [r for r in rows if r.condition == condition]
        if mine:
            values = {k: float(np.nanmean([r.values[k] for r in mine])) for k, _ in COLUMNS}
            rows.append(ConditionRow(math.nan, math.nan, condition,
                                     sum(r.cycles for r in mine), values))
    return rows


def _fmt(x: float, digits: int = 1) -> str:
    return "-" if not np.isfinite(x) else f"{x:.{digits}f}"


def table_lines(rows: Sequence[ConditionRow]) -> list[str]:
    """The rows as a markdown table (the scenarios, then the mean over them per condition)."""
    head = ["speed [m/s]", "slope [deg]", "condition", "cycles", *(h for _, h in COLUMNS)]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        where = (["all", "all"] if not np.isfinite(r.speed_m_s)
                 else [f"{r.speed_m_s:g}", f"{r.slope_deg:+g}"])
        cells = [*where, r.condition, str(r.cycles)]
        cells += [_fmt(r.values[k], 2 if k == "ta_charge_mc" else 1) for k, _ in COLUMNS]
        lines.append("| " + " | ".join(cells) + " |")
    return lines
