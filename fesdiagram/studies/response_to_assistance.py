"""``fesdiagram validate``'s "Response to assistance": simulated experiments on the cohort, each
with its band and source, and the protocol's four conditions side by side.

The experiments (:mod:`systems.plant.assistance_experiments`; right leg, 1.2 m/s, level) and
what each reads:

1. **Adaptation to a constant assist**: 30 s unstimulated, the TA trapezoid on every stride for
   3 min, then 1 min of catch strides. Per stride the MTC, the swing hip, knee and ankle and the
   voluntary TA drive (cohort mean). The time constant of the MTC's fall under the assist
   (``a + b exp(-k / tau)`` fitted to the cohort mean per stride), the after-effect on the first
   3 catch strides (baseline minus their MTC) and the strides until the catch strides' MTC is
   back (a 5-stride running mean within 1 mm of the baseline).
2. **Random perturbations**: the foot-drop GS on a random fraction ``p`` in {0, 0.1, 0.25, 0.5,
   1} of each leg's cycles for 3 min. Per ``p`` (cohort mean of each participant's difference
   to its own ``p = 0`` walk, strides after the first 20 s): the compensation on unperturbed
   strides (their MTC above the unperturbed walk's) and the shortfall of the perturbed ones.
3. **Superposition**: the isometric TA torque of stimulation at ``u_max`` at rest and on top of
   20, 50 and 80 % voluntary effort.

numpy and scipy here; matplotlib only in :func:`write_figures`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from systems.plant.assistance_experiments import (
    AssistWalk,
    Stride,
    Superposition,
    constant_assist,
    random_perturbations,
    superposition,
)

PROBABILITIES = (0.0, 0.1, 0.25, 0.5, 1.0)
"""Delivery probabilities of the random-perturbation experiment (the protocol's is 0.25)."""
EFFORTS = (0.0, 0.2, 0.5, 0.8)
"""Voluntary efforts of the superposition experiment (fractions of the maximal voluntary
dorsiflexion torque)."""
SETTLE_S = 20.0
"""Strides ending before this time are left out of the random-perturbation means [s] (the
adaptation's first strides)."""
TIME_CONSTANT_BAND = (10.0, 100.0)
"""Adaptation time constant [strides]: locomotor adaptation to a force field or an
exoskeleton returns to baseline within about 50 strides (Noel, Fortin & Bouyer 2009, JNER
6:16), most of it within the first minute in exoskeleton studies."""
RETURN_BAND_STRIDES = 50.0
"""After-effects wash out within tens of strides (Noel et al. 2009: catch strides)."""
LINEAR_TOLERANCE = 0.1
"""The superimposed torque relative to rest within this of ``1 - effort``: the evoked share
falls linearly as the voluntary share rises (Langzam et al. 2007, J Electromyogr Kinesiol
17:275; Kooistra et al. 2007, Eur J Appl Physiol 100:309)."""


@dataclass
class Check:
    """One band of the section (the validation table's row fields)."""

    metric: str
    group: str
    band: str
    source: str
    value: float
    passed: bool
    unit: str = ""


@dataclass
class AssistanceSection:
    """The section's experiments, their checks and the four-condition table."""

    participants: list[str]
    assist: dict[str, AssistWalk]
    perturbed: dict[str, dict[float, list[Stride]]]
    superposed: dict[str, Superposition]
    checks: list[Check] = field(default_factory=list)
    conditions: list = field(default_factory=list)
    """``condition_table.ConditionRow`` of the validation's protocol logs."""


def run_experiments(participants: Sequence[str]) -> AssistanceSection:
    """The three experiments for every participant (serial: about 10 s per participant)."""
    from fesdiagram.scenario.participants import load_participant

    section = AssistanceSection(list(participants), {}, {}, {})
    for name in participants:
        person = load_participant(name)
        section.assist[name] = constant_assist(person)
        section.perturbed[name] = random_perturbations(person, PROBABILITIES)
        section.superposed[name] = superposition(person, efforts=EFFORTS)
    section.checks = evaluate(section)
    return section


def _per_stride(walks: Sequence[AssistWalk], phase: str, attr: str) -> np.ndarray:
    """(participants, strides) of one stride attribute in one phase, NaN-padded."""
    rows = [[getattr(s, attr) for s in w.phase(phase)] for w in walks]
    n = max((len(r) for r in rows), default=0)
    out = np.full((len(rows), n), np.nan)
    for i, r in enumerate(rows):
        out[i, : len(r)] = r
    return out


def _cohort(walks: Sequence[AssistWalk], phase: str, attr: str, scale: float = 1.0) -> np.ndarray:
    """Cohort mean per stride of a phase (strides every participant has)."""
    values = _per_stride(walks, phase, attr) * scale
    keep = np.isfinite(values).sum(axis=0) == values.shape[0]
    cut = int(np.argmin(keep)) if not keep.all() else values.shape[1]
    return np.nanmean(values[:, :cut], axis=0) if cut else np.zeros(0)


def time_constant_strides(mtc: np.ndarray) -> float:
    """``tau`` of ``a + b exp(-k / tau)`` fitted to a per-stride series (least squares)."""
    from scipy.optimize import curve_fit

    k = np.arange(len(mtc), dtype=float)
    good = np.isfinite(mtc)
    if good.sum() < 10:
        return math.nan

    def model(k: np.ndarray, a: float, b: float, tau: float) -> np.ndarray:
        return a + b * np.exp(-k / tau)

    start = (float(np.mean(mtc[good][-20:])), float(mtc[good][0] - np.mean(mtc[good][-20:])), 20.0)
    try:
        params, _ = curve_fit(model, k[good], mtc[good], p0=start,
                              bounds=([-np.inf, -np.inf, 0.5], [np.inf, np.inf, 2000.0]))
    except RuntimeError:
        return math.nan
    return float(params[2])


def return_strides(catch: np.ndarray, baseline: float, window: int = 5,
                   tolerance: float = 1.0) -> float:
    """Catch strides until the ``window``-stride running mean is within ``tolerance`` of the
    baseline (and stays below it only by less), NaN if never."""
    if len(catch) < window:
        return math.nan
    run = np.convolve(catch, np.ones(window) / window, mode="valid")
    back = np.flatnonzero(run >= baseline - tolerance)
    return float(back[0] + window) if len(back) else math.nan


def adaptation_summary(section: AssistanceSection) -> dict[str, float]:
    """The cohort's adaptation figures [mm, strides, fraction] (module docstring)."""
    walks = [section.assist[n] for n in section.participants]
    base = float(np.nanmean(_per_stride(walks, "baseline", "mtc_m"))) * 1000.0
    assist = _cohort(walks, "assist", "mtc_m", 1000.0)
    catch = _cohort(walks, "catch", "mtc_m", 1000.0)
    ta_base = float(np.nanmean(_per_stride(walks, "baseline", "ta_voluntary")))
    ta_late = float(np.nanmean(_per_stride(walks, "assist", "ta_voluntary")[:, -20:]))
    return {
        "baseline_mtc_mm": base,
        "assist_first_mtc_mm": float(np.mean(assist[:5])),
        "assist_last_mtc_mm": float(np.mean(assist[-20:])),
        "time_constant_strides": time_constant_strides(assist),
        "after_effect_mm": base - float(np.mean(catch[:3])),
        "return_strides": return_strides(catch, base),
        "ta_drive_ratio": ta_late / ta_base if ta_base > 0 else math.nan,
        "contribution_mm": 1000.0 * float(np.nanmean(
            _per_stride(walks, "assist", "contribution_m")[:, -1])),
    }


def perturbation_summary(section: AssistanceSection) -> dict[float, dict[str, float]]:
    """Per ``p``: cohort means of the compensation on unperturbed strides and the shortfall of
    perturbed ones against each participant's own ``p = 0`` walk [mm], and the mean impedance
    level and own contribution [mm] over the walk's strides."""
    out: dict[float, dict[str, list[float]]] = {}
    for name in section.participants:
        walks = section.perturbed[name]
        ref = np.nanmean([s.mtc_m for s in walks[0.0] if s.end_s > SETTLE_S])
        for p, strides in walks.items():
            late = [s for s in strides if s.end_s > SETTLE_S]
            un = [s.mtc_m for s in late if not s.gs]
            pe = [s.mtc_m for s in late if s.gs]
            row = out.setdefault(p, {"compensation_mm": [], "shortfall_mm": [],
                                     "impedance_level": [], "contribution_mm": []})
            row["compensation_mm"].append(1000.0 * (np.nanmean(un) - ref) if un else math.nan)
            row["shortfall_mm"].append(1000.0 * (ref - np.nanmean(pe)) if pe else math.nan)
            row["impedance_level"].append(float(np.mean([s.impedance_level for s in late])))
            row["contribution_mm"].append(1000.0 * float(np.mean([s.contribution_m
                                                                  for s in late])))
    return {p: {k: float(np.mean(v)) for k, v in row.items()} for p, row in out.items()}


def superposition_summary(section: AssistanceSection) -> dict[float, dict[str, float]]:
    """Per effort: the cohort mean superimposed torque relative to rest, and the largest total
    torque relative to the muscle group's maximum."""
    out = {}
    for i, effort in enumerate(EFFORTS):
        sups = [section.superposed[n] for n in section.participants]
        out[effort] = {
            "relative": float(np.mean([s.relative[i] for s in sups])),
            "superimposed_nm": float(np.mean([s.superimposed_nm[i] for s in sups])),
            "total_of_max": float(max(s.total_nm[i] / s.maximum_nm for s in sups)),
        }
    return out


def _monotone(values: Sequence[float], rising: bool) -> bool:
    v = np.asarray(values, dtype=float)
    if not np.isfinite(v).all():
        return False
    d = np.diff(v)
    return bool((d > 0).all() if rising else (d < 0).all())


def evaluate(section: AssistanceSection) -> list[Check]:
    """The section's bands."""
    a = adaptation_summary(section)
    noel = "Noel, Fortin & Bouyer 2009 (JNER 6:16); exoskeleton studies"
    lo, hi = TIME_CONSTANT_BAND
    checks = [
        Check("adaptation to a constant assist: time constant of the MTC's fall",
              "TA trapezoid every stride, 1.2 m/s", f"{lo:g}-{hi:g} strides", noel,
              a["time_constant_strides"], bool(lo <= a["time_constant_strides"] <= hi),
              "strides"),
        Check("after-effect: baseline MTC minus the first 3 catch strides'",
              "catch strides after 3 min of assist", "> 0 mm",
              "Noel et al. 2009: after-effects on catch strides", a["after_effect_mm"],
              bool(a["after_effect_mm"] > 0.0), "mm"),
        Check("after-effect washes out: catch strides until the MTC is back (5-stride mean "
              "within 1 mm of baseline)", "catch strides", f"<= {RETURN_BAND_STRIDES:g} strides",
              "Noel et al. 2009: back to baseline within ~50 strides", a["return_strides"],
              bool(a["return_strides"] <= RETURN_BAND_STRIDES), "strides"),
        Check("voluntary TA drive under the assist (last 20 strides) / baseline",
              "TA trapezoid every stride", "< 1",
              "Kao & Ferris 2009 (Gait Posture 29:230): heel-strike TA burst -28 % with a TA "
              "exoskeleton; Geboers et al. 2002: TA EMG -20 % with an AFO",
              a["ta_drive_ratio"], bool(a["ta_drive_ratio"] < 1.0), "x"),
    ]
    per = perturbation_summary(section)
    ps = sorted(per)
    comp = [per[p]["compensation_mm"] for p in ps if p < 1.0]
    short = [per[p]["shortfall_mm"] for p in ps if p > 0.0]
    sources = ("Scheidt, Dingwell & Mussa-Ivaldi 2001 (J Neurophysiol 86:971); Takahashi, "
               "Scheidt & Reinkensmeyer 2001; Bucklin, Brown & Gordon 2022 (J Neurophysiol "
               "129:298); Lawrence et al. 2015 (Gait Posture 42:575)")
    checks += [
        Check("random perturbations: compensation on unperturbed strides at p = 0",
              "GS foot drop, p = 0", "0 mm", "no perturbation, nothing to anticipate",
              comp[0], bool(abs(comp[0]) < 1e-9), "mm"),
        Check("compensation on unperturbed strides rises with p (p = "
              + ", ".join(f"{p:g}" for p in ps if p < 1.0) + ")",
              "GS foot drop", "monotone rising", sources, float(comp[-1]),
              _monotone(comp, rising=True), "mm at the largest p"),
        Check("MTC shortfall of perturbed strides falls with p (p = "
              + ", ".join(f"{p:g}" for p in ps if p > 0.0) + ")",
              "GS foot drop", "monotone falling", sources, float(short[0]),
              _monotone(short, rising=False), "mm at the smallest p"),
    ]
    sup = superposition_summary(section)
    for effort in EFFORTS[1:]:
        rel = sup[effort]["relative"]
        want = 1.0 - effort
        low, high = want - LINEAR_TOLERANCE, want + LINEAR_TOLERANCE
        checks.append(Check(
            f"superimposed TA torque at {100 * effort:.0f} % voluntary effort / at rest",
            "isometric, u_max, 25 Hz", f"{low:.1f}-{high:.1f}",
            "Langzam et al. 2007: the evoked share falls linearly as the voluntary share rises; "
            "Kooistra et al. 2007: the superimposed response shrinks with effort",
            rel, bool(abs(rel - want) <= LINEAR_TOLERANCE), "x"))
    top = max(sup[e]["total_of_max"] for e in EFFORTS)
    checks.append(Check("stimulation on top of voluntary effort never above the muscle's "
                        "maximum (largest total / maximal voluntary torque)",
                        "isometric, any effort", "<= 1",
                        "stimulation recruits the same motor units (Paillard et al. 2005, "
                        "Sports Med 35:951)", top, bool(top <= 1.0 + 1e-12), "x"))
    return checks


def report_lines(section: AssistanceSection, figures: Sequence[str]) -> list[str]:
    """The section of ``validation.md`` (tables and figure links)."""
    from fesdiagram.analysis.condition_table import table_lines

    a = adaptation_summary(section)
    lines = [
        "## Response to assistance",
        "",
        "Simulated experiments of the person's answer to stimulation (docs/plant.md, "
        "'Response to assistance'), the default cohort's right leg at 1.2 m/s on level "
        "ground, stimulation timed from the walker's own gait phase.",
        "",
        "| check | experiment | band | source | walker | result |",
        "|---|---|---|---|---|---|",
    ]
    for c in section.checks:
        lines.append(f"| {c.metric} | {c.group} | {c.band} | {c.source} | "
                     f"{_fmt(c.value)} {c.unit} | {'pass' if c.passed else '**FAIL**'} |")
    lines += [
        "",
        f"Constant assist: MTC {_fmt(a['baseline_mtc_mm'])} mm before, "
        f"{_fmt(a['assist_first_mtc_mm'])} mm on the first 5 assisted strides, "
        f"{_fmt(a['assist_last_mtc_mm'])} mm on the last 20; own contribution at the end "
        f"{_fmt(a['contribution_mm'])} mm; voluntary TA drive x{_fmt(a['ta_drive_ratio'], 2)}; "
        f"first 3 catch strides {_fmt(a['baseline_mtc_mm'] - a['after_effect_mm'])} mm.",
        "",
        "| p | compensation on unperturbed strides [mm] | shortfall of perturbed strides [mm] "
        "| mean impedance level | own contribution [mm] |",
        "|---|---|---|---|---|",
    ]
    for p, row in sorted(perturbation_summary(section).items()):
        lines.append(f"| {p:g} | {_fmt(row['compensation_mm'], 2)} | "
                     f"{_fmt(row['shortfall_mm'], 2)} | {_fmt(row['impedance_level'], 2)} | "
                     f"{_fmt(row['contribution_mm'], 2)} |")
    lines += ["", "| voluntary effort | superimposed TA torque [N m] | relative to rest |",
              "|---|---|---|"]
    for effort, row in superposition_summary(section).items():
        lines.append(f"| {100 * effort:.0f} % | {_fmt(row['superimposed_nm'], 2)} | "
                     f"{_fmt(row['relative'], 2)} |")
    if section.conditions:
        lines += [
            "",
            "### The protocol's four conditions",
            "",
            "The validation's protocol walks (stimulated cycles; true clearance and events; "
            "`fesdiagram conditions DIR` prints the same for any protocol folder). No band: how "
            "the conditions compare is what the simulation is for.",
            "",
            *table_lines(section.conditions),
        ]
    lines += ["", *(f"![{n}]({n})" for n in figures), ""]
    return lines


def _fmt(x: float, digits: int = 1) -> str:
    return "-" if x is None or not np.isfinite(x) else f"{x:.{digits}f}"


def write_figures(section: AssistanceSection, out: Path) -> list[str]:
    """``assist_adaptation.png`` (per stride: MTC, swing angles, voluntary TA drive, cohort
    mean) and ``random_perturbations.png`` (compensation and shortfall against p)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    walks = [section.assist[n] for n in section.participants]
    series = [("mtc_m", 1000.0, "MTC [mm]"), ("hip_deg", 1.0, "swing hip [deg]"),
              ("knee_deg", 1.0, "swing knee [deg]"), ("ankle_deg", 1.0, "swing ankle [deg]"),
              ("ta_voluntary", 100.0, "voluntary TA [% MVC]")]
    fig, axes = plt.subplots(len(series), 1, figsize=(8, 10), sharex=True)
    for ax, (attr, scale, label) in zip(axes, series, strict=True):
        k0 = 0
        for phase, colour in (("baseline", "0.4"), ("assist", "tab:blue"), ("catch", "tab:red")):
            y = _cohort(walks, phase, attr, scale)
            ax.plot(np.arange(k0, k0 + len(y)), y, color=colour, lw=1.2, label=phase)
            k0 += len(y)
        ax.set_ylabel(label)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("stride (right leg)")
    fig.suptitle("Constant assist (TA trapezoid every stride), cohort mean")
    fig.tight_layout()
    fig.savefig(out / "assist_adaptation.png", dpi=100)
    plt.close(fig)
    per = perturbation_summary(section)
    ps = sorted(per)
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(ps, [per[p]["compensation_mm"] for p in ps], "o-", label="compensation, unperturbed")
    ax.plot(ps, [per[p]["shortfall_mm"] for p in ps], "s-", label="shortfall, perturbed")
    ax.set_xlabel("delivery probability p")
    ax.set_ylabel("MTC against p = 0 [mm]")
    ax.legend()
    ax.set_title("Random GS foot drop, cohort mean")
    fig.tight_layout()
    fig.savefig(out / "random_perturbations.png", dpi=100)
    plt.close(fig)
    return ["assist_adaptation.png", "random_perturbations.png"]


def assistance_section(
    out: Path, participants: Sequence[str] | None, *, jobs: int | None, duration_scale: float,
    progress: bool = True,
) -> tuple[AssistanceSection, list[str]]:
    """The section for ``fesdiagram validate`` into ``out``: the protocol's ``ol_cl`` walks
    run (or resumed) beside validate's FES OFF and FD ones in ``out/logs`` (same duration), the
    experiments, and the four-condition table of all of them. Returns the section and the
    failed runs (one line each)."""
    from fesdiagram.analysis.condition_table import condition_rows
    from fesdiagram.scenario.participants import participant_names
    from fesdiagram.scenario.schema import protocol_files
    from fesdiagram.studies.protocol import run_protocol

    files = [f for f in protocol_files() if f.stem.startswith("ol_cl_")]
    result = run_protocol(out / "logs", participants, jobs=jobs, duration_scale=duration_scale,
                          scenarios=files, progress=progress)
    failed = [f"{o.spec.label}: {o.error.splitlines()[0]}" for o in result.failed]
    section = run_experiments(list(participants) if participants else participant_names())
    section.conditions = condition_rows(out / "logs")
    return section, failed
