"""The shoe's rigid-body motion, what an IMU on it reads, and how to get that motion from poses.

A **shoe trajectory** (:class:`ShoeTrajectory`) is the shoe frame's pose and its exact time
derivatives, lab frame: rotation ``R`` (shoe -> lab), origin position ``o``, velocity,
acceleration ``a_o``, angular velocity ``omega`` and angular acceleration ``alpha``. An IMU at
``s`` (shoe frame) with axes ``M`` (sensor -> shoe, :class:`~systems.imu.spec.SensorMount`)
reads, with ``r = R s`` and gravity ``g = (0, 0, -G)``::

    a_s   = a_o + alpha x r + omega x (omega x r)            [m/s^2]  (rigid body)
    f     = (R M)^T (a_s - g)                                [m/s^2]  specific force
    w     = (R M)^T omega                                    [rad/s]  angular velocity

(:func:`ideal_imu`, the reference; the sensor block computes the same per sample in its
compiled kernel, ``systems/imu/sensor_kernel.py``).

**One sample on a port** (``shoe_kinematics``, :data:`KINEMATICS_SIZE` = 18 values):
``[R row-major (9), omega (3), alpha (3), a_o (3)]``, lab frame, SI units.

**From poses** (:func:`trajectory_from_poses`): a pose series (a rigid fit per motion-capture
frame) has no derivatives, so they are made by a documented differentiating filter: each
contiguous run of poses is low-passed with a zero-lag Butterworth filter (2nd order, run
forwards and backwards: 4th order, no phase lag) at ``cutoff_hz``, the positions are
interpolated with a quintic spline (continuous acceleration) and the rotations with a cubic
rotation spline (``scipy.spatial.transform.RotationSpline``, continuous angular acceleration),
whose derivatives give the velocities and accelerations at the IMU's sample times. Offline and
acausal on purpose: it makes the *motion* the sensor then measures; the estimator that reads
the sensor is causal.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import make_interp_spline
from scipy.signal import butter, filtfilt
from scipy.spatial.transform import Rotation, RotationSpline

from systems.imu.spec import GRAVITY_M_S2, SensorMount

KIN_R, KIN_OMEGA, KIN_ALPHA, KIN_ACCEL = 0, 9, 12, 15
"""Offsets of one kinematics sample (module docstring)."""
KINEMATICS_SIZE = 18
"""Values per kinematics sample."""
IMU_SIZE = 6
"""Values per IMU sample: specific force (3) [m/s^2], angular velocity (3) [rad/s], sensor
frame."""


@dataclass(frozen=True)
class ShoeTrajectory:
    """The shoe frame's motion at times ``t`` (module docstring); NaN rows where unknown.

    Attributes:
        t: (N,) sample times [s].
        rotation: (N, 3, 3) shoe -> lab.
        position: (N, 3) the shoe-frame origin [m].
        velocity: (N, 3) [m/s]; acceleration: (N, 3) [m/s^2] (of the origin).
        omega: (N, 3) angular velocity [rad/s]; alpha: (N, 3) angular acceleration [rad/s^2],
            both in the lab frame.
    """

    t: np.ndarray
    rotation: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    omega: np.ndarray
    alpha: np.ndarray

    def __post_init__(self) -> None:
        n = len(self.t)
        shapes = {
            "rotation": (n, 3, 3), "position": (n, 3), "velocity": (n, 3),
            "acceleration": (n, 3), "omega": (n, 3), "alpha": (n, 3),
        }
        for name, shape in shapes.items():
            if np.shape(getattr(self, name)) != shape:
                raise ValueError(f"{name}: got shape {np.shape(getattr(self, name))}, must be "
                                 f"{shape}")

    @property
    def known(self) -> np.ndarray:
        """(N,) bool: the samples whose motion is known (no NaN)."""
        return np.isfinite(self.port_rows()).all(axis=1)

    def port_rows(self) -> np.ndarray:
        """(N, 18) rows of the ``shoe_kinematics`` port (module docstring)."""
        n = len(self.t)
        rows = np.empty((n, KINEMATICS_SIZE))
        rows[:, KIN_R:KIN_OMEGA] = self.rotation.reshape(n, 9)
        rows[:, KIN_OMEGA:KIN_ALPHA] = self.omega
        rows[:, KIN_ALPHA:KIN_ACCEL] = self.alpha
        rows[:, KIN_ACCEL:] = self.acceleration
        return rows

    def points(self, shoe_points: np.ndarray) -> np.ndarray:
        """Lab positions (N, P, 3) of points given in the shoe frame (P, 3) [m]."""
        return np.einsum("nij,pj->npi", self.rotation, shoe_points) + self.position[:, None, :]

    def clearance(self, sole_points: np.ndarray, normal: np.ndarray, offset_m: float
                  ) -> np.ndarray:
        """(N,) shortest signed distance [m] of ``sole_points`` (shoe frame) to the plane
        ``normal . x = offset_m``: the true clearance of this motion."""
        m = np.einsum("nji,j->ni", self.rotation, normal)  # R^T n
        return (m @ np.asarray(sole_points).T).min(axis=1) + self.position @ normal - offset_m


def ideal_imu(
    trajectory: ShoeTrajectory, mount: SensorMount, gravity_m_s2: float = GRAVITY_M_S2
) -> np.ndarray:
    """(N, 6) error-free ``[f, w]`` of an IMU on ``mount`` (sensor frame; module docstring).
    The numpy reference of the compiled sensor kernel."""
    r = trajectory.rotation @ mount.position  # (N, 3) lab lever from the origin
    w, al = trajectory.omega, trajectory.alpha
    a_s = trajectory.acceleration + np.cross(al, r) + np.cross(w, np.cross(w, r))
    a_s = a_s + np.array([0.0, 0.0, gravity_m_s2])  # a - g, g = (0, 0, -G)
    sensor_to_lab = trajectory.rotation @ mount.rotation_matrix
    f = np.einsum("nji,nj->ni", sensor_to_lab, a_s)
    omega = np.einsum("nji,nj->ni", sensor_to_lab, w)
    return np.concatenate([f, omega], axis=1)


def _runs(valid: np.ndarray) -> list[tuple[int, int]]:
    """[start, stop) index ranges of the True runs of ``valid``."""
    edges = np.diff(np.concatenate([[0], valid.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True))


def _fill_gaps(values: np.ndarray, valid: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Linear interpolation of the rows of ``values`` across invalid samples inside a run."""
    out = values.copy()
    good = np.flatnonzero(valid)
    for j in range(values.shape[1]):
        out[:, j] = np.interp(t, t[good], values[good, j])
    return out


def trajectory_from_poses(
    t: np.ndarray,
    rotation: np.ndarray,
    position: np.ndarray,
    *,
    rate_hz: float,
    cutoff_hz: float | None = 10.0,
    max_gap_s: float = 0.05,
    min_run_s: float = 0.5,
    trim_s: float | None = None,
) -> ShoeTrajectory:
    """The shoe's motion at ``rate_hz`` from poses (module docstring, "From poses").

    ``t`` (N,) ascending sample times [s] (uniform); ``rotation`` (N, 3, 3) shoe -> lab and
    ``position`` (N, 3) [m] of the shoe-frame origin, NaN where the pose is unknown. Gaps up to
    ``max_gap_s`` are bridged (linear in the position and the rotation vector, before
    filtering); longer gaps split the poses into runs, and runs shorter than ``min_run_s`` are
    dropped. ``cutoff_hz``: the low-pass cutoff [Hz] (None: no filtering, for exact poses);
    ``trim_s``: what is cut at both ends of each run, where the filter and the spline are least
    accurate (default one cutoff period, 0 without a filter). Output samples at ``k / rate_hz``
    within ``[t[0], t[-1]]``; NaN outside the kept runs.

    Long: the documented filter's steps (bridge, split, low-pass, splines, trim) in the order
    the module docstring gives them, each a few lines.
    """
    t = np.asarray(t, dtype=float)
    rotation = np.asarray(rotation, dtype=float)
    position = np.asarray(position, dtype=float)
    n = len(t)
    if n < 2 or rotation.shape != (n, 3, 3) or position.shape != (n, 3):
        raise ValueError(
            f"poses: got t {t.shape}, rotation {rotation.shape}, position {position.shape}; "
            "need N >= 2 times, (N, 3, 3) rotations and (N, 3) positions"
        )
    step = float(np.median(np.diff(t)))
    if not (step > 0.0) or np.abs(np.diff(t) - step).max() > 1e-6 + 1e-3 * step:
        raise ValueError("t: the poses must be uniformly sampled, ascending")
    if cutoff_hz is not None and not (0.0 < cutoff_hz < 0.5 / step):
        raise ValueError(
            f"cutoff_hz: got {cutoff_hz!r}, must be in (0, {0.5 / step:g}) Hz (the poses' "
            "Nyquist frequency)"
        )
    if trim_s is None:
        trim_s = 0.0 if cutoff_hz is None else 1.0 / cutoff_hz
    valid = np.isfinite(rotation).all(axis=(1, 2)) & np.isfinite(position).all(axis=1)
    # bridge short gaps: a run is a stretch whose invalid gaps are all <= max_gap_s
    bridged = valid.copy()
    for start, stop in _runs(~valid):
        if 0 < start and stop < n and (stop - start + 1) * step <= max_gap_s + 1e-9:
            bridged[start:stop] = True
    t_out = np.arange(math.ceil(t[0] * rate_hz - 1e-9), math.floor(t[-1] * rate_hz + 1e-9) + 1
                      ) / rate_hz
    m = len(t_out)
    out = {name: np.full((m, 3), np.nan) for name in ("p", "v", "a", "w", "al")}
    rot_out = np.full((m, 3, 3), np.nan)
    order = 2
    b, a = butter(order, cutoff_hz * 2.0 * step) if cutoff_hz is not None else (None, None)
    for start, stop in _runs(bridged):
        if (stop - start) * step < max(min_run_s, 2 * trim_s + 4 * step):
            continue
        ts = t[start:stop]
        ok = valid[start:stop]
        rots = Rotation.from_matrix(np.where(ok[:, None, None], rotation[start:stop],
                                             np.eye(3)))
        # rotation vectors about the run's first valid orientation: continuous while the shoe
        # turns less than 180 deg from it (a foot turns well under that within a walk)
        ref = rots[int(np.flatnonzero(ok)[0])]
        rv = (ref.inv() * rots).as_rotvec()
        series = np.concatenate([position[start:stop], rv], axis=1)
        series = _fill_gaps(series, ok, ts)
        if b is not None:
            series = filtfilt(b, a, series, axis=0)
        keep = (t_out >= ts[0] + trim_s - 1e-9) & (t_out <= ts[-1] - trim_s + 1e-9)
        tk = t_out[keep]
        if len(tk) == 0:
            continue
        spline = make_interp_spline(ts, series[:, :3], k=5)
        out["p"][keep] = spline(tk)
        out["v"][keep] = spline(tk, 1)
        out["a"][keep] = spline(tk, 2)
        rspline = RotationSpline(ts, ref * Rotation.from_rotvec(series[:, 3:]))
        rk = rspline(tk).as_matrix()
        rot_out[keep] = rk
        # RotationSpline's rates are in the rotating (shoe) frame: to the lab frame with R
        out["w"][keep] = np.einsum("nij,nj->ni", rk, rspline(tk, 1))
        out["al"][keep] = np.einsum("nij,nj->ni", rk, rspline(tk, 2))
    return ShoeTrajectory(t_out, rot_out, out["p"], out["v"], out["a"], out["w"], out["al"])


STANDING_S: float = 3.0
"""A session's static pose before walking [s] (``docs/imu.md``, "Calibration": 2-5 s)."""
UNSEEN_S: float = 0.1
"""The step from the static pose into walking that the prelude does not show [s]: lost
samples, longer than the estimator bridges, so its first walking stance re-anchors."""


def standing_prelude(slope_deg: float, rate_hz: float, seconds: float = STANDING_S,
                     unseen_s: float = UNSEEN_S) -> np.ndarray:
    """Kinematics rows (S, 18) of a shoe standing flat on a belt at ``slope_deg`` [deg]
    (rising along +X, ``GroundPlane.from_slope``) for ``seconds``, carried by it at constant
    velocity (no acceleration, no rotation), then ``unseen_s`` of unknown motion (NaN):
    the static pose a simulated session starts with before its walker walks
    (``systems/plant/foot_kinematics.py``). Where the shoe stands does not matter: the
    first walking stance re-anchors the position and attitude, keeping the biases the
    filter learnt standing."""
    if not (math.isfinite(seconds) and 0.5 <= seconds <= 60.0):
        raise ValueError(f"seconds: got {seconds!r}, must be in [0.5, 60] s")
    a = math.radians(slope_deg)
    c, s = math.cos(a), math.sin(a)
    still = int(round(seconds * rate_hz))
    unseen = int(round(unseen_s * rate_hz))
    rows = np.zeros((still + unseen, KINEMATICS_SIZE))
    rows[:, KIN_R:KIN_R + 9] = (c, 0.0, -s, 0.0, 1.0, 0.0, s, 0.0, c)  # toe up by the slope
    rows[still:] = np.nan
    return rows
