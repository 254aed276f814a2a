"""Per-cycle and per-condition metrics: MTC, swing variability, TA profiles, delivered charge.

Definitions (also in ``docs/analysis.md``):

- **Minimum toe clearance (MTC)** of a cycle: the smallest *local* minimum of the clearance
  curve inside the mid-swing window (``mtc_window``, fractions of swing; swing runs from the
  cycle's toe-off to 100 %). A local minimum is a point lower than the point before and not
  higher than the point after. A cycle whose swing clearance has no local minimum in the window
  (a monotonic swing, typical of a dragging toe) has **no MTC**: it is NaN and counted, as the
  gait literature reports the share of "non-MTC" cycles.
- **Within-cycle variability of swing clearance** (per speed, slope and condition), two ways:
  ``pointwise``: at every swing point the SD across cycles, then the mean of these SDs ± their
  SD over the swing points (stride-to-stride variability of the swing trajectory);
  ``per_cycle``: the SD of the clearance over the swing of each cycle, then mean ± SD over the
  cycles (how much clearance changes within one swing).
- **TA profile**: TA pulse width / the participant's u_max of that channel (0..1), mean ± SD.
- **Delivered charge** per controller [mC]: FD = GS of both legs, OL = left TA, CL = right TA.
  The logged cumulative ``<channel>/charge_mc`` is the headline; the same total recomputed from
  pulse width × current × pulses (``frequency_hz`` × dt pulses per sample) is a cross-check.
  Reduction of closed against open loop: ``100 × (Q_OL − Q_CL) / Q_OL`` %.
- The same MTC and variability from the true clearance (simulation only), so the estimator's
  error (estimated − true MTC) is visible.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from fesdiagram.analysis.cycles import (
    CATCH_GROUPS,
    CONDITIONS,
    CycleSet,
    Run,
    charge_per_sample_mc,
)

CONTROLLERS: tuple[str, str, str] = ("FD", "OL", "CL")
"""Stimulation controllers whose charge is reported."""
CONTROLLER_CHANNELS: dict[str, dict[str, tuple[str, ...]]] = {
    "fd": {"FD": ("gs_left", "gs_right")},
    "ol_cl": {"FD": ("gs_left", "gs_right"), "OL": ("ta_left",), "CL": ("ta_right",)},
}
"""Which channels each controller drives, per run condition."""


@dataclass(frozen=True)
class MetricOptions:
    """Parameters of the metrics (the paper leaves the MTC window open)."""

    mtc_window: tuple[float, float] = (0.2, 0.8)
    """Mid-swing window where the MTC is searched, as fractions of swing (0 = toe-off,
    1 = heel strike). Healthy MTC falls at about 50 % of swing."""

    def __post_init__(self) -> None:
        a, b = self.mtc_window
        if not 0.0 <= a < b <= 1.0:
            raise ValueError(f"mtc_window: got {self.mtc_window}, must be 0 <= start < end <= 1")


def minimum_toe_clearance(
    curves: np.ndarray, toe_off_pct: np.ndarray, window: tuple[float, float] = (0.2, 0.8)
) -> tuple[np.ndarray, np.ndarray]:
    """MTC of each cycle and where it falls: ``(mtc (n,), mtc_pct (n,))``, NaN where none.

    ``curves`` (n, P) clearance over 0-100 %; ``toe_off_pct`` (n,) the swing onset of each cycle.
    """
    c = np.asarray(curves, dtype=float)
    n, p = c.shape
    pct = np.linspace(0.0, 100.0, p)
    to = np.asarray(toe_off_pct, dtype=float)[:, None]
    w0 = to + window[0] * (100.0 - to)
    w1 = to + window[1] * (100.0 - to)
    inner = np.zeros((n, p), dtype=bool)
    inner[:, 1:-1] = (c[:, 1:-1] < c[:, :-2]) & (c[:, 1:-1] <= c[:, 2:])
    candidate = inner & (pct[None, :] >= w0) & (pct[None, :] <= w1) & np.isfinite(c)
    masked = np.where(candidate, c, np.inf)
    idx = masked.argmin(axis=1)
    has = candidate.any(axis=1)
    mtc = np.where(has, masked[np.arange(n), idx], np.nan)
    where = np.where(has, pct[idx], np.nan)
    return mtc, where


def swing_mask(toe_off_pct: np.ndarray, num_points: int) -> np.ndarray:
    """(n, P) True at the swing points (percent >= toe-off) of each cycle."""
    pct = np.linspace(0.0, 100.0, num_points)
    return pct[None, :] >= np.asarray(toe_off_pct, dtype=float)[:, None]


def per_cycle_swing_sd(curves: np.ndarray, toe_off_pct: np.ndarray) -> np.ndarray:
    """SD (ddof 1) of each cycle's curve over its own swing points, (n,)."""
    c = np.asarray(curves, dtype=float)
    if c.shape[0] == 0:
        return np.zeros(0)
    m = swing_mask(toe_off_pct, c.shape[1]) & np.isfinite(c)
    k = m.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(m, c, 0.0).sum(axis=1) / k
        ss = np.where(m, (c - mean[:, None]) ** 2, 0.0).sum(axis=1)
        return np.where(k > 1, np.sqrt(ss / (k - 1)), np.nan)


def pointwise_swing_sd(curves: np.ndarray, toe_off_pct: np.ndarray) -> np.ndarray:
    """SD across cycles (ddof 1) at each swing point of the group, (k,) for k swing points.

    The group's swing starts at the median toe-off of its cycles.
    """
    c = np.asarray(curves, dtype=float)
    if c.shape[0] < 2:
        return np.zeros(0)
    pct = np.linspace(0.0, 100.0, c.shape[1])
    start = float(np.median(toe_off_pct))
    sd = np.std(c[:, pct >= start], axis=0, ddof=1)
    return sd[np.isfinite(sd)]


@dataclass(frozen=True)
class CycleMetrics:
    """Per-cycle metrics, row-aligned with the :class:`CycleSet` they were computed from."""

    mtc_m: np.ndarray
    """MTC from the estimated clearance [m]; NaN when the cycle has no MTC."""
    mtc_pct: np.ndarray
    """Where it falls [% of cycle]."""
    mtc_true_m: np.ndarray
    """MTC from the true clearance [m] (simulation; NaN otherwise)."""
    mtc_true_pct: np.ndarray
    swing_sd_m: np.ndarray
    """SD of the estimated clearance over the cycle's swing [m]."""
    swing_sd_true_m: np.ndarray
    ta_norm_peak: np.ndarray
    """Largest normalised TA pulse width of the cycle (fraction of u_max)."""

    @property
    def has_mtc(self) -> np.ndarray:
        return np.isfinite(self.mtc_m)


def cycle_metrics(cycles: CycleSet, options: MetricOptions = MetricOptions()) -> CycleMetrics:
    """MTC, swing SD and TA peak of every cycle (estimated and true clearance)."""
    est = cycles.curves["clearance_m"]
    true = cycles.curves["clearance_true_m"]
    mtc, mtc_pct = minimum_toe_clearance(est, cycles.toe_off_pct, options.mtc_window)
    mtc_t, mtc_t_pct = minimum_toe_clearance(true, cycles.toe_off_pct, options.mtc_window)
    ta = cycles.curves["ta_norm"]
    peak = np.where(np.isfinite(ta), ta, -np.inf).max(axis=1, initial=-np.inf)
    peak = np.where(np.isfinite(peak), peak, np.nan)
    return CycleMetrics(
        mtc_m=mtc,
        mtc_pct=mtc_pct,
        mtc_true_m=mtc_t,
        mtc_true_pct=mtc_t_pct,
        swing_sd_m=per_cycle_swing_sd(est, cycles.toe_off_pct),
        swing_sd_true_m=per_cycle_swing_sd(true, cycles.toe_off_pct),
        ta_norm_peak=peak,
    )


def _mean_sd(x: np.ndarray) -> tuple[float, float]:
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return math.nan, math.nan
    return float(x.mean()), float(x.std(ddof=1)) if x.size > 1 else math.nan


@dataclass(frozen=True)
class ConditionSummary:
    """Key numbers of one condition (group) in one walking scenario. Lengths in mm."""

    speed_m_s: float
    slope_deg: float
    group: str
    n_cycles: int
    n_participants: int
    n_no_mtc: int
    mtc_mean_mm: float
    mtc_sd_mm: float
    mtc_median_mm: float
    mtc_true_mean_mm: float
    mtc_true_sd_mm: float
    mtc_error_mean_mm: float
    """Mean of estimated − true MTC [mm] over cycles where both exist (simulation)."""
    mtc_error_sd_mm: float
    var_pointwise_mean_mm: float
    var_pointwise_sd_mm: float
    var_cycle_mean_mm: float
    var_cycle_sd_mm: float
    var_true_pointwise_mean_mm: float
    var_true_pointwise_sd_mm: float
    var_true_cycle_mean_mm: float
    var_true_cycle_sd_mm: float
    ta_peak_mean: float
    """Mean over cycles of the peak TA pulse width / u_max (0..1)."""
    ta_charge_per_cycle_mc: float
    """Mean TA charge per cycle [mC] (pulse width × current × pulses)."""
    n_toe_contact: int = 0
    """Cycles whose swing had a toe contact (a scuff; simulation only)."""

    @property
    def pct_no_mtc(self) -> float:
        return 100.0 * self.n_no_mtc / self.n_cycles if self.n_cycles else math.nan


def summarize_conditions(
    cycles: CycleSet,
    metrics: CycleMetrics,
    groups: Sequence[str] = (*CONDITIONS, *CATCH_GROUPS),
) -> list[ConditionSummary]:
    """One :class:`ConditionSummary` per (scenario, group) that has cycles."""
    rows: list[ConditionSummary] = []
    for speed, slope in cycles.scenarios():
        for group in groups:
            m = cycles.mask(group=group, speed_m_s=speed, slope_deg=slope)
            n = int(m.sum())
            if n == 0:
                continue
            to = cycles.toe_off_pct[m]
            mtc = metrics.mtc_m[m]
            mtc_t = metrics.mtc_true_m[m]
            both = np.isfinite(mtc) & np.isfinite(mtc_t)
            err_mean, err_sd = _mean_sd((mtc - mtc_t)[both] * 1e3)
            pw = pointwise_swing_sd(cycles.curves["clearance_m"][m], to) * 1e3
            pw_t = pointwise_swing_sd(cycles.curves["clearance_true_m"][m], to) * 1e3
            mtc_mean, mtc_sd = _mean_sd(mtc * 1e3)
            mtc_t_mean, mtc_t_sd = _mean_sd(mtc_t * 1e3)
            vc_mean, vc_sd = _mean_sd(metrics.swing_sd_m[m] * 1e3)
            vct_mean, vct_sd = _mean_sd(metrics.swing_sd_true_m[m] * 1e3)
            pw_mean, pw_sd = _mean_sd(pw)
            pwt_mean, pwt_sd = _mean_sd(pw_t)
            finite_mtc = mtc[np.isfinite(mtc)]
            rows.append(
                ConditionSummary(
                    speed_m_s=speed,
                    slope_deg=slope,
                    group=group,
                    n_cycles=n,
                    n_participants=len(set(cycles.participant[m].tolist())),
                    n_no_mtc=int((~np.isfinite(mtc)).sum()),
                    mtc_mean_mm=mtc_mean,
                    mtc_sd_mm=mtc_sd,
                    mtc_median_mm=(
                        float(np.median(finite_mtc) * 1e3) if finite_mtc.size else math.nan
                    ),
                    mtc_true_mean_mm=mtc_t_mean,
                    mtc_true_sd_mm=mtc_t_sd,
                    mtc_error_mean_mm=err_mean,
                    mtc_error_sd_mm=err_sd,
                    var_pointwise_mean_mm=pw_mean,
                    var_pointwise_sd_mm=pw_sd,
                    var_cycle_mean_mm=vc_mean,
                    var_cycle_sd_mm=vc_sd,
                    var_true_pointwise_mean_mm=pwt_mean,
                    var_true_pointwise_sd_mm=pwt_sd,
                    var_true_cycle_mean_mm=vct_mean,
                    var_true_cycle_sd_mm=vct_sd,
                    ta_peak_mean=_mean_sd(metrics.ta_norm_peak[m])[0],
                    ta_charge_per_cycle_mc=_mean_sd(cycles.ta_charge_mc[m])[0],
                    n_toe_contact=int(cycles.toe_contact[m].sum()),
                )
            )
    return rows


@dataclass(frozen=True)
class CurveGroup:
    """Mean ± SD of one group's curves in one scenario."""

    mean: np.ndarray
    sd: np.ndarray
    n: int
    toe_off_pct: float
    """Median toe-off of the group's cycles [%]."""
    curves: np.ndarray | None = None
    """Every cycle's curve (n, P) when kept (for the faint background of a profile plot)."""


@dataclass(frozen=True)
class CurveSummary:
    """Mean ± SD curves of one signal per scenario ``(speed_m_s, slope_deg)`` and group."""

    signal: str
    percent: np.ndarray
    groups: dict[tuple[float, float], dict[str, CurveGroup]]

    @property
    def scenarios(self) -> list[tuple[float, float]]:
        return sorted(self.groups)


def summarize_curves(
    cycles: CycleSet,
    signal: str,
    *,
    groups: Sequence[str] = CONDITIONS,
    keep_curves: bool = False,
) -> CurveSummary:
    """Mean ± SD (ddof 1) over cycles of ``signal`` per scenario and group."""
    data = cycles.curves[signal]
    out: dict[tuple[float, float], dict[str, CurveGroup]] = {}
    for scenario in cycles.scenarios():
        per: dict[str, CurveGroup] = {}
        for group in groups:
            m = cycles.mask(group=group, speed_m_s=scenario[0], slope_deg=scenario[1])
            if not m.any():
                continue
            x = data[m]
            with np.errstate(invalid="ignore"):
                sd = x.std(axis=0, ddof=1) if x.shape[0] > 1 else np.zeros(x.shape[1])
            per[group] = CurveGroup(
                mean=x.mean(axis=0),
                sd=sd,
                n=int(x.shape[0]),
                toe_off_pct=float(np.median(cycles.toe_off_pct[m])),
                curves=x.copy() if keep_curves else None,
            )
        out[scenario] = per
    return CurveSummary(signal=signal, percent=cycles.percent, groups=out)


@dataclass(frozen=True)
class ChargeRecord:
    """Charge delivered by one controller in one run."""

    path: str
    participant: str
    speed_m_s: float
    slope_deg: float
    run_condition: str
    controller: str
    channels: tuple[str, ...]
    total_mc: float
    """Logged cumulative charge at the end of the run, summed over the controller's channels."""
    total_from_pulses_mc: float
    """The same recomputed from pulse width × current × pulses."""
    duration_s: float
    n_stimulated_cycles: int
    """Kept stimulated cycles of the controller's leg(s)."""
    t: np.ndarray = field(repr=False)
    cumulative_mc: np.ndarray = field(repr=False)
    """Logged cumulative charge over the run [mC] (for the cumulative-charge figure)."""

    @property
    def per_stimulated_cycle_mc(self) -> float:
        return self.total_mc / self.n_stimulated_cycles if self.n_stimulated_cycles else math.nan


@dataclass(frozen=True)
class ChargeReduction:
    """Closed- against open-loop charge for one participant and scenario (or pooled)."""

    participant: str
    """Participant name, or ``"all"`` for the pooled value."""
    speed_m_s: float
    slope_deg: float
    ol_mc: float
    cl_mc: float

    @property
    def reduction_pct(self) -> float:
        """``100 × (Q_OL − Q_CL) / Q_OL`` [%]; positive when closed loop used less charge."""
        return 100.0 * (self.ol_mc - self.cl_mc) / self.ol_mc if self.ol_mc > 0 else math.nan


def percentage_reduction(open_loop_mc: float, closed_loop_mc: float) -> float:
    """``100 × (open − closed) / open`` [%] (NaN when open loop delivered nothing)."""
    return ChargeReduction("", 0.0, 0.0, open_loop_mc, closed_loop_mc).reduction_pct


def charge_records(runs: Sequence[Run], cycles: CycleSet | None = None) -> list[ChargeRecord]:
    """Delivered charge per controller for every stimulated run."""
    out: list[ChargeRecord] = []
    for i, run in enumerate(runs):
        table = CONTROLLER_CHANNELS.get(run.meta.condition)
        if not table:
            continue
        log = run.log
        t = np.asarray(log.t, dtype=float)
        dt = float(np.median(np.diff(t))) if t.size > 1 else 0.01
        duration = float(t[-1] - t[0] + dt) if t.size else 0.0
        for controller, channels in table.items():
            cumulative = np.zeros(t.shape[0])
            from_pulses = 0.0
            for ch in channels:
                view = log.channel(ch)
                cumulative = cumulative + np.nan_to_num(np.asarray(view.charge_mc, dtype=float))
                from_pulses += float(
                    charge_per_sample_mc(
                        view.pulse_width_us, view.current_ma, run.meta.frequency_hz, dt
                    ).sum()
                )
            legs = {ch.rsplit("_", 1)[1] for ch in channels}
            n_stim = 0
            if cycles is not None:
                m = (cycles.run_index == i) & cycles.stimulated & np.isin(cycles.leg, list(legs))
                n_stim = int(m.sum())
            out.append(
                ChargeRecord(
                    path=str(run.path),
                    participant=run.meta.participant,
                    speed_m_s=run.meta.speed_m_s,
                    slope_deg=run.meta.slope_deg,
                    run_condition=run.meta.condition,
                    controller=controller,
                    channels=channels,
                    total_mc=float(cumulative[-1]) if cumulative.size else 0.0,
                    total_from_pulses_mc=from_pulses,
                    duration_s=duration,
                    n_stimulated_cycles=n_stim,
                    t=t - (t[0] if t.size else 0.0),
                    cumulative_mc=cumulative,
                )
            )
    return out


def charge_reductions(records: Sequence[ChargeRecord]) -> list[ChargeReduction]:
    """Closed vs open loop per participant and scenario, then pooled per scenario and overall.

    Only ``ol_cl`` runs count (OL and CL walked together). Pooled rows (participant ``"all"``)
    sum the charge over participants; the overall row has NaN speed and slope.
    """
    by_key: dict[tuple[str, float, float], dict[str, float]] = {}
    for r in records:
        if r.run_condition != "ol_cl" or r.controller not in ("OL", "CL"):
            continue
        key = (r.participant, r.speed_m_s, r.slope_deg)
        entry = by_key.setdefault(key, {"OL": 0.0, "CL": 0.0})
        entry[r.controller] += r.total_mc
    rows = [
        ChargeReduction(p, s, a, v["OL"], v["CL"]) for (p, s, a), v in sorted(by_key.items())
    ]
    scenarios = sorted({(s, a) for (_, s, a) in by_key})
    for s, a in scenarios:
        ol = sum(v["OL"] for (_, s2, a2), v in by_key.items() if (s2, a2) == (s, a))
        cl = sum(v["CL"] for (_, s2, a2), v in by_key.items() if (s2, a2) == (s, a))
        rows.append(ChargeReduction("all", s, a, ol, cl))
    if by_key:
        rows.append(
            ChargeReduction(
                "all",
                math.nan,
                math.nan,
                sum(v["OL"] for v in by_key.values()),
                sum(v["CL"] for v in by_key.values()),
            )
        )
    return rows


@dataclass(frozen=True)
class MtcDistribution:
    """MTC values [mm] of one group in one scenario, and how many cycles had none."""

    values_mm: np.ndarray
    n_cycles: int
    n_no_mtc: int


def mtc_by_condition(
    cycles: CycleSet,
    metrics: CycleMetrics,
    *,
    groups: Sequence[str] = CONDITIONS,
    true_clearance: bool = False,
) -> dict[tuple[float, float], dict[str, MtcDistribution]]:
    """MTC distributions per scenario ``(speed, slope)`` and group (for the MTC figure)."""
    mtc = metrics.mtc_true_m if true_clearance else metrics.mtc_m
    out: dict[tuple[float, float], dict[str, MtcDistribution]] = {}
    for speed, slope in cycles.scenarios():
        per: dict[str, MtcDistribution] = {}
        for group in groups:
            m = cycles.mask(group=group, speed_m_s=speed, slope_deg=slope)
            if not m.any():
                continue
            v = mtc[m]
            per[group] = MtcDistribution(
                values_mm=v[np.isfinite(v)] * 1e3,
                n_cycles=int(m.sum()),
                n_no_mtc=int((~np.isfinite(v)).sum()),
            )
        out[(speed, slope)] = per
    return out
