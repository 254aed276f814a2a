"""The IMU sensor model: analytic motions read what physics says, the error model has the
statistics of its figures, and the block, the offline model and a batch agree bit for bit."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from systems.imu.kinematics import KINEMATICS_SIZE, ShoeTrajectory, ideal_imu
from systems.imu.sensor import ImuSensor, pack_sensor, simulate_imu
from systems.imu.sensor_kernel import SP_ERROR, SP_TURN_ON, SS_GM, gaussian
from systems.imu.spec import BMI270, GRAVITY_M_S2, MTW_AWINDA, SensorMount
from tests.systems.imu.stepping import step_block

# error-free and practically unquantised (32-bit words): what the physics alone reads
IDEAL = dataclasses.replace(MTW_AWINDA.scaled_errors(0.0), name="ideal", accel_bits=32,
                            gyro_bits=32)
MOUNT = SensorMount.from_rpy_deg((0.14, 0.01, 0.09), roll_deg=8.0, pitch_deg=-20.0, yaw_deg=5.0)


def _still(rotation: np.ndarray, n: int = 50) -> ShoeTrajectory:
    z = np.zeros((n, 3))
    return ShoeTrajectory(np.arange(n) / 100.0, np.repeat(rotation[None], n, axis=0),
                          z + 0.3, z, z, z, z)


def test_static_sensor_reads_gravity_rotated_into_its_frame() -> None:
    # at rest f = (R M)^T (a - g) = (R M)^T (0, 0, G): "up" in the sensor frame, |f| = G
    rot = Rotation.from_euler("zyx", [40.0, -25.0, 10.0], degrees=True).as_matrix()
    y = simulate_imu(_still(rot).port_rows(), IDEAL, MOUNT, seed=3)
    expected = (rot @ MOUNT.rotation_matrix).T @ np.array([0.0, 0.0, GRAVITY_M_S2])
    np.testing.assert_allclose(y[:, :3], np.tile(expected, (len(y), 1)), atol=1e-6)
    np.testing.assert_allclose(y[:, 3:], 0.0, atol=1e-6)
    assert abs(np.linalg.norm(y[0, :3]) - GRAVITY_M_S2) < 1e-6


def test_rotation_at_a_known_rate_reads_that_rate() -> None:
    # a shoe turning at a constant 3 rad/s about a fixed lab axis: the gyroscope reads that
    # vector in its own axes at every instant; the accelerometer adds the centripetal
    # acceleration of its lever about the axis (through the shoe origin)
    n, rate = 200, 100.0
    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    w = 3.0 * axis
    t = np.arange(n) / rate
    r0 = Rotation.from_euler("xyz", [5.0, 30.0, -60.0], degrees=True)
    rot = (Rotation.from_rotvec(np.outer(t, w)) * r0).as_matrix()
    z = np.zeros((n, 3))
    traj = ShoeTrajectory(t, rot, z, z, z, np.tile(w, (n, 1)), z)
    y = simulate_imu(traj.port_rows(), IDEAL, MOUNT, seed=3)
    sensor = rot @ MOUNT.rotation_matrix
    np.testing.assert_allclose(y[:, 3:], np.einsum("nji,j->ni", sensor, w), atol=1e-6)
    lever = rot @ MOUNT.position
    centripetal = np.cross(w, np.cross(w, lever))  # -|w|^2 (lever minus its part along w)
    along = lever - np.outer(lever @ axis, axis)
    np.testing.assert_allclose(centripetal, -9.0 * along, atol=1e-12)
    expected = np.einsum("nji,nj->ni", sensor, centripetal + [0.0, 0.0, GRAVITY_M_S2])
    np.testing.assert_allclose(y[:, :3], expected, atol=1e-5)


def test_foot_on_a_circle_reads_the_centripetal_force() -> None:
    # the shoe translates (no rotation) around a horizontal circle of radius 0.4 m at 2 rad/s:
    # every point accelerates towards the centre by w^2 r = 1.6 m/s^2, so the accelerometer's
    # horizontal part has that magnitude and points at the centre, its vertical part is G
    n, radius, spin = 400, 0.4, 2.0
    t = np.arange(n) / 200.0
    phase = spin * t
    centre = np.array([1.0, -0.5, 0.2])
    pos = centre + radius * np.stack([np.cos(phase), np.sin(phase), 0 * phase], axis=1)
    acc = -spin**2 * (pos - centre)
    rot = np.repeat(np.eye(3)[None], n, axis=0)
    z = np.zeros((n, 3))
    mount = SensorMount((0.14, 0.0, 0.09))  # axes along the lab's here
    traj = ShoeTrajectory(t, rot, pos, z, acc, z, z)
    y = simulate_imu(traj.port_rows(), IDEAL.with_rate(200.0), mount, seed=1)
    horizontal = y[:, :2]
    np.testing.assert_allclose(np.linalg.norm(horizontal, axis=1), spin**2 * radius, rtol=1e-6)
    towards_centre = (centre - pos)[:, :2] / radius
    np.testing.assert_allclose(horizontal / (spin**2 * radius), towards_centre, atol=1e-6)
    np.testing.assert_allclose(y[:, 2], GRAVITY_M_S2, atol=1e-6)


def test_kernel_equals_the_numpy_reference_of_the_rigid_body_reading() -> None:
    rng = np.random.default_rng(4)
    n = 100
    rot = Rotation.random(n, random_state=5).as_matrix()
    traj = ShoeTrajectory(np.arange(n) / 100.0, rot, rng.normal(size=(n, 3)),
                          rng.normal(size=(n, 3)), rng.normal(scale=20, size=(n, 3)),
                          rng.normal(scale=5, size=(n, 3)), rng.normal(scale=50, size=(n, 3)))
    y = simulate_imu(traj.port_rows(), IDEAL, MOUNT, seed=9)
    np.testing.assert_allclose(y, ideal_imu(traj, MOUNT), atol=1e-6)


def test_white_noise_has_the_datasheet_density() -> None:
    # per-sample SD = density * sqrt(rate) (docs/imu.md); 20000 samples give it within 3 %
    spec = dataclasses.replace(IDEAL, accel_noise_density=BMI270.accel_noise_density,
                               gyro_noise_density=BMI270.gyro_noise_density)
    y = simulate_imu(_still(np.eye(3), 20000).port_rows(), spec, SensorMount((0.1, 0, 0.08)), 2)
    sd = y.std(axis=0)
    np.testing.assert_allclose(sd[:3], BMI270.accel_noise_density * 10.0, rtol=0.03)
    np.testing.assert_allclose(sd[3:], BMI270.gyro_noise_density * 10.0, rtol=0.03)
    # and it is white: neighbouring samples are uncorrelated (|r| < 4 / sqrt(N))
    g = y[:, 3] - y[:, 3].mean()
    assert abs(np.dot(g[1:], g[:-1]) / np.dot(g, g)) < 0.03


def test_per_run_draws_have_the_datasheet_spreads() -> None:
    # turn-on bias, scale and cross-axis errors are drawn once per seed, 1 sigma = the figure
    draws = np.array([pack_sensor(BMI270, MOUNT, seed)[0] for seed in range(400)])
    turn_on = draws[:, SP_TURN_ON:SP_TURN_ON + 6]
    np.testing.assert_allclose(turn_on[:, :3].std(), BMI270.accel_turn_on_bias, rtol=0.1)
    np.testing.assert_allclose(turn_on[:, 3:].std(), BMI270.gyro_turn_on_bias, rtol=0.1)
    err = draws[:, SP_ERROR:SP_ERROR + 9].reshape(-1, 3, 3)
    np.testing.assert_allclose((np.diagonal(err, axis1=1, axis2=2) - 1).std(),
                               BMI270.accel_scale_error, rtol=0.1)
    off = err[:, ~np.eye(3, dtype=bool)]
    np.testing.assert_allclose(off.std(), BMI270.accel_cross_axis, rtol=0.1)
    # the Gauss-Markov biases start from their stationary spread
    start = np.array([pack_sensor(BMI270, MOUNT, s)[1][SS_GM + 3] for s in range(400)])
    np.testing.assert_allclose(start.std(), BMI270.gyro_bias_instability, rtol=0.12)


def test_bias_random_walk_grows_with_the_square_root_of_time() -> None:
    # only the random walk: after 50 s its SD over seeds is K sqrt(50 s)
    spec = dataclasses.replace(IDEAL, gyro_bias_random_walk=BMI270.gyro_bias_random_walk)
    rows = _still(np.eye(3), 5000).port_rows()
    end = np.array([simulate_imu(rows, spec, MOUNT, s)[-1, 3:] for s in range(150)])
    np.testing.assert_allclose(end.std(), BMI270.gyro_bias_random_walk * math.sqrt(50.0),
                               rtol=0.12)


def test_gaussian_stream_is_standard_normal_and_seeded() -> None:
    z = np.array([gaussian(7, k, 3) for k in range(20000)])
    assert abs(z.mean()) < 0.03 and abs(z.std() - 1.0) < 0.02
    assert gaussian(7, 5, 3) == gaussian(7, 5, 3)
    assert gaussian(7, 5, 3) != gaussian(8, 5, 3) != gaussian(7, 5, 4)


def test_saturation_and_quantisation_follow_the_output_word() -> None:
    # an acceleration far beyond +-16 g reads the top (or bottom) word; every reading is a
    # whole number of output steps
    n = 10
    z = np.zeros((n, 3))
    acc = np.tile([400.0, -400.0, 0.0], (n, 1))
    traj = ShoeTrajectory(np.arange(n) / 100.0, np.repeat(np.eye(3)[None], n, axis=0), z, z,
                          acc, z, z)
    y = simulate_imu(traj.port_rows(), BMI270, SensorMount((0.1, 0.0, 0.08)), 1)
    lsb = BMI270.accel_lsb_m_s2
    assert np.all(y[:, 0] == BMI270.accel_range_m_s2 - lsb)
    assert np.all(y[:, 1] == -BMI270.accel_range_m_s2)
    steps = y[:, 2] / lsb
    np.testing.assert_array_equal(steps, np.round(steps))


def test_lost_samples_read_nan_and_the_sensor_clock_runs_on() -> None:
    rows = _still(np.eye(3), 60).port_rows()
    full = simulate_imu(rows, BMI270, MOUNT, 5)
    holed = rows.copy()
    holed[20:30] = np.nan
    lost = simulate_imu(holed, BMI270, MOUNT, 5)
    assert np.isnan(lost[20:30]).all()
    # the noise and the drifting biases of every later sample are those without the gap
    np.testing.assert_array_equal(lost[30:], full[30:])
    np.testing.assert_array_equal(lost[:20], full[:20])


def test_seeds_fix_the_readings() -> None:
    rows = _still(np.eye(3), 30).port_rows()
    a, b = simulate_imu(rows, BMI270, MOUNT, 11), simulate_imu(rows, BMI270, MOUNT, 11)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, simulate_imu(rows, BMI270, MOUNT, 12))


def _walk_rows(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    rot = Rotation.from_rotvec(np.cumsum(rng.normal(scale=0.05, size=(n, 3)), axis=0))
    z = rng.normal(size=(n, 3))
    traj = ShoeTrajectory(np.arange(n) / 200.0, rot.as_matrix(), z, z, 10 * z, 3 * z, 30 * z)
    return traj.port_rows()


def test_block_reads_what_the_offline_model_reads() -> None:
    spec = BMI270.with_rate(200.0)
    rows = _walk_rows(120, 3)
    block = ImuSensor(spec, MOUNT, seed=21)
    assert block.samples_per_tick == 2
    out = step_block(block, {"shoe_kinematics": rows.reshape(60, 2 * KINEMATICS_SIZE)},
                     ["imu"], feedthrough=True)["imu"]
    np.testing.assert_array_equal(out.reshape(120, 6), simulate_imu(rows, spec, MOUNT, 21))


def test_batch_of_three_equals_three_solo_sensors_bit_for_bit() -> None:
    specs = [BMI270, MTW_AWINDA, BMI270.scaled_errors(2.0)]
    mounts = [MOUNT, SensorMount((0.1, 0.0, 0.08)), MOUNT.rotated(yaw_deg=10.0)]
    seeds = [1, 2, 3]
    rows = [_walk_rows(40, s) for s in seeds]
    batch = ImuSensor(specs, mounts, seed=seeds, batch=3)
    stacked = np.concatenate(rows, axis=1)  # (ticks, 3 * 18): instance-major per tick
    out = step_block(batch, {"shoe_kinematics": stacked}, ["imu"], feedthrough=True)["imu"]
    for i in range(3):
        solo = ImuSensor(specs[i], mounts[i], seed=seeds[i])
        alone = step_block(solo, {"shoe_kinematics": rows[i]}, ["imu"], feedthrough=True)["imu"]
        np.testing.assert_array_equal(out[:, 6 * i:6 * (i + 1)], alone)


def test_bad_arguments_name_the_field() -> None:
    with pytest.raises(ValueError, match="seed"):
        ImuSensor(BMI270, MOUNT, seed=-1)
    with pytest.raises(ValueError, match="spec"):
        ImuSensor([BMI270], MOUNT, seed=1, batch=2)
    with pytest.raises(ValueError, match="rates"):
        ImuSensor([BMI270, BMI270.with_rate(200.0)], MOUNT, seed=[1, 2], batch=2)
    with pytest.raises(ValueError, match="kinematics"):
        simulate_imu(np.zeros((3, 17)), BMI270, MOUNT, 1)
