"""The bands a simulated walk must fall in to be called real walking, each with its source, and
their evaluation on :class:`~fesdiagram.analysis.walk_fidelity.WalkFeatures` (numpy only).

Each band names the conditions it applies to. :func:`evaluate_bands` gives one row per band and
walker group (speed, slope, condition) with the walker's value, each real recording's value
where the recording can give it, and pass or fail. The numbers below are the ones asserted by
``tests/analysis/test_walk_fidelity.py`` and reported by ``fesdiagram validate``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from fesdiagram.analysis.walk_fidelity import WalkFeatures, mean_profile, profile_peaks

SPEEDS = (0.7, 1.2)
"""Walking speeds of the validation [m/s] (the protocol's)."""
SLOPES = (-5.0, 0.0, 5.0)
"""Belt slopes of the validation [deg] (the protocol's)."""
CONDITIONS = ("fes_off", "fd")
"""Conditions of the validation: FES off and induced foot drop."""


def group_walks(
    walks: Sequence[WalkFeatures], condition: str, speed: float, slope: float
) -> list[WalkFeatures]:
    """The walks of one condition, speed and slope."""
    return [
        w for w in walks
        if w.condition == condition and math.isclose(w.speed_m_s, speed)
        and math.isclose(w.slope_deg, slope)
    ]


def _nanmean(x: Sequence[float]) -> float:
    a = np.asarray(x, dtype=float)
    return float(np.nanmean(a)) if np.isfinite(a).any() else float("nan")


def _pooled(walks: Sequence[WalkFeatures], attr: str) -> list[float]:
    out: list[float] = []
    for w in walks:
        out.extend(getattr(w, attr))
    return out


def share_with_mtc(walks: Sequence[WalkFeatures]) -> float:
    m = np.asarray(_pooled(walks, "mtc_m"), dtype=float)
    return float(np.isfinite(m).mean()) if len(m) else float("nan")


def mean_of(attr: str, scale: float = 1.0) -> Callable[[Sequence[WalkFeatures]], float]:
    def f(walks: Sequence[WalkFeatures]) -> float:
        return scale * _nanmean(_pooled(walks, attr))

    return f


def mean_profile_order(walks: Sequence[WalkFeatures]) -> float:
    """1 if the mean swing profile has MX2 > MX1 > MTC, else 0."""
    mx1, mtc, mx2 = profile_peaks(mean_profile(_pooled(walks, "swing_profiles")))
    return float(np.isfinite(mtc) and mx2 > mx1 > mtc)


def estimate_dip_mm(walks: Sequence[WalkFeatures]) -> float:
    """Lowest point of the mean estimated-clearance cycle profile [mm] (the push-off dip of a
    rigid shoe model fitted to a bending shoe)."""
    prof = mean_profile(_pooled(walks, "estimate_cycles"))
    return 1000.0 * float(np.nanmin(prof)) if np.isfinite(prof).any() else float("nan")


def worst_true_mm(walks: Sequence[WalkFeatures]) -> float:
    vals = [w.worst_true_clearance_m for w in walks if np.isfinite(w.worst_true_clearance_m)]
    return 1000.0 * min(vals) if vals else float("nan")


def flat_heel_speed_percentile(q: float) -> Callable[[Sequence[WalkFeatures]], float]:
    """The ``q``-th percentile of the pooled foot-flat heel speeds relative to the belt
    [mm/s]."""
    def f(walks: Sequence[WalkFeatures]) -> float:
        v = np.asarray(_pooled(walks, "flat_heel_speed_m_s"), dtype=float)
        return 1000.0 * float(np.percentile(v, q)) if v.size else float("nan")

    return f


def dragged_share_pct(walks: Sequence[WalkFeatures]) -> float:
    """Dragged toe-offs [% of toe-offs]."""
    n = sum(w.toe_offs for w in walks)
    return 100.0 * sum(w.dragged_toe_offs for w in walks) / n if n else float("nan")


def toe_contact_share_pct(walks: Sequence[WalkFeatures]) -> float:
    """Swings with a toe contact [% of swings]."""
    swings = sum(w.swings for w in walks)
    return 100.0 * sum(w.toe_contacts for w in walks) / swings if swings else float("nan")


@dataclass(frozen=True)
class Band:
    """One check: ``low <= metric(walks) <= high`` on the walker groups it applies to."""

    key: str
    metric: str
    unit: str
    low: float
    high: float
    source: str
    value: Callable[[Sequence[WalkFeatures]], float]
    conditions: tuple[str, ...] = ("fes_off",)
    slopes: tuple[float, ...] = (0.0,)
    speeds: tuple[float, ...] = (0.7, 1.2)
    real: bool = True
    """Whether the recordings' value is computed too (from their estimated clearance)."""

    def band_text(self) -> str:
        lo = "" if not np.isfinite(self.low) else f"{self.low:g}"
        hi = "" if not np.isfinite(self.high) else f"{self.high:g}"
        if lo and hi:
            return f"{lo}-{hi} {self.unit}".strip()
        return (f">= {lo}" if lo else f"<= {hi}") + f" {self.unit}".rstrip()


INF = float("inf")
PELVIS_EXCURSION_MAX_MM = 40.0
"""Largest pelvis fore-aft excursion per stride on a treadmill [mm]."""
PELVIS_EXCURSION_SOURCE = (
    "the body's forward speed varies by about +-0.1 m/s within each step (inverted-pendulum "
    "walking: Cavagna, Thys & Zamboni 1976, J Physiol 262:639, recalled), about 10-20 mm "
    "fore-aft at the pelvis on a treadmill at 1.8 steps/s"
)

BANDS: tuple[Band, ...] = (
    Band("mtc_share", "swings with a distinct MTC", "%", 97.0, 100.0,
         "Schulz 2011 (J Biomech 44:1277); Santhiranayagam 2015 (JNER 12:58): 97-98 %",
         lambda w: 100.0 * share_with_mtc(w)),
    Band("mtc_mean", "MTC mean", "mm", 8.0, 22.0,
         "Winter 1992: 12.9 mm; Schulz 2011: 11.1 +- 5.7 mm", mean_of("mtc_m", 1000.0)),
    Band("mtc_sd", "MTC cycle-to-cycle SD", "mm", 1.5, 6.0,
         "Winter 1992 (SD ~4 mm); Schulz 2011", mean_of("mtc_sd_per_leg_m", 1000.0), real=False),
    Band("mtc_at", "MTC location", "% swing", 40.0, 65.0,
         "Moosabhoy & Gard 2006: ~51 % of swing", mean_of("mtc_at", 100.0)),
    Band("mx1_mean", "MX1 (early-swing maximum)", "mm", 20.0, 45.0,
         "issue 11 band (Winter 1992 toe trajectories)", mean_of("mx1_m", 1000.0)),
    Band("mx1_at", "MX1 location", "% swing", 10.0, 35.0,
         "issue 11 band (Winter 1992)", mean_of("mx1_at", 100.0)),
    Band("mx2_mean", "MX2 (late-swing maximum)", "mm", 33.0, 68.0,
         "issue 11 band (Winter 1992)", mean_of("mx2_m", 1000.0)),
    Band("profile_order", "mean profile MX2 > MX1 > MTC", "(1 = yes)", 1.0, 1.0,
         "Winter 1992; Moosabhoy & Gard 2006", mean_profile_order),
    Band("toe_off_1.2", "toe-off", "% cycle", 59.0, 64.0,
         "Kirtley 2006: stance % = 64.2 - 3.5 v", mean_of("toe_off_pct"), speeds=(1.2,)),
    Band("toe_off_0.7", "toe-off", "% cycle", 61.0, 67.0,
         "Kirtley 2006: stance % = 64.2 - 3.5 v", mean_of("toe_off_pct"), speeds=(0.7,)),
    Band("stride_cv", "stride-time CV", "%", 1.0, 3.0, "Hausdorff 2005: 1-3 % in healthy adults",
         mean_of("stride_cv", 100.0), real=False),
    Band("worst_true", "worst true clearance, any sample", "mm", -2.0, INF,
         "a foot cannot pass through the belt", worst_true_mm,
         conditions=("fes_off", "fd"), slopes=(-5.0, 0.0, 5.0), real=False),
    Band("slope_mtc", "MTC relative to the belt on a slope", "mm", 0.0, INF,
         "Khandoker 2010 (JNER 7:18): MTC stays positive", mean_of("mtc_m", 1000.0),
         slopes=(-5.0, 5.0), real=False),
    Band("off_contacts", "swings with a toe contact, FES OFF", "%", 0.0, 1.0,
         "healthy walking rarely scuffs: MTC 11.1 +- 5.7 mm (Schulz 2011) puts < 3 % of swings "
         "below 0 even if Gaussian", toe_contact_share_pct, slopes=(-5.0, 0.0, 5.0), real=False),
    Band("flat_heel_p5", "stance heel speed relative to the belt in foot-flat, 5th percentile",
         "mm/s", -50.0, INF, "issue 23: a foot on a treadmill belt moves with it",
         flat_heel_speed_percentile(5.0), conditions=("fes_off", "fd"),
         slopes=(-5.0, 0.0, 5.0), real=False),
    Band("flat_heel_p95", "stance heel speed relative to the belt in foot-flat, 95th percentile",
         "mm/s", -INF, 50.0, "issue 23: a foot on a treadmill belt moves with it",
         flat_heel_speed_percentile(95.0), conditions=("fes_off", "fd"),
         slopes=(-5.0, 0.0, 5.0), real=False),
    Band("dragged", "dragged toe-offs (toe moving forward relative to the pelvis before the "
         "toe-off)", "%", 0.0, 0.0, "issue 23: a toe still on the belt moves back with it",
         dragged_share_pct, conditions=("fes_off", "fd"), slopes=(-5.0, 0.0, 5.0), real=False),
    Band("pelvis_excursion", "pelvis fore-aft excursion per stride (mid-ASIS along the belt)",
         "mm", 0.0, PELVIS_EXCURSION_MAX_MM, PELVIS_EXCURSION_SOURCE,
         mean_of("pelvis_excursion_m", 1000.0), slopes=(-5.0, 0.0, 5.0), real=False),
)
"""The bands of issue 11 (items 1-3), in report order."""
