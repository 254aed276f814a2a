"""The walker's shoes as rigid bodies in motion (FootKinematics): the pose is exactly the one
its markers were made from, the derivatives are the poses' central differences, a batch
equals solo walkers, and a sensor and estimator started by a static prelude follow the walk."""

from __future__ import annotations

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from fesdiagram.scenario.loading import load_scenario
from systems.ground_plane import GroundPlane
from systems.imu import (
    MTW_AWINDA,
    ImuClearanceEstimator,
    ImuSensor,
    SensorMount,
    simulate_imu,
    standing_prelude,
)
from systems.imu.agreement import agreement, swings
from systems.imu.estimator_kernel import FLAG_REANCHORED, FLAG_ZUPT_MISSED
from systems.markers import LEGS, foot_marker_indices
from systems.plant import Treadmill, WalkerOptions, make_simulated_walker
from systems.plant.foot_kinematics import FootKinematics
from systems.plant.walker import default_shoes

TICKS = 1500


def _walk(seed: int, noise_m: float, ticks: int = TICKS) -> dict[str, np.ndarray]:
    person = load_scenario().participant_overrides
    builder = DiagramBuilder()
    walker = builder.AddSystem(make_simulated_walker(
        person, Treadmill(1.2, 0.0), seed=seed, options=WalkerOptions(marker_noise_m=noise_m)))
    feet = builder.AddSystem(FootKinematics(walker.GetSubsystemByName("walker_plant").core,
                                            default_shoes(person)))
    builder.Connect(walker.GetOutputPort("walker_state"), feet.GetInputPort("walker_state"))
    builder.ExportInput(walker.GetInputPort("stimulation"), "stimulation")
    for port in ("markers", "true_clearance_m", "true_events"):
        builder.ExportOutput(walker.GetOutputPort(port), port)
    for port in ("foot_kinematics", "shoe_pose"):
        builder.ExportOutput(feet.GetOutputPort(port), port)
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    diagram.GetInputPort("stimulation").FixValue(context, np.r_[np.zeros(4), np.full(4, 25.0)])
    sim = Simulator(diagram, context)
    sim.Initialize()
    names = ("markers", "true_clearance_m", "true_events", "foot_kinematics", "shoe_pose")
    out: dict[str, list] = {n: [] for n in names}
    for k in range(ticks):
        sim.AdvanceTo(k * 0.01)
        for n in names:
            out[n].append(np.array(diagram.GetOutputPort(n).Eval(context)))
    return {n: np.array(v) for n, v in out.items()} | {"shoes": default_shoes(person)}


def test_pose_is_the_one_the_markers_were_made_from_two_ticks_earlier() -> None:
    walk = _walk(seed=3, noise_m=0.0, ticks=400)
    worst = 0.0
    for k in range(4, 400):
        for i, leg in enumerate(LEGS):
            pose = walk["shoe_pose"][k, 12 * i:12 * i + 12]
            rot, origin = pose[:9].reshape(3, 3), pose[9:]
            made = walk["shoes"][i].markers_in_lab(rot, origin)
            seen = walk["markers"][k - 2].reshape(-1, 3)[list(foot_marker_indices(leg))]
            worst = max(worst, float(np.abs(made - seen).max()))
    # the same arithmetic as the walker's own marker output (rounding only): the shoe is
    # exactly where its noise-free markers are, two ticks before the markers on the port
    assert worst < 1e-12
    rows = walk["foot_kinematics"]
    # NaN until the block has kept four poses and the walker shows the one after them
    assert np.isnan(rows[:4]).all() and np.isfinite(rows[4:]).all()


def test_rate_is_the_central_difference_and_acceleration_the_stencil_of_the_poses() -> None:
    walk = _walk(seed=3, noise_m=0.0005, ticks=300)  # marker noise changes nothing here
    pose, rows = walk["shoe_pose"], walk["foot_kinematics"]
    accel = np.array([2.0, -1.0, -2.0, -1.0, 2.0]) / 7.0 / 1e-4  # 5-point quadratic SG
    rate = np.array([-1.0, 0.0, 1.0]) / 0.02  # phi' = (phi_{k+1} - phi_{k-1}) / (2 h)
    for i in range(2):
        o = pose[:, 12 * i + 9:12 * i + 12]
        rot = pose[:, 12 * i:12 * i + 9].reshape(-1, 3, 3)
        pitch = np.arctan2(rot[:, 2, 0], rot[:, 0, 0])  # R = R_y(-phi): phi from its column
        for k in range(8, 290):  # row k describes the pose on shoe_pose's row k
            np.testing.assert_allclose(rows[k, 18 * i + 15:18 * i + 18],
                                       accel @ o[k - 2:k + 3], atol=1e-6)
            # (summed over ticks, this rate gives back the pitch R is made from: the
            # strapdown's attitude follows the poses the true clearance is made from)
            assert abs(rows[k, 18 * i + 10] + rate @ pitch[k - 1:k + 2]) < 1e-9
    # the swing foot turns at several rad/s and accelerates at tens of m/s^2, and no contact
    # change of the walker reads as more than the MTw's 160 m/s^2 (the stencil's purpose)
    assert np.abs(rows[4:, 10]).max() > 4.0 and np.abs(rows[4:, 15]).max() > 10.0
    assert np.abs(rows[4:, [15, 17, 33, 35]]).max() < 150.0


def test_a_batch_of_two_walkers_equals_each_alone() -> None:
    person = load_scenario().participant_overrides
    shoes = default_shoes(person)
    cores, states = [], []
    for seed in (3, 4):
        walker = make_simulated_walker(person, Treadmill(1.2, 0.0), seed=seed)
        cores.append(walker.GetSubsystemByName("walker_plant").core)
        context = walker.CreateDefaultContext()
        walker.GetInputPort("stimulation").FixValue(context, np.zeros(8))
        sim = Simulator(walker, context)
        seq = []
        for k in range(60):
            sim.AdvanceTo(k * 0.01)
            seq.append(np.array(walker.GetOutputPort("walker_state").Eval(context)))
        states.append(np.array(seq))

    def run(block: FootKinematics, inputs: np.ndarray) -> np.ndarray:
        context = block.CreateDefaultContext()
        out = []
        for x in inputs:
            block.GetInputPort("walker_state").FixValue(context, x)
            out.append(np.array(block.GetOutputPort("foot_kinematics").Eval(context)))
            context.SetDiscreteState(block.EvalUniquePeriodicDiscreteUpdate(context))
        return np.array(out)

    solo = [run(FootKinematics(c, shoes), s) for c, s in zip(cores, states, strict=True)]
    both = run(FootKinematics(cores, shoes, batch=2), np.hstack(states))
    np.testing.assert_array_equal(both, np.hstack(solo))


def test_sensor_and_estimator_preludes_equal_one_long_run() -> None:
    rng = np.random.default_rng(0)
    mount = SensorMount.on_instep(default_shoes(load_scenario().participant_overrides)[1])
    prelude = standing_prelude(2.0, 100.0, seconds=1.0)
    moving = standing_prelude(2.0, 100.0, seconds=1.0, unseen_s=0.0)
    moving[:, 15:18] += rng.normal(0.0, 0.5, (len(moving), 3))
    whole = simulate_imu(np.vstack([prelude, moving]), MTW_AWINDA, mount, seed=9)
    sensor = ImuSensor(MTW_AWINDA, mount, seed=9, prelude=prelude)
    # the prelude's readings, then the block's first tick: exactly the long run's samples
    np.testing.assert_array_equal(sensor.prelude_imu[0], whole[:len(prelude)])
    context = sensor.CreateDefaultContext()
    sensor.GetInputPort("shoe_kinematics").FixValue(context, moving[0])
    np.testing.assert_array_equal(sensor.GetOutputPort("imu").Eval(context), whole[len(prelude)])
    shoe = default_shoes(load_scenario().participant_overrides)[1]
    ground = GroundPlane.from_slope(2.0)
    long_est, _ = ImuClearanceEstimator(shoe, ground, "right", mount, MTW_AWINDA).run(whole)
    started = ImuClearanceEstimator(shoe, ground, "right", mount, MTW_AWINDA,
                                    prelude_imu=whole[:len(prelude)])
    rest, _ = started.run(whole[len(prelude):])
    np.testing.assert_array_equal(rest, long_est[len(prelude):])


def test_the_walk_through_sensor_and_estimator_meets_the_walker_band() -> None:
    walk = _walk(seed=3, noise_m=0.0005, ticks=2500)
    prelude = standing_prelude(0.0, 100.0)
    t = np.arange(2500) * 0.01
    for i, leg in enumerate(LEGS):
        shoe = walk["shoes"][i]
        mount = SensorMount.on_instep(shoe)
        rows = np.vstack([prelude, walk["foot_kinematics"][:, 18 * i:18 * i + 18]])
        imu = simulate_imu(rows, MTW_AWINDA, mount, seed=20 + i)
        est = ImuClearanceEstimator(shoe, GroundPlane.from_slope(0.0), leg, mount, MTW_AWINDA,
                                    ground_velocity_m_s=(-1.2, 0.0, 0.0),
                                    prelude_imu=imu[:len(prelude)])
        estimate, status = est.run(imu[len(prelude):])
        # the start-up (docs/imu.md, "Anchoring"): the prelude's unseen step is a dropout
        # until the leg's first stance, which re-anchors; the stride from it to the next
        # accepted stance after its swing is the re-anchored one (flag 32: invalid, 1.2 s
        # measured), the walk's only one, and no update is missed after it (before the rule,
        # the first swing read 13-19 mm high while half valid, and on 1 of 16 walker legs
        # its next stance was refused: a missed update, another anchoring)
        flags = status[:, 3].astype(int)
        first = int(np.flatnonzero(status[:, 0] > 0)[0])
        reanchored = (flags & FLAG_REANCHORED) > 0
        starts = np.flatnonzero(np.diff(np.r_[0, reanchored.astype(int)]) == 1)
        assert list(starts) == [first], (leg, first, list(starts))
        assert 0.3 <= reanchored.sum() * 0.01 <= 2.0, (leg, reanchored.sum())
        assert not estimate[reanchored, 1].any() and not np.any(flags & FLAG_ZUPT_MISSED), leg
        ref = np.r_[np.nan, np.nan, walk["true_clearance_m"][:-2, i]]  # two ticks late
        events = walk["true_events"]
        heel, toe_off = t[events[:, 3 * i] > 0], t[events[:, 3 * i + 1] > 0]
        result = agreement(t, estimate[:, 0], ref, swings(toe_off, heel), window=(10.0, 1e9))
        # measured (seed 3, the 15 s after the first 10, the rolling stance contact, the
        # central-difference rate): left bias +1.4 mm, limits -1.2 .. +4.0 mm, swing RMSE
        # 2.1 mm, valid 100 %; right +0.8 mm, -1.3 .. +2.8 mm, 1.8 mm, 100 %. With the
        # stencil's rate the same walk read +2.7 / +1.9 mm (limits +0.1 .. +5.4 / -0.4 ..
        # +4.2 mm): that rate smoothed the turn unlike the pose R and the truth are made
        # from, so the strapdown's attitude could not follow the poses (a perfect sensor read
        # the same); the band is the simulation target widened for one seed's 30
        # swings (bias 2 mm, limits 6 mm), which the stencil's rate fails
        assert result.valid_share > 0.85, leg
        assert abs(result.bias_m) < 0.002 and result.swing_rmse_m < 0.004, leg
        assert -0.006 < result.limits_m[0] and result.limits_m[1] < 0.006, leg
