"""ClearanceEstimator: toe clearance of one shoe from its markers (paper, "Toe clearance").

Each frame the shoe scan is registered to the leg's shoe markers (the least-squares rigid fit of
``systems/rigid_fit.py``, by its compiled fast path: Horn's quaternion method,
:func:`systems.clearance_fit.horn_fit`, tested against the SVD reference) and the clearance is
the shortest signed distance from the registered anterior sole points to the ground plane::

    c = min_i  n . (R p_i + t) - d  =  min_i (p_i . (R^T n)) + n . t - d      [m]

with ``p_i`` the anterior sole points in the shoe frame, ``(R, t)`` the shoe pose, ``n`` the
plane's unit normal and ``d = n . point``. The minimum of a linear function over a point set is
attained at a vertex of its convex hull, so only the hull vertices are kept (exact, fewer points).
``c`` is negative when the sole is through the plane (a flexible outsole reads slightly negative
in stance, as in the paper).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import trimesh
from pydrake.systems.framework import BasicVector, Context, LeafSystem

from systems.batch import per_instance
from systems.clearance_fit import (
    OUT_CLEARANCE,
    OUT_SIZE,
    OUT_VALID,
    PLANE_D,
    PLANE_MAX_RMS,
    PLANE_NX,
    PLANE_NY,
    PLANE_NZ,
    PLANE_SIZE,
    clearance_batch,
    clearance_from_markers,
    pack_model,
)
from systems.content_key import Memo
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


_SOLE_HULLS: Memo[np.ndarray] = Memo()


def anterior_sole_hull(points: np.ndarray) -> np.ndarray:
    """The vertices of the 3-D convex hull of the shoe's anterior sole points (all of them when
    fewer than 4 or degenerate): the lowest sole point is always one of them. Kept per process
    under the points' exact bytes (``systems/content_key.py``; a read-only shared array)."""
    points = np.asarray(points, dtype=float)

    def make() -> np.ndarray:
        if len(points) >= 4:
            try:
                return np.ascontiguousarray(trimesh.convex.convex_hull(points).vertices,
                                            dtype=float)
            except Exception:  # degenerate (planar) point sets: keep them all
                pass
        return np.array(points)

    return _SOLE_HULLS.get((points,), make)


class ClearanceEstimator(LeafSystem):
    """Toe clearance [m] of one leg's shoe over the ground plane, from the shoe markers.

    Ports:
        in ``markers`` (3M, m): the marker layout of :mod:`systems.markers`, NaN = occluded.
        out ``estimate`` (2): ``[clearance, clearance_valid]``:

        - ``[0]`` clearance (m): shortest signed distance of the registered anterior sole
          points to the plane; NaN when invalid;
        - ``[1]`` clearance_valid (0/1): 1 when at least ``min_markers`` shoe markers are
          visible and the rigid-fit RMS residual is at most ``residual_threshold_m``.

    The output is direct feedthrough from ``markers`` (no state). One port rather than two so
    that a frame costs one Python callback: the controller splits it into its ``clearance``
    and ``clearance_valid`` signals with a C++ ``Demultiplexer``.

    ``batch`` = N estimators of this leg in one block (``systems/batch.py``; ports N x 3M and
    N x 2, instance-major): ``shoe``, ``ground`` and ``params`` are one value for all or one per
    instance (:func:`systems.clearance_fit.clearance_batch`).
    """

    def __init__(
        self,
        shoe: ShoeModel | Sequence[ShoeModel],
        ground: GroundPlane | Sequence[GroundPlane],
        leg: str,
        params: ClearanceParams | Sequence[ClearanceParams] = ClearanceParams(),  # noqa: B008
        *,
        batch: int = 1,
        name: str | None = None,
    ) -> None:
        super().__init__()
        check_leg(leg)
        shoes = per_instance("shoe", shoe, batch, ShoeModel)
        grounds = per_instance("ground", ground, batch, GroundPlane)
        instances = per_instance("params", params, batch, ClearanceParams)
        for i, s in enumerate(shoes):
            if s.leg != leg:
                where = "" if batch == 1 else f"instance {i}: "
                raise ValueError(
                    f"shoe: {where}got a {s.leg} shoe for leg {leg!r}; use shoe.mirrored() or "
                    f"ShoeModel.default({leg!r})"
                )
        self.set_name(name or f"clearance_{leg}")
        self.leg = leg
        self.batch = batch
        self.params = instances[0]
        self.shoe = shoes[0]
        self.ground = grounds[0]
        self.instances = tuple(zip(shoes, grounds, instances, strict=True))
        """(shoe, ground, params) of each instance."""
        # The per-frame math is the compiled kernel of systems.clearance_fit; its constant
        # arrays (which markers, the model side of every visible-marker set, the plane, the
        # sole hull) are built once here, stacked per instance, and never change during a
        # simulation (no memory: the output depends on the input only).
        soles = [anterior_sole_hull(s.anterior_sole_points) for s in shoes]
        self._sole = np.ascontiguousarray(np.concatenate(soles), dtype=float)
        self._sole_start = np.cumsum([0] + [len(h) for h in soles]).astype(np.int64)
        bases = [3 * int(i) for i in foot_marker_indices(leg)]
        packed = [pack_model(s.marker_positions.copy(), bases, p.min_markers)
                  for s, p in zip(shoes, instances, strict=True)]
        self._bases = np.ascontiguousarray(np.array([b for b, _ in packed]), dtype=np.int64)
        self._fits = np.ascontiguousarray(np.array([m for _, m in packed]), dtype=float)
        plane = np.empty((batch, PLANE_SIZE))
        for i, (g, p) in enumerate(zip(grounds, instances, strict=True)):
            plane[i, PLANE_NX], plane[i, PLANE_NY], plane[i, PLANE_NZ] = g.normal.tolist()
            plane[i, PLANE_D] = g.offset_m
            plane[i, PLANE_MAX_RMS] = p.residual_threshold_m
        self._plane = plane

        self._markers = self.DeclareVectorInputPort("markers", batch * MARKER_PORT_SIZE)
        self.DeclareVectorOutputPort(
            "estimate",
            batch * OUT_SIZE,
            self._calc_estimate,
            prerequisites_of_calc={self._markers.ticket()},
        )

    def num_sole_points(self, instance: int = 0) -> int:
        """Points used per frame (hull vertices of the anterior sole) by ``instance``."""
        return int(self._sole_start[instance + 1] - self._sole_start[instance])

    def estimate(self, markers: np.ndarray, instance: int = 0) -> tuple[float, float]:
        """(clearance [m] or NaN, valid 0/1) for a ``markers`` vector (3M,) of ``instance``:
        the per-frame math of :func:`systems.clearance_fit.clearance_from_markers`."""
        out = np.empty(OUT_SIZE)
        i = instance
        clearance_from_markers(
            np.ascontiguousarray(markers, dtype=float), self._bases[i], self._fits[i],
            self._plane[i], self._sole[self._sole_start[i] : self._sole_start[i + 1]], out,
        )
        return float(out[OUT_CLEARANCE]), float(out[OUT_VALID])

    def _calc_estimate(self, context: Context, output: BasicVector) -> None:
        clearance_batch(
            self._markers.Eval(context), self._bases, self._fits, self._plane, self._sole,
            self._sole_start, output.get_mutable_value(),
        )
