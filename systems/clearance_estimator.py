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

from dataclasses import dataclass

import numpy as np
import trimesh
from pydrake.systems.framework import BasicVector, Context, LeafSystem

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
        self._sole = np.array(anterior_sole_hull(shoe.anterior_sole_points))  # own, writeable
        self._model = shoe.marker_positions.copy()
        # The per-frame math is the compiled kernel of systems.clearance_fit; its constant
        # arrays (which markers, the model side of every visible-marker set, the plane) are
        # built once here and never change during a simulation (no memory: the output depends
        # on the input only).
        bases = [3 * int(i) for i in foot_marker_indices(leg)]
        self._bases, self._fits = pack_model(self._model, bases, params.min_markers)
        plane = np.empty(PLANE_SIZE)
        plane[PLANE_NX], plane[PLANE_NY], plane[PLANE_NZ] = ground.normal.tolist()
        plane[PLANE_D] = ground.offset_m
        plane[PLANE_MAX_RMS] = params.residual_threshold_m
        self._plane = plane

        self._markers = self.DeclareVectorInputPort("markers", MARKER_PORT_SIZE)
        self.DeclareVectorOutputPort(
            "estimate",
            OUT_SIZE,
            self._calc_estimate,
            prerequisites_of_calc={self._markers.ticket()},
        )

    def num_sole_points(self) -> int:
        """Points used per frame (hull vertices of the anterior sole)."""
        return len(self._sole)

    def estimate(self, markers: np.ndarray) -> tuple[float, float]:
        """(clearance [m] or NaN, valid 0/1) for a ``markers`` vector (3M,): the per-frame math
        of :func:`systems.clearance_fit.clearance_from_markers`."""
        out = np.empty(OUT_SIZE)
        clearance_from_markers(
            np.ascontiguousarray(markers, dtype=float), self._bases, self._fits, self._plane,
            self._sole, out,
        )
        return float(out[OUT_CLEARANCE]), float(out[OUT_VALID])

    def _calc_estimate(self, context: Context, output: BasicVector) -> None:
        clearance_from_markers(
            self._markers.Eval(context), self._bases, self._fits, self._plane, self._sole,
            output.get_mutable_value(),
        )
