"""Where the IMU sits on the shoe: from a static pose and a few steps, and from markers."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from systems.imu.analytic_walk import AnalyticWalk, AnalyticWalkParams
from systems.imu.calibration import calibrate_mount, level_mount, mount_from_angular_velocity
from systems.imu.kinematics import ShoeTrajectory
from systems.imu.sensor import simulate_imu
from systems.imu.spec import BMI270, MTW_AWINDA, SensorMount
from tests.systems.imu.synthetic import shoe

TRUE = SensorMount.on_instep(shoe()).rotated(roll_deg=6.0, pitch_deg=-15.0, yaw_deg=12.0)


def _session(spec, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(static, walking) samples of a sensor on ``TRUE``: 3 s standing flat, then 6 strides."""
    n = 300
    z = np.zeros((n, 3))
    still = ShoeTrajectory(np.arange(n) / 100.0, np.repeat(np.eye(3)[None], n, axis=0), z, z,
                           z, z, z)
    walk = AnalyticWalk(AnalyticWalkParams(), strides=6, seed=seed)
    t = np.arange(0.0, walk.duration_s, 0.01)
    static = simulate_imu(still.port_rows(), spec, TRUE, seed)
    walking = simulate_imu(walk.trajectory(t).port_rows(), spec, TRUE, seed + 1)
    return static, walking


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.degrees(Rotation.from_matrix(a @ b.T).magnitude()))


def test_static_pose_and_steps_recover_the_mount() -> None:
    # an error-free sensor on a walk that turns about the shoe's y axis only: the static
    # pose gives the tilt, the steps the heading, both exactly
    ideal = MTW_AWINDA.scaled_errors(0.0)
    static, walking = _session(ideal, 3)
    cal = calibrate_mount(static, walking, TRUE.position_m, 100.0)
    assert _angle_deg(cal.mount.rotation_matrix, TRUE.rotation_matrix) < 0.05
    assert cal.planarity > 0.999 and cal.steps >= 5
    assert cal.static_tilt_sd_deg < 0.05
    assert cal.mount.position_m == TRUE.position_m


def test_an_accelerometer_bias_reads_as_a_tilt_of_the_mount() -> None:
    # the BMI270's 20 mg zero-g offset across gravity tilts the calibrated mount by b / G
    # (1.1 deg at 20 mg, docs/imu.md): the mount is then consistent with what the sensor
    # reads in every foot flat; the gyroscope's bias is what it reads at rest
    static, walking = _session(BMI270, 5)
    cal = calibrate_mount(static, walking, TRUE.position_m, 100.0)
    m = cal.mount.rotation_matrix
    tilt = np.degrees(np.arccos(np.clip(m[2] @ TRUE.rotation_matrix[2], -1, 1)))
    bias_tilt = np.degrees(np.arctan(BMI270.accel_turn_on_bias * 3 / 9.81))  # 3 sigma
    assert tilt < bias_tilt
    up = static[:, :3].mean(axis=0)
    np.testing.assert_allclose(m[2], up / np.linalg.norm(up), atol=1e-12)
    np.testing.assert_allclose(cal.gyro_bias_rad_s, static[:, 3:].mean(axis=0))


def test_calibration_refuses_data_that_cannot_calibrate() -> None:
    static, walking = _session(MTW_AWINDA, 7)
    with pytest.raises(ValueError, match="static_imu"):
        calibrate_mount(static[:10], walking, TRUE.position_m, 100.0)
    with pytest.raises(ValueError, match="not still"):
        calibrate_mount(static * 1.5, walking, TRUE.position_m, 100.0)
    with pytest.raises(ValueError, match="walking_imu"):
        calibrate_mount(static, static, TRUE.position_m, 100.0)


def test_angular_velocities_from_markers_give_the_mount() -> None:
    # the lab's way: the rotation between the sensor's and the shoe's angular velocities
    rng = np.random.default_rng(2)
    shoe_rate = rng.normal(scale=3.0, size=(400, 3))
    sensor_rate = shoe_rate @ TRUE.rotation_matrix  # w_sensor = M^T w_shoe
    noisy = sensor_rate + rng.normal(scale=0.01, size=sensor_rate.shape)
    mount, rms = mount_from_angular_velocity(noisy, shoe_rate, TRUE.position_m)
    assert _angle_deg(mount.rotation_matrix, TRUE.rotation_matrix) < 0.05
    assert rms < 0.03


def test_the_static_pose_alone_levels_a_known_mount() -> None:
    # a mount known up to a tilt (the housing's markings): the static pose turns it so that
    # its z axis is up, by the smallest rotation, and leaves the heading alone
    static, _ = _session(MTW_AWINDA.scaled_errors(0.0), 4)
    guess = TRUE.rotated(roll_deg=-4.0, pitch_deg=3.0)
    levelled = level_mount(static, guess).rotation_matrix
    assert _angle_deg(levelled, TRUE.rotation_matrix) < 0.5
    # (the 16-bit output words quantise the static reading: its direction to 1e-3)
    np.testing.assert_allclose(levelled[2], TRUE.rotation_matrix[2], atol=1e-3)
