"""``fesdiagram validate``: how close is the simulated walker to real walking?

It simulates FES OFF and induced foot drop (FD) for the default cohort at 0.7 and 1.2 m/s on
-5, 0 and +5 deg (the protocol's ``off_*`` and ``fd_*`` scenarios, through the same run path as
``fesdiagram protocol``, resumable), replays the real recordings given (FES OFF, session shoe
calibration), reads every log with :mod:`fesdiagram.analysis.walk_fidelity` and checks the
bands of :mod:`fesdiagram.analysis.fidelity_bands`, then the IMU clearance's bands
(:mod:`fesdiagram.studies.imu_accuracy`). The report (``validation.md``,
``index.html``, figures) is written by :mod:`fesdiagram.analysis.fidelity_report`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from fesdiagram.analysis.fidelity_bands import (
    BANDS,
    CONDITIONS,
    SLOPES,
    SPEEDS,
    Band,
    estimate_dip_mm,
    group_walks,
    mean_of,
)
from fesdiagram.analysis.walk_fidelity import WalkFeatures, walk_features
from fesdiagram.errors import UserInputError

REPO = Path(__file__).resolve().parents[2]
DEFAULT_RECORDINGS = REPO / "tests" / "data"
"""Where the real recordings are when none are given: the project's own copies (a clone)."""
DEFAULT_DURATION_SCALE = 1.0 / 3.0
"""Fraction of the protocol's 180 s per simulated walk (60 s: about 40 swings per leg at
0.7 m/s, 50 at 1.2 m/s)."""
FD_FLEXION_BAND = (0.2, 10.0)
"""FD minus FES OFF mean swing hip and knee flexion [deg]: more flexion (a compensation), of a
few degrees ('typical compensations of a few degrees', issue 11)."""
IMU_SEEDS = 5
"""Noise seeds per real recording in the IMU section (the benchmark's: the same figures)."""
SLOPE_RATIO = (0.5, 2.0)
"""MTC on a +-5 deg slope relative to level ground (issue 11, from the direction and size of
Khandoker et al. 2010's treadmill changes: -25 % at +3 deg, +33 % at -3 deg)."""


@dataclass
class Row:
    """One line of the validation table."""

    metric: str
    group: str
    band: str
    source: str
    walker: float
    passed: bool
    unit: str = ""
    real: dict[str, float] = field(default_factory=dict)


@dataclass
class ValidationResult:
    rows: list[Row]
    walks: list[WalkFeatures]
    recordings: list[WalkFeatures]
    failed_runs: list[str]
    normative: dict[float, dict[str, tuple[np.ndarray, np.ndarray]]] = field(
        default_factory=dict
    )
    """Per speed the Schwartz 2008 mean and SD (51 points) of hip, knee, ankle [deg], for the
    joint-angle figure (the cohort's mean leg length)."""
    assistance: Any = None
    """The "Response to assistance" section (``studies.response_to_assistance``), or None."""
    assistance_lines: list[str] = field(default_factory=list)
    """Its part of the report (markdown lines; its figures are written already)."""
    imu: Any = None
    """The "IMU clearance" section (``studies.imu_accuracy.ImuSection``), or None."""
    imu_lines: list[str] = field(default_factory=list)
    """Its part of the report (markdown lines)."""

    @property
    def passed(self) -> bool:
        return not self.failed_runs and all(r.passed for r in self.rows)


def _scenario_name(condition: str, speed: float, slope: float) -> str:
    prefix = {"fes_off": "off", "fd": "fd"}[condition]
    where = "level" if slope == 0 else f"{'incline' if slope > 0 else 'decline'}{abs(slope):g}"
    return f"{prefix}_{speed:g}ms_{where}"


def simulate_cohort(
    out: Path, participants: Sequence[str] | None, *, jobs: int | None, duration_scale: float,
    progress: bool = True,
) -> tuple[list[WalkFeatures], list[str]]:
    """Run (or resume) the FES OFF and FD walks and read their features."""
    from fesdiagram import logs
    from fesdiagram.scenario.schema import protocol_files
    from fesdiagram.studies.protocol import run_protocol

    wanted = {
        _scenario_name(c, v, s): (c, v, s) for c in CONDITIONS for v in SPEEDS for s in SLOPES
    }
    files = [f for f in protocol_files() if f.stem in wanted]
    missing = sorted(set(wanted) - {f.stem for f in files})
    if missing:
        raise UserInputError(f"scenarios/protocol: missing {missing}")
    result = run_protocol(
        out, participants, jobs=jobs, duration_scale=duration_scale, scenarios=files,
        progress=progress,
    )
    walks = []
    for outcome in result.outcomes:
        if outcome.status == "failed":
            continue
        condition, speed, slope = wanted[outcome.spec.scenario_path.stem]
        log = logs.load(outcome.spec.out_path)
        walks.append(
            walk_features(
                {k: log[k] for k in log.keys()},
                outcome.spec.label,
                kind="walker",
                speed_m_s=speed,
                slope_deg=slope,
                condition=condition,
                participant=outcome.spec.participant,
                only_stimulated=condition == "fd",
            )
        )
    failed = [f"{o.spec.label}: {o.error.splitlines()[0]}" for o in result.failed]
    return walks, failed


def replay_recordings(folder: Path, out: Path) -> list[WalkFeatures]:
    """Replay every C3D recording under ``folder`` (FES OFF) and read its features."""
    from fesdiagram import logs
    from fesdiagram.runs.replay import load_replay, run_replay
    from fesdiagram.scenario.schema import PROTOCOL_DIR

    files = sorted(folder.rglob("*.c3d"))
    walks = []
    for path in files:
        scenario, setup = load_replay(path, PROTOCOL_DIR / "off_1.2ms_level.yaml")
        log_file = out / f"{path.stem}.npz"
        run_replay(scenario, log_file, setup=setup)
        log = logs.load(log_file)
        walks.append(
            walk_features({k: log[k] for k in log.keys()}, path.stem, kind="recording")
        )
    return walks


def swing_mean(walks: Sequence[WalkFeatures], joint: str) -> float:
    """Mean over swings of the joint's mean swing angle [deg]."""
    vals = [v for w in walks for v in w.swing_mean_deg.get(joint, [])]
    return float(np.mean(vals)) if vals else float("nan")


def _real_value(band: Band, recording: WalkFeatures) -> float:
    if not band.real or recording.swings == 0:
        return float("nan")
    return band.value([recording])


def evaluate(walks: Sequence[WalkFeatures], recordings: Sequence[WalkFeatures]) -> list[Row]:
    """Every band on every walker group it applies to, plus the cross-group checks (slope
    direction and ratio, FD compensation, the estimated push-off dip against the recordings)."""
    rows: list[Row] = []
    for band in BANDS:
        for condition in band.conditions:
            for speed in band.speeds:
                for slope in band.slopes:
                    group = group_walks(walks, condition, speed, slope)
                    if not group:
                        continue
                    value = band.value(group)
                    ok = bool(np.isfinite(value) and band.low <= value <= band.high)
                    real = {r.label: _real_value(band, r) for r in recordings}
                    rows.append(
                        Row(band.metric, f"{condition} {speed:g} m/s {slope:+g} deg",
                            band.band_text(), band.source, value, ok, band.unit, real)
                    )
    mtc = mean_of("mtc_m", 1000.0)
    for speed in SPEEDS:
        level = mtc(group_walks(walks, "fes_off", speed, 0.0))
        up = mtc(group_walks(walks, "fes_off", speed, 5.0))
        down = mtc(group_walks(walks, "fes_off", speed, -5.0))
        for slope, value in ((5.0, up), (-5.0, down)):
            ratio = value / level if level else float("nan")
            rows.append(
                Row("MTC on the slope / level", f"fes_off {speed:g} m/s {slope:+g} deg",
                    f"{SLOPE_RATIO[0]:g}-{SLOPE_RATIO[1]:g}", "Khandoker 2010 (JNER 7:18)",
                    ratio, bool(SLOPE_RATIO[0] <= ratio <= SLOPE_RATIO[1]), "x")
            )
        rows.append(
            Row("MTC order incline < level < decline", f"fes_off {speed:g} m/s", "(1 = yes)",
                "Khandoker 2010: -25 % at +3 deg, +33 % at -3 deg",
                float(up < level < down), bool(up < level < down))
        )
        for slope in SLOPES:
            off = group_walks(walks, "fes_off", speed, slope)
            fd = group_walks(walks, "fd", speed, slope)
            for joint in ("hip", "knee"):
                delta = swing_mean(fd, joint) - swing_mean(off, joint)
                rows.append(
                    Row(f"FD - OFF mean swing {joint} flexion", f"fd {speed:g} m/s {slope:+g} deg",
                        f"{FD_FLEXION_BAND[0]:g}-{FD_FLEXION_BAND[1]:g} deg",
                        "people flex hip and knee more when the swing ankle is pushed into "
                        "plantarflexion (issue 11: a few degrees)", delta,
                        bool(FD_FLEXION_BAND[0] <= delta <= FD_FLEXION_BAND[1]), "deg")
                )
    real_dips = [estimate_dip_mm([r]) for r in recordings]
    real_dips = [d for d in real_dips if np.isfinite(d)]
    deepest = min(real_dips) if real_dips else float("nan")
    for speed in SPEEDS:
        dip = estimate_dip_mm(group_walks(walks, "fes_off", speed, 0.0))
        ok = bool(np.isfinite(dip) and (not np.isfinite(deepest) or dip >= deepest))
        rows.append(
            Row("estimated clearance dip at push-off (mean cycle)",
                f"fes_off {speed:g} m/s +0 deg",
                f">= {deepest:.1f} mm (deepest recording)" if np.isfinite(deepest) else "-",
                "the real recordings' own dip (rigid shoe fit to a bending shoe)", dip, ok, "mm",
                {r.label: estimate_dip_mm([r]) for r in recordings})
        )
    return rows


def normative_bands(
    participants: Sequence[str] | None,
) -> dict[float, dict[str, tuple[np.ndarray, np.ndarray]]]:
    """The Schwartz 2008 bands at each speed for the cohort's mean leg length."""
    from fesdiagram.scenario.participants import load_participant, participant_names
    from systems.plant.leg_geometry import body_geometry
    from systems.plant.reference_gait import reference_band_deg
    from systems.shoe import ShoeModel

    names = list(participants) if participants else participant_names()
    heights = [load_participant(n).height_m for n in names]
    leg = body_geometry(float(np.mean(heights)), ShoeModel.default("right")).leg_length_m
    return {v: reference_band_deg(v, leg) for v in SPEEDS}


def imu_section(logs: Path, participants: Sequence[str] | None, recordings: Path) -> Any:
    """The "IMU clearance" section (``studies.imu_accuracy``): the analytic walks, the first
    participant's walker logs of every protocol scenario in ``logs`` (FES OFF, FD, OL + CL at
    both speeds and three slopes) and the recordings (:data:`IMU_SEEDS` noise seeds each)."""
    from fesdiagram.scenario.participants import participant_names
    from fesdiagram.studies.imu_accuracy import imu_section as section

    first = Path((list(participants) if participants else participant_names())[0]).stem
    return section(sorted((logs / first).glob("*.npz")), recordings, seeds=IMU_SEEDS)


def run_validation(
    out: str | Path,
    *,
    participants: Sequence[str] | None = None,
    jobs: int | None = None,
    duration_scale: float = DEFAULT_DURATION_SCALE,
    recordings: str | Path | None = None,
    progress: bool = True,
) -> ValidationResult:
    """Simulate, replay, evaluate and write the report into ``out``."""
    from fesdiagram.analysis.fidelity_report import write_report

    out_dir = Path(out)
    folder = Path(recordings) if recordings is not None else DEFAULT_RECORDINGS
    if recordings is not None and not folder.is_dir():
        raise UserInputError(f"--recordings: {str(folder)!r} is not a folder")
    walks, failed = simulate_cohort(
        out_dir / "logs", participants, jobs=jobs, duration_scale=duration_scale,
        progress=progress,
    )
    real = replay_recordings(folder, out_dir / "replays") if folder.is_dir() else []
    rows = evaluate(walks, real)
    from fesdiagram.studies import response_to_assistance as assistance

    section, section_failed = assistance.assistance_section(
        out_dir, participants, jobs=jobs, duration_scale=duration_scale, progress=progress
    )
    rows += [Row(c.metric, c.group, c.band, c.source, c.value, c.passed, c.unit)
             for c in section.checks]
    imu = imu_section(out_dir / "logs", participants, folder)
    rows += [Row(c.metric, c.group, c.band, c.source, c.value, c.passed, c.unit)
             for c in imu.checks]
    out_dir.mkdir(parents=True, exist_ok=True)
    lines = assistance.report_lines(section, assistance.write_figures(section, out_dir))
    from fesdiagram.studies import imu_accuracy

    result = ValidationResult(rows, walks, real, failed + section_failed,
                              normative_bands(participants), section, lines, imu,
                              imu_accuracy.report_lines(imu))
    write_report(result, out_dir)
    return result
