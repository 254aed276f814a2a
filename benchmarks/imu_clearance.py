"""Toe clearance from a foot-worn IMU against the reference clearance: MTC bias, 95 % limits of
agreement, swing-clearance RMSE and valid share, per source and pooled, for the Bosch BMI270 and
the Xsens MTw Awinda presets at their datasheet noise and at twice it (issue 28).

Run: ``.venv/bin/python benchmarks/imu_clearance.py [--seeds 5] [--walker-seconds 60]
[--walker-logs DIR | --no-walker]``. Three sources, each through the same chain (the sensor
model, the mount calibrated from a static pose and the walk's own steps, the causal
estimator; ``docs/imu.md``):

1. **real recordings**: every C3D in ``tests/data`` with three shoe markers on a leg; the IMU
   is synthesised from the shoe markers (the rigid fit, the 10 Hz differentiating filter),
   preceded by 3 s of standing at the leg's first foot flat (the session's static pose); the
   reference is the marker estimator's clearance on the same session shoe and floor. Every
   swing after the standing counts, once per noise seed (``--seeds``: the swings repeat, the
   sensor noise does not).
2. **analytic walks** (``systems/imu/analytic_walk.py``): exact motion, exact derivatives, the
   true clearance as reference; 0.7 and 1.2 m/s on a treadmill at -5, 0, +5 deg, 20 strides,
   the first 3 s left out (the filter's warm-up).
3. **the simulated walker** (``--walker-seconds`` of each of the 18 protocol scenarios:
   FES OFF, FD, OL + CL at both speeds and three slopes, run with ``fesdiagram simulate``):
   the IMU synthesised from the logged markers (the walker has no foot-kinematics output
   yet; phase 2 of issue 28 adds it), the true clearance as reference, the first 10 s left
   out. The walker's stance foot is not still and flat (docs/imu.md, "What it cannot do"),
   which is what these rows measure today.

Then the estimator's cost per 10 ms tick (the compiled kernel alone, and the block's update
through Drake), at 100 and 200 Hz.
"""

from __future__ import annotations

import argparse
import math
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import NamedTuple

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from systems.clearance_estimator import ClearanceEstimator, anterior_sole_hull  # noqa: E402
from systems.gait_phase import GaitPhaseEstimator  # noqa: E402
from systems.ground_plane import GroundPlane  # noqa: E402
from systems.imu import estimator_kernel  # noqa: E402
from systems.imu.agreement import Agreement, agreement, pooled, swings  # noqa: E402
from systems.imu.analytic_walk import AnalyticWalk, AnalyticWalkParams  # noqa: E402
from systems.imu.calibration import calibrate_mount, level_mount  # noqa: E402
from systems.imu.clearance_estimator import ImuClearanceEstimator  # noqa: E402
from systems.imu.from_markers import imu_from_markers, shoe_poses  # noqa: E402
from systems.imu.sensor import simulate_imu  # noqa: E402
from systems.imu.spec import BMI270, MTW_AWINDA, ImuSpec, SensorMount  # noqa: E402
from systems.markers import LEGS  # noqa: E402
from systems.mocap.c3d_recording import read_c3d  # noqa: E402
from systems.shoe import ShoeModel  # noqa: E402
from systems.shoe_calibration import calibrate_session  # noqa: E402

DATA = ROOT / "tests" / "data"
PRESETS: tuple[ImuSpec, ...] = (BMI270, MTW_AWINDA)
NOISE_FACTORS: tuple[float, ...] = (1.0, 2.0)
STANDING_S = 3.0
"""The static pose before each synthetic walk [s]."""
PERIOD_S = 0.01
ANALYTIC_WARM_UP_S = 3.0
WALKER_WARM_UP_S = 10.0
SLOW = {"speed_m_s": 0.7, "stride_s": 1.55, "foot_flat_s": 0.35}


class Row(NamedTuple):
    label: str
    sensor: str
    noise: float
    result: Agreement


def _mm(value: float) -> str:
    return "-" if not math.isfinite(value) else f"{value * 1e3:+.1f}"


def print_rows(title: str, rows: list[Row]) -> None:
    print(f"\n{title}")
    print(f"{'source':38s} {'sensor':17s} {'noise':>5s} {'MTC n':>5s} {'bias':>6s} "
          f"{'95% limits':>14s} {'swing RMSE':>10s} {'valid':>6s}")
    for r in rows:
        a = r.result
        low, high = a.limits_m
        limits = "-" if not math.isfinite(low) else f"{low * 1e3:+.1f}..{high * 1e3:+.1f}"
        rmse = "-" if not math.isfinite(a.swing_rmse_m) else f"{a.swing_rmse_m * 1e3:.1f}"
        valid = "-" if not math.isfinite(a.valid_share) else f"{100 * a.valid_share:.0f}%"
        print(f"{r.label:38s} {r.sensor:17s} {r.noise:>4g}x {len(a.differences_m):5d} "
              f"{_mm(a.bias_m):>6s} {limits:>14s} {rmse:>10s} {valid:>6s}")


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


def recorded_legs() -> list[RecordedLeg]:
    """Every leg with a session shoe (three shoe markers) of the C3Ds in tests/data."""
    out = []
    for path in sorted(DATA.rglob("*.c3d")):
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


def recording_rows(seeds: int) -> list[Row]:
    rows: list[Row] = []
    legs = recorded_legs()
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
            rows.append(Row("pooled (real recordings)", spec.name, factor, pooled(parts)))
    return rows


def analytic_rows() -> list[Row]:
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
            rows.append(Row("pooled (analytic walks)", spec.name, factor, pooled(parts)))
    return rows


def _number(text: str, key: str) -> float:
    """A top-level number of a scenario's YAML (read without its station tags)."""
    found = re.search(rf"^{key}:\s*([-+0-9.eE]+)", text, re.MULTILINE)
    if found is None:
        raise ValueError(f"scenario: no {key!r}")
    return float(found.group(1))


def simulate_walker_logs(seconds: float, folder: Path) -> list[Path]:
    """The 18 protocol scenarios, ``seconds`` each, through ``fesdiagram simulate``."""
    logs = []
    for scenario in sorted((ROOT / "scenarios" / "protocol").glob("*.yaml")):
        duration = _number(scenario.read_text(), "duration_s")
        subprocess.run(
            [sys.executable, "-m", "fesdiagram.cli", "simulate", str(scenario), "--out",
             str(folder), "--no-plot", "--quiet", "--duration-scale", str(seconds / duration)],
            check=True, cwd=ROOT, stdout=subprocess.DEVNULL,
        )
        logs.append(folder / f"{scenario.stem}.npz")
    return logs


def _flattest_stance_frame(t, markers, shoe, leg, ground, heel, toe_off) -> int:
    """The frame of the first whole stance where the shoe is closest to flat on the belt (the
    walker's stance foot rolls; its static pose is taken where it is flat)."""
    start = int(np.searchsorted(t, heel[0]))
    later = toe_off[toe_off > heel[0]]
    stop = int(np.searchsorted(t, later[0])) if len(later) else start + 30
    rot, _, _ = shoe_poses(markers[start:stop], shoe, leg)
    tilt = np.arccos(np.clip(rot[:, :, 2] @ ground.normal, -1.0, 1.0))
    return start + int(np.nanargmin(tilt))


def walker_rows(logs: list[Path]) -> list[Row]:
    rows: list[Row] = []
    for spec in PRESETS:
        for factor in NOISE_FACTORS:
            sensor = spec.scaled_errors(factor)
            parts = []
            for k, path in enumerate(logs):
                with np.load(path, allow_pickle=False) as log:
                    data = {key: log[key] for key in log.files}
                text = str(data["scenario_yaml"])
                speed, slope = _number(text, "speed_m_s"), _number(text, "slope_deg")
                ground = GroundPlane.from_slope(slope)
                a = math.radians(slope)
                belt = (-speed * math.cos(a), 0.0, -speed * math.sin(a))
                legs = []
                for leg in LEGS:
                    heel = data["t"][data[f"true/{leg}/heel_strike"] > 0]
                    toe_off = data["t"][data[f"true/{leg}/toe_off"] > 0]
                    shoe = ShoeModel.default(leg)
                    frame = _flattest_stance_frame(data["t"], data["markers"], shoe, leg,
                                                   ground, heel, toe_off)
                    legs.append(marker_leg(
                        data["t"], data["markers"], shoe, ground, leg,
                        sensor, 300 + k, frame, data[f"{leg}/clearance_true_m"],
                        swings(toe_off, heel), ground_velocity=belt,
                        warm_up_s=WALKER_WARM_UP_S,
                    ))
                result = pooled(legs)
                parts.append(result)
                rows.append(Row(f"walker {path.stem}", spec.name, factor, result))
            rows.append(Row("pooled (walker)", spec.name, factor, pooled(parts)))
    return rows


def cost() -> None:
    """The estimator's cost per 10 ms tick: the kernel alone and the block through Drake."""
    from pydrake.systems.analysis import Simulator

    shoe = ShoeModel.default("right")
    ground = GroundPlane.from_slope(0.0)
    mount = SensorMount.on_instep(shoe)
    print("\ncost per 10 ms tick and leg (median of 5 runs over 20 s of walking)")
    for rate in (100.0, 200.0):
        spec = BMI270.with_rate(rate)
        k = spec.samples_per_tick()
        walk = AnalyticWalk(AnalyticWalkParams(), strides=20, seed=1)
        ticks = int(walk.duration_s / PERIOD_S)
        t = (np.arange(ticks)[:, None] * PERIOD_S + (np.arange(k) - (k - 1)) / rate).ravel()
        imu = simulate_imu(walk.trajectory(t).port_rows(), spec, mount, 1)
        est = ImuClearanceEstimator(shoe, ground, "right", mount, spec)
        per_tick = np.ascontiguousarray(imu.reshape(ticks, k * 6))
        kernel = []
        for _ in range(5):
            x = est._x0.copy()
            start = time.perf_counter()
            for j in range(ticks):
                estimator_kernel.estimator_tick(x, per_tick[j], est._params, est._sole, k)
            kernel.append((time.perf_counter() - start) / ticks)
        context = est.CreateDefaultContext()
        est.GetInputPort("imu").FixValue(context, per_tick[ticks // 2])
        block = []
        for _ in range(5):
            simulator = Simulator(est, context.Clone())
            simulator.Initialize()
            start = time.perf_counter()
            simulator.AdvanceTo(ticks * PERIOD_S)
            block.append((time.perf_counter() - start) / ticks)
        kern, blk = float(np.median(kernel)), float(np.median(block))
        print(f"  {rate:.0f} Hz ({k} sample(s) per tick): kernel {kern * 1e6:.1f} us, block "
              f"(Drake update + kernel) {blk * 1e6:.1f} us per leg = "
              f"{100 * blk / PERIOD_S:.2f} % of the 10 ms tick")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5, help="noise seeds per recording (5)")
    parser.add_argument("--walker-seconds", type=float, default=60.0,
                        help="seconds of each walker scenario (60)")
    parser.add_argument("--walker-logs", type=Path, help="use these walker logs (*.npz)")
    parser.add_argument("--no-walker", action="store_true", help="skip the walker rows")
    args = parser.parse_args()
    print_rows("1. real recordings (synthetic IMU from the shoe markers; reference: marker "
               "clearance)", recording_rows(args.seeds))
    print_rows("2. analytic walks (exact motion; reference: true clearance; after a 3 s "
               "warm-up)", analytic_rows())
    if not args.no_walker:
        if args.walker_logs is not None:
            logs = sorted(args.walker_logs.glob("*.npz"))
            print_rows("3. simulated walker (IMU from its markers; reference: true clearance)",
                       walker_rows(logs))
        else:
            with tempfile.TemporaryDirectory() as folder:
                logs = simulate_walker_logs(args.walker_seconds, Path(folder))
                print_rows("3. simulated walker (IMU from its markers; reference: true "
                           "clearance; after a 10 s warm-up)", walker_rows(logs))
    cost()


if __name__ == "__main__":
    main()
