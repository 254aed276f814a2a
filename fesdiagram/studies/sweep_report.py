"""A sweep's outputs: ``results.csv``, ``summary.md`` and its figures.

``results.csv``: one row per run, in plan order: ``run_id``, ``participant``, every swept field
(dotted path), ``controller`` (the studied leg's TA), ``duration_s``, then
:data:`fesdiagram.analysis.run_outcomes.OUTCOME_FIELDS`. Numbers are written with ``repr`` (they
read back exactly), so the same sweep gives the same bytes wherever it ran. Failed runs have
empty result cells and ``status`` ``failed``.

Figures (PNG, next to the summary): ``tradeoff.png``: TA charge against MTC 5th percentile, one
colour per controller (the trade-off a clinician chooses on); ``effects.png``: each swept
field's effect on MTC 5th percentile and TA charge, mean and SD over the cohort, each
participant's value faint behind; ``timeline.png``: MTC 5th percentile, toe contacts and TA
fitness over the walk per controller (mean over the cohort).
"""

from __future__ import annotations

import csv
import io
import math
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from fesdiagram.analysis.run_outcomes import OUTCOME_FIELDS
from fesdiagram.studies.sweep import SweepSpec
from fesdiagram.studies.sweep_run import PointResult


def _fmt(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return "" if math.isnan(value) else repr(value)
    return str(value)


def _duration(result: PointResult) -> float:
    """The point's ``duration_s`` [s], read from its scenario's top-level line (NaN: none)."""
    from fesdiagram.yaml_reading import parse_yaml

    text = result.point.scenario_yaml
    for line in text.splitlines():
        if line.startswith("duration_s:"):
            return float(parse_yaml(line, what="duration_s")["duration_s"])
    return math.nan


def results_table(spec: SweepSpec, results: Sequence[PointResult]) -> str:
    """The text of ``results.csv``."""
    fields = spec.swept_fields
    header = ["run_id", "participant", *fields, "controller", "duration_s", *OUTCOME_FIELDS,
              "status"]
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(header)
    for r in results:
        status = "failed" if r.status == "failed" else "done"
        writer.writerow([r.point.run_id, r.point.participant,
                         *[_fmt(r.point.params.get(f)) for f in fields], r.point.controller,
                         _fmt(_duration(r)), *[_fmt(r.values.get(k)) for k in OUTCOME_FIELDS],
                         status])
    return buf.getvalue()


def _ok(results: Sequence[PointResult]) -> list[PointResult]:
    return [r for r in results if r.status != "failed"]


def _mean_sd(x: Sequence[float]) -> str:
    a = np.asarray([v for v in x if v is not None and np.isfinite(v)], dtype=float)
    if a.size == 0:
        return "-"
    if a.size == 1:
        return f"{a[0]:.2f}"
    return f"{a.mean():.2f} ± {a.std(ddof=1):.2f}"


TABLE_COLUMNS: tuple[tuple[str, str], ...] = (
    ("mtc_mean_mm", "MTC mean [mm]"),
    ("mtc_p5_mm", "MTC p5 [mm]"),
    ("toe_contact_pct", "toe contacts [% swings]"),
    ("below_c_min_pct", "swings < c_min [%]"),
    ("ta_charge_mc", "TA charge [mC]"),
    ("ta_fitness_end", "TA fitness at end"),
)


def _group_key(r: PointResult, fields: Sequence[str]) -> tuple:
    return (r.point.controller, *[str(r.point.params.get(f)) for f in fields])


def summary_table(spec: SweepSpec, results: Sequence[PointResult]) -> str:
    """Markdown: per controller and swept-value combination, mean ± SD over the cohort."""
    fields = [f for f in spec.swept_fields if f not in _controller_fields(spec)]
    groups: dict[tuple, list[PointResult]] = {}
    for r in _ok(results):
        groups.setdefault(_group_key(r, fields), []).append(r)
    head = ["controller", *fields, "runs", *[t for _, t in TABLE_COLUMNS]]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for key, rs in groups.items():
        cells = [*key, str(len(rs)),
                 *[_mean_sd([r.values.get(k, math.nan) for r in rs]) for k, _ in TABLE_COLUMNS]]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _controller_fields(spec: SweepSpec) -> list[str]:
    return [f for f in spec.swept_fields if f.startswith("controllers.")]


def _numeric(values: Sequence[Any]) -> bool:
    return all(isinstance(v, int | float) and not isinstance(v, bool) for v in values)


def figure_tradeoff(results: Sequence[PointResult], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4.5))
    kinds = sorted({r.point.controller for r in _ok(results)})
    for kind in kinds:
        rs = [r for r in _ok(results) if r.point.controller == kind]
        ax.scatter([r.values.get("mtc_p5_mm", np.nan) for r in rs],
                   [r.values.get("ta_charge_mc", np.nan) for r in rs], label=kind, alpha=0.7)
    ax.set_xlabel("MTC 5th percentile [mm] (higher: safer swings)")
    ax.set_ylabel("TA charge per run [mC] (lower: less stimulation)")
    ax.set_title("Charge against clearance, one point per run")
    ax.grid(alpha=0.3)
    ax.legend(title="TA controller")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def figure_effects(spec: SweepSpec, results: Sequence[PointResult], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fields = spec.swept_fields
    metrics = (("mtc_p5_mm", "MTC p5 [mm]"), ("ta_charge_mc", "TA charge [mC]"))
    fig, axes = plt.subplots(len(metrics), len(fields), figsize=(3.6 * len(fields), 6),
                             squeeze=False)
    ok = _ok(results)
    kinds = sorted({r.point.controller for r in ok})
    for col, field in enumerate(fields):
        values = list(dict.fromkeys(r.point.params.get(field) for r in ok))
        numeric = _numeric(values)
        order = sorted(values) if numeric else values
        for row, (key, label) in enumerate(metrics):
            ax = axes[row][col]
            for i, kind in enumerate(kinds if field not in _controller_fields(spec) else [None]):
                xs, means, sds = [], [], []
                for j, v in enumerate(order):
                    ys = np.asarray([r.values.get(key, np.nan) for r in ok
                                     if r.point.params.get(field) == v
                                     and (kind is None or r.point.controller == kind)], float)
                    ys = ys[np.isfinite(ys)]
                    if not ys.size:
                        continue
                    x = float(v) if numeric else float(j)
                    ax.scatter(np.full(ys.size, x), ys, s=8, alpha=0.25, color=f"C{i}")
                    xs.append(x)
                    means.append(ys.mean())
                    sds.append(ys.std(ddof=1) if ys.size > 1 else 0.0)
                ax.errorbar(xs, means, yerr=sds, marker="o", capsize=3, color=f"C{i}",
                            label=kind if kind is not None else None)
            if not numeric:
                ax.set_xticks(range(len(order)), [str(v) for v in order], rotation=20)
            ax.set_xlabel(field)
            ax.set_ylabel(label)
            ax.grid(alpha=0.3)

    legend_col = next((c for c, f in enumerate(fields) if f not in _controller_fields(spec)), None)
    if legend_col is not None and len(kinds) > 1:
        axes[0][legend_col].legend(title="TA controller", fontsize=8)
    fig.suptitle("Effect of each swept field: cohort mean ± SD (dots: runs)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def figure_timeline(results: Sequence[PointResult], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = [r for r in _ok(results) if r.timeline]
    keys = (("mtc_p5_mm", "MTC p5 [mm]"), ("toe_contacts", "toe contacts per bin"),
            ("ta_fitness", "TA fitness (1 fresh)"))
    fig, axes = plt.subplots(1, len(keys), figsize=(13, 3.8))
    for i, kind in enumerate(sorted({r.point.controller for r in ok})):
        rs = [r for r in ok if r.point.controller == kind]
        t = np.asarray(rs[0].timeline["t_end_s"]) / 60.0
        for ax, (key, label) in zip(axes, keys, strict=True):
            y = np.asarray([r.timeline[key] for r in rs], dtype=float)
            with warnings.catch_warnings():  # an empty bin (no cycle) stays NaN
                warnings.simplefilter("ignore", RuntimeWarning)
                m = np.nanmean(y, axis=0)
                s = np.nanstd(y, axis=0)
            ax.plot(t, m, marker="o", color=f"C{i}", label=kind)
            ax.fill_between(t, m - s, m + s, color=f"C{i}", alpha=0.15)
            ax.set_xlabel("time [min] (bin end)")
            ax.set_ylabel(label)
            ax.grid(alpha=0.3)
    axes[0].legend(title="TA controller")
    fig.suptitle("Over the walk: cohort mean ± SD per time bin")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _shown(path: Path) -> str:
    """``path`` relative to the working folder when inside it (what the user typed)."""
    try:
        return str(Path(path).resolve().relative_to(Path.cwd()))
    except ValueError:
        return str(path)


def write_report(spec: SweepSpec, results: Sequence[PointResult], out: Path, *,
                 command: str, wall_s: float, duration_scale: float) -> list[Path]:
    """Write results.csv, summary.md and the figures into ``out``; return the paths."""
    out.mkdir(parents=True, exist_ok=True)
    csv_path = out / "results.csv"
    csv_path.write_text(results_table(spec, results))
    figures = [out / "tradeoff.png", out / "effects.png"]
    ok = _ok(results)
    if ok:
        figure_tradeoff(results, figures[0])
        figure_effects(spec, results, figures[1])
        figures.append(out / "timeline.png")
        figure_timeline(results, figures[2])
    else:
        figures = []
    done = sum(r.status == "done" for r in results)
    skipped = sum(r.status == "skipped" for r in results)
    failed = [r for r in results if r.status == "failed"]
    simulated = sum(r.simulated_s for r in ok)
    worker = sum(r.wall_s for r in ok)
    lines = [
        f"# Sweep {spec.name}",
        "",
        spec.description.strip() or "",
        "",
        f"- sweep file: `{_shown(spec.path)}`; base scenario: `{_shown(spec.scenario)}`",
        f"- command: `{command}`",
        f"- runs: {len(results)} ({done} run now, {skipped} from an earlier run, "
        f"{len(failed)} failed); duration scale {duration_scale:g}",
        f"- wall time of this invocation: {wall_s:.1f} s; simulated walking in all runs: "
        f"{simulated:.0f} s; worker time of all runs (build, simulate, reduce): {worker:.0f} s",
        f"- studied leg: {spec.leg}; cohort: {', '.join(Path(p).stem for p in spec.participants)}",
        "",
        "Cohort mean ± SD (between participants) per controller and swept value:",
        "",
        summary_table(spec, results),
        "",
        *[f"![{f.stem}]({f.name})" for f in figures],
    ]
    if failed:
        lines += ["", "## Failed runs", ""]
        lines += [f"- {r.point.run_id} ({r.point.participant}): "
                  f"{r.error.splitlines()[0] if r.error else '?'}" for r in failed]
    (out / "summary.md").write_text("\n".join(lines) + "\n")
    return [csv_path, out / "summary.md", *figures]
