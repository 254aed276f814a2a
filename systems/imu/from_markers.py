"""What a foot-worn IMU would have read during a marker recording: the shoe's pose from its
markers (the project's one rigid fit, ``systems/rigid_fit.py``), its motion by the documented
differentiating filter (``systems/imu/kinematics.py``), and the sensor model
(``systems/imu/sensor.py``).

So every recording with three shoe markers (a C3D file, a walker log) also tests the IMU path
against its own marker clearance: the IMU estimator reads the synthetic samples, the marker
estimator reads the markers, both with the same shoe model and ground plane.

**Sample times.** Tick ``j`` of the control period ``h`` carries the K samples at
``j h - (K - 1 - i) / rate`` (i = 0..K-1), the last at the tick's own time, where the marker
clearance of that tick is read. Samples before the first or after the last usable pose are
NaN (lost), as are those inside a marker gap longer than ``max_gap_s``: a synthetic IMU knows
the motion only where the markers do.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from systems.channels import CONTROL_PERIOD_S
from systems.imu.kinematics import ShoeTrajectory, trajectory_from_poses
from systems.imu.sensor import simulate_imu
from systems.imu.spec import GRAVITY_M_S2, ImuSpec, SensorMount
from systems.markers import as_matrix, foot_marker_indices
from systems.rigid_fit import rigid_fit_batch
from systems.shoe import ShoeModel


@dataclass(frozen=True)
class MarkerImu:
    """The synthetic IMU of one shoe during a marker recording.

    Attributes:
        t: (S,) sample times [s] (module docstring), S = K * ticks.
        trajectory: the shoe's motion at ``t`` (NaN where unknown).
        imu: (S, 6) the sensor's readings ``[f, w]`` (NaN where the motion is unknown).
        tick_t: (ticks,) the control ticks' times [s] (the last sample of each).
        pose_residual_m: (N,) RMS residual of each marker frame's rigid fit [m] (NaN: not
            fitted).
    """

    t: np.ndarray
    trajectory: ShoeTrajectory
    imu: np.ndarray
    tick_t: np.ndarray
    pose_residual_m: np.ndarray


def shoe_poses(
    markers: np.ndarray, shoe: ShoeModel, leg: str, max_residual_m: float = 0.005
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The shoe's pose in every frame: ``(rotation (N, 3, 3) shoe -> lab, origin (N, 3) [m],
    RMS residual (N,) [m])`` of the least-squares rigid fit (Kabsch, ``rigid_fit_batch``) of
    every marker the shoe model knows onto ``markers`` (N, 30) (the layout of
    ``systems/markers.py``). NaN where one of them is occluded or the residual exceeds
    ``max_residual_m`` (the marker estimator's validity threshold): one fixed marker set, so
    the pose never jumps between subsets."""
    frames = as_matrix(np.asarray(markers, dtype=float))[:, list(foot_marker_indices(leg))]
    known = ~np.isnan(shoe.marker_positions).any(axis=1)
    if known.sum() < 3:
        raise ValueError(f"shoe: {shoe.source} knows {int(known.sum())} markers, needs >= 3")
    model = shoe.marker_positions[known]
    measured = frames[:, known]
    ok = np.isfinite(measured).all(axis=(1, 2))
    n = len(frames)
    rot = np.full((n, 3, 3), np.nan)
    pos = np.full((n, 3), np.nan)
    residual = np.full(n, np.nan)
    if ok.any():
        r, t = rigid_fit_batch(model, measured[ok])
        err = np.einsum("nij,kj->nki", r, model) + t[:, None, :] - measured[ok]
        rms = np.sqrt(np.mean(np.sum(err * err, axis=2), axis=1))
        residual[ok] = rms
        good = np.flatnonzero(ok)[rms <= max_residual_m]
        keep = rms <= max_residual_m
        rot[good] = r[keep]
        pos[good] = t[keep]
    return rot, pos, residual


def sample_times(start_s: float, end_s: float, rate_hz: float,
                 period_s: float = CONTROL_PERIOD_S) -> tuple[np.ndarray, np.ndarray]:
    """``(sample times (S,), tick times (ticks,))`` for the ticks ``j h`` from the first at or
    after ``start_s`` to the last at or before ``end_s`` (module docstring)."""
    k = int(round(rate_hz * period_s))
    first = int(np.ceil(start_s / period_s - 1e-9))
    last = int(np.floor(end_s / period_s + 1e-9))
    tick_t = np.arange(first, last + 1) * period_s
    offsets = (np.arange(k) - (k - 1)) / rate_hz
    return (tick_t[:, None] + offsets[None, :]).ravel(), tick_t


def imu_from_markers(
    t: np.ndarray,
    markers: np.ndarray,
    shoe: ShoeModel,
    leg: str,
    mount: SensorMount,
    spec: ImuSpec,
    seed: int,
    *,
    cutoff_hz: float | None = 10.0,
    max_gap_s: float = 0.05,
    max_residual_m: float = 0.005,
    standing: tuple[int, float] | None = None,
    ground_velocity_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0),
    period_s: float = CONTROL_PERIOD_S,
    gravity_m_s2: float = GRAVITY_M_S2,
) -> MarkerImu:
    """The synthetic IMU on ``mount`` of ``leg``'s shoe for a marker recording: ``t`` (N,)
    uniform frame times [s], ``markers`` (N, 30) [m] (lab frame, Z up). ``cutoff_hz`` is the
    differentiating filter's low-pass (None for exact, noise-free markers such as a
    simulation's at 0 marker noise); ``max_gap_s`` the longest marker gap bridged.

    ``standing = (frame, seconds)``: the IMU is switched on while the wearer stands still (a
    real session's static calibration, which short recordings lack): the shoe stands for
    ``seconds`` at its pose of ``frame`` (a foot-flat frame) before that frame, carried by the
    ground at ``ground_velocity_m_s`` (a treadmill's belt; 0 overground), and the recording
    before it is dropped. The sample and tick times then start at ``t[frame] - seconds``
    (negative when earlier than the recording)."""
    t = np.asarray(t, dtype=float)
    rot, pos, residual = shoe_poses(markers, shoe, leg, max_residual_m)
    if standing is not None:
        frame, seconds = standing
        if not (0 <= frame < len(t) and np.isfinite(pos[frame]).all()):
            raise ValueError(f"standing: frame {frame} has no pose (occluded or beyond the "
                             "recording)")
        step = float(t[1] - t[0])
        count = int(round(seconds / step))
        t = np.concatenate([t[frame] + step * np.arange(-count, 0), t[frame:]])
        rot = np.concatenate([np.repeat(rot[frame:frame + 1], count, axis=0), rot[frame:]])
        carried = pos[frame] + np.outer(step * np.arange(-count, 0), ground_velocity_m_s)
        pos = np.concatenate([carried, pos[frame:]])
    rate = spec.rate_hz
    samples, tick_t = sample_times(float(t[0]), float(t[-1]), rate, period_s)
    dense = trajectory_from_poses(t, rot, pos, rate_hz=rate, cutoff_hz=cutoff_hz,
                                  max_gap_s=max_gap_s)
    # the dense trajectory starts at the first whole sample at or after t[0]; place it on the
    # sample times (NaN where it has no value)
    index = np.round(samples * rate).astype(np.int64) - int(round(dense.t[0] * rate))
    inside = (index >= 0) & (index < len(dense.t))

    def place(values: np.ndarray) -> np.ndarray:
        out = np.full((len(samples),) + values.shape[1:], np.nan)
        out[inside] = values[index[inside]]
        return out

    trajectory = ShoeTrajectory(
        samples, place(dense.rotation), place(dense.position), place(dense.velocity),
        place(dense.acceleration), place(dense.omega), place(dense.alpha),
    )
    imu = simulate_imu(trajectory.port_rows(), spec, mount, seed, gravity_m_s2)
    return MarkerImu(samples, trajectory, imu, tick_t, residual)
