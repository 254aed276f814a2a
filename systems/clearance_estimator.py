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
from pydrake.systems.framework import BasicVector, Context, LeafSystem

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
        pts = shoe.anterior_sole_points
        if len(pts) >= 4:
            try:
                pts = np.asarray(trimesh.convex.convex_hull(pts).vertices, dtype=float)
            except Exception:  # degenerate (planar) point sets: keep them all
                pts = shoe.anterior_sole_points
        self._sole = np.ascontiguousarray(pts)
        self._model = shoe.marker_positions.copy()
        self._model_ok = ~np.isnan(self._model).any(axis=1)
        idx = foot_marker_indices(leg)
        # (bit, first coordinate in the 30-vector) of each shoe marker whose model is known
        self._bases = tuple(
            (1 << j, 3 * int(i)) for j, i in enumerate(idx) if self._model_ok[j]
        )
        # Per set of visible markers (a bit mask), precomputed once: the model points centred on
        # their centroid, the centroid, and the sum of their squared norms. Masks with fewer
        # than ``min_markers`` markers are absent (invalid).
        self._fits: dict[int, _ModelSet] = {}
        for mask in range(16):
            rows = [j for j in range(4) if mask >> j & 1]
            if len(rows) < params.min_markers or not all(self._model_ok[rows]):
                continue
            pts = self._model[rows]
            centroid = pts.mean(axis=0)
            centred = pts - centroid
            self._fits[mask] = (
                tuple(tuple(p) for p in centred.tolist()),
                tuple(centroid.tolist()),
                float(np.sum(centred * centred)),
            )
        self._nxyz = tuple(ground.normal.tolist())
        self._d = ground.offset_m
        self._threshold = params.residual_threshold_m
        self._nan = float("nan")
        # Scratch buffers for the one numpy product per frame (no per-frame allocation). They
        # are fully overwritten before each use and carry nothing from one frame to the next:
        # the output depends on the input only (this block has no memory).
        self._direction = np.zeros(3)  # R^T n
        self._dots = np.zeros(len(self._sole))

        self._markers = self.DeclareVectorInputPort("markers", MARKER_PORT_SIZE)
        self.DeclareVectorOutputPort(
            "estimate",
            2,
            self._calc_estimate,
            prerequisites_of_calc={self._markers.ticket()},
        )

    def num_sole_points(self) -> int:
        """Points used per frame (hull vertices of the anterior sole)."""
        return len(self._sole)

    def estimate(self, markers: np.ndarray) -> tuple[float, float]:
        """(clearance [m] or NaN, valid 0/1) for a ``markers`` vector (30,): the per-frame math.

        Plain Python floats throughout (at most 4 markers), one numpy product for the sole.
        The rigid fit is :func:`_horn_fit` on the visible markers (the model side is
        precomputed per set of visible markers). Only the plane normal in the shoe frame,
        ``m = R^T n``, is needed, and ``n . t = n . b_mean - m . a_mean`` (``t = b_mean - R
        a_mean``), so neither R nor t is formed.
        """
        v = markers.tolist() if isinstance(markers, np.ndarray) else list(markers)
        mask = 0
        meas: list[_Vec3] = []
        for bit, base in self._bases:
            x, y, z = v[base], v[base + 1], v[base + 2]
            if x == x and y == y and z == z:  # not NaN
                mask |= bit
                meas.append((x, y, z))
        model = self._fits.get(mask)
        if model is None:  # fewer than min_markers visible
            return self._nan, 0.0
        centred, (ax, ay, az), a_sq = model
        fit = _horn_fit(centred, a_sq, meas)
        if fit is None:  # degenerate geometry (e.g. every marker at one point)
            return self._nan, 0.0
        q0, q1, q2, q3, qq, sum_sq, (bx, by, bz) = fit
        rms = math.sqrt(max(sum_sq, 0.0) / len(meas))
        if not rms <= self._threshold:
            return self._nan, 0.0
        nx, ny, nz = self._nxyz
        # m = R^T n with R the rotation of the unnormalised quaternion q (|q|^2 = qq): the
        # columns of qq * R dotted with n
        w = 1.0 / qq
        q00, q11, q22, q33 = q0 * q0, q1 * q1, q2 * q2, q3 * q3
        q01, q02, q03 = q0 * q1, q0 * q2, q0 * q3
        q12, q13, q23 = q1 * q2, q1 * q3, q2 * q3
        d = self._direction
        dx = ((q00 + q11 - q22 - q33) * nx + 2.0 * ((q12 + q03) * ny + (q13 - q02) * nz)) * w
        dy = ((q00 - q11 + q22 - q33) * ny + 2.0 * ((q12 - q03) * nx + (q23 + q01) * nz)) * w
        dz = ((q00 - q11 - q22 + q33) * nz + 2.0 * ((q13 + q02) * nx + (q23 - q01) * ny)) * w
        d[0] = dx
        d[1] = dy
        d[2] = dz
        dots = np.dot(self._sole, d, out=self._dots)
        # The smallest entry read at its argmin: the same value as ``dots.min()`` (NaN first
        # either way), without the ufunc-reduction overhead on every frame.
        low = dots.item(dots.argmin())
        # n . t - d with t = b_mean - R a_mean, and n . R a_mean = m . a_mean
        offset = nx * bx + ny * by + nz * bz - (dx * ax + dy * ay + dz * az) - self._d
        return low + offset, 1.0

    def _calc_estimate(self, context: Context, output: BasicVector) -> None:
        c, ok = self.estimate(self._markers.Eval(context))
        output.SetAtIndex(0, c)
        output.SetAtIndex(1, ok)


_Vec3 = tuple[float, float, float]
_ModelSet = tuple[tuple[_Vec3, ...], _Vec3, float]
"""(model points centred on their centroid, that centroid, sum of their squared norms)."""


def _horn_fit(
    centred: tuple[_Vec3, ...] | list[_Vec3], a_sq: float, meas: list[_Vec3]
) -> tuple[float, float, float, float, float, float, _Vec3] | None:
    """Least-squares rotation taking centred model points onto the measured points (k >= 3).

    ``centred``: the model points minus their centroid; ``a_sq``: the sum of their squared
    norms; ``meas``: the measured points, same order. Returns ``(q0, q1, q2, q3, qq, sum_sq,
    b_mean)``: an unnormalised unit-quaternion direction q (``qq = |q|^2``, scalar first), the
    summed squared residual of the best rigid fit and the measured centroid; None when the best
    rotation is not unique (degenerate point sets). ``p_measured ~ R(q) (p_model - a_mean) +
    b_mean``.

    The quaternion form of the problem (Horn 1987; QCP, Theobald 2005): with ``S = sum a_i
    b_i^T`` (a centred, so b need not be), the best rotation is the unit quaternion of the
    largest eigenvalue ``lambda`` of the symmetric 4x4 key matrix K(S), found by Newton's
    method on its characteristic polynomial from the upper bound ``(|a|^2 + |b|^2) / 2``; q is
    a column of the adjugate of ``K - lambda I`` (``= c q q^T``), the one with the largest
    diagonal entry (its ``|q_i| >= 1/2``, so it is never a roundoff-level column); the summed
    squared residual is ``|a|^2 + |b|^2 - 2 lambda``. Equal to the SVD (Kabsch) fit, with plain
    floats only.
    """
    inv = 1.0 / len(meas)
    yx = yy = yz = 0.0
    for bx, by, bz in meas:
        yx += bx
        yy += by
        yz += bz
    yx *= inv
    yy *= inv
    yz *= inv
    sxx = sxy = sxz = syx = syy = syz = szx = szy = szz = b_sq = 0.0
    for (ax, ay, az), (bx, by, bz) in zip(centred, meas, strict=True):
        bx -= yx
        by -= yy
        bz -= yz
        sxx += ax * bx
        sxy += ax * by
        sxz += ax * bz
        syx += ay * bx
        syy += ay * by
        syz += ay * bz
        szx += az * bx
        szy += az * by
        szz += az * bz
        b_sq += bx * bx + by * by + bz * bz
    g = a_sq + b_sq
    # key matrix K (symmetric 4x4), Horn's quaternion form of max sum b_i . R a_i
    k00, k01, k02, k03 = sxx + syy + szz, syz - szy, szx - sxz, sxy - syx
    k11, k12, k13 = sxx - syy - szz, sxy + syx, szx + sxz
    k22, k23 = -sxx + syy - szz, syz + szy
    k33 = -sxx - syy + szz
    # characteristic polynomial l^4 + c2 l^2 + c1 l + c0
    c2 = -2.0 * (
        sxx * sxx + sxy * sxy + sxz * sxz + syx * syx + syy * syy + syz * syz
        + szx * szx + szy * szy + szz * szz
    )
    c1 = -8.0 * (
        sxx * (syy * szz - syz * szy) - sxy * (syx * szz - syz * szx)
        + sxz * (syx * szy - syy * szx)
    )
    a0 = k00 * k11 - k01 * k01
    a1 = k00 * k12 - k02 * k01
    a2 = k00 * k13 - k03 * k01
    a3 = k01 * k12 - k02 * k11
    a4 = k01 * k13 - k03 * k11
    a5 = k02 * k13 - k03 * k12
    b0 = k02 * k13 - k12 * k03
    b1 = k02 * k23 - k22 * k03
    b2 = k02 * k33 - k23 * k03
    b3 = k12 * k23 - k22 * k13
    b4 = k12 * k33 - k23 * k13
    b5 = k22 * k33 - k23 * k23
    c0 = a0 * b5 - a1 * b4 + a2 * b3 + a3 * b2 - a4 * b1 + a5 * b0
    # Newton from the upper bound (|a|^2 + |b|^2) / 2 converges down to the largest root
    lam = 0.5 * g
    for _ in range(50):
        l2 = lam * lam
        dp = 4.0 * l2 * lam + 2.0 * c2 * lam + c1
        if dp == 0.0:
            break
        step = (l2 * l2 + c2 * l2 + c1 * lam + c0) / dp
        lam -= step
        if abs(step) <= 1e-14 * abs(lam):
            break
    # M = K - lam I; adj(M) = c q q^T. Its diagonal entries (the principal 3x3 minors of M)
    # are c q_i^2: the largest picks the column to compute.
    m00, m11, m22, m33 = k00 - lam, k11 - lam, k22 - lam, k33 - lam
    # 2x2 minors of rows/columns (2, 3) and (1, 3), shared by the principal minors
    p23 = m22 * m33 - k23 * k23
    p13 = k12 * m33 - k23 * k13
    p12 = k12 * k23 - m22 * k13
    d0 = m11 * p23 - k12 * p13 + k13 * p12
    d1 = m00 * p23 - k02 * (k02 * m33 - k23 * k03) + k03 * (k02 * k23 - m22 * k03)
    d2 = m00 * (m11 * m33 - k13 * k13) - k01 * (k01 * m33 - k13 * k03) + k03 * (
        k01 * k13 - m11 * k03
    )
    d3 = m00 * (m11 * m22 - k12 * k12) - k01 * (k01 * m22 - k12 * k02) + k02 * (
        k01 * k12 - m11 * k02
    )
    e0, e1, e2, e3 = abs(d0), abs(d1), abs(d2), abs(d3)
    if e0 >= e1 and e0 >= e2 and e0 >= e3:
        q = _cofactors((k01, m11, k12, k13), (k02, k12, m22, k23), (k03, k13, k23, m33))
    elif e1 >= e2 and e1 >= e3:
        q = _cofactors((m00, k01, k02, k03), (k02, k12, m22, k23), (k03, k13, k23, m33))
    elif e2 >= e3:
        q = _cofactors((m00, k01, k02, k03), (k01, m11, k12, k13), (k03, k13, k23, m33))
    else:
        q = _cofactors((m00, k01, k02, k03), (k01, m11, k12, k13), (k02, k12, m22, k23))
    q0, q1, q2, q3 = q
    qq = q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3
    scale = lam * lam * lam
    if not (qq > 1e-20 * scale * scale) or not math.isfinite(qq):
        return None
    return q0, q1, q2, q3, qq, g - 2.0 * lam, (yx, yy, yz)


_Row4 = tuple[float, float, float, float]


def _cofactors(r1: _Row4, r2: _Row4, r3: _Row4) -> _Row4:
    """Signed 3x3 minors of the 3x4 matrix [r1; r2; r3] (a column of an adjugate, up to sign)."""
    m01 = r2[0] * r3[1] - r2[1] * r3[0]
    m02 = r2[0] * r3[2] - r2[2] * r3[0]
    m03 = r2[0] * r3[3] - r2[3] * r3[0]
    m12 = r2[1] * r3[2] - r2[2] * r3[1]
    m13 = r2[1] * r3[3] - r2[3] * r3[1]
    m23 = r2[2] * r3[3] - r2[3] * r3[2]
    return (
        r1[1] * m23 - r1[2] * m13 + r1[3] * m12,
        -(r1[0] * m23 - r1[2] * m03 + r1[3] * m02),
        r1[0] * m13 - r1[1] * m03 + r1[3] * m01,
        -(r1[0] * m12 - r1[1] * m02 + r1[2] * m01),
    )


def _fit_pose(
    pm: list[_Vec3], py: list[_Vec3]
) -> tuple[tuple[float, ...], _Vec3, float] | None:
    """Least-squares rigid pose taking model points ``pm`` onto measured ``py`` (k >= 3).

    Returns (R row-major 9-tuple, t, summed squared residual), or None when the best rotation
    is not unique (degenerate point sets). ``p_measured ~ R p_model + t``. The same fit as the
    estimator's hot path (:func:`_horn_fit`), with R and t formed (for tests and callers that
    need the pose).
    """
    inv = 1.0 / len(pm)
    mx = sum(p[0] for p in pm) * inv
    my = sum(p[1] for p in pm) * inv
    mz = sum(p[2] for p in pm) * inv
    centred = [(p[0] - mx, p[1] - my, p[2] - mz) for p in pm]
    a_sq = sum(x * x + y * y + z * z for x, y, z in centred)
    fit = _horn_fit(centred, a_sq, list(py))
    if fit is None:
        return None
    q0, q1, q2, q3, qq, sum_sq, (yx, yy, yz) = fit
    s = 1.0 / math.sqrt(qq)
    q0, q1, q2, q3 = q0 * s, q1 * s, q2 * s, q3 * s
    r = (
        q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3,
        2.0 * (q1 * q2 - q0 * q3),
        2.0 * (q1 * q3 + q0 * q2),
        2.0 * (q1 * q2 + q0 * q3),
        q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3,
        2.0 * (q2 * q3 - q0 * q1),
        2.0 * (q1 * q3 - q0 * q2),
        2.0 * (q2 * q3 + q0 * q1),
        q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3,
    )
    t = (
        yx - (r[0] * mx + r[1] * my + r[2] * mz),
        yy - (r[3] * mx + r[4] * my + r[5] * mz),
        yz - (r[6] * mx + r[7] * my + r[8] * mz),
    )
    return r, t, sum_sq
