"""The paper's figures from metrics (never from file paths); matplotlib with the Agg backend.

Every function returns a :class:`matplotlib.figure.Figure`; :func:`save_figure` writes PNG and
SVG. Panels form a grid of the walking scenarios: rows are treadmill speeds (slow on top),
columns are slopes (downhill left, uphill right). Colours: OFF green, FD red, OL orange,
CL blue.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

if "matplotlib.pyplot" not in sys.modules and not os.environ.get("MPLBACKEND"):
    # headless by default; a notebook (which sets MPLBACKEND) keeps its inline backend
    matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.gridspec import GridSpec, GridSpecFromSubplotSpec  # noqa: E402

from fesdiagram.analysis.cycles import CONDITIONS  # noqa: E402
from fesdiagram.analysis.metrics import (  # noqa: E402
    ChargeRecord,
    CurveSummary,
    MtcDistribution,
)
from fesdiagram.analysis.significance import Significance  # noqa: E402

COLORS: dict[str, str] = {
    "OFF": "#2ca02c",  # green
    "FD": "#d62728",  # red
    "OL": "#ff7f0e",  # orange
    "CL": "#1f77b4",  # blue
}
"""Condition colours of the paper."""
CONDITION_NAMES: dict[str, str] = {
    "OFF": "FES OFF",
    "FD": "FES FD (induced foot drop)",
    "OL": "FES OL (open-loop TA, left)",
    "CL": "FES CL (closed-loop TA, right)",
}
SIGNAL_LABELS: dict[str, tuple[str, str, float]] = {
    "clearance_m": ("Toe clearance", "mm", 1e3),
    "clearance_true_m": ("True toe clearance (simulation)", "mm", 1e3),
    "hip_deg": ("Hip flexion", "deg", 1.0),
    "knee_deg": ("Knee flexion", "deg", 1.0),
    "ankle_deg": ("Ankle dorsiflexion", "deg", 1.0),
    "ta_norm": ("TA pulse width", "% of u_max", 100.0),
    "ta_pulse_width_us": ("TA pulse width", "µs", 1.0),
    "gs_pulse_width_us": ("GS pulse width", "µs", 1.0),
}
"""signal -> (axis label, unit, scale from the stored unit to the plotted one)."""
CONTROLLER_COLORS: dict[str, str] = {"FD": COLORS["FD"], "OL": COLORS["OL"], "CL": COLORS["CL"]}
CONTROLLER_NAMES: dict[str, str] = {
    "FD": "FD: GS both legs",
    "OL": "OL: TA left",
    "CL": "CL: TA right",
}
FIGSIZE = (13.0, 8.0)
DPI = 120

plt.rcParams.update({"font.size": 10, "axes.titlesize": 11, "axes.labelsize": 10})


def scenario_title(scenario: tuple[float, float]) -> str:
    """``"1.2 m/s, +5°"`` (slope positive = uphill)."""
    speed, slope = scenario
    word = "uphill" if slope > 0 else ("downhill" if slope < 0 else "level")
    return f"{speed:.1f} m/s, {slope:+.0f}° ({word})"


def _grid_axes(scenarios: Sequence[tuple[float, float]]) -> tuple[list[float], list[float]]:
    speeds = sorted({s for s, _ in scenarios})
    slopes = sorted({a for _, a in scenarios})
    return speeds, slopes


def _new_figure(title: str) -> Figure:
    fig = plt.figure(figsize=FIGSIZE, dpi=DPI)
    fig.suptitle(title, fontsize=13)
    return fig


def _scenario_panels(
    fig: Figure, scenarios: Sequence[tuple[float, float]], *, strip: bool = False
) -> dict[tuple[float, float], tuple[Axes, Axes | None]]:
    """Main axes (and a significance strip below each) per scenario, speeds x slopes."""
    speeds, slopes = _grid_axes(scenarios)
    rows, cols = max(1, len(speeds)), max(1, len(slopes))
    gs = GridSpec(rows, cols, figure=fig, hspace=0.38 if not strip else 0.3, wspace=0.22,
                  top=0.86, bottom=0.08, left=0.09 if strip else 0.07, right=0.98)
    out: dict[tuple[float, float], tuple[Axes, Axes | None]] = {}
    for i, speed in enumerate(speeds):
        for j, slope in enumerate(slopes):
            if strip:
                cell = GridSpecFromSubplotSpec(
                    2, 1, subplot_spec=gs[i, j], height_ratios=[3.0, 1.1], hspace=0.06
                )
                ax = fig.add_subplot(cell[0])
                sax = fig.add_subplot(cell[1], sharex=ax)
                ax.tick_params(labelbottom=False)
            else:
                ax, sax = fig.add_subplot(gs[i, j]), None
            ax.set_title(scenario_title((speed, slope)))
            out[(speed, slope)] = (ax, sax)
    return out


def _legend(fig: Figure, handles: list, labels: list[str]) -> None:
    if handles:
        fig.legend(handles, labels, loc="upper center", ncol=min(len(labels), 6),
                   bbox_to_anchor=(0.5, 0.955), frameon=False)


def plot_condition_curves(
    summary: CurveSummary,
    significance: Significance | None = None,
    *,
    mtc_window: tuple[float, float] | None = (0.2, 0.8),
    swing_only: bool = False,
    fwer: bool = False,
    groups: Sequence[str] = CONDITIONS,
    title: str | None = None,
) -> Figure:
    """Mean ± SD over the gait cycle per condition, one panel per speed and slope.

    Below each panel, one row per pair of conditions with a vertical bar at every cycle point
    where the pair differs significantly (pointwise p < alpha, or family-wise with ``fwer``).
    The mid-swing window where the MTC is searched is shaded (``mtc_window``, fractions of the
    swing; None for no shading). ``swing_only`` limits the x axis to swing.
    """
    label, unit, scale = SIGNAL_LABELS.get(summary.signal, (summary.signal, "", 1.0))
    scenarios = summary.scenarios
    fig = _new_figure(title or f"{label} over the gait cycle (mean ± SD)")
    panels = _scenario_panels(fig, scenarios, strip=significance is not None)
    pct = summary.percent
    handles: dict[str, object] = {}
    pairs = [(a, b) for k, a in enumerate(groups) for b in groups[k + 1 :]]
    step = float(pct[1] - pct[0]) if pct.size > 1 else 1.0
    speeds, slopes = _grid_axes(scenarios)
    for scenario, (ax, sax) in panels.items():
        per = summary.groups.get(scenario, {})
        toe_offs = [g.toe_off_pct for g in per.values()]
        toe_off = float(np.median(toe_offs)) if toe_offs else 60.0
        if mtc_window is not None and summary.signal.startswith("clearance"):
            a = toe_off + mtc_window[0] * (100 - toe_off)
            b = toe_off + mtc_window[1] * (100 - toe_off)
            handles["MTC window"] = ax.axvspan(a, b, color="0.88", zorder=0, lw=0)
        handles["toe-off"] = ax.axvline(toe_off, color="0.5", ls=":", lw=1.0, zorder=1)
        for group in groups:
            g = per.get(group)
            if g is None:
                continue
            c = COLORS.get(group, "k")
            ax.fill_between(pct, (g.mean - g.sd) * scale, (g.mean + g.sd) * scale, color=c,
                            alpha=0.15, lw=0)
            (line,) = ax.plot(pct, g.mean * scale, color=c, lw=1.8)
            handles[f"{CONDITION_NAMES.get(group, group)}"] = line
        if not per:
            ax.text(0.5, 0.5, "no cycles", transform=ax.transAxes, ha="center", va="center")
        if scenario[1] == slopes[0]:
            ax.set_ylabel(f"{label} [{unit}]")
        lo = max(0.0, np.floor((toe_off - 10) / 5) * 5) if swing_only else 0.0
        ax.set_xlim(lo, 100)
        ax.grid(alpha=0.3)
        bottom_ax = ax
        if sax is not None and significance is not None:
            res = significance.results.get(scenario, {})
            for row, pair in enumerate(pairs):
                r = res.get(pair)
                if r is None:
                    continue
                spans = [
                    (pct[a] - step / 2, pct[b] - pct[a] + step) for a, b in r.regions(fwer)
                ]
                if spans:
                    sax.broken_barh(spans, (len(pairs) - 1 - row - 0.4, 0.8), color="0.25",
                                    lw=0)
            sax.set_ylim(-0.6, len(pairs) - 0.4)
            sax.set_yticks(range(len(pairs)))
            if scenario[1] == slopes[0]:
                sax.set_yticklabels([f"{a}–{b}" for a, b in reversed(pairs)], fontsize=7)
                kind = "FWER" if fwer else "pointwise"
                sax.set_ylabel(f"p<{significance.alpha:g}\n({kind})", fontsize=8)
            else:
                sax.set_yticklabels([])
            sax.grid(axis="x", alpha=0.3)
            bottom_ax = sax
        if scenario[0] == speeds[-1]:
            bottom_ax.set_xlabel("Gait cycle [%] (heel strike to heel strike)")
    _legend(fig, list(handles.values()), list(handles))
    return fig


def plot_mtc_distributions(
    distributions: Mapping[tuple[float, float], Mapping[str, MtcDistribution]],
    *,
    groups: Sequence[str] = CONDITIONS,
    title: str = "Minimum toe clearance (MTC) in mid-swing per condition",
) -> Figure:
    """Violin + points of MTC [mm] per condition, one panel per speed and slope.

    Below each violin: the number of cycles and how many had no MTC.
    """
    scenarios = sorted(distributions)
    fig = _new_figure(title)
    panels = _scenario_panels(fig, scenarios)
    rng = np.random.default_rng(0)  # jitter only; fixed so figures are reproducible
    speeds, slopes = _grid_axes(scenarios)
    for scenario, (ax, _) in panels.items():
        per = distributions.get(scenario, {})
        for k, group in enumerate(groups):
            d = per.get(group)
            if d is None:
                continue
            c = COLORS.get(group, "k")
            if d.values_mm.size > 1:
                parts = ax.violinplot(d.values_mm, positions=[k], widths=0.8, showmedians=True)
                for body in parts["bodies"]:
                    body.set_facecolor(c)
                    body.set_alpha(0.35)
                for key in ("cmedians", "cmins", "cmaxes", "cbars"):
                    if key in parts:
                        parts[key].set_color(c)
            if d.values_mm.size:
                x = k + rng.uniform(-0.12, 0.12, d.values_mm.size)
                ax.scatter(x, d.values_mm, s=6, color=c, alpha=0.6, lw=0)
        ax.axhline(0.0, color="0.4", lw=0.8)
        ax.set_xticks(range(len(groups)))
        ax.set_xticklabels(
            [
                f"{g}\nn={per[g].n_cycles}, no MTC {per[g].n_no_mtc}" if g in per else g
                for g in groups
            ],
            fontsize=8,
        )
        ax.set_xlim(-0.6, len(groups) - 0.4)
        ax.grid(axis="y", alpha=0.3)
        if scenario[1] == slopes[0]:
            ax.set_ylabel("MTC [mm]")
        if scenario[0] == speeds[-1]:
            ax.set_xlabel("Condition")
    return fig


def plot_ta_profiles(
    summary: CurveSummary,
    *,
    groups: Sequence[str] = ("OL", "CL"),
    title: str = "TA stimulation normalised by u_max (mean ± SD; every cycle faint)",
) -> Figure:
    """Normalised TA pulse width over the cycle, OL vs CL, every cycle in the background.

    ``summary`` must come from ``summarize_curves(..., "ta_norm", keep_curves=True)`` for the
    background cycles (without them only mean ± SD are drawn).
    """
    label, unit, scale = SIGNAL_LABELS["ta_norm"]
    scenarios = summary.scenarios
    fig = _new_figure(title)
    panels = _scenario_panels(fig, scenarios)
    pct = summary.percent
    handles: dict[str, object] = {}
    speeds, slopes = _grid_axes(scenarios)
    for scenario, (ax, _) in panels.items():
        per = summary.groups.get(scenario, {})
        for group in groups:
            g = per.get(group)
            if g is None:
                continue
            c = COLORS.get(group, "k")
            if g.curves is not None and g.curves.size:
                ax.plot(pct, (g.curves * scale).T, color=c, alpha=0.08, lw=0.6)
            ax.fill_between(pct, (g.mean - g.sd) * scale, (g.mean + g.sd) * scale, color=c,
                            alpha=0.2, lw=0)
            (line,) = ax.plot(pct, g.mean * scale, color=c, lw=2.0)
            handles[f"{CONDITION_NAMES.get(group, group)} (n={g.n})"] = line
        if not any(group in per for group in groups):
            ax.text(0.5, 0.5, "no stimulated cycles", transform=ax.transAxes, ha="center")
        ax.set_ylim(0, 105)
        ax.set_xlim(0, 100)
        ax.grid(alpha=0.3)
        if scenario[1] == slopes[0]:
            ax.set_ylabel(f"{label} [{unit}]")
        if scenario[0] == speeds[-1]:
            ax.set_xlabel("Gait cycle [%] (heel strike to heel strike)")
    # one legend entry per group (n differs per panel; keep the group name only)
    by_group: dict[str, object] = {}
    for text, h in handles.items():
        by_group.setdefault(text.split(" (n=")[0], h)
    _legend(fig, list(by_group.values()), list(by_group))
    return fig


def plot_cumulative_charge(
    records: Sequence[ChargeRecord],
    *,
    title: str = "Cumulative delivered charge per controller",
) -> Figure:
    """Cumulative charge [mC] over the run per controller (FD, OL, CL), per speed and slope.

    One line per run (participant); line styles tell participants apart. Runs of the FD
    condition are dashed-dotted for the FD controller so they are not mistaken for the GS of the
    OL+CL runs.
    """
    scenarios = sorted({(r.speed_m_s, r.slope_deg) for r in records})
    fig = _new_figure(title)
    panels = _scenario_panels(fig, scenarios) if scenarios else {}
    participants = sorted({r.participant for r in records})
    styles = ["-", "--", ":", (0, (5, 1, 1, 1)), (0, (3, 1, 1, 1, 1, 1))]
    handles: dict[str, object] = {}
    speeds, slopes = _grid_axes(scenarios) if scenarios else ([], [])
    for r in records:
        ax, _ = panels[(r.speed_m_s, r.slope_deg)]
        ls = styles[participants.index(r.participant) % len(styles)]
        name = CONTROLLER_NAMES.get(r.controller, r.controller)
        if r.run_condition == "fd":
            name += " (FD runs)"
        alpha = 0.55 if r.run_condition == "fd" else 1.0
        (line,) = ax.plot(r.t, r.cumulative_mc, color=CONTROLLER_COLORS.get(r.controller, "k"),
                          ls=ls, lw=1.6, alpha=alpha)
        handles.setdefault(name, line)
    for scenario, (ax, _) in panels.items():
        ax.grid(alpha=0.3)
        if scenario[1] == slopes[0]:
            ax.set_ylabel("Cumulative charge [mC]")
        if scenario[0] == speeds[-1]:
            ax.set_xlabel("Time since start of walk [s]")
    if not records:
        ax = fig.add_subplot(111)
        ax.text(0.5, 0.5, "no stimulated runs", ha="center", transform=ax.transAxes)
        ax.set_xlabel("Time since start of walk [s]")
        ax.set_ylabel("Cumulative charge [mC]")
    if len(participants) > 1:
        note = ", ".join(
            f"{p}: {'solid' if i == 0 else 'dashed' if i == 1 else 'dotted'}"
            for i, p in enumerate(participants[:3])
        )
        more = ", …" if len(participants) > 3 else ""
        fig.text(0.99, 0.005, f"line style = participant ({note}{more})",
                 ha="right", va="bottom", fontsize=8, color="0.3")
    _legend(fig, list(handles.values()), list(handles))
    return fig


def save_figure(
    fig: Figure,
    out_dir: str | os.PathLike[str],
    name: str,
    *,
    formats: Sequence[str] = ("png", "svg"),
) -> list[Path]:
    """Write ``<out_dir>/<name>.<fmt>`` for each format; close the figure; return the paths."""
    folder = Path(out_dir)
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for fmt in formats:
        path = folder / f"{name}.{fmt}"
        fig.savefig(path, format=fmt, dpi=DPI)
        paths.append(path)
    plt.close(fig)
    return paths
