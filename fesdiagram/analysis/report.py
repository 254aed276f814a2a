"""The report folder: figures (PNG + SVG), tables (Markdown + CSV), summary.md and index.html.

``index.html`` references the images and files by relative paths and has no scripts or remote
resources, so it opens straight from disk (double-click) and can be zipped and mailed.
"""

from __future__ import annotations

import csv
import html
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from fesdiagram import __version__
from fesdiagram.analysis import figures
from fesdiagram.analysis.cycles import CATCH_GROUPS, CONDITIONS, DROP_REASONS
from fesdiagram.analysis.metrics import mtc_by_condition
from fesdiagram.analysis.permutation import all_pairs
from fesdiagram.analysis.pipeline import AnalysisResult
from fesdiagram.analysis.significance import Significance

FIGURES: tuple[tuple[str, str], ...] = (
    ("clearance", "Toe clearance over the gait cycle"),
    ("clearance_true", "True toe clearance (simulation)"),
    ("ankle", "Ankle angle in swing"),
    ("knee", "Knee angle in swing"),
    ("hip", "Hip angle in swing"),
    ("mtc", "Minimum toe clearance per condition"),
    ("ta_profiles", "TA stimulation profiles, OL vs CL"),
    ("charge", "Cumulative charge per controller"),
)
ANGLE_FIGURES = {"ankle": "ankle_deg", "knee": "knee_deg", "hip": "hip_deg"}


def _fmt(x: float | None, digits: int = 1) -> str:
    if x is None or not math.isfinite(float(x)):
        return "–"
    return f"{x:.{digits}f}"


def _pm(mean: float, sd: float, digits: int = 1) -> str:
    if not math.isfinite(mean):
        return "–"
    return f"{mean:.{digits}f} ± {_fmt(sd, digits)}"


def _regions_text(mask_regions: list[tuple[int, int]], pct: np.ndarray) -> str:
    if not mask_regions:
        return "none"
    return ", ".join(
        f"{pct[a]:.0f} %" if a == b else f"{pct[a]:.0f}–{pct[b]:.0f} %" for a, b in mask_regions
    )


@dataclass
class _Doc:
    """A tiny document model rendered both as Markdown and as HTML."""

    blocks: list[tuple[str, Any]] = field(default_factory=list)

    def h(self, level: int, text: str) -> None:
        self.blocks.append(("h", (level, text)))

    def p(self, text: str) -> None:
        self.blocks.append(("p", text))

    def bullets(self, items: Sequence[str]) -> None:
        self.blocks.append(("ul", list(items)))

    def table(self, header: Sequence[str], rows: Sequence[Sequence[Any]]) -> None:
        cells = [[str(c) for c in r] for r in rows]
        self.blocks.append(("table", ([str(h) for h in header], cells)))

    def markdown(self) -> str:
        out: list[str] = []
        for kind, value in self.blocks:
            if kind == "h":
                out.append("#" * value[0] + " " + value[1])
            elif kind == "p":
                out.append(value)
            elif kind == "ul":
                out.append("\n".join(f"- {v}" for v in value))
            elif kind == "table":
                header, rows = value
                out.append(markdown_table(header, rows))
            out.append("")
        return "\n".join(out)

    def html(self) -> str:
        out: list[str] = []
        for kind, value in self.blocks:
            if kind == "h":
                out.append(f"<h{value[0] + 1}>{html.escape(value[1])}</h{value[0] + 1}>")
            elif kind == "p":
                out.append(f"<p>{html.escape(value)}</p>")
            elif kind == "ul":
                out.append("<ul>" + "".join(f"<li>{html.escape(v)}</li>" for v in value) + "</ul>")
            elif kind == "table":
                out.append(html_table(*value))
        return "\n".join(out)


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    """A GitHub-style Markdown table."""
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def html_table(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    head = "".join(f"<th>{html.escape(str(h))}</th>" for h in header)
    body = "".join(
        "<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in row) + "</tr>" for row in rows
    )
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def write_csv(path: Path, header: Sequence[str], rows: Sequence[Sequence[Any]]) -> Path:
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        w.writerows(rows)
    return path


# ---------------------------------------------------------------------------------------------
# tables


def variability_rows(result: AnalysisResult) -> tuple[list[str], list[list[Any]], list[list[Any]]]:
    """(header, display rows, numeric rows) of the swing-clearance variability table."""
    header = [
        "speed [m/s]",
        "slope [deg]",
        "condition",
        "cycles",
        "pointwise SD mean [mm]",
        "pointwise SD sd [mm]",
        "per-cycle SD mean [mm]",
        "per-cycle SD sd [mm]",
        "true pointwise SD mean [mm]",
        "true pointwise SD sd [mm]",
    ]
    display_header = [
        "speed [m/s]",
        "slope [°]",
        "condition",
        "cycles",
        "swing SD across cycles [mm] (mean ± SD)",
        "SD within each swing [mm] (mean ± SD)",
        "true clearance, across cycles [mm]",
    ]
    display, numeric = [], []
    for r in result.conditions:
        numeric.append(
            [r.speed_m_s, r.slope_deg, r.group, r.n_cycles, r.var_pointwise_mean_mm,
             r.var_pointwise_sd_mm, r.var_cycle_mean_mm, r.var_cycle_sd_mm,
             r.var_true_pointwise_mean_mm, r.var_true_pointwise_sd_mm]
        )
        display.append(
            [f"{r.speed_m_s:.1f}", f"{r.slope_deg:+.0f}", r.group, r.n_cycles,
             _pm(r.var_pointwise_mean_mm, r.var_pointwise_sd_mm, 2),
             _pm(r.var_cycle_mean_mm, r.var_cycle_sd_mm, 2),
             _pm(r.var_true_pointwise_mean_mm, r.var_true_pointwise_sd_mm, 2)]
        )
    return header, numeric, [display_header, *display]


def _condition_csv(result: AnalysisResult, path: Path) -> Path:
    from dataclasses import asdict

    rows = [asdict(r) for r in result.conditions]
    header = list(rows[0]) + ["pct_no_mtc"] if rows else ["group"]
    return write_csv(
        path, header, [[*r.values(), c.pct_no_mtc] for r, c in zip(rows, result.conditions,
                                                                     strict=True)]
    )


def _cycles_csv(result: AnalysisResult, path: Path) -> Path:
    c, m = result.cycles, result.cycle_metrics
    header = ["log", "participant", "run_condition", "group", "leg", "speed_m_s", "slope_deg",
              "stimulated", "start_s", "duration_s", "toe_off_pct", "mtc_mm", "mtc_pct",
              "mtc_true_mm", "swing_sd_mm", "ta_peak_of_u_max", "ta_charge_mc", "gs_charge_mc",
              "toe_contact"]
    rows = [
        [Path(c.path[i]).name, c.participant[i], c.run_condition[i], c.group[i], c.leg[i],
         c.speed_m_s[i], c.slope_deg[i], int(c.stimulated[i]), round(float(c.start_s[i]), 3),
         round(float(c.duration_s[i]), 3), round(float(c.toe_off_pct[i]), 2),
         m.mtc_m[i] * 1e3, m.mtc_pct[i], m.mtc_true_m[i] * 1e3, m.swing_sd_m[i] * 1e3,
         m.ta_norm_peak[i], c.ta_charge_mc[i], c.gs_charge_mc[i], int(c.toe_contact[i])]
        for i in range(c.num_cycles)
    ]
    return write_csv(path, header, rows)


def _significance_rows(sig: Significance, pct: np.ndarray) -> list[list[Any]]:
    rows = []
    for scenario in sorted(sig.results):
        for (a, b), r in sig.results[scenario].items():
            rows.append([sig.signal, sig.test, f"{scenario[0]:.1f}", f"{scenario[1]:+.0f}",
                         f"{a} vs {b}", r.n_a, r.n_b, r.n_permutations, "yes" if r.exact else "no",
                         _regions_text(r.regions(False), pct),
                         _regions_text(r.regions(True), pct)])
    return rows


SIGNIFICANCE_HEADER = ["signal", "test", "speed [m/s]", "slope [°]", "pair", "n a", "n b",
                       "permutations", "exact", "pointwise p<alpha", "family-wise p<alpha"]


# ---------------------------------------------------------------------------------------------
# summary


def _charge_numbers(result: AnalysisResult) -> dict[str, float]:
    ol = [r for r in result.charge if r.run_condition == "ol_cl" and r.controller == "OL"]
    cl = [r for r in result.charge if r.run_condition == "ol_cl" and r.controller == "CL"]
    q_ol, q_cl = sum(r.total_mc for r in ol), sum(r.total_mc for r in cl)
    n_ol, n_cl = sum(r.n_stimulated_cycles for r in ol), sum(r.n_stimulated_cycles for r in cl)
    per_ol = q_ol / n_ol if n_ol else math.nan
    per_cl = q_cl / n_cl if n_cl else math.nan
    return {
        "ol_mc": q_ol,
        "cl_mc": q_cl,
        "reduction_pct": 100 * (q_ol - q_cl) / q_ol if q_ol > 0 else math.nan,
        "ol_per_cycle_mc": per_ol,
        "cl_per_cycle_mc": per_cl,
        "per_cycle_reduction_pct": (
            100 * (per_ol - per_cl) / per_ol if math.isfinite(per_ol) and per_ol > 0 else math.nan
        ),
        "n_ol_cycles": n_ol,
        "n_cl_cycles": n_cl,
        "max_logged_vs_pulses_pct": max(
            (
                abs(r.total_mc - r.total_from_pulses_mc) / r.total_from_pulses_mc * 100
                for r in result.charge
                if r.total_from_pulses_mc > 0
            ),
            default=0.0,
        ),
    }


def _mtc_window_mask(result: AnalysisResult, scenario: tuple[float, float]) -> np.ndarray:
    """Cycle points inside the MTC window of a scenario (median toe-off of its groups)."""
    per = result.curves["clearance_m"].groups.get(scenario, {})
    toe_off = float(np.median([g.toe_off_pct for g in per.values()])) if per else 60.0
    a, b = result.options.metrics.mtc_window
    pct = result.cycles.percent
    return (pct >= toe_off + a * (100 - toe_off)) & (pct <= toe_off + b * (100 - toe_off))


def _key_numbers(result: AnalysisResult) -> list[str]:
    """The answer in a few lines: MTC per condition, charge saved, where CL beat FD."""
    c, m = result.cycles, result.cycle_metrics
    parts = []
    for g in CONDITIONS:
        sel = c.mask(group=g)
        if not sel.any():
            continue
        v = m.mtc_m[sel] * 1e3
        ok = np.isfinite(v)
        sd = float(np.std(v[ok], ddof=1)) if ok.sum() > 1 else math.nan
        mean = float(v[ok].mean()) if ok.any() else math.nan
        parts.append(f"{g} {_pm(mean, sd)} mm (n={int(sel.sum())}, "
                     f"no MTC {100 * (~ok).mean():.0f} %)")
    items = ["MTC, all scenarios pooled: " + "; ".join(parts)] if parts else []
    q = _charge_numbers(result)
    if q["ol_mc"] > 0:
        items.append(
            f"TA charge, closed vs open loop: {_fmt(q['reduction_pct'])} % less in total "
            f"({_fmt(q['cl_mc'], 2)} vs {_fmt(q['ol_mc'], 2)} mC), "
            f"{_fmt(q['per_cycle_reduction_pct'])} % less per stimulated cycle"
        )
    sig = result.clearance_tests.get(result.options.test)
    if sig is not None:
        for other in ("FD", "OL", "OFF"):
            n_tested = n_higher = n_lower = 0
            for scenario, per in sig.results.items():
                pair = (other, "CL") if (other, "CL") in per else None
                if pair is None:
                    continue
                n_tested += 1
                r = per[pair]
                window = _mtc_window_mask(result, scenario) & r.significant
                # statistic is other - CL: negative = CL higher
                n_higher += bool(np.any(r.statistic[window] < 0))
                n_lower += bool(np.any(r.statistic[window] > 0))
            if n_tested:
                items.append(
                    f"Toe clearance in the MTC window, CL vs {other} ({sig.test} test, pointwise "
                    f"p<{sig.alpha:g}): CL higher in {n_higher}, lower in {n_lower} of "
                    f"{n_tested} scenarios"
                )
    return items


def build_summary(result: AnalysisResult) -> _Doc:
    """The key numbers as a document (rendered to summary.md and into index.html): the
    sections in order, each written by its own function below."""
    doc = _Doc()
    doc.h(1, "fesdiagram analysis: toe clearance and stimulation")
    doc.p(
        "Did the closed loop keep the toe clear with less stimulation, at every speed and "
        "slope? Conditions: OFF (no FES), FD (GS stimulation inducing foot drop), OL (left TA, "
        "open-loop trapezoid), CL (right TA, closed-loop assist-as-needed). Only cycles drawn "
        "for stimulation count as FD/OL/CL; the unstimulated 'catch' cycles are kept apart."
    )
    doc.h(2, "Key numbers")
    doc.bullets(_key_numbers(result))
    for section in (_input_section, _cycles_section, _charge_section, _mtc_section,
                    _toe_contact_section, _tests_section, _settings_section):
        section(doc, result)
    return doc


def _input_section(doc: _Doc, result: AnalysisResult) -> None:
    """The logs analysed: per condition, participants, scenarios, skipped."""
    c = result.cycles
    by_cond: dict[str, int] = {}
    for run in result.runs:
        by_cond[run.meta.condition] = by_cond.get(run.meta.condition, 0) + 1
    participants = sorted({run.meta.participant for run in result.runs})
    doc.h(2, "Input")
    per_condition = ", ".join(f"{k}: {v}" for k, v in sorted(by_cond.items()))
    items = [
        f"{len(result.runs)} logs analysed ({per_condition}); "
        f"participants: {', '.join(participants)}",
        f"walking scenarios (speed, slope): {len(c.scenarios())}",
    ]
    if result.skipped_incomplete:
        items.append(
            f"{len(result.skipped_incomplete)} incomplete logs skipped: "
            + ", ".join(p.name for p in result.skipped_incomplete)
        )
    doc.bullets(items)


def _cycles_section(doc: _Doc, result: AnalysisResult) -> None:
    """Kept cycles per group and why the others were dropped."""
    c = result.cycles
    doc.h(2, "Cycles")
    counts = c.counts()
    dropped = c.dropped_total()
    doc.table(
        ["group", *CONDITIONS, *CATCH_GROUPS],
        [["kept cycles", *[counts[g] for g in (*CONDITIONS, *CATCH_GROUPS)]]],
    )
    doc.p(
        f"Dropped: {sum(dropped.values())} cycles ("
        + ", ".join(f"{r.replace('_', ' ')} {dropped[r]}" for r in DROP_REASONS)
        + "). 'incomplete' are the partial cycles before the first and after the last heel "
        "strike of each log."
    )


def _charge_section(doc: _Doc, result: AnalysisResult) -> None:
    """Delivered TA charge, closed against open loop, per scenario."""
    doc.h(2, "Delivered charge (closed vs open loop)")
    q = _charge_numbers(result)
    doc.bullets(
        [
            f"Total TA charge: OL {_fmt(q['ol_mc'], 2)} mC, CL {_fmt(q['cl_mc'], 2)} mC: "
            f"reduction of CL against OL {_fmt(q['reduction_pct'])} %",
            f"Per stimulated cycle: OL {_fmt(q['ol_per_cycle_mc'], 4)} mC "
            f"({q['n_ol_cycles']} cycles), CL {_fmt(q['cl_per_cycle_mc'], 4)} mC "
            f"({q['n_cl_cycles']} cycles): reduction {_fmt(q['per_cycle_reduction_pct'])} %",
            "Largest difference between the logged cumulative charge and pulse width × current "
            f"× pulses: {_fmt(q['max_logged_vs_pulses_pct'], 2)} %",
        ]
    )
    rows = []
    for r in result.charge_reduction:
        if r.participant != "all" or not math.isfinite(r.speed_m_s):
            continue
        rows.append([f"{r.speed_m_s:.1f}", f"{r.slope_deg:+.0f}", _fmt(r.ol_mc, 3),
                     _fmt(r.cl_mc, 3), _fmt(r.reduction_pct)])
    if rows:
        doc.table(["speed [m/s]", "slope [°]", "OL [mC]", "CL [mC]", "reduction [%]"], rows)


def _mtc_section(doc: _Doc, result: AnalysisResult) -> None:
    """Minimum toe clearance per condition and scenario."""
    c = result.cycles
    opts = result.options
    window = opts.metrics.mtc_window
    doc.h(2, "Minimum toe clearance (MTC) per condition")
    doc.p(
        f"MTC: smallest local minimum of the swing clearance within {window[0]:.0%}–"
        f"{window[1]:.0%} of swing, mean ± SD [mm] (cycles; cycles without an MTC)."
    )
    rows = []
    for speed, slope in c.scenarios():
        row: list[Any] = [f"{speed:.1f}", f"{slope:+.0f}"]
        for g in CONDITIONS:
            s = next(
                (x for x in result.conditions
                 if x.group == g and x.speed_m_s == speed and x.slope_deg == slope),
                None,
            )
            row.append("–" if s is None else
                       f"{_pm(s.mtc_mean_mm, s.mtc_sd_mm)} ({s.n_cycles}; {s.n_no_mtc})")
        rows.append(row)
    doc.table(["speed [m/s]", "slope [°]", *CONDITIONS], rows)


def _toe_contact_section(doc: _Doc, result: AnalysisResult) -> None:
    """Simulation only: toe contacts in swing, and the estimator's MTC against the truth."""
    if not result.has_true_clearance:
        return
    c = result.cycles
    doc.h(2, "Toe contacts in swing (trip risk)")
    doc.p("Cycles whose swing touched the belt with the toe (a scuff: the walker's foot "
          "meets the belt instead of passing through it), of the cycles kept (simulation).")
    rows = []
    for speed, slope in c.scenarios():
        row = [f"{speed:.1f}", f"{slope:+.0f}"]
        for g in CONDITIONS:
            s = next(
                (x for x in result.conditions
                 if x.group == g and x.speed_m_s == speed and x.slope_deg == slope),
                None,
            )
            row.append("–" if s is None else f"{s.n_toe_contact} of {s.n_cycles}")
        rows.append(row)
    doc.table(["speed [m/s]", "slope [°]", *CONDITIONS], rows)
    rows = []
    for g in CONDITIONS:
        sel = [x for x in result.conditions if x.group == g]
        if not sel:
            continue
        m = c.mask(group=g)
        est, true = result.cycle_metrics.mtc_m[m], result.cycle_metrics.mtc_true_m[m]
        both = np.isfinite(est) & np.isfinite(true)
        err = (est - true)[both] * 1e3
        rows.append([g, _pm(float(np.nanmean(true * 1e3)) if np.isfinite(true).any()
                            else math.nan, float(np.nanstd(true * 1e3, ddof=1))
                            if np.isfinite(true).sum() > 1 else math.nan),
                     _pm(float(err.mean()) if err.size else math.nan,
                         float(err.std(ddof=1)) if err.size > 1 else math.nan, 2)])
    doc.p("Estimator check (simulation): MTC of the true clearance and the error of the "
          "estimated MTC (estimated − true), all scenarios pooled.")
    doc.table(["condition", "true MTC [mm]", "estimated − true [mm]"], rows)


def _tests_section(doc: _Doc, result: AnalysisResult) -> None:
    """Where the toe clearance differs: the permutation tests' regions."""
    c = result.cycles
    opts = result.options
    doc.h(2, "Where the toe clearance differs (permutation tests)")
    pct = c.percent
    for test, sig in result.clearance_tests.items():
        what = ("cycles pooled over participants, labels permuted" if test == "unpaired"
                else "participant means, signs flipped")
        doc.p(f"{test.capitalize()} test ({what}); statistic {sig.statistic}, "
              f"{sig.n_permutations} permutations, seed {opts.seed}, alpha {sig.alpha:g}.")
        rows = []
        for scenario in sorted(sig.results):
            for a, b in all_pairs(list(CONDITIONS)):
                r = sig.results[scenario].get((a, b))
                if r is None:
                    continue
                rows.append([f"{scenario[0]:.1f}", f"{scenario[1]:+.0f}", f"{a} vs {b}",
                             _regions_text(r.regions(False), pct),
                             _regions_text(r.regions(True), pct)])
        if rows:
            doc.table(["speed [m/s]", "slope [°]", "pair", "pointwise p<alpha",
                       "family-wise p<alpha"], rows)
        else:
            doc.p("No pair had enough cycles (or participants) for this test.")


def _settings_section(doc: _Doc, result: AnalysisResult) -> None:
    """The analysis settings and the version."""
    opts = result.options
    window = opts.metrics.mtc_window
    doc.h(2, "Settings")
    doc.bullets(
        [
            f"events: {opts.cycles.events}; cycle {opts.cycles.num_points} points; duration "
            f"{opts.cycles.min_duration_s}–{opts.cycles.max_duration_s} s; toe-off "
            f"{opts.cycles.toe_off_pct_range[0]:.0f}–{opts.cycles.toe_off_pct_range[1]:.0f} %",
            f"MTC window {window[0]:.2f}–{window[1]:.2f} of swing",
            f"figures' significance bars: {opts.test} test, "
            f"{'family-wise' if opts.fwer else 'pointwise'}",
            f"fesdiagram {__version__}",
        ]
    )


# ---------------------------------------------------------------------------------------------
# writing


@dataclass(frozen=True)
class ReportFiles:
    """Paths of everything :func:`write_report` wrote."""

    folder: Path
    figures: dict[str, list[Path]]
    tables: dict[str, Path]
    summary: Path
    index: Path


def make_figures(result: AnalysisResult) -> dict[str, Any]:
    """Every figure of the report as ``name -> Figure`` (not saved)."""
    opts = result.options
    sig = result.significance
    out: dict[str, Any] = {}
    out["clearance"] = figures.plot_condition_curves(
        result.curves["clearance_m"], sig.get("clearance_m"),
        mtc_window=opts.metrics.mtc_window, fwer=opts.fwer,
        title="Toe clearance over the gait cycle (mean ± SD)",
    )
    if result.has_true_clearance:
        out["clearance_true"] = figures.plot_condition_curves(
            result.curves["clearance_true_m"], None, mtc_window=opts.metrics.mtc_window,
            title="True toe clearance (simulation; mean ± SD)",
        )
    for name, signal in ANGLE_FIGURES.items():
        if signal not in result.curves or not np.isfinite(result.cycles.curves[signal]).any():
            continue  # not logged (hardware and replay logs have no joint angles)
        label = figures.SIGNAL_LABELS[signal][0]
        out[name] = figures.plot_condition_curves(
            result.curves[signal], sig.get(signal), mtc_window=None, swing_only=True,
            fwer=opts.fwer, title=f"{label} in swing (mean ± SD)",
        )
    out["mtc"] = figures.plot_mtc_distributions(mtc_by_condition(result.cycles,
                                                                 result.cycle_metrics))
    out["ta_profiles"] = figures.plot_ta_profiles(result.ta_profiles)
    out["charge"] = figures.plot_cumulative_charge(result.charge)
    return out


_CSS = """
body { font-family: -apple-system, Segoe UI, Helvetica, Arial, sans-serif; margin: 2em auto;
       max-width: 1200px; color: #222; line-height: 1.4; }
table { border-collapse: collapse; margin: 0.6em 0 1.2em; font-size: 0.9em; }
th, td { border: 1px solid #bbb; padding: 3px 8px; text-align: left; }
th { background: #eee; }
figure { margin: 1.5em 0; }
figure img { max-width: 100%; border: 1px solid #ddd; }
figcaption { font-weight: bold; margin-bottom: 0.3em; }
.files a { margin-right: 1em; }
"""


def write_report(
    result: AnalysisResult,
    out_dir: str | os.PathLike[str],
    *,
    formats: Sequence[str] = ("png", "svg"),
) -> ReportFiles:
    """Write figures, tables, ``summary.md`` and ``index.html`` into ``out_dir``."""
    folder = Path(out_dir)
    folder.mkdir(parents=True, exist_ok=True)
    fig_dir = folder / "figures"
    written: dict[str, list[Path]] = {}
    for name, fig in make_figures(result).items():
        written[name] = figures.save_figure(fig, fig_dir, name, formats=formats)
    header, numeric, display = variability_rows(result)
    tables = _write_tables(result, folder, header, numeric, display)
    doc = build_summary(result)
    summary = folder / "summary.md"
    summary.write_text(doc.markdown(), encoding="utf-8")
    index = folder / "index.html"
    index.write_text(_index_html(doc, folder, written, tables, display), encoding="utf-8")
    return ReportFiles(folder=folder, figures=written, tables=tables, summary=summary,
                       index=index)


def _write_tables(result: AnalysisResult, folder: Path, header: list[str],
                  numeric: list[list[Any]], display: list[list[Any]]) -> dict[str, Path]:
    """Every table of the report (CSV, and the variability table as Markdown); by name."""
    tables: dict[str, Path] = {}
    tables["variability_csv"] = write_csv(folder / "variability.csv", header, numeric)
    var_md = (
        "# Within-cycle variability of swing toe clearance\n\n"
        "Across cycles: at every swing point the SD over cycles, then mean ± SD over the swing "
        "points. Within each swing: the SD of each cycle's swing clearance, then mean ± SD over "
        "cycles. mm.\n\n" + markdown_table(display[0], display[1:]) + "\n"
    )
    tables["variability_md"] = folder / "variability.md"
    tables["variability_md"].write_text(var_md, encoding="utf-8")
    tables["conditions_csv"] = _condition_csv(result, folder / "conditions.csv")
    tables["cycles_csv"] = _cycles_csv(result, folder / "cycles.csv")
    tables["charge_csv"] = write_csv(
        folder / "charge.csv",
        ["log", "participant", "speed_m_s", "slope_deg", "run_condition", "controller",
         "channels", "total_mc", "total_from_pulses_mc", "duration_s", "stimulated_cycles",
         "mc_per_stimulated_cycle"],
        [[Path(r.path).name, r.participant, r.speed_m_s, r.slope_deg, r.run_condition,
          r.controller, "+".join(r.channels), r.total_mc, r.total_from_pulses_mc, r.duration_s,
          r.n_stimulated_cycles, r.per_stimulated_cycle_mc] for r in result.charge],
    )
    tables["charge_reduction_csv"] = write_csv(
        folder / "charge_reduction.csv",
        ["participant", "speed_m_s", "slope_deg", "ol_mc", "cl_mc", "reduction_pct"],
        [[r.participant, r.speed_m_s, r.slope_deg, r.ol_mc, r.cl_mc, r.reduction_pct]
         for r in result.charge_reduction],
    )
    sig_rows: list[list[Any]] = []
    for sig in result.significance.values():
        sig_rows += _significance_rows(sig, result.cycles.percent)
    for test, sig in result.clearance_tests.items():
        if test != result.options.test:
            sig_rows += _significance_rows(sig, result.cycles.percent)
    tables["significance_csv"] = write_csv(folder / "significance.csv", SIGNIFICANCE_HEADER,
                                           sig_rows)
    tables["dropped_csv"] = write_csv(
        folder / "dropped.csv",
        ["log", "leg", *DROP_REASONS],
        [[Path(p).name, leg, *[d[r] for r in DROP_REASONS]]
         for (p, leg), d in sorted(result.cycles.dropped.items())],
    )
    return tables


def _index_html(doc: _Doc, folder: Path, written: dict[str, list[Path]],
                tables: dict[str, Path], display: list[list[Any]]) -> str:
    """The report's ``index.html``: the summary, the figures, the variability table, the
    files."""
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        "<title>fesdiagram analysis</title>",
        f"<style>{_CSS}</style></head><body>",
        doc.html(),
        "<h2>Figures</h2>",
    ]
    titles = dict(FIGURES)
    for name, paths in written.items():
        png = next((p for p in paths if p.suffix == ".png"), paths[0])
        links = " ".join(
            f'<a href="{html.escape(p.relative_to(folder).as_posix())}">{p.suffix[1:].upper()}</a>'
            for p in paths
        )
        parts.append(
            f'<figure id="{name}"><figcaption>{html.escape(titles.get(name, name))}</figcaption>'
            f'<img src="{html.escape(png.relative_to(folder).as_posix())}" '
            f'alt="{html.escape(titles.get(name, name))}">'
            f'<div class="files">{links}</div></figure>'
        )
    parts.append("<h2>Variability of swing toe clearance</h2>")
    parts.append(html_table(display[0], display[1:]))
    parts.append("<h2>Files</h2><ul class=\"files\">")
    for path in tables.values():
        rel = html.escape(path.relative_to(folder).as_posix())
        parts.append(f'<li><a href="{rel}">{rel}</a></li>')
    parts.append('<li><a href="summary.md">summary.md</a></li></ul>')
    parts.append("</body></html>")
    return "\n".join(parts)
