"""The differentiating filter that turns poses into the motion an IMU measures, and the analytic
walk it is tested on."""

from __future__ import annotations

import numpy as np
import pytest

from systems.clearance_estimator import anterior_sole_hull
from systems.clearance_profile import swing_profile_features
from systems.imu.analytic_walk import AnalyticWalk, AnalyticWalkParams
from systems.imu.kinematics import IMU_SIZE, KINEMATICS_SIZE, trajectory_from_poses
from systems.imu.sensor_kernel import KIN_SIZE, OUT_SIZE
from tests.systems.imu.synthetic import shoe


def _walk_poses(rate: float = 200.0):
    walk = AnalyticWalk(AnalyticWalkParams(), strides=4, seed=1)
    t = np.arange(0.0, walk.duration_s, 1.0 / rate)
    return t, walk.trajectory(t)


def _errors(estimate, exact, t):
    known = np.isfinite(estimate.position[:, 0])
    idx = np.searchsorted(t, estimate.t[known] - 1e-9)
    return {name: getattr(estimate, name)[known] - getattr(exact, name)[idx]
            for name in ("position", "velocity", "acceleration", "omega", "alpha")}


def test_layouts_agree_between_the_kernel_and_the_python_side() -> None:
    assert (KIN_SIZE, OUT_SIZE) == (KINEMATICS_SIZE, IMU_SIZE)


def test_exact_poses_give_back_their_derivatives() -> None:
    # interpolating splines through exact 200 Hz poses of a smooth walk: velocities to
    # 0.2 mm/s and accelerations to a few mm/s^2 RMS (the quintic's own error)
    t, exact = _walk_poses()
    err = _errors(trajectory_from_poses(t, exact.rotation, exact.position, rate_hz=200.0,
                                        cutoff_hz=None), exact, t)
    assert np.abs(err["position"]).max() < 1e-9
    assert np.abs(err["velocity"]).max() < 2e-4
    assert np.sqrt(np.mean(err["acceleration"] ** 2)) < 0.01
    assert np.sqrt(np.mean(err["omega"] ** 2)) < 2e-3


def test_the_low_pass_keeps_a_foot_s_motion() -> None:
    # a 10 Hz zero-lag low-pass (the default for marker data) moves a walking foot by under
    # 1 mm and its acceleration by a few tenths of a m/s^2 RMS, and leaves MTC within 0.5 mm
    t, exact = _walk_poses()
    smooth = trajectory_from_poses(t, exact.rotation, exact.position, rate_hz=200.0,
                                   cutoff_hz=10.0)
    err = _errors(smooth, exact, t)
    assert np.abs(err["position"]).max() < 1e-3
    assert np.sqrt(np.mean(err["acceleration"] ** 2)) < 0.3
    hull = anterior_sole_hull(shoe().anterior_sole_points)
    normal = np.array([0.0, 0.0, 1.0])
    c_exact = exact.clearance(hull, normal, 0.0)
    c_smooth = smooth.clearance(hull, normal, 0.0)
    walk = AnalyticWalk(AnalyticWalkParams(), strides=4, seed=1)
    for to, hs in zip(walk.toe_off_s[1:-1], walk.heel_strike_s[1:-1], strict=True):
        sel = (t >= to) & (t <= hs) & np.isfinite(c_smooth)
        s = (t[sel] - to) / (hs - to)
        a = swing_profile_features(s, c_exact[sel]).mtc_m
        b = swing_profile_features(s, c_smooth[sel]).mtc_m
        assert abs(a - b) < 5e-4


def test_gaps_are_bridged_when_short_and_split_the_poses_when_long() -> None:
    t, exact = _walk_poses(100.0)
    rot, pos = exact.rotation.copy(), exact.position.copy()
    rot[100:103], pos[100:103] = np.nan, np.nan  # 30 ms: bridged
    rot[300:340], pos[300:340] = np.nan, np.nan  # 0.4 s: split
    out = trajectory_from_poses(t, rot, pos, rate_hz=100.0, cutoff_hz=None)
    assert np.isfinite(out.position[95:110]).all()
    assert np.isnan(out.position[300:340]).all()
    assert np.isfinite(out.position[200:290]).all() and np.isfinite(out.position[350:400]).all()


def test_bad_pose_series_are_refused() -> None:
    t, exact = _walk_poses(100.0)
    with pytest.raises(ValueError, match="uniformly"):
        trajectory_from_poses(t ** 1.01, exact.rotation, exact.position, rate_hz=100.0)
    with pytest.raises(ValueError, match="cutoff_hz"):
        trajectory_from_poses(t, exact.rotation, exact.position, rate_hz=100.0, cutoff_hz=60.0)


def test_analytic_walk_is_a_plausible_swing() -> None:
    # the template's swing: MTC 8-20 mm at 40-65 % of swing (Winter 1992; Moosabhoy & Gard
    # 2006), MX1 above it early, the foot still and flat in every foot flat
    walk = AnalyticWalk(AnalyticWalkParams(), strides=6, seed=2)
    t = np.arange(0.0, walk.duration_s, 0.005)
    traj = walk.trajectory(t)
    hull = anterior_sole_hull(shoe().anterior_sole_points)
    c = traj.clearance(hull, np.array([0.0, 0.0, 1.0]), 0.0)
    for to, hs in zip(walk.toe_off_s, walk.heel_strike_s, strict=True):
        sel = (t >= to) & (t <= hs)
        f = swing_profile_features((t[sel] - to) / (hs - to), c[sel])
        assert 0.008 < f.mtc_m < 0.02 and 0.4 < f.mtc_at < 0.65
        assert f.mx1_m > f.mtc_m + 0.01
    first = t < 0.19  # the first foot flat (0.2 s)
    assert np.abs(traj.velocity[first]).max() == 0.0 and np.abs(c[first]).max() < 1e-12
