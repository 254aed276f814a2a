"""A synthetic IMU from a recording's shoe markers, read back by the IMU estimator, against the
marker estimator on the same recording (the real Qualisys walk of tests/data)."""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest

from systems.clearance_estimator import ClearanceEstimator
from systems.imu.agreement import agreement, swings
from systems.imu.calibration import calibrate_mount
from systems.imu.clearance_estimator import ImuClearanceEstimator
from systems.imu.from_markers import imu_from_markers, sample_times, shoe_poses
from systems.imu.spec import MTW_AWINDA, SensorMount
from systems.markers import as_matrix, foot_marker_indices
from systems.mocap.c3d_recording import read_c3d
from systems.shoe_calibration import calibrate_session

QUALISYS = Path(__file__).resolve().parents[2] / "data" / "c3d-qualisys-fm1fm5" / "Qualisys.c3d"


@lru_cache(maxsize=1)
def _recording():
    recording = read_c3d(QUALISYS)
    return recording, calibrate_session(recording)


def test_shoe_poses_are_the_shoe_s_registration() -> None:
    recording, cal = _recording()
    shoe = cal.shoe("right")
    rot, pos, residual = shoe_poses(recording.markers, shoe, "right")
    frame = 150
    foot = as_matrix(recording.markers[frame])[list(foot_marker_indices("right"))]
    reg = shoe.register(foot)
    np.testing.assert_allclose(rot[frame], reg.rotation, atol=1e-9)
    np.testing.assert_allclose(pos[frame], reg.translation, atol=1e-9)
    assert residual[frame] == pytest.approx(reg.residual_m, abs=1e-9)


def test_sample_times_end_each_tick_at_the_tick() -> None:
    t, ticks = sample_times(-0.02, 0.05, 200.0)
    np.testing.assert_allclose(ticks, [-0.02, -0.01, 0.0, 0.01, 0.02, 0.03, 0.04, 0.05])
    np.testing.assert_allclose(t[1::2], ticks)
    np.testing.assert_allclose(t[0::2], ticks - 0.005)


def test_imu_path_follows_the_marker_clearance_on_a_real_walk() -> None:
    # the synthetic IMU of each foot (3 s of standing at its first foot flat, then the walk),
    # the mount calibrated from that standing and the walk's own steps: the IMU estimator
    # and the marker estimator agree on MTC within a few mm on the recording's two swings
    # after the standing (measured: -2.7 and -2.9 mm with this seed; the IMU's own noise and
    # the one or two strides the filter has to learn its biases in account for that,
    # benchmarks/imu_clearance.py has every recording and seed)
    recording, cal = _recording()
    grid = recording.resampled(0.01)
    parts = []
    for leg in ("left", "right"):
        shoe = cal.shoe(leg)
        mount = SensorMount.on_instep(shoe)
        _, pos, _ = shoe_poses(recording.markers, shoe, leg)
        frame = int(np.flatnonzero(cal.floor.flat_frames[leg] & np.isfinite(pos).all(1))[0])
        synth = imu_from_markers(recording.t, recording.markers, shoe, leg, mount, MTW_AWINDA,
                                 seed=1, standing=(frame, 3.0))
        t_flat = float(recording.t[frame])
        static = (synth.t >= t_flat - 2.5) & (synth.t < t_flat - 0.1)
        mount_cal = calibrate_mount(synth.imu[static], synth.imu[synth.t >= t_flat],
                                    mount.position_m, MTW_AWINDA.rate_hz).mount
        est = ImuClearanceEstimator(shoe, cal.floor.plane, leg, mount_cal, MTW_AWINDA)
        estimate, _ = est.run(synth.imu)
        first = int(round(-synth.tick_t[0] / 0.01))  # the tick at t = 0
        n = min(len(estimate) - first, len(grid.t))
        marker = ClearanceEstimator(shoe, cal.floor.plane, leg)
        reference = np.array([marker.estimate(m)[0] for m in grid.markers[:n]])
        events = recording.events[leg]
        parts.append(agreement(grid.t[:n], estimate[first:first + n, 0], reference,
                               swings(events.toe_off, events.heel_strike),
                               window=(t_flat, np.inf)))
    mtc = np.concatenate([p.differences_m for p in parts])
    assert len(mtc) >= 2
    assert np.abs(mtc).max() < 0.006
    assert all(p.valid_share > 0.9 for p in parts)
    assert all(p.swing_rmse_m < 0.008 for p in parts)
