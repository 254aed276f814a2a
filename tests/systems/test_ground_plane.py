"""GroundPlane: slope planes, signed distance, and calibration from static shoe poses."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from systems.ground_plane import GroundPlane
from systems.shoe import ShoeModel


@pytest.fixture(scope="module")
def shoes() -> dict[str, ShoeModel]:
    return {"left": ShoeModel.default("left"), "right": ShoeModel.default("right")}


@given(slope=st.floats(-40.0, 40.0), height=st.floats(-1.0, 1.0))
def test_from_slope_rises_along_x(slope: float, height: float) -> None:
    plane = GroundPlane.from_slope(slope, height_m=height)
    a = math.radians(slope)
    # uphill (slope > 0): a point 1 m further along +X is tan(a) higher on the plane
    on_plane = np.array([1.0, 0.3, height + math.tan(a)])
    assert plane.signed_distance(on_plane) == pytest.approx(0.0, abs=1e-9)
    # 1 m along the normal is 1 m above it
    assert plane.signed_distance(plane.point + plane.normal) == pytest.approx(1.0)
    assert np.linalg.norm(plane.normal) == pytest.approx(1.0)
    assert plane.slope_deg() == pytest.approx(slope, abs=1e-9)


def test_signed_distance_is_negative_below_and_vectorised() -> None:
    plane = GroundPlane.from_slope(0.0, height_m=0.1)
    d = plane.signed_distance(np.array([[0, 0, 0.15], [5, -2, 0.05]]))
    np.testing.assert_allclose(d, [0.05, -0.05])  # heights above z = 0.1


@pytest.mark.parametrize(
    ("point", "normal", "match"),
    [
        ([0, 0, 0], [0, 0, 0], "normal: got .* with length 0, must be a unit vector"),
        ([0, 0, 0], [0, 0, 2], "normal: got .* with length 2, must be a unit vector"),
        ([0, 0, 0], [0, 0, -1], r"normal: got .*, must point up \(z component > 0\)"),
        ([0, 0, np.nan], [0, 0, 1], "point: got .* must be three finite numbers"),
        ([0, 0], [0, 0, 1], "point: got"),
    ],
)
def test_bad_plane_raises(point: list, normal: list, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        GroundPlane(np.array(point, float), np.array(normal, float))


def test_bad_slope_raises() -> None:
    with pytest.raises(ValueError, match=r"slope_deg: got 60.0, must be in \(-45, 45\) deg"):
        GroundPlane.from_slope(60.0)


def _tilt(axis_point: np.ndarray, angle_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """Treadmill pose: rotation about a lab-Y axis through axis_point (uphill for > 0)."""
    rot = Rotation.from_euler("y", -angle_deg, degrees=True).as_matrix()
    return rot, axis_point - rot @ axis_point


def _static_recording(
    shoes: dict[str, ShoeModel], angle_deg: float, rng: np.random.Generator
) -> tuple[dict[str, np.ndarray], GroundPlane]:
    """Both shoes standing on a belt at z = 0.9 m tilted about an axis at x = 0.4 m; 100 frames
    with 0.5 mm marker noise and one occluded frame. Returns the recording and the true plane."""
    axis_point = np.array([0.4, 0.0, 0.9])
    rot_t, t_t = _tilt(axis_point, angle_deg)
    rec = {}
    for leg, y in (("left", 0.1), ("right", -0.1)):
        # shoe standing on the level belt at (x, y) with a 5 deg toe-out
        r0 = Rotation.from_euler("z", 5 if leg == "left" else -5, degrees=True).as_matrix()
        t0 = np.array([0.2, y, 0.9])
        r, t = rot_t @ r0, rot_t @ t0 + t_t
        markers = shoes[leg].markers_in_lab(r, t)
        frames = markers + rng.normal(scale=0.0005, size=(100, 4, 3))
        frames[7, 2] = np.nan
        rec[leg] = frames
    normal = rot_t @ np.array([0.0, 0.0, 1.0])
    return rec, GroundPlane(rot_t @ np.array([0.0, 0.0, 0.9]) + t_t, normal)


def test_from_static_poses_reproduces_both_treadmill_angles(shoes: dict) -> None:
    rng = np.random.default_rng(7)
    level, true0 = _static_recording(shoes, 0.0, rng)
    tilted, true10 = _static_recording(shoes, 10.0, rng)
    for slope, truth, rec in ((0.0, true0, level), (10.0, true10, tilted)):
        plane = GroundPlane.from_static_poses(shoes, level, tilted, slope_deg=slope)
        # the normal is the treadmill's within 0.1 deg (0.5 mm noise averaged over 100 frames)
        angle = math.degrees(math.acos(min(1.0, float(plane.normal @ truth.normal))))
        assert angle < 0.1
        # zero clearance is the static pose: the mean static clearance of both shoes is 0
        static = []
        for leg, frames in rec.items():
            reg = shoes[leg].register(np.nanmean(frames, axis=0))
            pts = shoes[leg].anterior_sole_points @ reg.rotation.T + reg.translation
            static.append(plane.signed_distance(pts).min())
        assert np.mean(static) == pytest.approx(0.0, abs=1e-9)
        # and the plane is the true belt within 0.3 mm where the shoes stand
        foot = np.array([0.35, 0.0, 0.9])
        assert abs(truth.signed_distance(foot) - plane.signed_distance(foot)) < 3e-4


def test_from_static_poses_interpolates_other_slopes(shoes: dict) -> None:
    rng = np.random.default_rng(8)
    level, _ = _static_recording(shoes, 0.0, rng)
    tilted, _ = _static_recording(shoes, 10.0, rng)
    _, true5 = _static_recording(shoes, 5.0, rng)
    plane = GroundPlane.from_static_poses(shoes, level, tilted, tilted_deg=10.0, slope_deg=5.0)
    # the 5 deg plane is the level plane turned about the recovered tilt axis by 5 deg
    assert plane.slope_deg() == pytest.approx(5.0, abs=0.1)
    for x in (0.0, 0.4, 0.8):  # along the belt, within 0.5 mm
        p = np.array([x, 0.0, 0.95])
        assert abs(true5.signed_distance(p) - plane.signed_distance(p)) < 5e-4


def test_from_static_poses_level_only(shoes: dict) -> None:
    rng = np.random.default_rng(9)
    level, truth = _static_recording(shoes, 0.0, rng)
    plane = GroundPlane.from_static_poses(shoes, level)
    # the belt surface is z = 0.9 m
    assert plane.signed_distance(np.array([0.3, 0.0, 0.9])) == pytest.approx(0.0, abs=3e-4)
    with pytest.raises(ValueError, match="slope_deg: got 5.0 with only the level recording"):
        GroundPlane.from_static_poses(shoes, level, slope_deg=5.0)


def test_from_static_poses_bad_inputs(shoes: dict) -> None:
    rng = np.random.default_rng(10)
    level, _ = _static_recording(shoes, 0.0, rng)
    with pytest.raises(ValueError, match=r"level\['right'\]: got shape \(100, 3, 3\)"):
        GroundPlane.from_static_poses(shoes, {"right": level["right"][:, :3]})
    occluded = level["right"].copy()
    occluded[:, :2] = np.nan
    with pytest.raises(ValueError, match=r"level\['right'\]: measured: got 2 usable"):
        GroundPlane.from_static_poses(shoes, {"right": occluded})
    with pytest.raises(ValueError, match="shoes: no ShoeModel for leg 'left'"):
        GroundPlane.from_static_poses({"right": shoes["right"]}, level)
    with pytest.raises(ValueError, match="tilted: the two recordings' planes differ by"):
        GroundPlane.from_static_poses(shoes, level, level, slope_deg=3.0)
    with pytest.raises(ValueError, match=r"tilted_deg: got 0.5"):
        GroundPlane.from_static_poses(shoes, level, level, tilted_deg=0.5)
