"""ClearanceEstimator: toe clearance of one shoe from its markers (paper, "Toe clearance").

Each frame the shoe scan is registered to the leg's shoe markers (least-squares rigid transform,
Kabsch/SVD) and the clearance is the shortest signed distance from the registered anterior sole
points to the ground plane::

    c = min_i  n . (R p_i + t) - d  =  min_i (p_i . (R^T n)) + n . t - d      [m]

with ``p_i`` the anterior sole points in the shoe frame, ``(R, t)`` the shoe pose, ``n`` the
plane's unit normal and ``d = n . point``. The minimum of a linear function over a point set is
attained at a vertex of its convex hull, so only the hull vertices are kept (exact, fewer points).
``c`` is negative when the sole is through the plane (a flexible outsole reads slightly negative
in stance, as in the paper).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import trimesh
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, Context, LeafSystem, ValueProducer

from systems.ground_plane import GroundPlane
from systems.markers import MARKER_PORT_SIZE, check_leg, foot_marker_indices
from systems.shoe import ShoeModel


@dataclass(frozen=True)
class ClearanceParams:
    """When a clearance is trusted.

    Attributes:
        residual_threshold_m: largest RMS rigid-fit residual [m] of the shoe markers for a
            valid clearance. A marker that slipped or was swapped shows up here. The paper
            does not give a value; 5 mm (default) is well above the sub-millimetre noise of
            Vicon markers and well below a marker swap. Range (0, 0.05].
        min_markers: fewest shoe markers (of 4) for a valid clearance; 3 is the minimum for a
            rigid fit. Range {3, 4}.
    """

    residual_threshold_m: float = 0.005
    min_markers: int = 3

    def __post_init__(self) -> None:
        if not (0.0 < self.residual_threshold_m <= 0.05):
            raise ValueError(
                f"residual_threshold_m: got {self.residual_threshold_m}, must be in (0, 0.05] m"
            )
        if self.min_markers not in (3, 4):
            raise ValueError(f"min_markers: got {self.min_markers}, allowed values are 3 or 4")


class ClearanceEstimator(LeafSystem):
    """Toe clearance [m] of one leg's shoe over the ground plane, from the shoe markers.

    Ports:
        in ``markers`` (30, m): the marker layout of :mod:`systems.markers`, NaN = occluded.
        out ``clearance`` (1, m): shortest signed distance of the registered anterior sole
            points to the plane; NaN when invalid.
        out ``clearance_valid`` (1, 0/1): 1 when at least ``min_markers`` shoe markers are
            visible and the rigid-fit RMS residual is at most ``residual_threshold_m``.

    Both outputs are direct feedthrough from ``markers`` (no state); they share one cached
    computation per input value.
    """

    def __init__(
        self,
        shoe: ShoeModel,
        ground: GroundPlane,
        leg: str,
        params: ClearanceParams = ClearanceParams(),  # noqa: B008 (frozen dataclass)
        *,
        name: str | None = None,
    ) -> None:
        super().__init__()
        check_leg(leg)
        if not isinstance(shoe, ShoeModel):
            raise ValueError(f"shoe: got {type(shoe).__name__}, must be a ShoeModel")
        if not isinstance(ground, GroundPlane):
            raise ValueError(f"ground: got {type(ground).__name__}, must be a GroundPlane")
        if shoe.leg != leg:
            raise ValueError(
                f"shoe: got a {shoe.leg} shoe for leg {leg!r}; use shoe.mirrored() or "
                f"ShoeModel.default({leg!r})"
            )
        self.set_name(name or f"clearance_{leg}")
        self.leg = leg
        self.params = params
        self.shoe = shoe
        self.ground = ground
        pts = shoe.anterior_sole_points
        if len(pts) >= 4:
            try:
                pts = np.asarray(trimesh.convex.convex_hull(pts).vertices, dtype=float)
            except Exception:  # degenerate (planar) point sets: keep them all
                pts = shoe.anterior_sole_points
        self._sole = np.ascontiguousarray(pts)
        self._model = shoe.marker_positions.copy()
        self._model_ok = ~np.isnan(self._model).any(axis=1)
        self._idx = np.array(foot_marker_indices(leg))
        self._pairs = tuple(
            (3 * i, tuple(self._model[j].tolist()))
            for j, i in enumerate(self._idx.tolist())
            if self._model_ok[j]
        )
        self._nxyz = tuple(ground.normal.tolist())
        self._d = ground.offset_m
        self._threshold = params.residual_threshold_m
        self._min = params.min_markers
        self._nan = float("nan")

        self._markers = self.DeclareVectorInputPort("markers", MARKER_PORT_SIZE)
        self._cache = self.DeclareCacheEntry(
            "clearance and validity",
            ValueProducer(
                allocate=AbstractValue.Make(BasicVector(2)).Clone,
                calc=self._calc_cache,
            ),
            {self._markers.ticket()},
        )
        ticket = {self._cache.ticket()}
        self.DeclareVectorOutputPort(
            "clearance", 1, self._calc_clearance, prerequisites_of_calc=ticket
        )
        self.DeclareVectorOutputPort(
            "clearance_valid", 1, self._calc_valid, prerequisites_of_calc=ticket
        )

    def num_sole_points(self) -> int:
        """Points used per frame (hull vertices of the anterior sole)."""
        return len(self._sole)

    def estimate(self, markers: np.ndarray) -> tuple[float, float]:
        """(clearance [m] or NaN, valid 0/1) for a ``markers`` vector (30,): the per-frame math.

        Kabsch fit with the 3x3 cross-covariance built in plain Python (4 points at most) and
        one numpy SVD; the RMS residual from ``|A|^2 + |B|^2 - 2 tr(R H)`` (no per-point
        loop); then one matrix-vector product over the hull points of the anterior sole.
        """
        v = markers.tolist() if isinstance(markers, np.ndarray) else list(markers)
        pm: list[tuple[float, float, float]] = []
        py: list[tuple[float, float, float]] = []
        for base, model in self._pairs:
            x, y, z = v[base], v[base + 1], v[base + 2]
            if x == x and y == y and z == z:  # not NaN
                pm.append(model)
                py.append((x, y, z))
        k = len(pm)
        if k < self._min:
            return self._nan, 0.0
        inv = 1.0 / k
        mx = sum(p[0] for p in pm) * inv
        my = sum(p[1] for p in pm) * inv
        mz = sum(p[2] for p in pm) * inv
        yx = sum(p[0] for p in py) * inv
        yy = sum(p[1] for p in py) * inv
        yz = sum(p[2] for p in py) * inv
        h00 = h01 = h02 = h10 = h11 = h12 = h20 = h21 = h22 = 0.0
        g = 0.0
        for (ax, ay, az), (bx, by, bz) in zip(pm, py, strict=True):
            ax -= mx
            ay -= my
            az -= mz
            bx -= yx
            by -= yy
            bz -= yz
            h00 += ax * bx
            h01 += ax * by
            h02 += ax * bz
            h10 += ay * bx
            h11 += ay * by
            h12 += ay * bz
            h20 += az * bx
            h21 += az * by
            h22 += az * bz
            g += ax * ax + ay * ay + az * az + bx * bx + by * by + bz * bz
        u, _, vt = np.linalg.svd(np.array(((h00, h01, h02), (h10, h11, h12), (h20, h21, h22))))
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = (vt.T @ u.T).tolist()
        det = (
            r00 * (r11 * r22 - r12 * r21)
            - r01 * (r10 * r22 - r12 * r20)
            + r02 * (r10 * r21 - r11 * r20)
        )
        if det < 0.0:  # reflection: flip the axis of the smallest singular value
            vt[2] = -vt[2]
            (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = (vt.T @ u.T).tolist()
        # sum |R a_i - b_i|^2 = sum |a|^2 + |b|^2 - 2 tr(R H)
        tr = (
            r00 * h00 + r01 * h10 + r02 * h20
            + r10 * h01 + r11 * h11 + r12 * h21
            + r20 * h02 + r21 * h12 + r22 * h22
        )
        rms = math.sqrt(max(g - 2.0 * tr, 0.0) * inv)
        if not rms <= self._threshold:
            return self._nan, 0.0
        tx = yx - (r00 * mx + r01 * my + r02 * mz)
        ty = yy - (r10 * mx + r11 * my + r12 * mz)
        tz = yz - (r20 * mx + r21 * my + r22 * mz)
        nx, ny, nz = self._nxyz
        # direction of the plane normal in the shoe frame: R^T n
        dx = r00 * nx + r10 * ny + r20 * nz
        dy = r01 * nx + r11 * ny + r21 * nz
        dz = r02 * nx + r12 * ny + r22 * nz
        low = float(np.dot(self._sole, (dx, dy, dz)).min())
        return low + nx * tx + ny * ty + nz * tz - self._d, 1.0

    def _calc_cache(self, context: Context, value: AbstractValue) -> None:
        c, ok = self.estimate(self._markers.Eval(context))
        value.get_mutable_value().SetAtIndex(0, c)
        value.get_mutable_value().SetAtIndex(1, ok)

    def _calc_clearance(self, context: Context, output: BasicVector) -> None:
        output.SetAtIndex(0, self._cache.Eval(context).GetAtIndex(0))

    def _calc_valid(self, context: Context, output: BasicVector) -> None:
        output.SetAtIndex(0, self._cache.Eval(context).GetAtIndex(1))


