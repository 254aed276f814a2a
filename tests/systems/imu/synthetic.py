"""Synthetic IMU recordings of the analytic walk (``systems/imu/analytic_walk.py``) for the IMU
tests: the exact motion, the sensor's samples, the true clearance at the control ticks and the
walk's swings."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from systems.clearance_estimator import anterior_sole_hull
from systems.ground_plane import GroundPlane
from systems.imu.analytic_walk import AnalyticWalk, AnalyticWalkParams
from systems.imu.clearance_estimator import ImuClearanceEstimator, ImuClearanceParams
from systems.imu.kinematics import ShoeTrajectory
from systems.imu.sensor import simulate_imu
from systems.imu.spec import ImuSpec, SensorMount
from systems.shoe import ShoeModel


@lru_cache(maxsize=2)
def shoe(leg: str = "right") -> ShoeModel:
    return ShoeModel.default(leg)


@dataclass(frozen=True)
class SyntheticWalk:
    """One analytic walk seen by one IMU."""

    walk: AnalyticWalk
    spec: ImuSpec
    mount: SensorMount
    ground: GroundPlane
    t: np.ndarray
    """(S,) sample times [s]; the last sample of tick j is at ``tick_t[j]``."""
    trajectory: ShoeTrajectory
    imu: np.ndarray
    """(S, 6) the sensor's samples."""
    tick_t: np.ndarray
    true_clearance_m: np.ndarray
    """(ticks,) the exact clearance of the shoe at the ticks [m]."""

    @property
    def swings(self) -> list[tuple[float, float]]:
        return list(zip(self.walk.toe_off_s, self.walk.heel_strike_s, strict=True))

    def estimator(self, params: ImuClearanceParams = ImuClearanceParams()  # noqa: B008
                  ) -> ImuClearanceEstimator:
        """An estimator for this walk (the true mount, the walk's ground and its velocity)."""
        return ImuClearanceEstimator(
            shoe(), self.ground, "right", self.mount, self.spec, params,
            ground_velocity_m_s=self.walk.ground_velocity_m_s(),
        )


def synthetic_walk(spec: ImuSpec, params: AnalyticWalkParams = AnalyticWalkParams(),  # noqa: B008
                   *, strides: int = 20, seed: int = 1) -> SyntheticWalk:
    """The analytic walk ``params`` (``strides`` strides, variability ``seed``) read by an IMU
    ``spec`` on the default instep mount (noise seed ``seed``)."""
    walk = AnalyticWalk(params, strides=strides, seed=seed)
    k = spec.samples_per_tick()
    ticks = int(walk.duration_s / 0.01)
    tick_t = np.arange(ticks) * 0.01
    t = (tick_t[:, None] + (np.arange(k) - (k - 1)) / spec.rate_hz).ravel()
    trajectory = walk.trajectory(t)
    mount = SensorMount.on_instep(shoe())
    ground = GroundPlane.from_slope(params.slope_deg)
    imu = simulate_imu(trajectory.port_rows(), spec, mount, seed)
    hull = anterior_sole_hull(shoe().anterior_sole_points)
    clearance = trajectory.clearance(hull, ground.normal, ground.offset_m)[k - 1::k]
    return SyntheticWalk(walk, spec, mount, ground, t, trajectory, imu, tick_t, clearance)
