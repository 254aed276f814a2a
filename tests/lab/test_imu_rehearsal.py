"""The closed loop on a foot-worn IMU rehearsed against `fesdiagram sim-lab` (issue 28's check):
`fesdiagram run --hardware --markers lsl:NAME --imu lsl:NAME-imu` through the real driver, the
real LSL clients and the simulated walker's shoes; the run records its static pose while the
simulated participant stands (`walk at-init`), then the walker walks from the run's Ml_init.

What it checks (valid = the share of the logged ticks, every tick after the static pose, at
which the controller's clearance, the IMU's, was valid): both TAs stimulated; the IMU valid in
>= 95 % of the ticks per leg outside its start-up and in >= 75 % over the whole 15 s run; the
live grid's latency at its stated bound with no window jumped; 0 missed deadlines unless the
simulated lab itself stalled (its `stats`), when the recording is tried again (at most 3
times), as `tests/lab/test_lab_rehearsal.py` does for markers. A second re-anchoring mid-run
(about 1 run in 4, always the left leg at the same stride, 10.8 s) is the walker's toe
scuffing the belt 20-30 ms after lift-off, turned up about the ankle in one tick: a turn and
an impact within one 10 ms sample, which the strapdown cannot resolve, a swing read 40-70 mm
high, the next stance refused and re-anchored
(docs/imu.md, "In the loop", diagnosed from the logged `imu_samples`): such a run is tried
again too, and the test fails when all attempts show it.

The start-up, left out by its mechanism, not by a time cut (docs/imu.md, "In the loop"): the
run records its static pose standing and its estimators see every sample from it on, but
the walker starts mid-stride (a jump no foot makes: sim-lab's IMUs read NaN for its first
0.1 s), so the step into walking is unseen (flag 16, dropout) until each leg's first stance,
which re-anchors the strapdown, and the stride from it to the next accepted stance is the
re-anchored stride (flag 32): its tilt is one stance's accelerometer window, 0.7-2.7 deg off
on the walker. Each leg must have exactly that one re-anchored stride, starting at its first
stance; every other tick counts.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
import uuid
from pathlib import Path

import numpy as np
import pytest

from fesdiagram.analysis.run_summary import summarize_run
from systems.imu.live_source import LATENCY_MARGIN_S, REGRID_S

REPO = Path(__file__).resolve().parents[2]
SCENARIO = REPO / "scenarios" / "protocol" / "ol_cl_1.2ms_level.yaml"
ENV = {**os.environ, "PYTHONUNBUFFERED": "1"}
RECORDING_S = 15.0
ATTEMPTS = 3


class _Lab:
    def __init__(self) -> None:
        self.name = "fesdiagram-imu-rehearsal-" + uuid.uuid4().hex[:8]
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "fesdiagram.cli", "sim-lab", str(SCENARIO), "--lsl",
             self.name, "--seed", "3"], cwd=REPO, stdin=subprocess.PIPE,
            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, env=ENV)
        self.port = self.proc.stdout.readline().split()[1]
        assert self.proc.stdout.readline().strip() == f"lsl: {self.name}"

    def say(self, line: str) -> str:
        self.proc.stdin.write(line + "\n")
        self.proc.stdin.flush()
        return self.proc.stdout.readline().strip()

    def stalled(self) -> bool:
        words = self.say("stats").split()
        stats = {words[i]: float(words[i + 1]) for i in range(2, len(words), 2)}
        return stats["max_gap_ms"] > 50.0 or stats["late_gaps"] > 0


@pytest.fixture(scope="module")
def lab():
    lab = _Lab()
    try:
        assert lab.say("speed 1.2").startswith("ok speed 1.2")
        assert lab.say("walk").startswith("ok walk 1.2 m/s")  # the walker built once
        yield lab
        assert lab.say("quit") == "ok quit"
        assert lab.proc.wait(10) == 0
    finally:
        if lab.proc.poll() is None:
            lab.proc.kill()
        lab.proc.wait(10)


def _reanchorings(stance: np.ndarray, flags: np.ndarray) -> tuple[int, list[int]]:
    """The leg's first accepted stance (tick) and the ticks its re-anchored strides (flag 32)
    start at."""
    first = int(np.flatnonzero(stance)[0]) if stance.any() else -1
    reanchored = (flags & 32) > 0
    return first, [int(i) for i in np.flatnonzero(np.diff(np.r_[0, reanchored.astype(int)]) == 1)]


def _start_up(stance: np.ndarray, flags: np.ndarray) -> np.ndarray:
    """The leg's start-up ticks (module docstring): before its first accepted stance, and its
    one re-anchored stride (flag 32) from there; asserts there is exactly one, there."""
    first, runs = _reanchorings(stance, flags)
    assert runs == [first], (first, runs)  # one re-anchoring: the start-up's
    start_up = np.zeros(len(stance), bool)
    start_up[:first] = True
    start_up |= (flags & 32) > 0
    return start_up


def _one_reanchoring_per_leg(path: Path) -> bool:
    """Whether each leg of the log re-anchored only at its start-up (:func:`_start_up`)."""
    log = np.load(path)
    for leg in ("left", "right"):
        first, runs = _reanchorings(log[f"{leg}/imu_stance"] > 0.5,
                                    log[f"{leg}/imu_flags"].astype(int))
        if first < 0 or runs != [first]:
            return False
    return True


def test_closed_loop_on_the_imu_rehearsed_against_sim_lab(lab: _Lab, tmp_path: Path) -> None:
    for attempt in range(1, ATTEMPTS + 1):
        # standing for the static pose; walking from the run's Ml_init
        assert "standing until Ml_init" in lab.say("walk at-init")
        lab.stalled()  # reset the counters
        out = tmp_path / f"attempt{attempt}"
        run = subprocess.run(
            [sys.executable, "-m", "fesdiagram.cli", "run", str(SCENARIO), "--hardware",
             "--port", lab.port, "--markers", f"lsl:{lab.name}", "--imu",
             f"lsl:{lab.name}-imu", "--participant", "P01", "--duration-s", str(RECORDING_S),
             "--yes", "--force-start", "--preflight-s", "1", "--out", str(out)],
            cwd=REPO, capture_output=True, text=True, env=ENV, timeout=120)
        stalled = lab.stalled()
        logs = sorted(out.glob("*.npz"))
        summary = summarize_run(logs[0]) if logs else None
        completed = run.returncode == 0 and summary is not None
        if completed and summary.missed_deadlines == 0 and _one_reanchoring_per_leg(logs[0]):
            break
        # a missed deadline is tried again only when the simulated lab itself stalled (the
        # host, not the code); a second re-anchoring mid-run is the walker's instantaneous
        # toe scuff (about 1 run in 4, docs/imu.md "In the loop"): tried again too, and the
        # test fails when every attempt shows it
        second = completed and not _one_reanchoring_per_leg(logs[0])
        assert stalled or second, f"the run failed with no stall of the simulated lab:\n" \
                                  f"{run.stdout}\n{run.stderr[-3000:]}"
        time.sleep(5.0)
    assert run.returncode == 0 and summary is not None, run.stderr[-3000:]
    assert summary.missed_deadlines == 0, "the host stalled the simulated lab in every attempt"
    assert "end:  completed" in run.stdout
    # the run said which mount its estimators use (no session file: the scenario's)
    assert "imu mount: the scenario's imu.mount" in run.stderr
    # ... and started them from its static pose, standing (sim-lab stands until the run's
    # Ml_init), with the samples after it up to the first step
    assert "up to the first step, seen: the estimators start from it" in run.stderr
    log = np.load(logs[0])
    # both TAs stimulated (the OL trapezoid left, the assist-as-needed loop on the IMU right)
    assert min(summary.ta_charge_mc) > 0.0, summary
    for leg in ("left", "right"):
        valid = log[f"{leg}/clearance_valid"] > 0.5  # the controller's: the IMU's
        assert np.array_equal(valid, log[f"{leg}/imu_clearance_valid"] > 0.5)
        start_up = _start_up(log[f"{leg}/imu_stance"] > 0.5,
                             log[f"{leg}/imu_flags"].astype(int))
        assert valid[~start_up].mean() >= 0.95, (leg, valid[~start_up].mean())
        assert valid.mean() >= 0.75, (leg, valid.mean())
    # the live grid: the newest sample's age within its bound (one 100 Hz period + the
    # margin, +- REGRID_S and one grid step), no window jumped, nothing missing once walking
    latency = 0.01 + LATENCY_MARGIN_S
    lat = log["imu_latency_s"]
    assert np.median(lat) == pytest.approx(latency, abs=REGRID_S + 0.01)
    assert lat.max() <= latency + 0.2 and log["imu_regrids"][-1] == 0
    assert log["imu_missing_points"][-1] <= 10
