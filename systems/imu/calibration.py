"""Where the IMU sits on the shoe, from the IMU itself: a static pose and a few steps
(``docs/imu.md``, "Calibration").

1. **Static pose** (the wearer stands still, the shoes flat on a level floor, 2-5 s): the mean
   specific force points up, so it gives the shoe's z axis in the sensor frame,
   ``z_s = mean(f) / |mean(f)|``; the mean angular velocity is the gyroscope's bias.
2. **A few steps** of straight walking: a foot turns mostly about its lateral axis (pitch), so
   the principal axis of the bias-corrected angular velocity in the moving phases, made
   orthogonal to ``z_s``, is the shoe's y axis; its sign makes the first turn after each stance
   toe-down (heel rise: a positive pitch rate about +y, y to the wearer's left). ``x_s = y_s x
   z_s``; the mount's rotation (sensor -> shoe) has rows ``x_s, y_s, z_s``.

The sensor's position on the shoe is not observable from a few seconds of IMU data; it is
measured (a ruler, or the shoe scan) and given.

What the two steps absorb or miss: the accelerometer's bias across gravity reads as a tilt of
the mount (``b / G`` rad: 20 mg is 1.1 deg), which keeps the filter consistent in every foot
flat (``docs/imu.md`` quantifies what is left in swing); the foot's swing axis is not exactly
the shoe's y axis (the ankle and MTP axes are oblique), which turns the mount in yaw by a few
degrees, a second-order effect on clearance.

Without steps (or for a sensor whose orientation on the shoe is known from its housing),
:func:`level_mount` applies step 1 alone to a given mount. With markers (the lab):
:func:`mount_from_angular_velocity` fits the rotation between the
sensor's and the shoe's angular velocities (the rigid fit of ``systems/rigid_fit.py`` on the
two sets of vectors), which needs no assumption about the gait.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from systems.imu.spec import GRAVITY_M_S2, SensorMount
from systems.rigid_fit import rigid_fit

STILL_RATE_RAD_S = 0.5
"""A sample belongs to a stance when the angular speed is below this [rad/s] (the estimator's
default gyroscope tolerance)."""
MOVING_RATE_RAD_S = 1.0
"""Samples faster than this [rad/s] build the swing axis."""
FIRST_TURN_S = 0.15
"""How long after a stance the first turn's direction is read [s]."""


@dataclass(frozen=True)
class MountCalibration:
    """A calibrated mount and how well the data supported it.

    Attributes:
        mount: the sensor's pose on the shoe (position as given).
        gyro_bias_rad_s: (3,) the gyroscope's bias from the static pose [rad/s].
        static_tilt_sd_deg: the spread of the static pose's specific-force direction [deg]
            (a still pose reads under 0.1 deg; a pose that moved reads more).
        planarity: share of the moving phases' angular-velocity variance about the swing axis
            (1 = every turn about one axis; straight walking reads 0.8-0.95).
        steps: turns after a stance used for the axis's sign.
    """

    mount: SensorMount
    gyro_bias_rad_s: np.ndarray
    static_tilt_sd_deg: float
    planarity: float
    steps: int


def calibrate_mount(
    static_imu: np.ndarray,
    walking_imu: np.ndarray,
    position_m: tuple[float, float, float],
    rate_hz: float,
) -> MountCalibration:
    """The mount from a static pose ``static_imu`` (S, 6) and a few steps ``walking_imu``
    (W, 6) of ``[f, w]`` samples at ``rate_hz`` (module docstring); NaN rows are skipped.
    Raises ``ValueError`` naming what the data lacks."""
    static = np.asarray(static_imu, dtype=float)
    static = static[np.isfinite(static).all(axis=1)]
    if len(static) < int(0.5 * rate_hz):
        raise ValueError(
            f"static_imu: got {len(static)} samples, need at least 0.5 s ({int(0.5 * rate_hz)})"
        )
    f_mean = static[:, :3].mean(axis=0)
    if abs(np.linalg.norm(f_mean) - GRAVITY_M_S2) > 0.05 * GRAVITY_M_S2:
        raise ValueError(
            f"static_imu: the mean specific force is {np.linalg.norm(f_mean):.2f} m/s^2, not "
            f"gravity ({GRAVITY_M_S2} m/s^2 within 5 %): the sensor was not still, or reads "
            "in other units"
        )
    z_s = f_mean / np.linalg.norm(f_mean)
    unit = static[:, :3] / np.linalg.norm(static[:, :3], axis=1, keepdims=True)
    tilt_sd = float(np.degrees(np.sqrt(np.mean(np.sum((unit - z_s) ** 2, axis=1)))))
    bias = static[:, 3:].mean(axis=0)
    walk = np.asarray(walking_imu, dtype=float)
    known = np.isfinite(walk).all(axis=1)
    w = walk[:, 3:] - bias
    speed = np.linalg.norm(w, axis=1)
    moving = known & (speed > MOVING_RATE_RAD_S)
    if moving.sum() < int(0.5 * rate_hz):
        raise ValueError(
            f"walking_imu: got {int(moving.sum())} samples turning faster than "
            f"{MOVING_RATE_RAD_S} rad/s, need at least 0.5 s of swing (a few steps)"
        )
    wm = w[moving] - np.outer(w[moving] @ z_s, z_s)
    _, sv, vt = np.linalg.svd(wm, full_matrices=False)
    y_s = vt[0] - (vt[0] @ z_s) * z_s
    y_s /= np.linalg.norm(y_s)
    planarity = float(sv[0] ** 2 / np.sum(sv**2))
    # sign: the first turn after each stance is toe-down, a positive rate about +y
    still = known & (speed < STILL_RATE_RAD_S)
    ends = np.flatnonzero(still[:-1] & ~still[1:]) + 1
    span = max(1, int(round(FIRST_TURN_S * rate_hz)))
    votes = [float(np.nanmean(w[e:e + span] @ y_s)) for e in ends if e + span <= len(w)]
    if not votes:
        raise ValueError("walking_imu: no stance followed by a turn; walk a few steps")
    if np.median(votes) < 0.0:
        y_s = -y_s
    x_s = np.cross(y_s, z_s)
    rotation = np.vstack([x_s, y_s, z_s])  # rows: shoe axes in sensor coordinates
    return MountCalibration(
        SensorMount(tuple(position_m), tuple(rotation.ravel())), bias, tilt_sd, planarity,
        len(votes),
    )


def level_mount(static_imu: np.ndarray, mount: SensorMount) -> SensorMount:
    """``mount`` turned by the smallest rotation that puts its shoe z axis along the static
    pose's mean specific force (step 1 alone; the heading stays the given mount's): for a
    sensor whose orientation on the shoe is known from its housing, or when there are no steps
    to calibrate from. NaN rows are skipped."""
    static = np.asarray(static_imu, dtype=float)
    static = static[np.isfinite(static).all(axis=1)]
    if not len(static):
        raise ValueError("static_imu: no samples")
    up = static[:, :3].mean(axis=0)
    up /= np.linalg.norm(up)
    rotation = mount.rotation_matrix  # rows: shoe axes in sensor coordinates
    z = rotation[2]
    axis = np.cross(z, up)
    s, c = np.linalg.norm(axis), float(z @ up)
    if s < 1e-12:
        return mount
    k = axis / s
    angle = np.arctan2(s, c)
    turn = np.cos(angle) * np.eye(3) + np.sin(angle) * np.array(
        [[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]]) + (1 - np.cos(angle)) * np.outer(
        k, k)
    # the shoe axes, seen in the sensor frame, turned together: z onto up
    return SensorMount(mount.position_m, tuple((rotation @ turn.T).ravel()))


def mount_from_angular_velocity(
    sensor_rate: np.ndarray, shoe_rate: np.ndarray, position_m: tuple[float, float, float]
) -> tuple[SensorMount, float]:
    """The mount whose rotation best maps the sensor's angular velocities (N, 3) [rad/s,
    sensor frame, bias removed] onto the shoe's (N, 3) [rad/s, shoe frame, from the markers'
    rigid fits], time-aligned: ``w_shoe = M w_sensor`` by the least-squares rigid fit of
    ``systems/rigid_fit.py`` (the vectors and their negatives, so the fit's translation is
    zero). Returns the mount and the RMS residual [rad/s]. NaN rows are skipped; needs turns
    about at least two axes (a walk has them)."""
    a = np.asarray(sensor_rate, dtype=float)
    b = np.asarray(shoe_rate, dtype=float)
    ok = np.isfinite(a).all(axis=1) & np.isfinite(b).all(axis=1)
    if ok.sum() < 10:
        raise ValueError(f"rates: got {int(ok.sum())} paired samples, need at least 10")
    rotation, _, rms = rigid_fit(np.vstack([a[ok], -a[ok]]), np.vstack([b[ok], -b[ok]]))
    return SensorMount(tuple(position_m), tuple(rotation.ravel())), rms
