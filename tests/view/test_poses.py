"""The view's poses from a log's markers: shoe fit, clearance, hip/knee/ankle (fesdiagram/view)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from fesdiagram.logs import load
from fesdiagram.view.poses import knee_centres, walk_poses
from fesdiagram.view.recording import leg_angles
from fesdiagram.view.setup import setup_from_log
from systems.markers import LEGS, foot_marker_indices, marker_slice
from systems.plant.leg_geometry import BELL_MEDIAL, IAD_FRACTION


def test_clearance_of_the_fitted_shoe_is_the_estimators(sloped_log: Path) -> None:
    log = load(sloped_log)
    setup = setup_from_log(log)
    # The slope of the scenario: the belt plane's normal is (-sin 5 deg, 0, cos 5 deg).
    assert setup.plane.normal == pytest.approx([-np.sin(np.radians(5)), 0, np.cos(np.radians(5))])
    poses = walk_poses(log["markers"], setup, leg_angles(log))
    for leg in LEGS:
        valid = log[f"{leg}/clearance_valid"] == 1
        assert valid.mean() > 0.95  # no occlusion in this scenario
        # Same rigid fit, same anterior sole points, same plane as the ClearanceEstimator: the
        # lowest sole point's height is the logged clearance to rounding.
        np.testing.assert_allclose(
            poses[leg].clearance_m[valid], log[f"{leg}/clearance_m"][valid], atol=1e-9
        )


def test_the_walkers_chain_puts_the_hips_where_the_walker_has_them(sloped_log: Path) -> None:
    log = load(sloped_log)
    setup = setup_from_log(log)
    poses = walk_poses(log["markers"], setup, leg_angles(log))
    height = float(yaml.safe_load(log.participant_yaml)["height_m"])
    for leg, sign in (("left", 1.0), ("right", -1.0)):
        hip = poses[leg].hip
        # The walker's hip joint centres sit at x = 0 of the lab (the treadmill keeps the
        # person in place; the belt moves), up to the 0.5 mm marker noise turned by the shoe
        # fit through the 0.9 m leg (a few mm). Bell's rule on the level ASIS markers would
        # put them 14 mm back: it does not see the pelvis tilt.
        assert np.median(np.abs(hip[:, 0])) < 0.003
        assert np.max(np.abs(hip[:, 0])) < 0.015
        # ... and at y = +-(0.5 - 0.14) IAD, IAD = 0.14 H (Bell's medial offset).
        half = (0.5 - BELL_MEDIAL) * IAD_FRACTION * height
        assert np.median(hip[:, 1]) == pytest.approx(sign * half, abs=0.003)
        # Segment lengths are the participant's: |hip - knee| = thigh, |knee - ankle| = shank.
        np.testing.assert_allclose(
            np.linalg.norm(hip - poses[leg].knee, axis=1), setup.thigh_m, atol=1e-9
        )
        np.testing.assert_allclose(
            np.linalg.norm(poses[leg].knee - poses[leg].ankle, axis=1), setup.shank_m, atol=1e-9
        )


def test_inverse_kinematics_finds_a_known_knee() -> None:
    # A leg drawn from angles: thigh 30 deg forward of the vertical, knee flexed 50 deg.
    thigh, shank = 0.44, 0.45
    a_t, a_s = np.radians(30.0), np.radians(30.0 - 50.0)
    hip = np.array([[0.1, 0.09, 0.9]])
    knee = hip + thigh * np.array([[np.sin(a_t), 0.0, -np.cos(a_t)]])
    ankle = knee + shank * np.array([[np.sin(a_s), 0.0, -np.cos(a_s)]])
    np.testing.assert_allclose(knee_centres(hip, ankle, thigh, shank), knee, atol=1e-12)
    # Too far apart for the leg: a straight leg along the hip-ankle line, the thigh's share.
    far = hip + np.array([[0.0, 0.0, -1.2]])
    np.testing.assert_allclose(
        knee_centres(hip, far, thigh, shank), hip + [[0.0, 0.0, -thigh]], atol=1e-9
    )


def test_occluded_shoe_markers(sloped_log: Path) -> None:
    log = load(sloped_log)
    setup = setup_from_log(log)
    markers = np.array(log["markers"][:50], dtype=float)
    full = walk_poses(markers, setup)["right"]
    idx = foot_marker_indices("right")
    one = markers.copy()
    one[:, 3 * idx[1] : 3 * idx[1] + 3] = np.nan  # MTP5 occluded: three markers remain
    fit3 = walk_poses(one, setup)["right"]
    assert fit3.shoe_ok.all()
    # Three noisy markers give nearly the same pose (0.5 mm noise on each coordinate).
    assert np.max(np.abs(fit3.translation - full.translation)) < 0.01
    two = one.copy()
    two[:, 3 * idx[0] : 3 * idx[0] + 3] = np.nan  # and MTP1: heel and toe only
    fit2 = walk_poses(two, setup)["right"]
    assert not fit2.shoe_ok.any()
    assert np.isnan(fit2.clearance_m).all()
    # The leg is still drawn: the ankle from the lateral-malleolus marker (the walker's sits on
    # the ankle joint centre in the sagittal plane, 4 cm lateral), as the fitted one to the
    # markers' noise (0.5 mm per coordinate)
    assert fit2.leg_ok.all()
    assert np.max(np.linalg.norm(fit2.ankle - full.ankle, axis=1)) < 0.003
    # without it, from the heel marker (the default shoe's offset), within 3 cm of the fitted
    three = two.copy()
    three[:, marker_slice("RANK")] = np.nan
    fit1 = walk_poses(three, setup)["right"]
    assert fit1.leg_ok.all()
    assert np.max(np.linalg.norm(fit1.ankle - full.ankle, axis=1)) < 0.03
    # a toe-and-ankle marker set (no heel): the leg is drawn from the ankle marker
    toe_ankle = two.copy()
    toe_ankle[:, 3 * idx[3] : 3 * idx[3] + 3] = np.nan  # HEEL
    fit_ta = walk_poses(toe_ankle, setup)["right"]
    assert fit_ta.leg_ok.all() and not fit_ta.shoe_ok.any()
    np.testing.assert_array_equal(fit_ta.ankle, fit2.ankle)
