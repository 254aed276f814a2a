"""sim-lab's IMU stream: read over LSL by the live IMU client, it carries gravity at rest and
the walker's shoes in motion, and the IMU clearance estimator follows the walker's clearance
from it."""

from __future__ import annotations

import math
import time
import uuid

import numpy as np

from fesdiagram.lab.sim_lab import sim_lab_of_scenario
from fesdiagram.lab.sim_lab_imu import imu_stream_name
from fesdiagram.scenario.loading import load_scenario
from systems.ground_plane import GroundPlane
from systems.imu import GRAVITY_M_S2, ImuClearanceEstimator
from systems.mocap.lsl_imu import LslImuClient


def _ticks(lab, client: LslImuClient, n: int) -> tuple[np.ndarray, np.ndarray]:
    """``n`` frames of the lab, stepped here (no publisher thread), 50 at a time (the client
    keeps 2 s); the IMU samples (n, 12) as the client received them and the walker's true
    clearance after each frame."""
    samples, truth = [], []
    for start in range(0, n, 50):
        before = client.frames_received
        count = min(50, n - start)
        for _ in range(count):
            lab.tick()
            walker = lab._walker
            truth.append(walker.true_clearance_m() if walker is not None else [np.nan] * 2)
        end = time.monotonic() + 10.0
        while client.frames_received < before + count:
            assert time.monotonic() < end, "the IMU samples did not all arrive"
            time.sleep(0.005)
        samples.append(client.raw()[1][-count:])
    return np.vstack(samples), np.array(truth)


def test_sim_lab_publishes_the_shoes_imus_and_the_estimator_follows_the_walk() -> None:
    scenario = load_scenario(text="speed_m_s: 1.2\nimu: {preset: mtw_awinda}\n")
    name = "fesdiagram-sim-lab-imu-test-" + uuid.uuid4().hex[:8]
    lab, fake = sim_lab_of_scenario(scenario, name, seed=3)
    fake.start()  # idle: the walker walks unstimulated
    with LslImuClient(imu_stream_name(name)) as client:
        time.sleep(0.3)  # the inlet is open before the first sample
        assert lab.command("stand")[0] == "ok stand"
        still, _ = _ticks(lab, client, 300)
        # at rest the accelerometer reads +G up: its mean norm G within the MTw's 3 mg
        # turn-on bias per axis (3 SD: 0.1 m/s^2), its spread the white noise's
        # (200 ug/sqrt(Hz) at 100 Hz: 0.02 m/s^2); the gyroscope 0 within its 0.2 deg/s bias
        norms = np.linalg.norm(still[:, [0, 1, 2, 6, 7, 8]].reshape(-1, 2, 3), axis=2)
        assert np.all(np.abs(norms.mean(axis=0) - GRAVITY_M_S2) < 0.1)
        assert np.all(norms.std(axis=0) < 0.04)
        assert np.abs(still[:, [3, 4, 5, 9, 10, 11]]).max() < math.radians(1.5)
        assert lab.command("walk")[0].startswith("ok walk 1.2 m/s +0 deg")
        walking, truth = _ticks(lab, client, 2000)
        # standing parks the walker; walking again at the same belt restarts it, unbuilt
        walker = lab._walker
        assert lab.command("stand")[0] == "ok stand" and lab._walker is None
        assert lab.command("walk")[0].startswith("ok walk") and lab._walker is walker
        assert walker._ticks == 0  # from its initial state
    fake.stop()
    # NaN samples for the unseen 0.1 s after the walker starts (mid-stride: a jump from
    # standing no foot makes, a dropout for the estimators; foot_kinematics' own first
    # unknown rows are within it), then every sample known
    unknown = int(np.isnan(walking).any(axis=1).sum())
    assert unknown == 10 and np.isnan(walking[:10]).all() and np.isfinite(walking[10:]).all()
    # in swing the shoe turns about its pitch axis (sensor y) at several rad/s
    assert np.abs(walking[unknown:, 4]).max() > 4.0 and np.abs(walking[unknown:, 10]).max() > 4.0
    # the right shoe's estimator, started by the static pose (the samples as a prelude, then
    # the walk), follows the walker's true clearance one tick late (the foot motion's lag)
    shoe = lab.shoes["right"]
    estimator = ImuClearanceEstimator(
        shoe, GroundPlane.from_slope(0.0), "right", lab.imu.mounts[1], lab.imu.spec,
        ground_velocity_m_s=(-1.2, 0.0, 0.0),
        prelude_imu=np.vstack([still[:, 6:], np.full((10, 6), np.nan)]))
    estimate, _ = estimator.run(walking[:, 6:])
    late = estimate[1002:, 0]  # after 10 s; estimate k is the truth of frame k - 2
    ref = truth[1000:-2, 1]
    ok = np.isfinite(late) & np.isfinite(ref)
    assert ok.mean() > 0.85  # valid 90-95 % of the time on the walker (docs/imu.md)
    # within a few mm: the docs' walker rows give a 4-5 mm swing RMSE
    assert np.sqrt(np.mean((late[ok] - ref[ok]) ** 2)) < 0.008


def test_walk_at_init_walks_while_the_stimulator_is_initialised_and_stands_when_stopped(
) -> None:
    # a run with a static pose (fesdiagram run --imu): its pre-flight initialises and stops
    # the stimulator (Ml_init, Ml_stop) before the run records the pose, so the participant
    # must stand again at the stop, or the "static pose" is a walk (it was, before this rule:
    # the estimators then started at the first stance)
    from fesdiagram.lab.sim_lab import _Output

    scenario = load_scenario(text="speed_m_s: 1.2\nimu: {preset: mtw_awinda}\n")
    lab, _fake = sim_lab_of_scenario(scenario, "fesdiagram-sim-lab-at-init-" +
                                     uuid.uuid4().hex[:8], seed=3)
    device = [_Output("idle")]
    lab._device = lambda: device[0]
    assert "standing until Ml_init" in lab.command("walk at-init")[0]
    for _ in range(5):
        lab.tick()
    assert lab.mode == "stand"  # idle: standing
    device[0] = _Output("initialized")  # the pre-flight's check: Ml_init ...
    for _ in range(20):
        lab.tick()
    walker = lab._walker
    assert lab.mode == "walk" and walker is not None and walker._ticks == 20
    device[0] = _Output("idle")  # ... then Ml_stop: standing again, the walker kept
    lab.tick()
    assert lab.mode == "stand" and lab._walker is None
    rest = lab.imu.reading(None, 0.0)  # what a shoe at rest reads: g up
    assert np.all(np.abs(np.linalg.norm(rest[:, :3], axis=1) - GRAVITY_M_S2) < 0.2)
    for _ in range(5):
        lab.tick()
    assert lab.mode == "stand"
    device[0] = _Output("initialized")  # the run's Ml_init: the walker from its start
    lab.tick()
    assert lab.mode == "walk" and lab._walker is walker and walker._ticks == 1
    device[0] = _Output("running", ())  # stimulating: walking on
    for _ in range(3):
        lab.tick()
    assert lab.mode == "walk" and walker._ticks == 4
