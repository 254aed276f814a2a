"""A live run's foot-worn IMU at start: its stream's first sample and the static pose.

With ``fesdiagram run --imu lsl:NAME`` the runner starts the IMU client after the marker client
(``fesdiagram/runs/realtime/runner.py``) and, before the Simulator starts, records
:data:`STATIC_POSE_S` of samples while the participant stands still (the session's static pose,
``docs/imu.md``, "Calibration"): the IMU clearance estimators start from the filter those
samples leave (the gyroscope's bias and the tilt learnt at rest) and from the samples after
them up to the run's first step (:func:`bridge_samples`: the same grid, so the estimators see
every sample from the pose on and a participant who stands until the run starts never
re-anchors; when that stretch is not in the client's buffer, an unseen step into walking, and
the first walking stance re-anchors). A pose that was not still (the feet turned faster than
:data:`STILL_GYRO_RAD_S` on average, or the accelerometer's norm spread more than
:data:`STILL_ACCEL_SD_M_S2`) is not used: the estimators then start at the first stance, which
is noted in the run's status (the first strides' clearance is then less accurate).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from fesdiagram.errors import UserInputError
from systems.imu.kinematics import UNSEEN_S
from systems.markers import LEGS

STATIC_POSE_S = 2.0
"""The static pose recorded before a live run [s] (2-5 s, ``docs/imu.md``)."""
STILL_GYRO_RAD_S = 0.1
"""Largest mean angular speed of a still foot [rad/s] (a swinging foot turns at 2-10)."""
STILL_ACCEL_SD_M_S2 = 0.3
"""Largest SD of a still foot's specific-force norm [m/s^2] (sensor noise is 0.02)."""
FIRST_SAMPLE_TIMEOUT_S = 5.0
RECORD_LATENCY_S = 0.05
"""How long a recorded grid point waits for the samples around it [s] (off the control loop:
generous)."""
MAX_MISSING_SHARE = 0.05
"""The largest share of unknown points a static pose may have (lost samples)."""
MAX_BRIDGE_S = 1.5
"""The longest stretch from the static pose to the run's first step given to the estimators
[s]: within what the IMU client keeps (2 s, ``systems/mocap/lsl_imu.py``); a longer one is the
unseen step."""


@dataclass(frozen=True)
class StaticPose:
    """A static pose on the estimators' grid: its samples (S, 12) and the grid index of the
    first (point ``n`` at ``n / rate_hz`` s of ``time.monotonic()``, the live source's grid)."""

    samples: np.ndarray
    first_index: int
    rate_hz: float

    @property
    def end_index(self) -> int:
        """The grid index after the pose's last sample."""
        return self.first_index + len(self.samples)


def start_imu(client: Any) -> None:
    """Start the IMU client and wait for its first sample (``UserInputError`` otherwise)."""
    try:
        client.start()
    except (OSError, RuntimeError, ValueError, TimeoutError) as exc:
        raise UserInputError(f"imu: cannot start the IMU client: {exc}") from None
    if not client.wait_for_frame(FIRST_SAMPLE_TIMEOUT_S):
        raise UserInputError(
            f"imu: no sample within {FIRST_SAMPLE_TIMEOUT_S:g} s; is the IMU stream running?")


def record_grid(client: Any, rate_hz: float, seconds: float, *,
                latency_s: float = RECORD_LATENCY_S) -> np.ndarray:
    """``seconds`` of the stream from now, on the grid of ``rate_hz`` (S, 12): each grid point
    the client's value at its time (``LslImuClient.resample``: linear between the samples
    around it by their LSL time stamps, NaN in a gap), asked for every 0.1 s once
    ``latency_s`` has passed (the samples after it have arrived)."""
    return _record(client, rate_hz, seconds, latency_s).samples


def _record(client: Any, rate_hz: float, seconds: float, latency_s: float) -> StaticPose:
    """:func:`record_grid` with the grid index of its first point."""
    n = int(round(seconds * rate_hz))
    first = math.floor(time.monotonic() * rate_hz) + 1
    rows: list[np.ndarray] = []
    done = 0
    while done < n:
        time.sleep(0.1)
        due = min(n, math.floor((time.monotonic() - latency_s) * rate_hz) - first + 1)
        if due > done:
            times = (first + np.arange(done, due)) / rate_hz
            rows.append(client.resample(times)[0])
            done = due
    return StaticPose(np.vstack(rows) if rows else np.empty((0, 12)), first, rate_hz)


def record_static_pose(client: Any, rate_hz: float, seconds: float = STATIC_POSE_S
                       ) -> StaticPose:
    """``seconds`` of the stream on the estimator's grid at ``rate_hz`` (:func:`record_grid`,
    with where on the grid it starts); ``UserInputError`` when more than
    :data:`MAX_MISSING_SHARE` of its points are unknown."""
    pose = _record(client, rate_hz, seconds, RECORD_LATENCY_S)
    samples = pose.samples
    known = int(np.isfinite(samples).all(axis=1).sum())
    if known < (1.0 - MAX_MISSING_SHARE) * len(samples):
        raise UserInputError(f"imu: only {known} of {len(samples)} samples in the static pose "
                             f"({seconds:g} s at {rate_hz:g} Hz); is the IMU streaming?")
    return pose


def bridge_samples(client: Any, pose: StaticPose, first_step_index: int) -> np.ndarray | None:
    """The grid points from the end of ``pose`` up to the run's first step's window, which
    starts at grid index ``first_step_index`` (S, 12; NaN where the stream had a gap), or None
    when there are none or more than :data:`MAX_BRIDGE_S` of them (the unseen step then)."""
    n = first_step_index - pose.end_index
    if n <= 0 or n > MAX_BRIDGE_S * pose.rate_hz:
        return None
    return np.asarray(client.resample((pose.end_index + np.arange(n)) / pose.rate_hz)[0],
                      dtype=float)


def static_prelude(samples: np.ndarray, rate_hz: float, bridge: np.ndarray | None = None
                   ) -> tuple[np.ndarray | None, str]:
    """The estimators' prelude (2, S', 6) from a static pose's samples (S, 12) on the
    estimators' grid at ``rate_hz``: the pose, then ``bridge`` (the samples after it up to the
    run's first step, :func:`bridge_samples`) or, None, the unseen step into walking (NaN for
    ``UNSEEN_S``); None when the feet were not still; and a note."""
    feet = samples.reshape(len(samples), len(LEGS), 6)
    gyro = float(np.nanmean(np.linalg.norm(feet[:, :, 3:], axis=2)))
    spread = float(np.nanstd(np.linalg.norm(feet[:, :, :3], axis=2), axis=0).max())
    if gyro > STILL_GYRO_RAD_S or spread > STILL_ACCEL_SD_M_S2:
        return None, (f"imu: static pose not still (mean angular speed {gyro:.2f} rad/s, "
                      f"force spread {spread:.2f} m/s^2): the estimators start at the first "
                      "stance")
    per_tick = max(1, int(round(rate_hz * 0.01)))
    if bridge is None:
        tail = np.full((per_tick * int(round(UNSEEN_S * 100.0)), len(LEGS), 6), np.nan)
        then = "then an unseen step"
    else:
        tail = np.asarray(bridge, dtype=float).reshape(len(bridge), len(LEGS), 6)
        then = f"then {len(bridge) / rate_hz:.2f} s up to the first step, seen"
    rows = np.concatenate([feet, tail])
    rows = rows[len(rows) % per_tick:]  # whole ticks only (the oldest pose samples cut)
    prelude = np.ascontiguousarray(rows.transpose(1, 0, 2))
    return prelude, (f"imu: static pose of {len(samples) / rate_hz:.1f} s at {rate_hz:g} Hz "
                     f"(mean angular speed {gyro:.3f} rad/s), {then}: the estimators start "
                     "from it")


def apply_prelude(controller: Any, root: Any, prelude: np.ndarray) -> None:
    """Start each leg's IMU estimator in the run's context ``root`` from ``prelude``."""
    for i, leg in enumerate(LEGS):
        estimator = controller.GetSubsystemByName(f"imu_clearance_{leg}")
        estimator.set_prelude(estimator.GetMyMutableContextFromRoot(root), prelude[i][None])
