"""The ground plane that toe clearance is measured from: a point and a unit normal, lab frame.

Zero clearance is defined by the **static pose**: in the paper the unloaded shoes are recorded
standing still on the treadmill at 0 and 10 degrees, and the plane is placed so that those poses
read zero clearance (``docs/method.md``, "Lab setup"). :meth:`GroundPlane.from_static_poses`
does that; :meth:`GroundPlane.from_slope` gives the ideal plane of a simulated treadmill.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from systems.markers import FOOT_MARKERS, check_leg
from systems.shoe import ShoeModel

_UNIT_TOL = 1e-6
MAX_SLOPE_DEG = 45.0


class GroundPlane:
    """A plane in the lab frame: ``point`` (3,) [m] on it and its upward unit ``normal`` (3,).

    The signed distance of a point p is ``normal . (p - point)`` [m]: positive above the plane,
    negative through it. ``normal`` must be unit length (within 1e-6) and point up (z > 0).
    """

    def __init__(self, point: np.ndarray, normal: np.ndarray) -> None:
        p = np.asarray(point, dtype=float)
        n = np.asarray(normal, dtype=float)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ValueError(f"point: got {point!r}, must be three finite numbers [m]")
        if n.shape != (3,) or not np.all(np.isfinite(n)):
            raise ValueError(f"normal: got {normal!r}, must be three finite numbers")
        norm = float(np.linalg.norm(n))
        if abs(norm - 1.0) > _UNIT_TOL:
            raise ValueError(
                f"normal: got {normal!r} with length {norm:.9g}, must be a unit vector "
                f"(length 1 within {_UNIT_TOL})"
            )
        if n[2] <= 0.0:
            raise ValueError(f"normal: got {normal!r}, must point up (z component > 0)")
        self.point = p
        self.normal = n / norm
        self.offset_m = float(self.normal @ p)
        """``d`` in ``n . x = d`` [m]."""

    @classmethod
    def from_slope(cls, slope_deg: float, height_m: float = 0.0) -> GroundPlane:
        """The plane of a treadmill inclined by ``slope_deg`` [deg] about the lab Y axis.

        ``slope_deg > 0`` is walking uphill: the plane rises along +X (normal
        ``(-sin a, 0, cos a)``). It passes through ``(0, 0, height_m)``. Range |slope| < 45 deg.
        """
        a = float(slope_deg)
        if not (abs(a) < MAX_SLOPE_DEG):
            raise ValueError(f"slope_deg: got {slope_deg}, must be in (-45, 45) deg")
        if not math.isfinite(height_m):
            raise ValueError(f"height_m: got {height_m}, must be finite [m]")
        r = math.radians(a)
        normal = np.array([-math.sin(r), 0.0, math.cos(r)])
        return cls(np.array([0.0, 0.0, float(height_m)]), normal)

    @classmethod
    def from_static_poses(
        cls,
        shoes: Mapping[str, ShoeModel],
        level: Mapping[str, np.ndarray],
        tilted: Mapping[str, np.ndarray] | None = None,
        *,
        tilted_deg: float = 10.0,
        slope_deg: float = 0.0,
    ) -> GroundPlane:
        """Estimate the ground plane from static recordings of the unloaded shoes.

        Args:
            shoes: ``{"left": ShoeModel, "right": ShoeModel}`` (one or both legs).
            level: per leg, the static recording at 0 deg: (frames, 4, 3) [m] lab frame, shoe
                markers in FOOT_MARKERS order, NaN where occluded (or (4, 3) for one frame).
            tilted: the same at ``tilted_deg`` (10 deg in the paper), or None.
            tilted_deg: treadmill angle of the ``tilted`` recording [deg]; |angle| in [2, 45).
            slope_deg: the treadmill angle to return the plane for [deg].

        Method (assumptions: the shoes stand still, unloaded and flat on the belt, and the
        treadmill tilts about one fixed horizontal axis):

        1. Per recording and leg, the markers are averaged over frames (NaN-aware) and the shoe
           is registered to them (:meth:`ShoeModel.register`).
        2. The plane of one recording: its normal is the mean of the registered shoes' z axes
           (the normal of the plane each shoe stands on), normalised; its offset is chosen so
           that the static clearance (minimum height of the registered anterior sole points,
           the same quantity :class:`~systems.clearance_estimator.ClearanceEstimator` reports)
           averaged over the legs is exactly zero.
        3. With only ``level`` (``tilted`` None), that plane is returned (``slope_deg`` must be
           0). With both, the tilt axis is the intersection line of the two planes; the plane
           at ``slope_deg`` is the level plane rotated about it by
           ``slope_deg / tilted_deg`` times the measured angle between the two planes, so both
           recorded poses read zero and other slopes are interpolated (or extrapolated).
        """
        if not (abs(slope_deg) < MAX_SLOPE_DEG):
            raise ValueError(f"slope_deg: got {slope_deg}, must be in (-45, 45) deg")
        n0, d0, c0 = _plane_from_pose(shoes, level, "level")
        if tilted is None:
            if slope_deg != 0.0:
                raise ValueError(
                    f"slope_deg: got {slope_deg} with only the level recording; a plane at "
                    "another slope needs the tilted recording too (or use 0)"
                )
            return cls(n0 * d0, n0)
        if not (2.0 <= abs(tilted_deg) < MAX_SLOPE_DEG):
            raise ValueError(f"tilted_deg: got {tilted_deg}, |tilted_deg| must be in [2, 45) deg")
        n1, d1, c1 = _plane_from_pose(shoes, tilted, "tilted")
        axis = np.cross(n0, n1)
        sin_phi = float(np.linalg.norm(axis))
        phi = math.atan2(sin_phi, float(n0 @ n1))
        if phi < math.radians(0.5):
            raise ValueError(
                f"tilted: the two recordings' planes differ by {math.degrees(phi):.2f} deg, "
                f"must differ by about tilted_deg ({tilted_deg} deg); check the recordings"
            )
        axis /= sin_phi
        # a point on the tilt axis: on both planes, nearest the shoes' mean position
        centre = (c0 + c1) / 2
        a = np.vstack([n0, n1, axis])
        on_axis = np.linalg.solve(a, np.array([d0, d1, axis @ centre]))
        angle = phi * slope_deg / tilted_deg
        normal = _rotate(n0, axis, angle)
        return cls(on_axis, normal / np.linalg.norm(normal))

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """Signed distance [m] of points (..., 3) to the plane: > 0 above, < 0 through it."""
        return np.asarray(points, dtype=float) @ self.normal - self.offset_m

    def slope_deg(self) -> float:
        """Incline about the lab Y axis [deg] (> 0 rises along +X), for reports."""
        return math.degrees(math.atan2(-self.normal[0], self.normal[2]))

    def __repr__(self) -> str:
        return f"GroundPlane(point={self.point.tolist()}, normal={self.normal.tolist()})"


def _rotate(v: np.ndarray, axis: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues rotation of v about a unit axis by angle [rad]."""
    c, s = math.cos(angle), math.sin(angle)
    return v * c + np.cross(axis, v) * s + axis * (axis @ v) * (1 - c)


def _plane_from_pose(
    shoes: Mapping[str, ShoeModel], recording: Mapping[str, np.ndarray], name: str
) -> tuple[np.ndarray, float, np.ndarray]:
    """(unit normal, offset d, mean shoe position) of one static recording (see caller)."""
    if not recording:
        raise ValueError(f"{name}: got no legs, must map 'left'/'right' to marker recordings")
    normals, positions, lows = [], [], []
    for leg, frames in recording.items():
        check_leg(leg)
        if leg not in shoes:
            raise ValueError(f"shoes: no ShoeModel for leg {leg!r} recorded in {name}")
        shoe = shoes[leg]
        a = np.asarray(frames, dtype=float)
        if a.ndim == 2:
            a = a[None]
        if a.ndim != 3 or a.shape[1:] != (len(FOOT_MARKERS), 3):
            raise ValueError(
                f"{name}[{leg!r}]: got shape {a.shape}, must be (frames, 4, 3) in FOOT_MARKERS "
                f"order {FOOT_MARKERS}"
            )
        with np.errstate(all="ignore"):
            valid = ~np.isnan(a).any(axis=2)
            count = valid.sum(axis=0)
            mean = np.where(valid[..., None], a, 0.0).sum(axis=0) / np.maximum(count, 1)[:, None]
        mean[count == 0] = np.nan
        try:
            reg = shoe.register(mean)
        except ValueError as exc:
            raise ValueError(f"{name}[{leg!r}]: {exc}") from None
        normals.append(reg.rotation[:, 2])
        positions.append(reg.translation)
        lows.append(reg)
    n = np.mean(normals, axis=0)
    n /= np.linalg.norm(n)
    if n[2] <= 0.0:
        raise ValueError(f"{name}: the shoes' up axes point down (normal {n}); check the markers")
    heights = []
    for leg, reg in zip(recording, lows, strict=True):
        pts = shoes[leg].anterior_sole_points
        heights.append(float(np.min(pts @ (reg.rotation.T @ n)) + n @ reg.translation))
    return n, float(np.mean(heights)), np.mean(positions, axis=0)
