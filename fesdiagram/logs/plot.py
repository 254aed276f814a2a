"""One figure per log: what happened to each leg, at a glance.

Two columns (left leg, right leg), four rows sharing the time axis:

1. toe clearance [mm]: estimated (solid) and true (dashed, simulation), with the closed-loop
   controller's ``c_min`` and ``c_thr`` lines from the log's scenario;
2. gait phase (early stance, late stance, swing) and the cycles the gate drew for stimulation;
3. pulse width per channel [us] (TA and GS of the leg, as sent to the stimulator);
4. cumulative charge per channel [mC].

Swing (phase code 2) is shaded in every row. Only reads the log; matplotlib (Agg) is imported
here and nowhere else on the simulation path.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from fesdiagram.logs.read import RunLog, load

COLORS = {"ta": "tab:blue", "gs": "tab:red", "true": "0.35", "est": "tab:green"}
SUBPLOT_MARGINS = {
    "left": 0.058, "right": 0.989, "bottom": 0.065, "top": 0.924, "wspace": 0.132, "hspace": 0.118
}
"""The figure's margins: what ``tight_layout`` computed for it (fractions of the figure)."""


def fault_banner(fault: Any) -> str:
    """The title's note of the supervisor's interventions: the names of the fault bits the log
    holds, ``""`` when none. ``OPERATOR_STOP`` is left out: the runner sets it on the last
    sample of every run (the stimulator switched off at the end), it is no intervention."""
    from systems.gait_codes import Fault

    if fault is None:
        return ""
    bits = int(np.bitwise_or.reduce(np.asarray(fault, dtype=np.int64))) if len(fault) else 0
    bits &= ~int(Fault.OPERATOR_STOP)
    if not bits:
        return ""
    names = [f.name for f in Fault if f.value & bits and f.name]
    return "  |  SUPERVISOR: " + ", ".join(names)


def _scenario_values(log: RunLog) -> dict[str, Any]:
    """c_min, c_thr [mm], condition, name from the log's scenario (raw YAML, tags ignored)."""
    from fesdiagram.yaml_reading import read_raw

    raw = read_raw(log.scenario_yaml, str(log.path))
    aan = raw.get("assist_as_needed") or {}

    def number(value: Any, default: float) -> float:
        try:
            return float(value)
        except (TypeError, ValueError):
            return default

    return {
        "name": str(raw.get("name", log.path.stem)),
        "participant": str(raw.get("participant", "")),
        "condition": str(raw.get("condition", "")),
        "speed": raw.get("speed_m_s", ""),
        "slope": raw.get("slope_deg", ""),
        "c_min_mm": number(aan.get("c_min_mm"), 10.0),
        "c_thr_mm": number(aan.get("c_thr_mm"), 25.0),
    }


def swing_spans(t: np.ndarray, phase: np.ndarray) -> list[tuple[float, float]]:
    """``(start, width)`` [s] of each run of swing samples (phase code 2): from its first
    sample's time to its last's (the spans the former ``fill_between(where=...)`` drew)."""
    swing = np.asarray(phase) == 2
    if not swing.any():
        return []
    edges = np.diff(np.concatenate(([False], swing, [False])).astype(np.int8))
    starts = np.flatnonzero(edges == 1)
    ends = t[np.flatnonzero(edges == -1) - 1]  # the run's last sample
    return [(float(t[a]), float(e - t[a])) for a, e in zip(starts, ends, strict=True)]


def _shade_swing(ax: Any, t: np.ndarray, phase: np.ndarray) -> None:
    """Swing shaded over the whole height of ``ax``: one collection of rectangles (a 180 s log
    has about 150 swings per leg; one polygon per span instead of a 18 000-point fill)."""
    spans = swing_spans(t, phase)
    if spans:
        ax.broken_barh(
            spans, (0.0, 1.0), transform=ax.get_xaxis_transform(), color="0.85", lw=0,
            zorder=0,
        )


def plot_log(log_path: str | Path, out: str | Path | None = None) -> Path:
    """Render the figure of a log to ``out`` (default: the log's path with ``.png``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    log = load(log_path)
    info = _scenario_values(log)
    out_path = Path(out) if out is not None else log.path.with_suffix(".png")
    t = log.t
    fig, axes = plt.subplots(4, 2, figsize=(14, 9), sharex=True, squeeze=False)
    for col, leg in enumerate(("left", "right")):
        data = log.leg(leg)
        phase = data.phase.astype(int)
        ax = axes[0, col]
        _shade_swing(ax, t, phase)
        ax.plot(t, data.clearance_m * 1000.0, color=COLORS["est"], lw=1.0, label="estimated")
        if np.isfinite(data.clearance_true_m).any():
            ax.plot(t, data.clearance_true_m * 1000.0, color=COLORS["true"], lw=0.8, ls="--",
                    label="true")
        ax.axhline(info["c_min_mm"], color="tab:orange", lw=0.8, ls=":",
                   label=f"c_min {info['c_min_mm']:g} mm")
        ax.axhline(info["c_thr_mm"], color="tab:purple", lw=0.8, ls=":",
                   label=f"c_thr {info['c_thr_mm']:g} mm")
        ax.set_ylabel("toe clearance [mm]")
        ax.set_title(f"{leg} leg")
        ax.legend(loc="upper right", fontsize=7, ncol=2)

        ax = axes[1, col]
        _shade_swing(ax, t, phase)
        ax.step(t, phase, where="post", color="k", lw=0.8, label="phase")
        ax.step(t, data.stimulated_cycle * 2.4, where="post", color="tab:cyan", lw=0.8,
                label="cycle drawn for stimulation")
        ax.set_yticks([0, 1, 2])
        ax.set_yticklabels(["early st.", "late st.", "swing"])
        ax.set_ylim(-0.3, 2.7)
        ax.legend(loc="upper right", fontsize=7)

        ax = axes[2, col]
        _shade_swing(ax, t, phase)
        for muscle in ("ta", "gs"):
            ch = log.channel(f"{muscle}_{leg}")
            ax.plot(t, ch.pulse_width_us, color=COLORS[muscle], lw=0.9, label=muscle.upper())
        ax.set_ylabel("pulse width [µs]")
        ax.legend(loc="upper right", fontsize=7)

        ax = axes[3, col]
        _shade_swing(ax, t, phase)
        for muscle in ("ta", "gs"):
            ch = log.channel(f"{muscle}_{leg}")
            ax.plot(t, ch.charge_mc, color=COLORS[muscle], lw=1.0,
                    label=f"{muscle.upper()} {ch.charge_mc[-1] if len(t) else 0:.2f} mC")
        ax.set_ylabel("charge [mC]")
        ax.set_xlabel("time [s]")
        ax.legend(loc="upper left", fontsize=7)
    faults = fault_banner(log.get("supervisor/fault"))
    fig.suptitle(
        f"{info['name']}: participant {info['participant']}, condition {info['condition']}, "
        f"{info['speed']} m/s, slope {info['slope']}°  (swing shaded){faults}"
    )
    # fixed margins for this fixed layout (4 x 2 axes, 14 x 9 in): what tight_layout computed,
    # without its second pass over every tick label (about 1 s of a 180 s log's 2.3 s plot)
    fig.subplots_adjust(**SUBPLOT_MARGINS)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out_path, dpi=110)
    plt.close(fig)
    return out_path
