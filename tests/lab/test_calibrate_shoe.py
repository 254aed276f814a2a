"""`fesdiagram calibrate shoe SCAN`: marker balls found in a synthetic scan, labelled, written,
checked against a static pose, and each refusal.

The scan is the packaged default right shoe with four 14 mm balls at its marker centres, moved
to an arbitrary scanner pose and written in millimetres, as a scanner would give it.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
import trimesh
import yaml

from fesdiagram.cli import main
from fesdiagram.lab.session_file import read_session, session_shoes
from systems.markers import FOOT_MARKERS, MARKER_LABELS, MARKER_PORT_SIZE, NUM_MARKERS
from systems.shoe import ShoeModel
from tests.lab.test_calibrate_ground import pose_frames, write_pose

SHOE = ShoeModel.default("right")
SCANNER = trimesh.transformations.rotation_matrix(0.7, [0.3, 0.5, 0.8])
SCANNER[:3, 3] = [0.1, -0.3, 0.5]  # the scanner's frame: anywhere, any orientation [m]


def _truth() -> np.ndarray:
    return SHOE.marker_positions @ SCANNER[:3, :3].T + SCANNER[:3, 3]


def write_scan(path: Path, balls: int = 4) -> Path:
    parts = [SHOE.to_trimesh()]
    for centre in SHOE.marker_positions[:balls]:
        ball = trimesh.creation.icosphere(subdivisions=3, radius=0.007)
        ball.apply_translation(centre)
        parts.append(ball)
    scan = trimesh.util.concatenate(parts)
    scan.apply_transform(SCANNER)
    scan.apply_scale(1e3)  # millimetres
    scan.export(path)
    return path


@pytest.fixture(scope="module")
def scan(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_scan(tmp_path_factory.mktemp("scan") / "shoe_r.ply")


def test_finds_and_labels_the_balls_and_writes_the_shoe(scan: Path, tmp_path: Path,
                                                        capsys) -> None:
    session = tmp_path / "s.yaml"
    assert main(["calibrate", "shoe", str(scan), "--session", str(session), "--yes"]) == 0
    out = capsys.readouterr().out
    assert len(re.findall(r"ball #\d: centre", out)) == 4
    sidecar = yaml.safe_load(scan.with_name(scan.name + ".markers.yaml").read_text())
    # every centre found within 0.01 mm of the true ball centre, under its own label (the
    # labels come from positions alone: HEEL farthest, PP2 farthest from HEEL, MTP1 medial)
    truth = _truth() * 1e3
    for i, label in enumerate(FOOT_MARKERS):
        assert np.linalg.norm(np.array(sidecar["markers"][label]) - truth[i]) < 0.01, label
    doc = read_session(session)
    assert doc["shoe"]["side"] == "right" and doc["shoe"]["centres_from"] == "spheres (14 mm)"
    shoes = session_shoes(doc)
    # the shoe frame found from the scan: the same shoe as the default one, so the same marker
    # geometry (distances between markers) and the same marker heights above the sole
    got = shoes["right"].marker_positions
    want = SHOE.marker_positions
    np.testing.assert_allclose(np.linalg.norm(got[:, None] - got[None], axis=2),
                               np.linalg.norm(want[:, None] - want[None], axis=2), atol=1e-5)
    np.testing.assert_allclose(got[:, 2], want[:, 2], atol=5e-4)
    assert shoes["left"].leg == "left"  # the mirror image


def test_checked_against_a_static_pose_and_used_by_the_ground_calibration(
    scan: Path, tmp_path: Path, capsys
) -> None:
    session = tmp_path / "s.yaml"
    level = write_pose(tmp_path / "level.c3d", pose_frames(0.0, seed=1))
    tilted = write_pose(tmp_path / "tilted.c3d", pose_frames(10.0, seed=2))
    assert main(["calibrate", "shoe", str(scan), "--session", str(session), "--yes",
                 "--markers", f"c3d:{level}"]) == 0
    # the live markers are the same shoe with 0.3 mm capture noise: a residual well below 1 mm
    m = re.search(r"rigid-fit residual (\d+\.\d+) mm \(allowed <= 5 mm\)", capsys.readouterr().out)
    assert m and float(m.group(1)) < 1.0
    assert read_session(session)["shoe"]["pose_check"]["residual_mm"] < 1.0
    assert main(["calibrate", "ground", "--markers", f"c3d:{level}", "--markers",
                 f"c3d:{tilted}", "--session", str(session)]) == 0
    assert read_session(session)["ground"]["shoe"].startswith("session shoe ")


def test_a_pose_that_does_not_fit_the_scan_is_refused(scan: Path, tmp_path: Path,
                                                      capsys) -> None:
    frames = pose_frames(0.0, seed=3).reshape(-1, NUM_MARKERS, 3)
    i, j = MARKER_LABELS.index("RMTP1"), MARKER_LABELS.index("RMTP5")
    frames[:, [i, j]] = frames[:, [j, i]]  # swapped labels on the live right shoe
    pose = write_pose(tmp_path / "swapped.c3d", frames.reshape(-1, MARKER_PORT_SIZE))
    session = tmp_path / "s.yaml"
    sidecar = scan.with_name(scan.name + ".markers.yaml")
    sidecar.unlink(missing_ok=True)
    assert main(["calibrate", "shoe", str(scan), "--session", str(session), "--yes",
                 "--markers", f"c3d:{pose}"]) == 2
    err = capsys.readouterr().err
    assert re.search(r"the scan's markers do not fit the live right shoe markers: rigid-fit "
                     r"residual 19\.\d mm \(allowed <= 5\.0 mm\).*nothing written", err), err
    assert not session.exists() and not sidecar.exists()


def test_three_balls_need_labels_and_a_csv_gives_the_centres(tmp_path: Path, capsys) -> None:
    three = write_scan(tmp_path / "three.ply", balls=3)
    session = tmp_path / "s.yaml"
    assert main(["calibrate", "shoe", str(three), "--session", str(session), "--yes"]) == 2
    assert "found 3 marker balls of 14 mm, need 4 to label them by position" in (
        capsys.readouterr().err)
    # named in the printed order; but without a HEEL ball the scan has no forward axis
    assert main(["calibrate", "shoe", str(three), "--session", str(session),
                 "--labels", "MTP1,MTP5,PP2"]) == 2
    assert "three.ply.markers.yaml: frame: 'scan' needs the HEEL and PP2 markers" in (
        capsys.readouterr().err)
    assert not session.exists()
    csv = tmp_path / "centres.csv"
    truth = _truth() * 1e3
    csv.write_text("label,x,y,z\n" + "".join(
        f"{lab},{x},{y},{z}\n" for lab, (x, y, z) in zip(FOOT_MARKERS, truth, strict=True)))
    assert main(["calibrate", "shoe", str(three), "--session", str(session),
                 "--centres", str(csv)]) == 0
    assert read_session(session)["shoe"]["centres_from"] == f"csv {csv}"
    csv.write_text("label,x,y,z\nTOE,1,2,3\n")
    assert main(["calibrate", "shoe", str(three), "--session", str(session),
                 "--centres", str(csv)]) == 2
    assert "row 2: got ['TOE', '1', '2', '3'], must be label,x,y,z" in capsys.readouterr().err
