"""ShoeModel: the packaged default shoe, scan loading, the sole selection and registration."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest
import trimesh
import yaml
from hypothesis import given
from hypothesis import strategies as st
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from systems.markers import FOOT_MARKERS
from systems.rigid_fit import rigid_fit
from systems.shoe import DEFAULT_MESH, ShoeModel, ShoeParams


@pytest.fixture(scope="module")
def shoe() -> ShoeModel:
    return ShoeModel.default()


def _write_scan(
    tmp: Path, shoe: ShoeModel, rot: np.ndarray, shift: np.ndarray, markers: dict | None = None,
    **extra: object,
) -> tuple[Path, Path]:
    """Write the shoe as a 'scan' in mm, moved by (rot, shift) [m], with a sidecar."""
    mesh = trimesh.Trimesh(shoe.vertices @ rot.T * 1000 + shift * 1000, shoe.faces)
    mesh_path = tmp / "scan.stl"
    mesh.export(mesh_path)
    m = (shoe.marker_positions @ rot.T + shift) * 1000
    if markers is None:
        markers = {"MTP1": m[0].tolist(), "MTP5": m[1].tolist(), "PP2": m[2].tolist(),
                   "HEEL": m[3].tolist()}
    doc = {"units": "mm", "markers": markers, **extra}
    yaml_path = tmp / "scan.yaml"
    yaml_path.write_text(yaml.safe_dump(doc))
    return mesh_path, yaml_path


def test_default_shoe_is_a_plausible_adult_shoe(shoe: ShoeModel) -> None:
    lo, hi = shoe.vertices.min(axis=0), shoe.vertices.max(axis=0)
    # the issue asks for a 28-30 cm long shoe; the generator builds 290 mm
    assert 0.28 <= shoe.length_m <= 0.30
    # about 10 cm wide across the ball
    assert 0.09 <= hi[1] - lo[1] <= 0.11
    # shoe frame: origin at the heel end on the ground, flat sole at z = 0
    assert lo[0] == pytest.approx(0.0, abs=1e-6)
    assert lo[2] == pytest.approx(0.0, abs=1e-6)
    # toe spring: the sole is still on the ground at 70 % of the length, and the lowest point
    # of the last 2 % is lifted by the 15 mm spring plus the rounding of the toe (< 25 mm)
    ball = shoe.vertices[np.abs(shoe.vertices[:, 0] - 0.7 * shoe.length_m) < 0.005]
    assert ball[:, 2].min() == pytest.approx(0.0, abs=2e-4)
    tip = shoe.vertices[shoe.vertices[:, 0] > 0.98 * shoe.length_m]
    assert 0.015 <= tip[:, 2].min() <= 0.025
    # a closed surface (the generator's contract), outward normals (positive volume)
    mesh = shoe.to_trimesh()
    assert mesh.is_watertight
    assert mesh.volume > 0
    assert shoe.leg == "right"


def test_default_shoe_markers_and_ankle(shoe: ShoeModel) -> None:
    m = dict(zip(FOOT_MARKERS, shoe.marker_positions, strict=True))
    assert shoe.marker_positions.shape == (4, 3)
    assert not np.isnan(shoe.marker_positions).any()
    # right shoe: MTP1 is medial (+y, towards the left foot), MTP5 lateral (-y)
    assert m["MTP1"][1] > 0.02 and m["MTP5"][1] < -0.02
    # order along the foot: HEEL behind, then MTP5, MTP1, PP2 (metatarsal break is oblique)
    assert m["HEEL"][0] < m["MTP5"][0] < m["MTP1"][0] < m["PP2"][0]
    # 14 mm spheres: every centre is 7 mm outside the surface
    # (nearest of 200k surface samples, ~0.6 mm apart: distance error << 0.1 mm)
    surface, _ = trimesh.sample.sample_surface(shoe.to_trimesh(), 200_000, seed=0)
    dist, _ = cKDTree(surface).query(shoe.marker_positions)
    np.testing.assert_allclose(dist, 0.007, atol=5e-4)
    # ankle joint centre ~5-6 cm in front of the heel end, ~9 cm above the ground
    assert 0.05 <= shoe.ankle_position[0] <= 0.07
    assert 0.07 <= shoe.ankle_position[2] <= 0.10


def test_anterior_sole_points_are_the_front_half_of_the_sole(shoe: ShoeModel) -> None:
    pts = shoe.anterior_sole_points
    assert len(pts) > 100  # a dense sole, not a handful of points
    # front half along heel -> toe
    assert pts[:, 0].min() >= 0.5 * shoe.length_m - 1e-9
    # the flat part (x < 0.7 L) of the selection lies within 10 mm of the ground
    flat = pts[pts[:, 0] < 0.7 * shoe.length_m]
    assert flat[:, 2].max() <= 0.010 + 1e-9
    # and reaches the ground: the lowest anterior point is on z = 0
    assert pts[:, 2].min() == pytest.approx(0.0, abs=1e-9)
    # the upper (MTP markers sit ~60 mm high) is not part of it
    assert pts[:, 2].max() < 0.04


def test_params_change_the_selection(shoe: ShoeModel) -> None:
    front_third = ShoeModel.default(params=ShoeParams(anterior_fraction=1 / 3))
    assert front_third.anterior_sole_points[:, 0].min() >= 2 / 3 * shoe.length_m - 1e-9
    assert len(front_third.anterior_sole_points) < len(shoe.anterior_sole_points)


def test_left_default_is_the_mirror_image(shoe: ShoeModel) -> None:
    left = ShoeModel.default("left")
    assert left.leg == "left"
    np.testing.assert_allclose(left.vertices[:, 1], -shoe.vertices[:, 1])
    np.testing.assert_allclose(left.marker_positions[:, 1], -shoe.marker_positions[:, 1])
    assert left.marker_positions[0, 1] < 0  # MTP1 medial = -y on a left shoe
    # reflection keeps the normals outward (faces reversed)
    assert left.to_trimesh().volume > 0
    assert left.mirrored().leg == "right"


@given(
    rotvec=st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3),
    shift=st.lists(st.floats(-2.0, 2.0), min_size=3, max_size=3),
    missing=st.integers(-1, 3),
)
def test_register_recovers_a_rigid_pose(
    shoe: ShoeModel, rotvec: list[float], shift: list[float], missing: int
) -> None:
    rot = Rotation.from_rotvec(rotvec).as_matrix()
    t = np.array(shift)
    measured = shoe.markers_in_lab(rot, t)
    if missing >= 0:
        measured[missing] = np.nan
    reg = shoe.register(measured)
    # noise-free markers: exact pose, zero residual, the markers that were there
    np.testing.assert_allclose(reg.rotation, rot, atol=1e-9)
    np.testing.assert_allclose(reg.translation, t, atol=1e-9)
    assert reg.residual_m < 1e-9
    assert reg.num_markers == (4 if missing < 0 else 3)


def test_register_residual_is_the_rms_marker_error(shoe: ShoeModel) -> None:
    measured = shoe.marker_positions.copy()
    measured[3, 0] -= 0.02  # heel marker slipped 20 mm backwards (stretches the marker set)
    reg = shoe.register(measured)
    fitted = shoe.markers_in_lab(reg.rotation, reg.translation)
    rms = np.sqrt(np.mean(np.sum((fitted - measured) ** 2, axis=1)))
    assert reg.residual_m == pytest.approx(rms, rel=1e-9)  # definition of the residual
    # a 20 mm change of the HEEL-PP2 distance cannot be fitted rigidly: > 5 mm RMS, but the
    # fit spreads it over all four markers, so < 20 mm
    assert 0.005 < reg.residual_m < 0.02


def test_register_needs_three_markers(shoe: ShoeModel) -> None:
    measured = shoe.marker_positions.copy()
    measured[:2] = np.nan
    with pytest.raises(ValueError, match="measured: got 2 usable shoe markers, need >= 3"):
        shoe.register(measured)


def test_rigid_fit_never_returns_a_reflection() -> None:
    a = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    r, _, _ = rigid_fit(a, a * np.array([1, 1, -1]))  # the mirror image of a
    assert np.linalg.det(r) == pytest.approx(1.0)


def test_load_estimates_the_shoe_frame_of_a_scan(shoe: ShoeModel, tmp_path: Path) -> None:
    rot = Rotation.from_euler("xyz", [20, -15, 70], degrees=True).as_matrix()
    shift = np.array([0.3, -0.1, 0.5])
    ankle = ((shoe.ankle_position @ rot.T + shift) * 1000).tolist()
    mesh_path, yaml_path = _write_scan(tmp_path, shoe, rot, shift, ankle=ankle)
    scan = ShoeModel.load(mesh_path, yaml_path)
    # the frame found from the scan matches the generator's within 0.5 mm (the default's
    # PP2 is 0.13 mm off the y = 0 line, a 0.03 degree yaw)
    np.testing.assert_allclose(scan.marker_positions, shoe.marker_positions, atol=5e-4)
    np.testing.assert_allclose(scan.ankle_position, shoe.ankle_position, atol=5e-4)
    assert scan.length_m == pytest.approx(shoe.length_m, abs=5e-4)
    assert scan.anterior_sole_points[:, 2].min() == pytest.approx(0.0, abs=5e-4)


def test_load_accepts_layout_aliases(shoe: ShoeModel, tmp_path: Path) -> None:
    m = shoe.marker_positions * 1000
    aliases = {"RFM1": m[0].tolist(), "R_MT5": m[1].tolist(), "TOE": m[2].tolist(),
               "hee": m[3].tolist()}
    mesh_path, yaml_path = _write_scan(tmp_path, shoe, np.eye(3), np.zeros(3), aliases)
    scan = ShoeModel.load(mesh_path, yaml_path)
    np.testing.assert_allclose(scan.marker_positions, shoe.marker_positions, atol=5e-4)


def test_load_with_three_markers_keeps_a_nan_row(shoe: ShoeModel, tmp_path: Path) -> None:
    m = shoe.marker_positions * 1000
    three = {"MTP1": m[0].tolist(), "PP2": m[2].tolist(), "HEEL": m[3].tolist()}
    mesh_path, yaml_path = _write_scan(tmp_path, shoe, np.eye(3), np.zeros(3), three)
    scan = ShoeModel.load(mesh_path, yaml_path)
    assert np.isnan(scan.marker_positions[1]).all()  # MTP5 not in the sidecar
    assert np.isnan(scan.ankle_position).all()  # no ankle entry
    reg = scan.register(shoe.marker_positions)
    assert reg.num_markers == 3


@pytest.mark.parametrize(
    ("markers", "match"),
    [
        ({"MTP1": [0, 0, 0], "MTP5": [1, 0, 0], "PP2": [0, 1, 0], "KNEE": [0, 0, 1]},
         "unknown marker label 'KNEE'"),
        ({"MTP1": [0, 0, 0], "PP2": [0, 1, 0]}, "got 2 shoe markers, need >= 3"),
        ({"MTP1": [0, 0, 0], "MTP5": [1, 0], "PP2": [0, 1, 0]}, "markers: MTP5: got"),
        ({"MTP1": [0, 0, 0], "FM1": [1, 0, 0], "PP2": [0, 1, 0]}, "second entry for MTP1"),
        ({"MTP1": [0, 0, 0], "MTP5": [100, 0, 0], "PP2": [200, 0, 0.1]}, r"nearly\) collinear"),
    ],
)
def test_bad_sidecar_markers_raise(
    shoe: ShoeModel, tmp_path: Path, markers: dict, match: str
) -> None:
    mesh_path, yaml_path = _write_scan(tmp_path, shoe, np.eye(3), np.zeros(3), markers)
    with pytest.raises(ValueError, match=match) as info:
        ShoeModel.load(mesh_path, yaml_path)
    assert "scan.yaml" in str(info.value)  # names the file


def test_bad_sidecar_entries_raise(shoe: ShoeModel, tmp_path: Path) -> None:
    mesh_path, yaml_path = _write_scan(tmp_path, shoe, np.eye(3), np.zeros(3))
    doc = yaml.safe_load(yaml_path.read_text())
    for key, value, match in [
        ("units", "inch", r"units: got 'inch', allowed values are \('mm', 'cm', 'm'\)"),
        ("frame", "lab", r"frame: got 'lab', allowed values are \('scan', 'shoe'\)"),
        ("side", "middle", "side: got 'middle'"),
        ("colour", "red", r"unknown keys \['colour'\]"),
    ]:
        yaml_path.write_text(yaml.safe_dump({**doc, key: value}))
        with pytest.raises(ValueError, match=match):
            ShoeModel.load(mesh_path, yaml_path)


def test_missing_files_raise(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="markers_yaml_path: file .* does not exist"):
        ShoeModel.load(DEFAULT_MESH, tmp_path / "nope.yaml")
    _, yaml_path = _write_scan(tmp_path, ShoeModel.default(), np.eye(3), np.zeros(3))
    with pytest.raises(ValueError, match="mesh_path: file .* does not exist"):
        ShoeModel.load(tmp_path / "nope.obj", yaml_path)


def test_mesh_without_a_sole_raises(shoe: ShoeModel, tmp_path: Path) -> None:
    # frame: shoe, but the mesh floats 10 cm above the ground: nothing near z = 0
    mesh_path, yaml_path = _write_scan(
        tmp_path, shoe, np.eye(3), np.array([0, 0, 0.1]), frame="shoe"
    )
    with pytest.raises(ValueError, match="anterior_sole_points: got 0 sole points"):
        ShoeModel.load(mesh_path, yaml_path)


def test_scan_frame_needs_heel_and_pp2(shoe: ShoeModel, tmp_path: Path) -> None:
    m = shoe.marker_positions * 1000
    no_pp2 = {"MTP1": m[0].tolist(), "MTP5": m[1].tolist(), "HEEL": m[3].tolist()}
    mesh_path, yaml_path = _write_scan(tmp_path, shoe, np.eye(3), np.zeros(3), no_pp2)
    with pytest.raises(ValueError, match="needs the HEEL and PP2 markers"):
        ShoeModel.load(mesh_path, yaml_path)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"sole_height_m": 0.0}, r"sole_height_m: got 0.0, must be in \(0, 0.05\]"),
        ({"anterior_fraction": 1.5}, r"anterior_fraction: got 1.5, must be in \(0, 1\]"),
        ({"slice_m": -1.0}, "slice_m: got -1.0"),
        ({"max_sole_z_m": 0.2}, "max_sole_z_m: got 0.2"),
    ],
)
def test_bad_shoe_params_raise(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        ShoeParams(**kwargs)


def test_shipped_default_shoe_is_what_the_generator_makes(shoe: ShoeModel) -> None:
    # the packaged files must come from tools/make_default_shoe.py, not be hand-edited
    path = Path(__file__).resolve().parents[2] / "tools" / "make_default_shoe.py"
    spec = importlib.util.spec_from_file_location("make_default_shoe", path)
    assert spec is not None and spec.loader is not None
    gen = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(gen)
    mesh = gen.build_mesh()
    assert len(mesh.vertices) == len(shoe.vertices)
    np.testing.assert_allclose(np.sort(mesh.vertices, axis=0), np.sort(shoe.vertices, axis=0),
                               atol=1e-6)  # OBJ written with 6 decimals [m]
    markers = gen.marker_centres(mesh)
    for i, label in enumerate(FOOT_MARKERS):
        np.testing.assert_allclose(markers[label], shoe.marker_positions[i], atol=1e-6)
