"""The IMU clearance estimator: accuracy on synthetic walks, causality, validity on injected
faults, a batch equal to solo runs bit for bit, and the block equal to its offline run."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import VectorLogSink

from systems.ground_plane import GroundPlane
from systems.imu.agreement import agreement
from systems.imu.analytic_walk import AnalyticWalkParams
from systems.imu.clearance_estimator import ImuClearanceEstimator, ImuClearanceParams
from systems.imu.estimator_kernel import (
    FLAG_DROPOUT,
    FLAG_NOT_INITIALISED,
    FLAG_REANCHORED,
    FLAG_SATURATED,
    FLAG_ZUPT_MISSED,
)
from systems.imu.kinematics import KINEMATICS_SIZE
from systems.imu.sensor import ImuSensor
from systems.imu.spec import BMI270, MTW_AWINDA, SensorMount
from tests.systems.imu.stepping import step_block
from tests.systems.imu.synthetic import shoe, synthetic_walk

SLOW = {"speed_m_s": 0.7, "stride_s": 1.55, "foot_flat_s": 0.35}
WARM_UP_S = 3.0
"""The first strides are left out: the filter learns the biases and the mount there (a
session's calibration walk)."""


@pytest.mark.parametrize(
    ("spec", "walk", "max_bias_m"),
    [
        # the simulation target, |bias| < 1 mm and limits within +-5 mm, with the
        # research IMU (individually calibrated: small scale and alignment errors)
        (MTW_AWINDA, AnalyticWalkParams(), 0.001),
        (MTW_AWINDA, AnalyticWalkParams(slope_deg=5.0, treadmill=True), 0.001),
        (MTW_AWINDA, AnalyticWalkParams(slope_deg=-5.0, treadmill=True, **SLOW), 0.001),
        # the consumer IMU uncalibrated: its 0.4 % scale errors leave up to about 1.5 mm of
        # bias (docs/imu.md, "Accuracy"); the limits still within +-5 mm
        (BMI270, AnalyticWalkParams(), 0.002),
        (BMI270, AnalyticWalkParams(**SLOW), 0.002),
    ],
    ids=["mtw-level", "mtw-treadmill-up5", "mtw-treadmill-down5-slow", "bmi-level",
         "bmi-slow"],
)
def test_mtc_agrees_with_the_true_clearance_on_synthetic_walks(spec, walk, max_bias_m) -> None:
    sw = synthetic_walk(spec, walk, strides=20, seed=3)
    estimate, status = sw.estimator().run(sw.imu)
    a = agreement(sw.tick_t, estimate[:, 0], sw.true_clearance_m, sw.swings,
                  window=(WARM_UP_S, np.inf))
    assert a.swings >= 14 and a.swings_without_mtc == 0
    assert abs(a.bias_m) < max_bias_m
    low, high = a.limits_m
    assert -0.005 < low and high < 0.005
    # every swing after the warm-up is valid, and the swing clearance is within a few mm
    assert a.valid_share > 0.97
    assert a.swing_rmse_m < 0.004


def test_emitted_values_never_change_when_samples_are_appended() -> None:
    # causal: the estimate of tick k depends on the samples up to tick k only
    sw = synthetic_walk(BMI270, strides=6, seed=4)
    est = sw.estimator()
    full_e, full_s = est.run(sw.imu)
    cut = len(sw.imu) // 2
    part_e, part_s = est.run(sw.imu[:cut])
    np.testing.assert_array_equal(part_e, full_e[:cut])
    np.testing.assert_array_equal(part_s, full_s[:cut])
    # and a different future leaves the past alone
    other = sw.imu.copy()
    other[cut:] = other[cut:][::-1]
    np.testing.assert_array_equal(est.run(other)[0][:cut], full_e[:cut])


def test_block_shows_what_the_offline_run_computes() -> None:
    sw = synthetic_walk(MTW_AWINDA.with_rate(200.0), strides=4, seed=5)
    est = sw.estimator()
    ticks = len(sw.imu) // 2
    out = step_block(est, {"imu": sw.imu.reshape(ticks, 12)}, ["estimate", "status"])
    estimate, status = est.run(sw.imu)
    np.testing.assert_array_equal(out["estimate"], estimate)
    np.testing.assert_array_equal(out["status"], status)


def test_invalid_until_the_first_stance_then_valid() -> None:
    sw = synthetic_walk(BMI270, strides=4, seed=6)
    estimate, status = sw.estimator().run(sw.imu)
    first = int(np.flatnonzero(status[:, 0] > 0)[0])
    # the walk starts in a 0.2 s foot flat: the 3-sample window sees it by the third tick
    assert first <= 3
    assert np.all(status[:first, 3].astype(int) & FLAG_NOT_INITIALISED)
    assert np.isnan(estimate[:first, 0]).all() and not estimate[:first, 1].any()
    # the initialising sample sets the priors (position 1 cm: above the 5 mm drift bound);
    # the next foot-flat sample tightens them and the clearance is valid, about 0
    assert estimate[first, 1] == 0.0
    assert estimate[first + 1, 1] == 1.0 and abs(estimate[first + 1, 0]) < 0.002


def _swing_ticks(sw, index: int) -> tuple[int, int]:
    to, hs = sw.swings[index]
    return int(np.ceil(to / 0.01)), int(np.floor(hs / 0.01))


def test_saturation_invalidates_the_stride_until_the_next_stance() -> None:
    sw = synthetic_walk(BMI270, strides=8, seed=7)
    imu = sw.imu.copy()
    start, end = _swing_ticks(sw, 4)
    hit = start + 5
    imu[hit, 0] = BMI270.accel_range_m_s2 - BMI270.accel_lsb_m_s2  # the top output word
    estimate, status = sw.estimator().run(imu)
    flags = status[:, 3].astype(int)
    assert np.all(flags[hit:end] & FLAG_SATURATED)
    assert not estimate[hit:end, 1].any()
    clean, _ = sw.estimator().run(sw.imu)
    assert clean[hit:end, 1].all()
    # the next foot flat re-anchors the strapdown: the saturation is over, but the stride
    # from the re-anchoring stance to the next accepted one is invalid (its tilt is one
    # stance's accelerometer window; docs/imu.md, "Anchoring"); valid again from the stance
    # after it, and accurate
    after = int(np.flatnonzero(status[end:, 0] > 0)[0]) + end
    assert not flags[after] & FLAG_SATURATED and flags[after] & FLAG_REANCHORED
    nxt_start, nxt_end = _swing_ticks(sw, 5)
    assert np.all(flags[after:nxt_end] & FLAG_REANCHORED)
    assert not estimate[after:nxt_end, 1].any()
    then_start, then_end = _swing_ticks(sw, 6)
    assert estimate[then_start:then_end, 1].all()
    err = estimate[then_start:then_end, 0] - sw.true_clearance_m[then_start:then_end]
    assert np.nanmax(np.abs(err)) < 0.005


def test_a_dropout_longer_than_the_bridge_invalidates_until_the_next_stance() -> None:
    sw = synthetic_walk(BMI270, strides=8, seed=8)
    start, end = _swing_ticks(sw, 4)
    imu = sw.imu.copy()
    imu[start + 5:start + 15] = np.nan  # 0.1 s lost in mid-swing
    estimate, status = sw.estimator().run(imu)
    flags = status[:, 3].astype(int)
    assert np.all(flags[start + 8:end] & FLAG_DROPOUT)
    assert not estimate[start + 8:end, 1].any()
    # the next foot flat re-anchors the strapdown with fresh priors: the swing after it is
    # invalid (the re-anchored stride: its tilt is one stance's accelerometer window), the
    # one after that valid throughout, and accurate
    re_start, re_end = _swing_ticks(sw, 5)
    assert np.all(flags[re_start:re_end] & FLAG_REANCHORED)
    nxt_start, nxt_end = _swing_ticks(sw, 6)
    assert estimate[nxt_start:nxt_end, 1].all()
    err = estimate[nxt_start:nxt_end, 0] - sw.true_clearance_m[nxt_start:nxt_end]
    assert np.nanmax(np.abs(err)) < 0.005
    # one lost sample (10 ms, within the 20 ms bridge) keeps the clearance valid and close
    one = sw.imu.copy()
    one[start + 5] = np.nan
    estimate, status = sw.estimator().run(one)
    assert estimate[start:end, 1].all()
    err = estimate[start:end, 0] - sw.true_clearance_m[start:end]
    assert np.abs(err).max() < 0.005


def test_no_stance_for_too_long_is_a_missed_zero_velocity_update() -> None:
    # after the first foot flat the foot never rests again (it keeps turning): invalid once
    # max_unaided_s has passed
    sw = synthetic_walk(BMI270, strides=3, seed=9)
    imu = sw.imu.copy()
    turning = np.zeros(6)
    turning[2] = 9.81
    turning[4] = 1.0  # 1 rad/s about the sensor's y axis
    imu[30:] = turning
    params = ImuClearanceParams(max_unaided_s=1.0)
    estimate, status = sw.estimator(params).run(imu)
    flags = status[:, 3].astype(int)
    last = int(np.flatnonzero(status[:, 0] > 0)[-1])
    assert last < 30
    assert not np.any(flags[:last + 100] & FLAG_ZUPT_MISSED)  # 1.0 s after the last stance
    assert np.all(flags[last + 101:] & FLAG_ZUPT_MISSED) and not estimate[last + 101:, 1].any()


def test_a_still_foot_flat_the_gates_refuse_re_anchors_in_that_stance() -> None:
    # one swing integrated wrong (2 m/s^2 too much along the sensor's x for the whole swing,
    # as the walker's instantaneous toe scuffs give: 0.8 m/s off at the next foot flat): the
    # foot then rests flat by its own readings but its velocity fails the gate. The filter is
    # off, not the foot: after one detector window of such samples the zero-velocity update
    # counts as missed and the next one re-anchors, in that same stance, instead of after
    # max_unaided_s (1.5 s, the next stance but one)
    sw = synthetic_walk(MTW_AWINDA, strides=8, seed=5)
    start, end = _swing_ticks(sw, 4)
    imu = sw.imu.copy()
    imu[start:end, 0] += 2.0
    estimate, status = sw.estimator().run(imu)
    flags = status[:, 3].astype(int)
    clean, clean_status = sw.estimator().run(sw.imu)
    assert not np.any(clean_status[3 * 100:, 3].astype(int) & (FLAG_ZUPT_MISSED
                                                               | FLAG_REANCHORED))
    flat = int(np.flatnonzero(clean_status[end:, 0] > 0)[0]) + end  # the next foot flat
    missed = np.flatnonzero(flags[end:] & FLAG_ZUPT_MISSED) + end
    assert len(missed) and missed[0] - flat <= 5  # within the detector window or two
    assert np.all(missed < flat + 10)  # shown until the re-anchoring, not for 1.5 s
    anchored = int(np.flatnonzero(flags[end:] & FLAG_REANCHORED)[0]) + end
    assert anchored == missed[-1] + 1  # the next still sample re-anchored the strapdown
    assert status[anchored, 0] == 1.0  # an accepted stance sample, in that foot flat
    # the re-anchored stride is invalid (its tilt one stance's window); the stride after
    # the next accepted stance valid again, and accurate
    then_start, then_end = _swing_ticks(sw, 6)
    assert estimate[then_start:then_end, 1].all()
    err = estimate[then_start:then_end, 0] - sw.true_clearance_m[then_start:then_end]
    assert np.nanmax(np.abs(err)) < 0.005


def test_batch_of_three_equals_three_solo_estimators_bit_for_bit() -> None:
    walks = [
        synthetic_walk(MTW_AWINDA, strides=4, seed=10),
        synthetic_walk(BMI270, AnalyticWalkParams(slope_deg=5.0, treadmill=True), strides=4,
                       seed=11),
        synthetic_walk(BMI270.scaled_errors(2.0), AnalyticWalkParams(**SLOW), strides=3,
                       seed=12),
    ]
    ticks = min(len(w.imu) for w in walks)
    shoes = [shoe("right"), shoe("left"), shoe("right")]
    legs = ["right", "left", "right"]
    mounts = [w.mount for w in walks]
    mounts[1] = SensorMount.on_instep(shoes[1])
    batch = ImuClearanceEstimator(
        shoes, [w.ground for w in walks], legs, mounts, [w.spec for w in walks], batch=3,
        ground_velocity_m_s=[w.walk.ground_velocity_m_s() for w in walks],
    )
    stacked = np.concatenate([w.imu[:ticks] for w in walks], axis=1)
    out = step_block(batch, {"imu": stacked}, ["estimate", "status"])
    for i, w in enumerate(walks):
        solo = ImuClearanceEstimator(shoes[i], w.ground, legs[i], mounts[i], w.spec,
                                     ground_velocity_m_s=w.walk.ground_velocity_m_s())
        alone = step_block(solo, {"imu": w.imu[:ticks]}, ["estimate", "status"])
        np.testing.assert_array_equal(out["estimate"][:, 2 * i:2 * i + 2], alone["estimate"])
        np.testing.assert_array_equal(out["status"][:, 4 * i:4 * i + 4], alone["status"])
        # and the instance saw a walk: valid clearance for most ticks (not in the first
        # stride's swing, before the filter has learnt the biases)
        assert alone["estimate"][:, 1].mean() > 0.75
    np.testing.assert_array_equal(
        batch.run(np.stack([w.imu[:ticks] for w in walks]))[0][:, 1], out["estimate"][:, 2:4])


def test_sensor_and_estimator_run_wired_in_a_diagram() -> None:
    from pydrake.systems.primitives import TrajectorySource
    from pydrake.trajectories import PiecewisePolynomial

    sw = synthetic_walk(MTW_AWINDA, strides=5, seed=13)
    rows = sw.trajectory.port_rows()  # one sample per tick at 100 Hz
    ticks = len(rows)
    times = np.arange(ticks + 1) * 0.01
    values = np.vstack([rows, rows[-1:]]).T
    builder = DiagramBuilder()
    source = builder.AddSystem(TrajectorySource(PiecewisePolynomial.ZeroOrderHold(times, values)))
    sensor = builder.AddSystem(ImuSensor(MTW_AWINDA, sw.mount, seed=13))
    est = builder.AddSystem(sw.estimator())
    log = builder.AddSystem(VectorLogSink(2, 0.01))
    builder.Connect(source.get_output_port(), sensor.GetInputPort("shoe_kinematics"))
    builder.Connect(sensor.GetOutputPort("imu"), est.GetInputPort("imu"))
    builder.Connect(est.GetOutputPort("estimate"), log.get_input_port())
    diagram = builder.Build()
    assert sensor.get_input_port().size() == KINEMATICS_SIZE
    simulator = Simulator(diagram)
    simulator.AdvanceTo((ticks - 1) * 0.01)
    data = log.FindLog(simulator.get_context()).data().T
    valid = data[:, 1] > 0
    assert valid[120:].mean() > 0.95  # after the first stride (the filter's warm-up)
    truth = sw.true_clearance_m[: len(data)]
    # the diagram's pipeline delays the estimate by a tick or two: compare loosely
    lag = np.nanmin([np.nanmean(np.abs(data[k:, 0][valid[k:]] - truth[: len(data) - k][
        valid[k:]])) for k in range(3)])
    assert lag < 0.004


def test_bad_arguments_name_the_field() -> None:
    s = shoe()
    g = GroundPlane.from_slope(0.0)
    m = SensorMount.on_instep(s)
    with pytest.raises(ValueError, match="left shoe"):
        ImuClearanceEstimator(shoe("left"), g, "right", m, BMI270)
    with pytest.raises(ValueError, match="zupt_window_s"):
        ImuClearanceParams(zupt_window_s=1.0)
    with pytest.raises(ValueError, match="ground_velocity_m_s"):
        ImuClearanceEstimator(s, g, "right", m, BMI270, ground_velocity_m_s=(0.0, 0.0, 1.0))
    with pytest.raises(ValueError, match="batch"):
        ImuClearanceEstimator([s, s], g, "right", m, BMI270, batch=3)
    with pytest.raises(ValueError, match="imu"):
        ImuClearanceEstimator(s, g, "right", m, BMI270).run(np.zeros((7, 5)))


def _rolling_on_the_heel(contact: str) -> np.ndarray:
    """One stance update of a correct state: the shoe pitched toes-up by 5 deg, rolling down
    onto its sole at 0.3 rad/s about its heel, which is on the (level, still) ground; the
    filter's state is the truth; the flat foot's tilt constraint made weak (20 deg SD: this
    foot is not flat, which the gate says in a walk) to see the contact alone. Returns the
    update's change of the sensor's position and velocity, (2, 3): [dp, dv]."""
    from scipy.spatial.transform import Rotation

    from systems.imu import estimator_kernel as ek

    s = shoe()
    mount = SensorMount.on_instep(s)
    est = ImuClearanceEstimator(s, GroundPlane.from_slope(0.0), "right", mount, MTW_AWINDA,
                                ImuClearanceParams(stance_contact=contact, tilt_sd_deg=20.0))
    params, sole = est._params[0], est._sole[0]
    r_shoe = Rotation.from_euler("y", -5.0, degrees=True).as_matrix()  # toes up
    m = np.asarray(mount.rotation).reshape(3, 3)  # sensor -> shoe
    r_sensor = r_shoe @ m
    heel = sole[int(params[ek.EP_SOLE_ANTERIOR]):]
    low = heel[np.argmin((heel @ r_shoe.T)[:, 2])]  # the lowest sole point: the heel
    origin = -(r_shoe @ low)  # the heel's lowest point on the plane z = 0
    position = origin + r_shoe @ np.asarray(mount.position_m)
    omega = np.array([0.0, 0.3, 0.0])  # toes coming down about the heel [rad/s]
    velocity = np.cross(omega, position - (origin + r_shoe @ low))
    x = est._x0.copy()
    x[ek.ES_INIT] = 1.0
    x[ek.ES_P:ek.ES_P + 3] = position
    x[ek.ES_V:ek.ES_V + 3] = velocity
    x[ek.ES_Q:ek.ES_Q + 4] = Rotation.from_matrix(r_sensor).as_quat(scalar_first=True)
    cov = x[ek.ES_COV:ek.ES_COV + ek.NX * ek.NX].reshape(ek.NX, ek.NX)
    cov[:] = np.diag([1e-4] * 3 + [1e-3] * 3 + [1e-4] * 3 + [1e-4] * 3 + [1e-6] * 3 + [1e-4] * 2)
    f = r_sensor.T @ np.array([0.0, 0.0, 9.81])
    w = r_sensor.T @ omega
    before = x.copy()
    accepted = ek._stance_updates(x, params, f, w, sole, False)
    assert accepted
    return np.stack([x[ek.ES_P:ek.ES_P + 3] - before[ek.ES_P:ek.ES_P + 3],
                     x[ek.ES_V:ek.ES_V + 3] - before[ek.ES_V:ek.ES_V + 3]])


def test_a_foot_rolling_on_its_heel_is_a_pivot_not_a_still_sensor() -> None:
    # The stance contact is the sole's lowest point (the heel here), still against the ground,
    # and the sensor moves about it: a correct state is left where it is (measured: 0.0 mm/s
    # and 0.02 mm) ...
    pivot = _rolling_on_the_heel("lowest")
    assert np.abs(pivot[1]).max() < 1e-6
    assert np.abs(pivot[0]).max() < 0.0005
    # ... where the sole under the sensor as the contact (the estimator before the rolling
    # contact) says the sensor is still and that sole on the ground, 10 mm below the truth
    # for this pitch: it pulls the sensor down by 10.6 mm and slows it by 20 mm/s
    still = _rolling_on_the_heel("under_sensor")
    assert still[0, 2] < -0.005
    assert np.linalg.norm(still[1]) > 0.015
