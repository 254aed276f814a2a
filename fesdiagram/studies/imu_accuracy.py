"""Toe clearance from a foot-worn IMU against the reference clearance (issue 28, item 3): the
sources, the chain and the bands shared by ``benchmarks/imu_clearance.py`` (every figure, more
seeds) and ``fesdiagram validate``'s "IMU clearance" section (the bands, pass or fail).

Three sources, each through the same chain (the sensor model, the mount calibrated from a
static pose and the walk's own steps, the causal estimator; ``docs/imu.md``):

1. **real recordings**: every C3D with three shoe markers on a leg; the IMU is synthesised
   from the shoe markers (the rigid fit, the 10 Hz differentiating filter), preceded by
   :data:`STANDING_S` of standing at the leg's first foot flat (the session's static pose);
   the reference is the marker estimator's clearance on the same session shoe and floor. Every
   swing after the standing counts, once per noise seed (the swings repeat, the sensor noise
   does not).
2. **analytic walks** (``systems/imu/analytic_walk.py``): exact motion, exact derivatives, the
   true clearance as reference; 0.7 and 1.2 m/s on a treadmill at -5, 0, +5 deg, 20 strides,
   the first :data:`ANALYTIC_WARM_UP_S` left out (the filter's warm-up).
3. **the simulated walker** (logs of the protocol's scenarios): the IMU synthesised from the
   logged markers, the true clearance as reference, the first :data:`WALKER_WARM_UP_S` left
   out.

Agreement figures: :mod:`systems.imu.agreement` (MTC bias, 95 % limits, swing RMSE, valid).
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np

from fesdiagram.studies.response_to_assistance import Check
from systems.clearance_estimator import ClearanceEstimator, anterior_sole_hull
from systems.gait_phase import GaitPhaseEstimator
from systems.ground_plane import GroundPlane
from systems.imu.agreement import Agreement, agreement, pooled, swings
from systems.imu.analytic_walk import AnalyticWalk, AnalyticWalkParams
from systems.imu.calibration import calibrate_mount, level_mount
from systems.imu.clearance_estimator import ImuClearanceEstimator
from systems.imu.from_markers import imu_from_markers, shoe_poses
from systems.imu.sensor import simulate_imu
from systems.imu.spec import BMI270, MTW_AWINDA, ImuSpec, SensorMount
from systems.markers import LEGS
from systems.mocap.c3d_recording import read_c3d
from systems.shoe import ShoeModel
from systems.shoe_calibration import calibrate_session

PRESETS: tuple[ImuSpec, ...] = (BMI270, MTW_AWINDA)
NOISE_FACTORS: tuple[float, ...] = (1.0, 2.0)
STANDING_S = 3.0
"""The static pose before each synthetic walk [s]."""
PERIOD_S = 0.01
ANALYTIC_WARM_UP_S = 3.0
WALKER_WARM_UP_S = 10.0
SLOW = {"speed_m_s": 0.7, "stride_s": 1.55, "foot_flat_s": 0.35}
"""The analytic walk's slow-speed timing."""


class Row(NamedTuple):
    """One source's agreement for one sensor at one noise factor."""

    label: str
    sensor: str
    noise: float
    result: Agreement


def _calibrated_mount(synth, t_flat: float, mount: SensorMount, spec: ImuSpec) -> SensorMount:
    """The mount from the static pose and the steps after it; the static pose alone (on the
    nominal heading) where the recording has too few steps after its first foot flat."""
    static = (synth.t >= t_flat - STANDING_S + 0.5) & (synth.t < t_flat - 0.1)
    walking = (synth.t >= t_flat) & (synth.t < t_flat + 10.0)
    try:
        return calibrate_mount(synth.imu[static], synth.imu[walking], mount.position_m,
                               spec.rate_hz).mount
    except ValueError:
        return level_mount(synth.imu[static], mount)


def marker_leg(
    t: np.ndarray, markers: np.ndarray, shoe: ShoeModel, ground: GroundPlane, leg: str,
    spec: ImuSpec, seed: int, frame: int, reference: np.ndarray, swing_list, *,
    ground_velocity=(0.0, 0.0, 0.0), warm_up_s: float = 0.0,
) -> Agreement:
    """The IMU chain on one leg of a marker recording (module docstring); ``reference`` (T,)
    at ticks ``k * PERIOD_S`` from 0."""
    mount = SensorMount.on_instep(shoe)
    synth = imu_from_markers(t, markers, shoe, leg, mount, spec, seed,
                             standing=(frame, STANDING_S), ground_velocity_m_s=ground_velocity)
    t_flat = float(t[frame])
    est = ImuClearanceEstimator(shoe, ground, leg, _calibrated_mount(synth, t_flat, mount, spec),
                                spec, ground_velocity_m_s=ground_velocity)
    estimate, _ = est.run(synth.imu)
    first = int(round(-synth.tick_t[0] / PERIOD_S))  # the tick at t = 0
    n = min(len(estimate) - first, len(reference))
    grid = np.arange(n) * PERIOD_S
    return agreement(grid, estimate[first:first + n, 0], reference[:n], swing_list,
                     window=(t_flat + warm_up_s, np.inf))


class RecordedLeg(NamedTuple):
    """What the IMU chain needs of one leg of a recording."""

    source: str
    t: np.ndarray
    markers: np.ndarray
    shoe: ShoeModel
    floor: GroundPlane
    leg: str
    frame: int
    reference: np.ndarray
    swings: list[tuple[float, float]]


def recorded_legs(folder: Path) -> list[RecordedLeg]:
    """Every leg with a session shoe (three shoe markers) of the C3Ds under ``folder``."""
    out = []
    for path in sorted(Path(folder).rglob("*.c3d")):
        rec = read_c3d(path)
        cal = calibrate_session(rec)
        grid = rec.resampled(PERIOD_S)
        for leg in LEGS:
            shoe = cal.shoe(leg)
            if shoe is None:
                continue
            _, pos, _ = shoe_poses(rec.markers, shoe, leg)
            flat = np.flatnonzero(cal.floor.flat_frames[leg] & np.isfinite(pos).all(1))
            if not len(flat):
                continue
            marker = ClearanceEstimator(shoe, cal.floor.plane, leg)
            reference = np.array([marker.estimate(m)[0] for m in grid.markers])
            events = rec.events[leg]
            if events.toe_off and events.heel_strike:
                toe_off, heel = events.toe_off, events.heel_strike
            else:  # detected on the markers, as fesdiagram replay reports them
                detected = GaitPhaseEstimator(leg).detect(grid.markers)
                shown = (np.arange(len(grid.t)) + 1) * PERIOD_S
                toe_off, heel = shown[detected[:, 2] > 0], shown[detected[:, 3] > 0]
            out.append(RecordedLeg(f"{path.parent.name}/{path.name}", rec.t, rec.markers, shoe,
                                   cal.floor.plane, leg, int(flat[0]), reference,
                                   swings(toe_off, heel)))
    return out


def recording_rows(folder: Path, seeds: int) -> list[Row]:
    """Per recording and pooled, per preset and noise factor (``seeds`` noise seeds each)."""
    rows: list[Row] = []
    legs = recorded_legs(folder)
    sources = list(dict.fromkeys(leg.source for leg in legs))
    for spec in PRESETS:
        for factor in NOISE_FACTORS:
            sensor = spec.scaled_errors(factor)
            parts = []
            for source in sources:
                results = [
                    marker_leg(r.t, r.markers, r.shoe, r.floor, r.leg, sensor, 100 + seed,
                               r.frame, r.reference, r.swings)
                    for r in legs if r.source == source for seed in range(seeds)
                ]
                result = pooled(results)
                parts.append(result)
                rows.append(Row(source, spec.name, factor, result))
            if parts:
                rows.append(Row(POOLED["recordings"], spec.name, factor, pooled(parts)))
    return rows


def analytic_rows() -> list[Row]:
    """Per condition and pooled, per preset and noise factor."""
    rows: list[Row] = []
    shoe = ShoeModel.default("right")
    hull = anterior_sole_hull(shoe.anterior_sole_points)
    mount = SensorMount.on_instep(shoe)
    cases = [(speed, slope) for speed in (0.7, 1.2) for slope in (-5.0, 0.0, 5.0)]
    for spec in PRESETS:
        for factor in NOISE_FACTORS:
            sensor = spec.scaled_errors(factor)
            parts = []
            for i, (speed, slope) in enumerate(cases):
                extra = SLOW if speed < 1.0 else {}
                params = AnalyticWalkParams(slope_deg=slope, treadmill=True, **extra)
                walk = AnalyticWalk(params, strides=20, seed=i)
                ticks = int(walk.duration_s / PERIOD_S)
                tick_t = np.arange(ticks) * PERIOD_S
                traj = walk.trajectory(tick_t)
                ground = GroundPlane.from_slope(slope)
                imu = simulate_imu(traj.port_rows(), sensor, mount, 200 + i)
                est = ImuClearanceEstimator(shoe, ground, "right", mount, sensor,
                                            ground_velocity_m_s=walk.ground_velocity_m_s())
                estimate, _ = est.run(imu)
                truth = traj.clearance(hull, ground.normal, ground.offset_m)
                result = agreement(tick_t, estimate[:, 0], truth,
                                   list(zip(walk.toe_off_s, walk.heel_strike_s, strict=True)),
                                   window=(ANALYTIC_WARM_UP_S, np.inf))
                parts.append(result)
                rows.append(Row(f"analytic {speed} m/s treadmill {slope:+.0f} deg", spec.name,
                                factor, result))
            rows.append(Row(POOLED["analytic"], spec.name, factor, pooled(parts)))
    return rows


def scenario_number(text: str, key: str) -> float:
    """A top-level number of a scenario's YAML (read without its station tags)."""
    found = re.search(rf"^{key}:\s*([-+0-9.eE]+)", text, re.MULTILINE)
    if found is None:
        raise ValueError(f"scenario: no {key!r}")
    return float(found.group(1))


def flattest_stance_frame(t, markers, shoe, leg, ground, heel, toe_off) -> int:
    """The frame of the first whole stance where the shoe is closest to flat on the belt (the
    walker's stance foot rolls; its static pose is taken where it is flat)."""
    start = int(np.searchsorted(t, heel[0]))
    later = toe_off[toe_off > heel[0]]
    stop = int(np.searchsorted(t, later[0])) if len(later) else start + 30
    rot, _, _ = shoe_poses(markers[start:stop], shoe, leg)
    tilt = np.arccos(np.clip(rot[:, :, 2] @ ground.normal, -1.0, 1.0))
    return start + int(np.nanargmin(tilt))


class WalkerLeg(NamedTuple):
    """What the IMU chain needs of one leg of a walker log."""

    t: np.ndarray
    markers: np.ndarray
    shoe: ShoeModel
    ground: GroundPlane
    leg: str
    frame: int
    reference: np.ndarray
    swings: list[tuple[float, float]]
    belt: tuple[float, float, float]


def walker_legs(path: Path) -> list[WalkerLeg]:
    """Both legs of one walker log (``fesdiagram simulate``'s npz): its markers, the true
    clearance and events, the belt's velocity from the scenario's speed and slope."""
    with np.load(path, allow_pickle=False) as log:
        data = {key: log[key] for key in log.files}
    text = str(data["scenario_yaml"])
    speed, slope = scenario_number(text, "speed_m_s"), scenario_number(text, "slope_deg")
    ground = GroundPlane.from_slope(slope)
    a = math.radians(slope)
    belt = (-speed * math.cos(a), 0.0, -speed * math.sin(a))
    legs = []
    for leg in LEGS:
        heel = data["t"][data[f"true/{leg}/heel_strike"] > 0]
        toe_off = data["t"][data[f"true/{leg}/toe_off"] > 0]
        shoe = ShoeModel.default(leg)
        frame = flattest_stance_frame(data["t"], data["markers"], shoe, leg, ground, heel,
                                      toe_off)
        legs.append(WalkerLeg(data["t"], data["markers"], shoe, ground, leg, frame,
                              data[f"{leg}/clearance_true_m"], swings(toe_off, heel), belt))
    return legs


def walker_rows(logs: Sequence[Path]) -> list[Row]:
    """Per walker log and pooled, per preset and noise factor (one noise seed per log)."""
    rows: list[Row] = []
    walks = [walker_legs(path) for path in logs]
    for spec in PRESETS:
        for factor in NOISE_FACTORS:
            sensor = spec.scaled_errors(factor)
            parts = []
            for k, (path, legs) in enumerate(zip(logs, walks, strict=True)):
                result = pooled([
                    marker_leg(w.t, w.markers, w.shoe, w.ground, w.leg, sensor, 300 + k,
                               w.frame, w.reference, w.swings, ground_velocity=w.belt,
                               warm_up_s=WALKER_WARM_UP_S)
                    for w in legs
                ])
                parts.append(result)
                rows.append(Row(f"walker {Path(path).stem}", spec.name, factor, result))
            if parts:
                rows.append(Row(POOLED["walker"], spec.name, factor, pooled(parts)))
    return rows


POOLED = {"analytic": "pooled (analytic walks)", "walker": "pooled (walker)",
          "recordings": "pooled (real recordings)"}
"""The pooled rows' labels, per source."""


@dataclass(frozen=True)
class ImuBand:
    """A band on a source's pooled MTC agreement: ``abs(bias) <= bias_mm`` and both 95 % limits
    within ``+-limits_mm``, and the valid share at least ``valid_min`` (None: no band on it),
    for the sensors and noise factors listed (at least ``min_mtc`` MTC pairs, else the row
    says too few)."""

    source: str
    sensors: tuple[str, ...]
    noises: tuple[float, ...]
    bias_mm: float
    limits_mm: float
    valid_min: float | None
    min_mtc: int
    reference: str


TARGET = "issue 28's target in simulation (bias within +-1 mm, 95 % limits within +-5 mm)"
BANDS: tuple[ImuBand, ...] = (
    ImuBand("analytic", (BMI270.name, MTW_AWINDA.name), NOISE_FACTORS, 1.0, 5.0, 0.95, 20,
            TARGET + "; exact motion"),
    ImuBand("walker", (MTW_AWINDA.name,), (1.0,), 1.0, 5.0, 0.9, 20, TARGET),
    ImuBand("walker", (MTW_AWINDA.name,), (2.0,), 1.5, 7.0, 0.9, 20,
            "wider than the target: twice the sensor's errors (docs/imu.md, 'Accuracy')"),
    ImuBand("recordings", (MTW_AWINDA.name,), NOISE_FACTORS, 3.0, 8.2, None, 5,
            "Fehr 2024's limits (+-8.2 mm); the bias: the synthesis from a non-rigid foot's "
            "markers and the 1-3 strides each leg has (docs/imu.md, 'Accuracy')"),
)
"""The section's bands (docs/validation.md, "IMU clearance"). Reported without a band: the
consumer sensor on the walker (uncalibrated, it loses its accelerometer bias in the first
strides of some walks: limits -7 .. +11 mm over 60 s walks, wider over shorter ones;
docs/imu.md, "Accuracy") and on the recordings (mostly invalid in their first strides: 2-8
MTC pairs, too few for limits), and the recordings' valid share (their first strides are
invalid while the filter learns: 84-95 %)."""


def _checks_of(band: ImuBand, row: Row) -> list[Check]:
    """The band's checks on a pooled row: bias, the larger 95 % limit, the valid share. With
    fewer than ``min_mtc`` MTC pairs the MTC checks fail (too few swings to read limits)."""
    a = row.result
    n = len(a.differences_m)
    group = f"{band.source}, {row.sensor} {row.noise:g}x, {n} MTCs"
    enough = n >= band.min_mtc
    low, high = a.limits_m
    widest = max(abs(low), abs(high)) * 1e3
    least = f" (>= {band.min_mtc} MTCs)"
    out = [
        Check("IMU MTC bias, absolute", group, f"<= {band.bias_mm:g} mm{least}", band.reference,
                 abs(a.bias_m) * 1e3, bool(enough and abs(a.bias_m) * 1e3 <= band.bias_mm),
                 "mm"),
        Check("IMU MTC 95 % limits, the larger absolute", group,
                 f"<= {band.limits_mm:g} mm{least}", band.reference, widest,
                 bool(enough and widest <= band.limits_mm), "mm"),
    ]
    if band.valid_min is not None:
        out.append(Check("IMU clearance valid share", group,
                            f">= {100 * band.valid_min:.0f} %", band.reference,
                            100 * a.valid_share, bool(a.valid_share >= band.valid_min), "%"))
    return out


def imu_checks(rows: Sequence[Row]) -> list[Check]:
    """Every band of :data:`BANDS` on the pooled rows it applies to."""
    checks: list[Check] = []
    for band in BANDS:
        for row in rows:
            if row.label == POOLED[band.source] and row.sensor in band.sensors \
                    and row.noise in band.noises:
                checks += _checks_of(band, row)
    return checks


def mm(value: float) -> str:
    """A length in m as signed mm with one decimal ("-" when not finite)."""
    return "-" if not math.isfinite(value) else f"{value * 1e3:+.1f}"


def row_cells(row: Row) -> list[str]:
    """A row's figures as text: MTC n, bias, 95 % limits, swing RMSE [mm], valid share."""
    a = row.result
    low, high = a.limits_m
    limits = "-" if not math.isfinite(low) else f"{low * 1e3:+.1f} .. {high * 1e3:+.1f}"
    rmse = "-" if not math.isfinite(a.swing_rmse_m) else f"{a.swing_rmse_m * 1e3:.1f}"
    valid = "-" if not math.isfinite(a.valid_share) else f"{100 * a.valid_share:.0f} %"
    return [str(len(a.differences_m)), mm(a.bias_m), limits, rmse, valid]


@dataclass
class ImuSection:
    """The rows of every source, the checks and how long it took."""

    rows: list[Row]
    checks: list[Check]
    wall_s: float
    walker_logs: int
    seeds: int


def imu_section(logs: Sequence[Path], recordings: Path | None, *, seeds: int) -> ImuSection:
    """The section for ``fesdiagram validate``: the analytic walks, the walker's ``logs`` and
    the recordings under ``recordings`` (None or no leg with three shoe markers: none)."""
    import time

    start = time.perf_counter()
    rows = analytic_rows() + walker_rows(logs)
    if recordings is not None and Path(recordings).is_dir():
        rows += recording_rows(Path(recordings), seeds)
    return ImuSection(rows, imu_checks(rows), time.perf_counter() - start, len(logs), seeds)


def report_lines(section: ImuSection) -> list[str]:
    """The section of ``validation.md``: its checks, then every pooled row."""
    lines = [
        "## IMU clearance",
        "",
        "The foot-worn IMU's clearance (docs/imu.md) against the true clearance (analytic walks,"
        f" the walker: {section.walker_logs} logs, after a {WALKER_WARM_UP_S:g} s warm-up) and "
        f"against the marker clearance (real recordings with three shoe markers, "
        f"{section.seeds} noise seed(s)); the IMU synthesised from the motion or the markers, "
        "the mount calibrated, the causal estimator. "
        f"{section.wall_s:.0f} s.",
        "",
        "| check | source, sensor, noise | band | source of the band | value | result |",
        "|---|---|---|---|---|---|",
    ]
    for c in section.checks:
        lines.append(f"| {c.metric} | {c.group} | {c.band} | {c.source} | {c.value:.1f} {c.unit} | "
                     f"{'pass' if c.passed else '**FAIL**'} |")
    lines += ["", "| source | sensor | noise | MTC n | bias [mm] | 95 % limits [mm] | "
              "swing RMSE [mm] | valid |", "|---|---|---|---|---|---|---|---|"]
    for row in section.rows:
        lines.append(f"| {row.label} | {row.sensor} | {row.noise:g}x | "
                     + " | ".join(row_cells(row)) + " |")
    return lines + [""]
