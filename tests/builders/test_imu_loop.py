"""The closed loop on a foot-worn IMU, wired: an ``imu`` section with ``clearance_source:
markers`` changes no bit of the marker run, ``clearance_source: imu`` gives the controller the
IMU's clearance (the markers' beside), a batch equals its solo runs, and a replay synthesises
its IMU from the shoe markers."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from fesdiagram.builders.diagram import make_diagram
from fesdiagram.logs.keys import IMU_SIGNALS
from fesdiagram.runs.batch import simulate_batch
from fesdiagram.runs.core import run_to_end
from fesdiagram.scenario.loading import load_scenario
from fesdiagram.scenario.schema import PROTOCOL_DIR
from systems.imu.agreement import agreement, swings
from systems.markers import LEGS

BASE = (PROTOCOL_DIR / "ol_cl_1.2ms_level.yaml").read_text()


def _run(extra: str, seconds: float = 14.0, participant: str | None = None
         ) -> dict[str, np.ndarray]:
    scenario = load_scenario(text=BASE + extra, participant=participant)
    scenario.duration_s = seconds
    scenario.delivery_probability = 1.0  # every cycle stimulated: the loop has work
    arrays, _ = run_to_end(scenario)
    return arrays


def _differing(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> list[str]:
    out = []
    for key in sorted(set(a) & set(b)):
        x, y = np.asarray(a[key]), np.asarray(b[key])
        if x.shape != y.shape or not np.array_equal(x, y, equal_nan=x.dtype.kind == "f"):
            out.append(key)
    return out


@pytest.fixture(scope="module")
def marker_run() -> dict[str, np.ndarray]:
    return _run("")


@pytest.fixture(scope="module")
def imu_run() -> dict[str, np.ndarray]:
    return _run("clearance_source: imu\nimu: {preset: mtw_awinda}\n")


def test_an_imu_beside_the_markers_changes_no_bit_of_the_marker_run(marker_run) -> None:
    beside = _run("clearance_source: markers\nimu: {preset: mtw_awinda}\n")
    imu_keys = {f"{leg}/{s.key}" for leg in LEGS for s in IMU_SIGNALS}
    # every key of the marker run is the same bit for bit (the IMU only watches) ...
    assert set(marker_run) <= set(beside)
    assert _differing(marker_run, beside) == []
    # ... and the IMU's keys are added (its signals and what its estimators read), the
    # markers' clearance beside equal to the used one
    assert set(beside) - set(marker_run) == imu_keys | {"imu_samples"}
    assert beside["imu_samples"].shape == (len(beside["t"]), 12)  # 2 feet x 1 sample x 6
    for leg in LEGS:
        np.testing.assert_array_equal(beside[f"{leg}/marker_clearance_m"],
                                      beside[f"{leg}/clearance_m"])
    # a scenario without the section has none of them
    assert not imu_keys & set(marker_run)


def test_clearance_source_imu_closes_the_loop_on_the_imu(imu_run, marker_run) -> None:
    t = imu_run["t"]
    late = t >= 6.0  # after the first strides (the filter's start)
    for leg in LEGS:
        used, imu = imu_run[f"{leg}/clearance_m"], imu_run[f"{leg}/imu_clearance_m"]
        np.testing.assert_array_equal(used, imu)
        np.testing.assert_array_equal(imu_run[f"{leg}/clearance_valid"],
                                      imu_run[f"{leg}/imu_clearance_valid"])
        # the IMU is valid most of the walk (85-95 % measured on the walker, docs/imu.md)
        assert imu_run[f"{leg}/imu_clearance_valid"][late].mean() > 0.8, leg
        # in swing its clearance is the truth of two ticks earlier (the foot motion's lag)
        # within a few mm (in push-off the rigid shoe model's toe goes through the belt, as
        # the marker estimator's does, while the walker's toe bends: not compared)
        true = np.r_[np.nan, np.nan, imu_run[f"{leg}/clearance_true_m"][:-2]]
        heel = t[imu_run[f"true/{leg}/heel_strike"] > 0]
        toe_off = t[imu_run[f"true/{leg}/toe_off"] > 0]
        result = agreement(t, imu, true, swings(toe_off, heel), window=(6.0, 1e9))
        # measured (P01, 14 s, every cycle stimulated): MTC bias -1.4 / +2.1 mm, swing RMSE
        # 7.8 / 5.7 mm (left / right)
        assert result.swing_rmse_m < 0.010 and abs(result.bias_m) < 0.004, leg
        # the markers' clearance is logged beside, valid throughout in simulation
        assert imu_run[f"{leg}/marker_clearance_valid"][late].mean() == 1.0
    # the closed loop stimulated the right TA, and the run differs from the marker run
    assert imu_run["ta_right/charge_mc"][-1] > 0.0
    assert not np.array_equal(imu_run["ta_right/pulse_width_us"],
                              marker_run["ta_right/pulse_width_us"])


def test_a_batch_of_imu_recordings_equals_each_alone() -> None:
    scenarios = []
    for person, seconds in (("P01", 2.0), ("P03", 1.5)):
        s = load_scenario(text=BASE + "clearance_source: imu\nimu: {}\n", participant=person)
        s.duration_s = seconds
        scenarios.append(s)
    batch = simulate_batch(scenarios)
    for i, scenario in enumerate(scenarios):
        alone, _ = run_to_end(scenario)
        assert _differing(batch.arrays(i), alone) == [], scenario.participant


def test_the_controller_and_station_ports(imu_run) -> None:
    scenario = load_scenario(text=BASE + "clearance_source: imu\nimu: {}\n")
    built = make_diagram(scenario)
    station, controller = built.station, built.controller
    assert station.GetOutputPort("imu").size() == 2 * 6  # two feet x one sample x [f, w]
    assert controller.GetInputPort("imu").size() == 12
    names = {s.get_name() for s in controller.GetSystems()}
    assert {"imu_clearance_left", "imu_clearance_right", "imu_split"} <= names
    assert {"foot_kinematics", "imu"} <= {s.get_name() for s in station.GetSystems()}


def test_a_replay_synthesises_its_imu_from_the_shoe_markers(tmp_path: Path,
                                                             real_data: Path) -> None:
    from fesdiagram.cli import main

    scenario = tmp_path / "imu.yaml"
    scenario.write_text("name: rep\nclearance_source: imu\nimu: {preset: mtw_awinda}\n")
    c3d = real_data / "c3d-opensim-walking" / "walking5.c3d"
    out = tmp_path / "out"
    assert main(["replay", str(c3d), str(scenario), "--out", str(out)]) == 0
    log = np.load(next(out.glob("*.npz")))
    for leg in LEGS:
        imu, markers = log[f"{leg}/imu_clearance_m"], log[f"{leg}/marker_clearance_m"]
        ok = np.isfinite(imu) & np.isfinite(markers)
        # 4.4 s, the first strides only: valid on a part of the walk (measured 23 % left,
        # 43 % right), within a few mm of the marker clearance on the same session shoe
        # (measured RMSE 7.3 and 5.8 mm; the anchors' limits are +-8 mm)
        assert ok.mean() > 0.1, leg
        assert math.sqrt(float(np.mean((imu[ok] - markers[ok]) ** 2))) < 0.012, leg
