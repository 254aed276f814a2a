"""A live run's foot-worn IMU: ``--imu lsl:NAME`` into the scenario, the hardware station's live
IMU source wired into the controller, and the static pose the estimators start from."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fesdiagram.errors import UserInputError
from fesdiagram.runs.realtime.imu_start import static_prelude
from fesdiagram.scenario.loading import load_scenario
from fesdiagram.scenario.marker_specs import parse_imu_spec
from systems.imu import GRAVITY_M_S2
from systems.imu.config import LslImu


def test_imu_spec_and_the_scenario_override() -> None:
    assert parse_imu_spec("lsl:Feet") == LslImu(name="Feet")
    for bad in ("Feet", "lsl:", "vicon:host"):
        with pytest.raises(UserInputError, match="--imu: got .*, allowed form lsl:NAME"):
            parse_imu_spec(bad)
    s = load_scenario(text="imu: {preset: bmi270}\n", imu=LslImu(name="Feet"))
    # the file's section kept (its sensor), the stream as its source, the loop on the IMU
    assert s.imu.preset == "bmi270" and s.imu.source == LslImu(name="Feet")
    assert s.clearance_source == "imu"
    plain = load_scenario(imu=LslImu(name="Feet"))
    assert plain.imu.preset == "mtw_awinda"  # the section's defaults


def test_the_hardware_station_and_controller_carry_the_live_imu() -> None:
    from fesdiagram.builders.diagram import make_diagram
    from fesdiagram.builders.stations.hardware import HardwareDevices, make_imu_client
    from fesdiagram.runs.realtime.runner import realtime_setup
    from fesdiagram.runs.realtime.session import hardware_station
    from systems.stimulator_sink import RecordingBackend

    scenario = load_scenario(imu=LslImu(name="Feet"))
    station = hardware_station(scenario, port="/dev/null", markers="lsl:Mocap")
    client = make_imu_client(scenario)
    assert client.stream_name == "Feet"  # unstarted: nothing is resolved here

    class _Markers:
        def latest(self):
            return None

    devices = HardwareDevices.wrap(_Markers(), RecordingBackend(), client)
    built = make_diagram(scenario, setup=realtime_setup(scenario, station), devices=devices)
    names = {s.get_name() for s in built.station.GetSystems()}
    assert "live_imu_source" in names
    assert built.controller.GetInputPort("imu").size() == 12
    keys = {c.key for c in built.columns}
    assert {"imu_age_s", "imu_timing", "imu_samples", "right/imu_clearance_m",
            "right/marker_clearance_m"} <= keys
    # the scenario file's station is the simulated walker, the run's the lab: its estimators
    # start from nothing known (the first stance, or the static pose the runner applies), not
    # from the simulated walker's prelude (they did before 2026-12-24: a filter 3.7 m down
    # the belt at its speed, and a static pose stepped on from there re-anchored)
    from systems.imu import estimator_kernel as ek

    for leg in ("left", "right"):
        estimator = built.controller.GetSubsystemByName(f"imu_clearance_{leg}")
        status = estimator.GetOutputPort("status").Eval(
            estimator.GetMyContextFromRoot(built.diagram.CreateDefaultContext()))
        assert status[3] == ek.FLAG_NOT_INITIALISED
        assert np.array_equal(estimator._x0, estimator._x_fresh, equal_nan=True)


def _pose(rng: np.random.Generator, n: int, turn_rad_s: float) -> np.ndarray:
    """(n, 12) samples of two feet at rest (gravity up, sensor noise), turning at
    ``turn_rad_s`` about their y axes."""
    feet = np.zeros((n, 2, 6))
    feet[:, :, 2] = GRAVITY_M_S2
    feet[:, :, 4] = turn_rad_s
    return (feet + rng.normal(0.0, 0.02, feet.shape)).reshape(n, 12)


def test_a_still_static_pose_starts_the_estimators_and_a_moving_one_does_not() -> None:
    rng = np.random.default_rng(1)
    prelude, note = static_prelude(_pose(rng, 200, 0.0), 100.0)
    # 200 samples of each foot then the 0.1 s unseen step into walking (NaN): the estimator
    # re-anchors at its first walking stance, keeping the bias learnt at rest
    assert prelude.shape == (2, 210, 6)
    assert np.isfinite(prelude[:, :200]).all() and np.isnan(prelude[:, 200:]).all()
    assert note.startswith("imu: static pose of 2.0 s")
    moving, note = static_prelude(_pose(rng, 200, 0.5), 100.0)  # a foot turning: not still
    assert moving is None and "not still" in note
    assert math.isfinite(float(note.split("speed ")[1].split(" ")[0]))


class _PoseClient:
    """A client whose samples are ``values`` on the 100 Hz grid from index ``first`` on."""

    def __init__(self, values: np.ndarray, first: int) -> None:
        self.values, self.first = values, first

    def resample(self, times: np.ndarray):
        index = np.round(np.asarray(times) * 100.0).astype(int) - self.first
        return self.values[index], 0.0, None


def test_the_samples_after_the_pose_up_to_the_first_step_are_given_not_an_unseen_gap() -> None:
    from fesdiagram.runs.realtime.imu_start import MAX_BRIDGE_S, StaticPose, bridge_samples
    from systems.ground_plane import GroundPlane
    from systems.imu.clearance_estimator import ImuClearanceEstimator
    from systems.imu.config import ImuConfig
    from systems.imu.estimator_kernel import FLAG_DROPOUT, FLAG_REANCHORED
    from systems.imu.spec import MTW_AWINDA
    from systems.shoe import ShoeModel

    rng = np.random.default_rng(2)
    stream = _pose(rng, 400, 0.0)  # standing for 4 s, from grid index 10_000 on
    client = _PoseClient(stream, 10_000)
    pose = StaticPose(stream[:200], 10_000, 100.0)  # the 2 s pose
    # the run's first window starts 0.8 s after the pose (side check, Ml_init): those 80
    # points are given to the estimators, exactly the stream's
    bridge = bridge_samples(client, pose, 10_280)
    np.testing.assert_array_equal(bridge, stream[200:280])
    prelude, note = static_prelude(pose.samples, 100.0, bridge)
    assert prelude.shape == (2, 280, 6) and np.isfinite(prelude).all()
    assert "0.80 s up to the first step, seen" in note
    # a participant standing until the run starts: never a dropout, never re-anchored (the
    # unseen gap made the first stance re-anchor and its stride invalid)
    shoe = ShoeModel.default("right")
    for start, flagged in ((prelude, False), (static_prelude(pose.samples, 100.0)[0], True)):
        estimator = ImuClearanceEstimator(shoe, GroundPlane.from_slope(0.0), "right",
                                          ImuConfig().sensor_mount(shoe), MTW_AWINDA,
                                          prelude_imu=start[1][None])
        _, status = estimator.run(stream[280:, 6:])
        flags = status[:, 3].astype(int)
        assert bool(np.any(flags & (FLAG_DROPOUT | FLAG_REANCHORED))) == flagged
    # none to give, or more than the client keeps: the unseen step
    assert bridge_samples(client, pose, 10_200) is None
    assert bridge_samples(client, pose, 10_200 + int(MAX_BRIDGE_S * 100) + 1) is None
