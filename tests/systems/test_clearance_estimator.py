"""ClearanceEstimator: clearance of a posed shoe against the analytic distance, validity, Drake."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource
from scipy.spatial.transform import Rotation

from systems.clearance_estimator import ClearanceEstimator, ClearanceParams
from systems.ground_plane import GroundPlane
from systems.markers import MARKER_PORT_SIZE, NUM_MARKERS, foot_marker_indices, marker_slice
from systems.shoe import ShoeModel

SLOPE_DEG = 5.0


@pytest.fixture(scope="module")
def shoe() -> ShoeModel:
    return ShoeModel.default("right")


@pytest.fixture(scope="module")
def ground() -> GroundPlane:
    return GroundPlane.from_slope(SLOPE_DEG)


@pytest.fixture(scope="module")
def estimator(shoe: ShoeModel, ground: GroundPlane) -> ClearanceEstimator:
    return ClearanceEstimator(shoe, ground, "right")


def _pose(pitch_deg: float, roll_deg: float, yaw_deg: float, x: float) -> np.ndarray:
    """A shoe orientation relative to the 5 deg uphill plane (toe-up pitch > 0)."""
    return Rotation.from_euler(
        "zyx", [yaw_deg, -SLOPE_DEG - pitch_deg, roll_deg], degrees=True
    ).as_matrix()


def _markers(shoe: ShoeModel, rot: np.ndarray, t: np.ndarray, leg: str = "right") -> np.ndarray:
    """The marker vector with this leg's shoe markers at the pose; every other marker NaN."""
    m = np.full((NUM_MARKERS, 3), np.nan)
    m[list(foot_marker_indices(leg))] = shoe.markers_in_lab(rot, t)
    return m.ravel()


def _true_clearance(shoe: ShoeModel, ground: GroundPlane, rot: np.ndarray, t: np.ndarray) -> float:
    """Ground truth: distance of the posed anterior sole points to the plane (brute force)."""
    return float(ground.signed_distance(shoe.anterior_sole_points @ rot.T + t).min())


def _eval(est: ClearanceEstimator, markers: np.ndarray) -> tuple[float, float]:
    ctx = est.CreateDefaultContext()
    est.get_input_port(0).FixValue(ctx, markers)
    c, ok = est.GetOutputPort("estimate").Eval(ctx)
    return float(c), float(ok)


@pytest.mark.parametrize("lift_m", [0.0, 0.012, 0.05, -0.003])
def test_flat_shoe_lifted_off_a_5_degree_plane(
    estimator: ClearanceEstimator, shoe: ShoeModel, ground: GroundPlane, lift_m: float
) -> None:
    # shoe flat on the 5 deg plane at x = 0.2 m, lifted lift_m along the plane normal: the
    # flat front half of the sole (z = 0 in the shoe frame) is then exactly lift_m away
    rot = _pose(0.0, 0.0, 0.0, 0.0)
    t = np.array([0.2, 0.0, 0.2 * math.tan(math.radians(SLOPE_DEG))]) + lift_m * ground.normal
    c, ok = _eval(estimator, _markers(shoe, rot, t))
    assert ok == 1.0
    assert c == pytest.approx(lift_m, abs=1e-4)  # the 0.1 mm


def test_heel_raised_toe_down_analytic(
    estimator: ClearanceEstimator, shoe: ShoeModel, ground: GroundPlane
) -> None:
    # shoe pitched 20 deg toe-down relative to the plane, its heel-end origin 8 cm above it:
    # a sole point p (shoe frame) is then 0.08 + p_x sin(-20) + p_z cos(-20) above the plane
    a = math.radians(-20.0)
    rot = _pose(-20.0, 0.0, 0.0, 0.0)
    t = np.array([0.0, 0.0, 0.0]) + 0.08 * ground.normal
    p = shoe.anterior_sole_points
    analytic = 0.08 + float(np.min(p[:, 0] * math.sin(a) + p[:, 2] * math.cos(a)))
    c, ok = _eval(estimator, _markers(shoe, rot, t))
    assert ok == 1.0
    assert c == pytest.approx(analytic, abs=1e-4)
    assert c < 0.0  # 20 deg toe-down with the heel 8 cm up drives the toe through the plane


@given(
    pitch=st.floats(-35.0, 35.0),
    roll=st.floats(-15.0, 15.0),
    yaw=st.floats(-180.0, 180.0),
    x=st.floats(-0.5, 0.5),
    lift=st.floats(-0.01, 0.15),
    missing=st.integers(-1, 3),
)
def test_matches_ground_truth_for_any_pose(
    estimator: ClearanceEstimator,
    shoe: ShoeModel,
    ground: GroundPlane,
    pitch: float,
    roll: float,
    yaw: float,
    x: float,
    lift: float,
    missing: int,
) -> None:
    rot = _pose(pitch, roll, yaw, x)
    t = np.array([x, 0.1, x * math.tan(math.radians(SLOPE_DEG))]) + lift * ground.normal
    markers = _markers(shoe, rot, t)
    if missing >= 0:
        markers[3 * foot_marker_indices("right")[missing] + 1] = np.nan  # one coordinate is enough
    c, ok = _eval(estimator, markers)
    # noise-free markers, with or without one missing: exact within the 0.1 mm
    assert ok == 1.0
    assert c == pytest.approx(_true_clearance(shoe, ground, rot, t), abs=1e-4)


@pytest.mark.parametrize("missing", [0, 1, 2, 3])
def test_one_marker_missing_and_half_millimetre_noise(
    estimator: ClearanceEstimator, shoe: ShoeModel, ground: GroundPlane, missing: int
) -> None:
    # 200 swing-like poses, marker noise 0.5 mm SD per coordinate (WalkerOptions default),
    # one marker missing: the RMS clearance error stays under the 1 mm. (Single
    # frames can exceed 1 mm: three markers 0.1-0.25 m apart turn 0.5 mm noise into ~0.2 deg
    # of orientation error, levered over the 0.15 m to the toe.)
    rng = np.random.default_rng(100 + missing)
    errors = []
    for _ in range(200):
        rot = _pose(rng.uniform(-30, 30), rng.uniform(-8, 8), rng.uniform(-10, 10), 0.0)
        t = np.array([rng.uniform(-0.3, 0.3), 0.1, 0.0]) + rng.uniform(0, 0.1) * ground.normal
        truth = _true_clearance(shoe, ground, rot, t)
        m = shoe.markers_in_lab(rot, t) + rng.normal(scale=0.0005, size=(4, 3))
        m[missing] = np.nan
        vec = np.full((NUM_MARKERS, 3), np.nan)
        vec[list(foot_marker_indices("right"))] = m
        c, ok = estimator.estimate(vec.ravel())
        assert ok == 1.0  # 0.5 mm noise is far under the 5 mm residual threshold
        errors.append(c - truth)
    assert math.sqrt(np.mean(np.square(errors))) < 1e-3
    assert abs(np.mean(errors)) < 3e-4  # and unbiased


def test_too_few_markers_is_invalid(estimator: ClearanceEstimator, shoe: ShoeModel) -> None:
    markers = _markers(shoe, np.eye(3), np.array([0, 0, 0.05]))
    idx = foot_marker_indices("right")
    markers[3 * idx[0] : 3 * idx[0] + 3] = np.nan
    markers[3 * idx[2] : 3 * idx[2] + 3] = np.nan
    c, ok = _eval(estimator, markers)
    assert ok == 0.0 and math.isnan(c)  # 2 markers cannot give a rigid pose
    c, ok = _eval(estimator, np.full(MARKER_PORT_SIZE, np.nan))
    assert ok == 0.0 and math.isnan(c)


def test_large_residual_is_invalid(estimator: ClearanceEstimator, shoe: ShoeModel) -> None:
    markers = _markers(shoe, np.eye(3), np.array([0, 0, 0.05]))
    heel = 3 * foot_marker_indices("right")[3]
    markers[heel] -= 0.02  # heel marker slipped 20 mm: RMS residual 8.6 mm > 5 mm
    c, ok = _eval(estimator, markers)
    assert ok == 0.0 and math.isnan(c)
    # the same frame passes with a looser threshold
    loose = ClearanceEstimator(
        shoe, GroundPlane.from_slope(SLOPE_DEG), "right", ClearanceParams(residual_threshold_m=0.01)
    )
    c, ok = _eval(loose, markers)
    assert ok == 1.0 and math.isfinite(c)


def test_min_markers_four(shoe: ShoeModel, ground: GroundPlane) -> None:
    est = ClearanceEstimator(shoe, ground, "right", ClearanceParams(min_markers=4))
    markers = _markers(shoe, np.eye(3), np.array([0, 0, 0.05]))
    assert _eval(est, markers)[1] == 1.0  # all four present
    markers[3 * foot_marker_indices("right")[1]] = np.nan
    assert _eval(est, markers)[1] == 0.0  # three are not enough when four are required


@given(values=st.lists(st.one_of(st.floats(-2, 2), st.just(math.nan)), min_size=30, max_size=30))
def test_validity_and_nan_agree(estimator: ClearanceEstimator, values: list[float]) -> None:
    # safety invariant: a clearance is a number exactly when it is flagged valid
    c, ok = estimator.estimate(np.array(values))
    assert ok in (0.0, 1.0)
    assert (ok == 1.0) == math.isfinite(c)


def test_ankle_markers_do_not_change_the_clearance(
    estimator: ClearanceEstimator, shoe: ShoeModel
) -> None:
    # the lateral malleolus is on the shank, not the shoe: never registered, whatever it reads
    # (NaN, or 3 cm below the sole, where a rigid fit using it would tilt the shoe)
    rot, t = _pose(10.0, 2.0, 3.0, 0.0), np.array([0.3, -0.1, 0.05])
    markers = _markers(shoe, rot, t)
    base = _eval(estimator, markers)
    for value in ([0.3, -0.1, -0.03], [np.nan] * 3):
        for label in ("LANK", "RANK"):
            markers[marker_slice(label)] = value
        assert _eval(estimator, markers) == base


def test_left_leg_reads_the_left_markers(ground: GroundPlane) -> None:
    left = ShoeModel.default("left")
    est = ClearanceEstimator(left, ground, "left")
    assert est.get_name() == "clearance_left"
    rot = _pose(0.0, 0.0, 0.0, 0.0)
    t = 0.03 * ground.normal
    c, ok = _eval(est, _markers(left, rot, t, leg="left"))
    assert ok == 1.0 and c == pytest.approx(0.03, abs=1e-4)
    # right-leg markers only: the left estimator sees no shoe
    c, ok = _eval(est, _markers(left, rot, t, leg="right"))
    assert ok == 0.0


def test_drake_diagram_and_feedthrough(shoe: ShoeModel, ground: GroundPlane) -> None:
    rot = _pose(10.0, 0.0, 0.0, 0.0)
    t = np.array([0.1, 0.0, 0.0]) + 0.02 * ground.normal
    builder = DiagramBuilder()
    source = builder.AddSystem(ConstantVectorSource(_markers(shoe, rot, t)))
    est = builder.AddSystem(ClearanceEstimator(shoe, ground, "right", name="clearance_r"))
    builder.Connect(source.get_output_port(), est.GetInputPort("markers"))
    builder.ExportOutput(est.GetOutputPort("estimate"), "estimate")
    diagram = builder.Build()
    ctx = diagram.CreateDefaultContext()
    c, ok = diagram.GetOutputPort("estimate").Eval(ctx)
    assert c == pytest.approx(_true_clearance(shoe, ground, rot, t), abs=1e-4)
    assert ok == 1.0
    # the contract: [clearance, clearance_valid] is direct feedthrough from markers, no state
    assert est.num_output_ports() == 1 and est.HasDirectFeedthrough(0, 0)
    assert est.num_discrete_state_groups() == 0 and est.num_continuous_states() == 0
    assert est.num_abstract_states() == 0
    assert est.get_name() == "clearance_r"
    assert est.GetInputPort("markers").size() == MARKER_PORT_SIZE
    assert est.GetOutputPort("estimate").size() == 2


def test_bad_construction_raises(shoe: ShoeModel, ground: GroundPlane) -> None:
    with pytest.raises(ValueError, match="shoe: got a right shoe for leg 'left'"):
        ClearanceEstimator(shoe, ground, "left")
    with pytest.raises(ValueError, match="leg: got 'centre'"):
        ClearanceEstimator(shoe, ground, "centre")
    with pytest.raises(ValueError, match=r"residual_threshold_m: got 0.0, must be in \(0, 0.05\]"):
        ClearanceParams(residual_threshold_m=0.0)
    with pytest.raises(ValueError, match="min_markers: got 2, allowed values are 3 or 4"):
        ClearanceParams(min_markers=2)
