"""Toe clearance from a foot-worn IMU against the reference clearance: MTC bias, 95 % limits of
agreement, swing-clearance RMSE and valid share, per source and pooled, for the Bosch BMI270 and
the Xsens MTw Awinda presets at their datasheet noise and at twice it (issue 28).

Run: ``.venv/bin/python benchmarks/imu_clearance.py [--seeds 5] [--walker-seconds 60]
[--walker-logs DIR | --no-walker]``. The sources, the chain and the bands are
:mod:`fesdiagram.studies.imu_accuracy`'s (``fesdiagram validate``'s "IMU clearance" section
checks the bands on fewer seeds): the real recordings in ``tests/data`` (``--seeds`` noise seeds
per recording), the analytic walks and the simulated walker (``--walker-seconds`` of each of the
18 protocol scenarios: FES OFF, FD, OL + CL at both speeds and three slopes, run with
``fesdiagram simulate``; or the logs of ``--walker-logs``).

Then the estimator's cost per 10 ms tick (the compiled kernel alone, and the block's update
through Drake), at 100 and 200 Hz.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fesdiagram.studies.imu_accuracy import (  # noqa: E402
    PERIOD_S,
    Row,
    analytic_rows,
    recording_rows,
    row_cells,
    scenario_number,
    walker_rows,
)
from systems.ground_plane import GroundPlane  # noqa: E402
from systems.imu import estimator_kernel  # noqa: E402
from systems.imu.analytic_walk import AnalyticWalk, AnalyticWalkParams  # noqa: E402
from systems.imu.clearance_estimator import ImuClearanceEstimator  # noqa: E402
from systems.imu.sensor import simulate_imu  # noqa: E402
from systems.imu.spec import BMI270, SensorMount  # noqa: E402
from systems.shoe import ShoeModel  # noqa: E402

DATA = ROOT / "tests" / "data"


def print_rows(title: str, rows: list[Row]) -> None:
    print(f"\n{title}")
    print(f"{'source':38s} {'sensor':17s} {'noise':>5s} {'MTC n':>5s} {'bias':>6s} "
          f"{'95% limits':>16s} {'swing RMSE':>10s} {'valid':>6s}")
    for r in rows:
        n, bias, limits, rmse, valid = row_cells(r)
        print(f"{r.label:38s} {r.sensor:17s} {r.noise:>4g}x {n:>5s} {bias:>6s} {limits:>16s} "
              f"{rmse:>10s} {valid:>6s}")


def simulate_walker_logs(seconds: float, folder: Path) -> list[Path]:
    """The 18 protocol scenarios, ``seconds`` each, through ``fesdiagram simulate``."""
    logs = []
    for scenario in sorted((ROOT / "scenarios" / "protocol").glob("*.yaml")):
        duration = scenario_number(scenario.read_text(), "duration_s")
        subprocess.run(
            [sys.executable, "-m", "fesdiagram.cli", "simulate", str(scenario), "--out",
             str(folder), "--no-plot", "--quiet", "--duration-scale", str(seconds / duration)],
            check=True, cwd=ROOT, stdout=subprocess.DEVNULL,
        )
        logs.append(folder / f"{scenario.stem}.npz")
    return logs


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
               "clearance)", recording_rows(DATA, args.seeds))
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
