"""`fesdiagram calibrate ground`: belt planes from static shoe poses, and every refusal.

The poses are synthetic and exact by construction: the packaged default shoes (the walker's
shoe model) placed flat on a known belt (sole on the plane, so the marker centres sit at the
shoe model's heights above it), the tilted pose made by turning the whole belt about a known
tilt axis, plus capture noise.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from unittest import mock

import numpy as np
import pytest
import yaml

from fesdiagram.cli import main
from fesdiagram.errors import UserInputError
from fesdiagram.lab.ground_calibration import StaticPose, calibrate_ground
from fesdiagram.lab.session_file import ground_plane, read_session
from systems.markers import MARKER_LABELS, MARKER_PORT_SIZE, NUM_MARKERS, foot_marker_indices
from systems.shoe import ShoeModel
from tests.systems.mocap.c3d_helpers import write_c3d

BELT_HEIGHT_M = 0.04  # belt surface above the lab origin at 0 deg
AXIS_X_M = -0.55  # the treadmill tilts about the lab-Y line x = -0.55 m, z = BELT_HEIGHT_M
SHOES = {leg: ShoeModel.default(leg) for leg in ("left", "right")}
SHOE_PLACES = {"left": (0.15, 0.11, 4.0), "right": (-0.05, -0.12, -3.0)}  # x, y [m], yaw [deg]


def _rot_y(deg: float) -> np.ndarray:
    a = math.radians(deg)
    return np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])


def _rot_z(deg: float) -> np.ndarray:
    a = math.radians(deg)
    return np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])


def _belt_turn(slope_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """(R, pivot) of the belt at ``slope_deg``: uphill along +X is a turn of -slope about +Y."""
    return _rot_y(-slope_deg), np.array([AXIS_X_M, 0.0, BELT_HEIGHT_M])


def true_plane_height(slope_deg: float, xy: np.ndarray) -> np.ndarray:
    """Height [m] of the true belt plane at ``slope_deg`` above lab points (k, 2)."""
    r, pivot = _belt_turn(slope_deg)
    n = r @ np.array([0.0, 0.0, 1.0])
    d = n @ pivot
    return (d - xy @ n[:2]) / n[2]


def pose_frames(
    slope_deg: float, *, n: int = 150, noise_m: float = 0.0003, seed: int = 0,
    slide_m: float = 0.0,
) -> np.ndarray:
    """(n, MARKER_PORT_SIZE) frames of the unloaded shoes standing on the belt at
    ``slope_deg``; the left
    shoe slides ``slide_m`` along +X over the pose (a moved shoe); pelvis markers NaN."""
    rng = np.random.default_rng(seed)
    r_belt, pivot = _belt_turn(slope_deg)
    frames = np.full((n, len(MARKER_LABELS), 3), np.nan)
    for leg, (x, y, yaw) in SHOE_PLACES.items():
        level = SHOES[leg].markers_in_lab(_rot_z(yaw), np.array([x, y, BELT_HEIGHT_M]))
        on_belt = (level - pivot) @ r_belt.T + pivot
        slide = np.linspace(0.0, slide_m, n)[:, None, None] * (r_belt @ [1.0, 0.0, 0.0])
        frames[:, list(foot_marker_indices(leg)), :] = on_belt[None] + slide
    frames[:, :8] += rng.normal(0.0, noise_m, size=(n, 8, 3))
    return frames.reshape(n, MARKER_PORT_SIZE)


def write_pose(path: Path, frames: np.ndarray, *, drop: str | None = None) -> Path:
    """A static-pose C3D (mm, 100 Hz) of the 8 shoe markers; ``drop`` leaves one label out."""
    labels = [lab for lab in MARKER_LABELS[:8] if lab != drop]
    idx = [MARKER_LABELS.index(lab) for lab in labels]
    pts = frames.reshape(len(frames), NUM_MARKERS, 3)[:, idx, :].transpose(2, 1, 0) * 1e3
    return write_c3d(path, labels, pts, 100.0)


def test_recovers_the_belt_plane_at_every_protocol_slope() -> None:
    cal = calibrate_ground(
        SHOES,
        StaticPose(pose_frames(0.0, seed=1), 0.0, "level"),
        StaticPose(pose_frames(10.0, seed=2), 10.0, "tilted"),
    )
    # The angle between the two poses reads the treadmill's 10 deg (0.3 mm noise averaged over
    # 150 frames moves it by hundredths of a degree).
    assert cal.angle_between_poses_deg == pytest.approx(10.0, abs=0.05)
    # The shoes lie flat on one plane: contact points on it within a fraction of a millimetre.
    assert cal.level.plane_fit_residual_m < 0.2e-3
    assert cal.tilted.plane_fit_residual_m < 0.2e-3
    # The tilt axis is the lab Y line through x = AXIS_X_M at the belt's height.
    assert abs(cal.axis_direction[1]) == pytest.approx(1.0, abs=1e-3)
    assert cal.axis_point_m[0] == pytest.approx(AXIS_X_M, abs=0.01)
    assert cal.axis_point_m[2] == pytest.approx(BELT_HEIGHT_M, abs=0.002)
    # Each protocol slope's plane: within 0.2 deg and 1 mm of the true belt (the check),
    # heights compared over the whole treadmill area the feet use (1 m x 0.6 m).
    grid = np.array([[x, y] for x in np.linspace(-0.5, 0.5, 5) for y in (-0.3, 0.0, 0.3)])
    assert set(cal.planes) == {-5.0, 0.0, 5.0}
    for slope, plane in cal.planes.items():
        truth = _rot_y(-slope) @ np.array([0.0, 0.0, 1.0])
        err_deg = math.degrees(math.acos(min(1.0, float(plane.normal @ truth))))
        assert err_deg < 0.2, slope
        got = (plane.offset_m - grid @ plane.normal[:2]) / plane.normal[2]
        assert np.max(np.abs(got - true_plane_height(slope, grid))) < 1e-3, slope
        assert plane.slope_deg() == pytest.approx(slope, abs=0.2)


@pytest.fixture(scope="module")
def poses(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("poses")
    return {
        "level": write_pose(folder / "level.c3d", pose_frames(0.0, seed=3)),
        "tilted": write_pose(folder / "tilted.c3d", pose_frames(10.0, seed=4)),
        "moved": write_pose(folder / "moved.c3d", pose_frames(10.0, seed=5, slide_m=0.02)),
        "missing": write_pose(folder / "missing.c3d", pose_frames(10.0, seed=6), drop="RPP2"),
        "seven": write_pose(folder / "seven.c3d", pose_frames(7.0, seed=7)),
    }


def _calibrate(session: Path, level: Path, tilted: Path, *extra: str) -> int:
    return main(["calibrate", "ground", "--markers", f"c3d:{level}", "--markers",
                 f"c3d:{tilted}", "--session", str(session), *extra])


def test_cli_writes_the_ground_into_the_session_file(poses, tmp_path: Path, capsys) -> None:
    session = tmp_path / "P01" / "session.yaml"
    assert _calibrate(session, poses["level"], poses["tilted"], "--participant", "P01") == 0
    out = capsys.readouterr().out
    # 10 deg within the capture noise; the shoes' contact points lie on the plane within 0.1 mm
    assert re.search(r"angle between poses: (9\.9\d|10\.0\d) deg \(expected 10\)", out), out
    assert re.findall(r"plane fit residual (\d\.\d\d) mm", out) == [mock.ANY, mock.ANY]
    assert all(float(r) < 0.1 for r in re.findall(r"plane fit residual (\d\.\d\d) mm", out))
    assert f"session: {session} (ground written)" in out
    doc = read_session(session)
    assert doc["participant"] == "P01"
    ground = doc["ground"]
    assert ground["shoe"] == "default" and ground["tilted_deg"] == 10.0
    assert ground["poses"]["level"]["frames"] == 150  # the whole C3D file is the pose
    assert abs(ground["angle_between_poses_deg"] - 10.0) < 0.05
    # The plane read back from the file is the true belt at +5 deg within 1 mm at the shoes.
    plane = ground_plane(doc, 5.0)
    xy = np.array([[0.1, 0.0]])
    got = (plane.offset_m - xy @ plane.normal[:2]) / plane.normal[2]
    assert abs(got[0] - true_plane_height(5.0, xy)[0]) < 1e-3
    # Other sections survive a re-calibration (the file is one per participant).
    text = session.read_text().replace("participant: P01", "participant: P01\nnotes: keep me")
    session.write_text(text)
    assert _calibrate(session, poses["level"], poses["tilted"]) == 0
    assert yaml.safe_load(session.read_text())["notes"] == "keep me"


def test_no_ground_plane_for_an_uncalibrated_slope(poses, tmp_path: Path) -> None:
    session = tmp_path / "s.yaml"
    assert _calibrate(session, poses["level"], poses["tilted"], "--slopes", "0") == 0
    with pytest.raises(UserInputError, match=r"no ground plane for slope \+5 deg "
                       r"\(calibrated: \+0 deg\)"):
        ground_plane(read_session(session), 5.0)


@pytest.mark.parametrize(
    ("tilted", "message"),
    [
        # the left shoe slid 20 mm during the tilted pose: its markers were up to ~10 mm from
        # their mean (half the slide), far above the 3 mm a still shoe allows
        ("moved", r"pose at 10 deg \(c3d:.*moved\.c3d\): the left shoe moved: marker LMTP1 "
                  r"was up to 10\.\d mm from its mean position \(allowed <= 3\.0 mm\)"),
        ("missing", r"pose at 10 deg \(c3d:.*missing\.c3d\): marker RPP2 missing \(seen in 0 of "
                    r"150 frames, need >= 90%\)"),
        # the treadmill was at 7 deg, not the 10 deg the operator said
        ("seven", r"the belt planes of the two poses are 7\.0\d deg apart, must be 10 \+- 0\.5"),
    ],
)
def test_refused_pose_writes_nothing(poses, tmp_path: Path, capsys, tilted, message) -> None:
    session = tmp_path / "s.yaml"
    assert _calibrate(session, poses["level"], poses[tilted]) == 2
    err = capsys.readouterr().err
    assert re.search(message, err), err
    assert not session.exists()  # nothing written


def test_markers_that_do_not_fit_the_shoe_are_refused() -> None:
    # RMTP1 and RMTP5 labels swapped in the capture software: the markers sit where the shoe
    # model has none, a 19 mm RMS rigid-fit residual (4 times the 5 mm the estimator allows)
    frames = pose_frames(0.0, seed=8).reshape(-1, NUM_MARKERS, 3)
    i, j = MARKER_LABELS.index("RMTP1"), MARKER_LABELS.index("RMTP5")
    frames[:, [i, j]] = frames[:, [j, i]]
    frames = frames.reshape(-1, MARKER_PORT_SIZE)
    with pytest.raises(UserInputError, match=r"pose at 0 deg \(level\): the right shoe's markers "
                       r"do not fit the shoe model: rigid-fit residual 19\.\d mm \(allowed <= "
                       r"5\.0 mm\)"):
        calibrate_ground(SHOES, StaticPose(frames, 0.0, "level"),
                         StaticPose(pose_frames(10.0), 10.0, "tilted"))


def test_one_c3d_source_is_refused(poses, tmp_path: Path, capsys) -> None:
    assert main(["calibrate", "ground", "--markers", f"c3d:{poses['level']}",
                 "--session", str(tmp_path / "s.yaml")]) == 2
    assert "a c3d: file holds one pose; give --markers twice" in capsys.readouterr().err


def test_live_pose_is_the_frames_of_the_stream(poses) -> None:
    """A live pose (the LSL/Vicon path) records the frames the client delivers in --pose-s."""
    from fesdiagram.lab.static_pose import record_pose
    from fesdiagram.scenario.schema import Lsl
    from systems.mocap import C3dStreamClient

    client = C3dStreamClient(poses["level"], speed=4.0, loop=True)  # 400 frames/s
    frames = record_pose(Lsl(name="unused"), 0.3, client=client)
    # about 0.3 s x 400 frames/s = 120 frames (some slack for a loaded machine)
    assert 40 <= len(frames) <= 125
    assert frames.shape[1] == MARKER_PORT_SIZE and np.isfinite(frames[:, :24]).all()
