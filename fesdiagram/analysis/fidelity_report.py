"""The report of ``fesdiagram validate``: ``validation.md`` (one table: metric, band, source,
walker value, each real recording's value, pass or fail), ``index.html`` and three figures.

Figures: the walker's mean toe-clearance profile over swing at each speed over the real
recordings' swings; the walker's joint angles over the Schwartz 2008 normative bands; event
timing (toe-off %) per participant against Kirtley's band. matplotlib is imported here only.
"""

from __future__ import annotations

import html
from pathlib import Path
from typing import Any

import numpy as np

from fesdiagram.analysis.fidelity_bands import (
    BANDS,
    CONDITIONS,
    SLOPES,
    SPEEDS,
    group_walks,
)
from fesdiagram.analysis.walk_fidelity import SWING_POINTS, mean_profile


def _fmt(x: float) -> str:
    if x is None or not np.isfinite(x):
        return "-"
    return f"{x:.1f}" if abs(x) < 1000 else f"{x:.0f}"


def _table(result: Any) -> list[str]:
    names = [r.label for r in result.recordings]
    head = ["metric", "walker group", "band", "source", "walker", *names, "result"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for row in result.rows:
        cells = [row.metric, row.group, row.band, row.source, f"{_fmt(row.walker)} {row.unit}"]
        cells += [_fmt(row.real.get(n, float("nan"))) for n in names]
        cells.append("pass" if row.passed else "**FAIL**")
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def _recording_lines(result: Any) -> list[str]:
    lines = []
    for r in result.recordings:
        mtc = np.asarray(r.mtc_m, dtype=float)
        toe = np.asarray(r.toe_marker_mtc_m, dtype=float)
        lines.append(
            f"- `{r.label}`: {r.swings} swing(s) with a shoe-fit clearance, "
            f"{len(r.toe_marker_profiles)} with a toe marker; "
            f"shoe-fit MTC {_fmt(1000 * np.nanmean(mtc)) if np.isfinite(mtc).any() else '-'} mm "
            f"({int(np.isfinite(mtc).sum())} distinct); toe-marker MTC "
            f"{_fmt(1000 * np.nanmean(toe)) if np.isfinite(toe).any() else '-'} mm; toe-off "
            f"{_fmt(float(np.mean(r.toe_off_pct))) if r.toe_off_pct else '-'} % of the cycle"
        )
    return lines


def _toe_marker_lines(result: Any) -> list[str]:
    """The single-marker comparison: every recording with a toe marker against the walker."""
    def stats(walks: list) -> list[str]:
        out = []
        for attr in ("toe_marker_mtc_m", "toe_marker_mx1_m", "toe_marker_mx2_m"):
            vals = np.asarray([v for w in walks for v in getattr(w, attr)], dtype=float)
            out.append(_fmt(1000 * np.nanmean(vals)) if np.isfinite(vals).any() else "-")
        n = sum(len(w.toe_marker_profiles) for w in walks)
        share = [v for w in walks for v in w.toe_marker_mtc_m]
        dist = f"{100 * np.isfinite(share).mean():.0f} %" if share else "-"
        return [*out, dist, str(n)]

    lines = [
        "| walk | toe-marker MTC [mm] | MX1 [mm] | MX2 [mm] | distinct MTC | swings |",
        "|---|---|---|---|---|---|",
    ]
    for v in SPEEDS:
        lines.append("| walker " + f"{v:g} m/s level | " + " | ".join(stats(
            group_walks(result.walks, "fes_off", v, 0.0))) + " |")
    for r in result.recordings:
        lines.append(f"| {r.label} | " + " | ".join(stats([r])) + " |")
    return lines


def _walker_lines(result: Any) -> list[str]:
    lines = [
        "| condition | speed | slope | MTC mean +- SD [mm] | MTC at [% swing] | MX1 [mm] | "
        "MX2 [mm] | toe-off [%] | distinct MTC | worst true clearance [mm] | toe contacts | "
        "mean swing hip / knee [deg] |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for c in CONDITIONS:
        for v in SPEEDS:
            for s in SLOPES:
                g = group_walks(result.walks, c, v, s)
                if not g:
                    continue
                mtc = np.concatenate([np.asarray(w.mtc_m, dtype=float) for w in g])
                at = np.concatenate([np.asarray(w.mtc_at, dtype=float) for w in g])
                mx1 = np.concatenate([np.asarray(w.mx1_m, dtype=float) for w in g])
                mx2 = np.concatenate([np.asarray(w.mx2_m, dtype=float) for w in g])
                to = np.concatenate([np.asarray(w.toe_off_pct, dtype=float) for w in g])
                hip = np.asarray([v for w in g for v in w.swing_mean_deg.get("hip", [])])
                knee = np.asarray([v for w in g for v in w.swing_mean_deg.get("knee", [])])
                worst = min(w.worst_true_clearance_m for w in g)
                lines.append(
                    f"| {c} | {v:g} | {s:+g} | {1000 * np.nanmean(mtc):.1f} +- "
                    f"{1000 * np.nanstd(mtc):.1f} | {100 * np.nanmean(at):.0f} | "
                    f"{1000 * np.nanmean(mx1):.1f} | {1000 * np.nanmean(mx2):.1f} | "
                    f"{np.mean(to):.1f} | {100 * np.isfinite(mtc).mean():.1f} % | "
                    f"{1000 * worst:.2f} | {sum(w.toe_contacts for w in g)} of "
                    f"{sum(w.swings for w in g)} | {np.mean(hip):.1f} / {np.mean(knee):.1f} |"
                )
    return lines


def _figures(result: Any, out: Path) -> list[str]:
    """The report's figures, written into ``out``; their file names."""
    import matplotlib

    matplotlib.use("Agg")
    return [_clearance_profile_figure(result, out), _joint_angles_figure(result, out),
            _event_timing_figure(result, out)]


def _clearance_profile_figure(result: Any, out: Path) -> str:
    """Toe clearance over swing at both speeds (level, FES OFF): the walker's band and mean
    against each recording's swings."""
    import matplotlib.pyplot as plt

    s = np.linspace(0.0, 100.0, SWING_POINTS)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    for ax, v in zip(axes, SPEEDS, strict=True):
        g = group_walks(result.walks, "fes_off", v, 0.0)
        profiles = [p for w in g for p in w.swing_profiles]
        if profiles:
            arr = 1000 * np.vstack(profiles)
            lo, hi = np.nanpercentile(arr, [5, 95], axis=0)
            ax.fill_between(s, lo, hi, color="C0", alpha=0.2, label="walker 5-95 %")
            ax.plot(s, 1000 * mean_profile(profiles), "C0", lw=2, label="walker mean (true)")
        for i, r in enumerate(result.recordings):
            for j, p in enumerate(r.swing_profiles):
                ax.plot(s, 1000 * p, color=f"C{(i % 8) + 1}", lw=1,
                        label=f"{r.label} (shoe fit)" if j == 0 else None)
            for j, p in enumerate(r.toe_marker_profiles):
                ax.plot(s, 1000 * p, color=f"C{(i % 8) + 1}", lw=0.8, ls=":",
                        label=f"{r.label} (toe marker)" if j == 0 else None)
        ax.axhline(0.0, color="k", lw=0.5)
        ax.set_title(f"toe clearance over swing, {v:g} m/s level, FES OFF")
        ax.set_xlabel("swing [%] (0 = toe-off, 100 = heel strike)")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("clearance [mm]")
    axes[0].set_ylim(-10, 110)
    axes[1].legend(fontsize=6, loc="upper left")
    fig.tight_layout()
    fig.savefig(out / "clearance_profile.png", dpi=110)
    plt.close(fig)
    return "clearance_profile.png"


def _joint_angles_figure(result: Any, out: Path) -> str:
    """Hip, knee and ankle over swing at both speeds: the walker (and with FD) against the
    normative bands."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 3, figsize=(12, 6))
    pct = np.linspace(0.0, 100.0, SWING_POINTS)
    for row, v in enumerate(SPEEDS):
        g = group_walks(result.walks, "fes_off", v, 0.0)
        band = result.normative.get(v)
        for col, joint in enumerate(("hip", "knee", "ankle")):
            ax = axes[row, col]
            if band is not None:
                m, sd = band[joint]
                ax.fill_between(pct, m - 2 * sd, m + 2 * sd, color="0.88", label="Schwartz +-2 SD")
                ax.fill_between(pct, m - sd, m + sd, color="0.75", label="+-1 SD")
            cycles = [c for w in g for c in w.angle_cycles.get(joint, [])]
            if cycles:
                ax.plot(pct, np.nanmean(np.vstack(cycles), axis=0), "C0", lw=2, label="walker")
            fd = [c for w in group_walks(result.walks, "fd", v, 0.0)
                  for c in w.angle_cycles.get(joint, [])]
            if fd:
                ax.plot(pct, np.nanmean(np.vstack(fd), axis=0), "C3", lw=1.2, label="walker FD")
            ax.set_title(f"{joint}, {v:g} m/s")
            ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "joint_angles.png", dpi=110)
    plt.close(fig)
    return "joint_angles.png"


def _event_timing_figure(result: Any, out: Path) -> str:
    """Toe-off timing of each participant's walk and of the recordings against the bands."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 3.5))
    bands = {b.speeds[0]: (b.low, b.high) for b in BANDS if b.key.startswith("toe_off_")}
    for i, v in enumerate(SPEEDS):
        lo, hi = bands[v]
        ax.axhspan(lo, hi, xmin=i / 2 + 0.02, xmax=(i + 1) / 2 - 0.02, color="0.85")
        g = group_walks(result.walks, "fes_off", v, 0.0)
        for k, w in enumerate(g):
            ax.plot(i + 0.1 + 0.8 * k / max(len(g), 1), np.mean(w.toe_off_pct), "o", color="C0")
    for r in result.recordings:
        if r.toe_off_pct:
            ax.plot(1.95, np.mean(r.toe_off_pct), "x", color="C3")
    ax.set_xticks([0.5, 1.5], [f"{v:g} m/s (walker)" for v in SPEEDS])
    ax.set_ylabel("toe-off [% of cycle]")
    ax.set_title("toe-off: participants (dots), overground recordings (x, right), bands (grey)",
                 fontsize=9)
    fig.tight_layout()
    fig.savefig(out / "event_timing.png", dpi=110)
    plt.close(fig)
    return "event_timing.png"


def write_report(result: Any, out: str | Path) -> Path:
    """Write ``validation.md``, ``index.html`` and the figures into ``out``."""
    out_dir = Path(out)
    out_dir.mkdir(parents=True, exist_ok=True)
    figures = _figures(result, out_dir)
    failed = [r for r in result.rows if not r.passed]
    lines = [
        "# How close is the simulated walker to real walking?",
        "",
        f"**{'PASS' if result.passed else 'FAIL'}**: {len(result.rows) - len(failed)} of "
        f"{len(result.rows)} checks pass; {len(result.walks)} simulated walks, "
        f"{len(result.recordings)} real recordings.",
        "",
        "The walker's values are means over the default cohort (both legs, every complete "
        "swing after the first cycle), from the *true* clearance (the anterior sole's shortest "
        "distance to the belt plane). The recordings' values come from the clearance the "
        "project *estimates* from their shoe markers with the session calibration (an "
        "approximation: no shoe scan), where a recording has three shoe markers; `-` where a "
        "recording cannot give the value. Public recordings are short overground walks of 1-3 "
        "swings per leg: read their numbers as examples, not as a reference population.",
        "",
    ]
    if result.failed_runs:
        lines += ["## Failed runs", ""] + [f"- {f}" for f in result.failed_runs] + [""]
    lines += ["## Checks", ""] + _table(result) + [""]
    lines += ["## The walker per condition", ""] + _walker_lines(result) + [""]
    lines += ["## The real recordings", ""] + _recording_lines(result) + [""]
    lines += [
        "## Toe marker: the same measure on every walk",
        "",
        "Height of the toe marker (PP2, or the recording's toe / 2nd metatarsal marker) along "
        "the floor normal above its own mid-stance height (15-40 % of the cycle), the single-"
        "marker clearance of Winter 1992: every recording with a toe marker gives it, shoe "
        "markers or not, and the walker gives it from its PP2 marker.",
        "",
    ] + _toe_marker_lines(result) + [""]
    lines += list(getattr(result, "assistance_lines", []))  # "Response to assistance"
    lines += list(getattr(result, "imu_lines", []))  # "IMU clearance"
    lines += ["## Figures", ""] + [f"![{n}]({n})" for n in figures] + [""]
    md = "\n".join(lines)
    (out_dir / "validation.md").write_text(md)
    body = ["<!doctype html><meta charset='utf-8'><title>fesdiagram validate</title>",
            "<style>body{font-family:sans-serif;max-width:1200px;margin:auto}"
            "table{border-collapse:collapse;font-size:12px}td,th{border:1px solid #ccc;"
            "padding:2px 5px}.fail{color:#b00;font-weight:bold}</style>"]
    for line in lines:
        if line.startswith("# "):
            body.append(f"<h1>{html.escape(line[2:])}</h1>")
        elif line.startswith("## "):
            body.append(f"<h2>{html.escape(line[3:])}</h2>")
        elif line.startswith("!["):
            name = line[line.index("(") + 1 : -1]
            body.append(f"<p><img src='{html.escape(name)}' style='max-width:100%'></p>")
        elif line.startswith("|---"):
            continue
        elif line.startswith("| "):
            cells = [c.strip() for c in line.strip("|").split("|")]
            tag = "th" if not body[-1].startswith("<tr") and not body[-1].startswith("<table") \
                else "td"
            if not body[-1].startswith(("<tr", "<table")):
                body.append("<table>")
                tag = "th"
            row = "".join(
                f"<{tag} class='fail'>FAIL</{tag}>" if c == "**FAIL**"
                else f"<{tag}>{html.escape(c)}</{tag}>" for c in cells
            )
            body.append(f"<tr>{row}</tr>")
        else:
            if body[-1].startswith("<tr"):
                body.append("</table>")
            if line:
                body.append(f"<p>{html.escape(line).replace('**', '')}</p>")
    if body[-1].startswith("<tr"):
        body.append("</table>")
    (out_dir / "index.html").write_text("\n".join(body))
    return out_dir / "validation.md"
