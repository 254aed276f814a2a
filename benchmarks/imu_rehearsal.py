"""The closed loop on a foot-worn IMU rehearsed against ``fesdiagram sim-lab`` (issue 28's check).

    python benchmarks/imu_rehearsal.py [--seconds 40] [--out DIR] [--markerless]

Starts ``fesdiagram sim-lab`` (the protocol's OL + CL scenario, P01, 1.2 m/s level), builds its
walker and parks it standing, then runs ``fesdiagram run --hardware --markers lsl:NAME --imu
lsl:NAME-imu`` against it: the run records its 2 s static pose while the simulated participant
stands, and the walker walks from the run's Ml_init on (``walk at-init``: from its initial
state, once, before the run's first step). Prints
the issue's figures from the log: valid clearance per leg (the IMU's, which the controller
used), TA charge per leg, missed 10 ms deadlines, and the IMU clearance against the markers'
logged beside it (swing RMSE at the lag that fits best). ``--force-start``: the rehearsal has
no ground calibration. A real-time script: run it on a quiet machine (the simulated lab shares
the host with the system under test; its ``stats`` line says whether it stalled).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import threading
import uuid
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
SCENARIO = REPO / "scenarios" / "protocol" / "ol_cl_1.2ms_level.yaml"
ENV = {**os.environ, "PYTHONUNBUFFERED": "1"}


class SimLab:
    def __init__(self, name: str) -> None:
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "fesdiagram.cli", "sim-lab", str(SCENARIO), "--lsl", name,
             "--seed", "3"], cwd=REPO, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL, text=True, env=ENV)
        self.port = self.proc.stdout.readline().split()[1]
        self.proc.stdout.readline()  # lsl: NAME
        self._lock = threading.Lock()

    def say(self, line: str) -> str:
        with self._lock:
            self.proc.stdin.write(line + "\n")
            self.proc.stdin.flush()
            return self.proc.stdout.readline().strip()


def rehearse(seconds: float, out: Path, markerless: bool = False) -> Path:
    """One rehearsed recording (``markerless``: the run reads the IMU stream alone, gait
    phase and clearance, ``docs/blocks/imu_gait_events.md``); returns its log."""
    name = "fesdiagram-imu-rehearsal-" + uuid.uuid4().hex[:6]
    lab = SimLab(name)
    try:
        # the walker built, then the participant standing until the run's Ml_init, where the
        # walker starts from its initial state (walk at-init): the static pose is standing
        for line in ("speed 1.2", "walk", "walk at-init"):
            print("sim-lab:", lab.say(line))
        run = subprocess.Popen(
            [sys.executable, "-m", "fesdiagram.cli", "run", str(SCENARIO), "--hardware",
             "--port", lab.port, *([] if markerless else ["--markers", f"lsl:{name}"]),
             "--imu", f"lsl:{name}-imu",
             "--participant", "P01", "--duration-s", f"{seconds:g}", "--yes", "--force-start",
             "--preflight-s", "1", "--out", str(out)],
            cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)

        stderr: list[str] = []
        drain = threading.Thread(target=lambda: stderr.extend(run.stderr), daemon=True)
        drain.start()
        stdout = run.stdout.read()
        run.wait(seconds + 120)
        drain.join(5)
        print(stdout.strip())
        print("".join(line for line in stderr if line.startswith("imu")).strip())
        if run.returncode != 0:
            print("".join(stderr)[-3000:])
        print("sim-lab:", lab.say("stats"))
    finally:
        lab.say("quit")
        lab.proc.wait(10)
    return sorted(out.glob("*.npz"))[-1]


def report(path: Path) -> None:
    from fesdiagram.analysis.run_summary import summarize_run
    from systems.imu.agreement import agreement, swings

    summary = summarize_run(path)
    log = np.load(path)
    t = log["t"]
    print(f"log: {path}")
    # valid: the share of every logged tick (the run starts after its static pose) at which
    # the controller's clearance (the IMU's) was valid
    print(f"valid clearance (the IMU's) left {summary.valid_share[0]:.1%}, right "
          f"{summary.valid_share[1]:.1%} (target >= 95 %); TA charge left "
          f"{summary.ta_charge_mc[0]:.3f} mC, right {summary.ta_charge_mc[1]:.3f} mC; missed "
          f"deadlines {summary.missed_deadlines}")
    if "imu_latency_s" in log:  # the live grid (systems/imu/live_source.py)
        lat = log["imu_latency_s"][np.isfinite(log["imu_latency_s"])]
        print(f"IMU grid latency p50 {1e3 * np.median(lat):.1f} ms, max {1e3 * lat.max():.1f} ms;"
              f" points missing {int(log['imu_missing_points'][-1])}, late samples "
              f"{int(log['imu_late_samples'][-1])}, windows put back "
              f"{int(log['imu_regrids'][-1])}, still samples skipped or repeated "
              f"{int(log['imu_window_moves'][-1]) if 'imu_window_moves' in log else 'n/a'} "
              f"(of {len(t)} ticks); imu_age p99 "
              f"{1e3 * np.percentile(log['imu_age_s'], 99):.1f} ms")
    for leg in ("left", "right"):  # each re-anchored stride (flag 32): where it starts
        flags = log[f"{leg}/imu_flags"].astype(int)
        starts = np.flatnonzero(np.diff(np.r_[0, (flags & 32) > 0].astype(int)) == 1)
        print(f"{leg}: re-anchored strides start at {', '.join(f'{t[i]:.2f}' for i in starts)}"
              f" s (the start-up's is the first)")
    if "run/markerless" in log:  # no reference: what the IMUs alone gave the controller
        for leg in ("left", "right"):
            drawn = np.diff(np.r_[0, log[f"{leg}/stimulated_cycle"] > 0].astype(int)) == 1
            print(f"{leg}: {int(log[f'{leg}/toe_off'].sum())} toe-offs and "
                  f"{int(log[f'{leg}/heel_strike'].sum())} heel strikes from the IMU; "
                  f"{int(drawn.sum())} cycles drawn for stimulation")
        return
    for leg in ("left", "right"):
        imu, markers = log[f"{leg}/imu_clearance_m"], log[f"{leg}/marker_clearance_m"]
        heel = t[log[f"{leg}/heel_strike"] > 0]
        toe_off = t[log[f"{leg}/toe_off"] > 0]
        best = None
        for lag in range(8):
            ref = np.r_[np.full(lag, np.nan), markers[:len(markers) - lag]]
            a = agreement(t, imu, ref, swings(toe_off, heel), window=(5.0, 1e9))
            if best is None or a.swing_rmse_m < best[1].swing_rmse_m:
                best = (lag, a)
        lag, a = best
        print(f"{leg}: IMU vs markers, lag {10 * lag} ms: MTC bias {1e3 * a.bias_m:+.1f} mm, "
              f"95 % limits {1e3 * a.limits_m[0]:+.1f} .. {1e3 * a.limits_m[1]:+.1f} mm, swing "
              f"RMSE {1e3 * a.swing_rmse_m:.1f} mm ({len(a.differences_m)} swings)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=40.0)
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("--markerless", action="store_true",
                        help="the run without --markers: the foot IMUs alone")
    args = parser.parse_args()
    out = args.out or Path(tempfile.mkdtemp(prefix="imu-rehearsal-"))
    report(rehearse(args.seconds, out, args.markerless))


if __name__ == "__main__":
    main()
