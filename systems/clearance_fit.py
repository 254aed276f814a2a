"""The clearance estimator's per-frame math, compiled: rigid fit of the shoe markers (Horn's
quaternion method, the fast path of ``systems/rigid_fit.py``, tested against its SVD reference in
``tests/systems/test_rigid_fit.py``) and the lowest registered sole point over the ground plane.

One frame is one call of :func:`clearance_from_markers` (numba ``njit``, cached on disk after
the first compilation), so the :class:`~systems.clearance_estimator.ClearanceEstimator` costs
one Drake port read, one compiled call and one output write per frame. ``NUMBA_DISABLE_JIT=1``
runs the very same source as plain Python; the tests compare the two bit for bit
(``tests/interpreted.py``).

Array layouts (built once per estimator by :func:`pack_model`):

* ``bases`` (4,) int64: first coordinate in the 30-vector of each of the leg's four shoe
  markers, -1 where the shoe model does not know that marker;
* ``model`` (16, 6, 3) float64, one block per set of visible markers (bit ``j`` = marker ``j``):
  rows 0-3 the model points of the visible markers (in marker order) minus their centroid,
  row 4 that centroid, row 5 ``[usable (0/1), sum of the squared norms of rows 0-3, count]``;
* ``plane`` (5,) float64: ``[n_x, n_y, n_z, d, residual_threshold_m]`` (unit normal, offset
  ``d = n . point`` [m], largest RMS fit residual [m]);
* ``sole`` (P, 3) float64: anterior sole points in the shoe frame [m] (hull vertices).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

NUM_SHOE_MARKERS = 4
"""Markers per shoe (the marker layout's heel, lateral, medial and toe markers)."""

# Named offsets of the array layouts above (the kernels index with these, never bare numbers).
CENTROID_ROW = 4  # row of a ``model`` block holding the model centroid
INFO_ROW = 5  # row of a ``model`` block holding [usable, sum of squared norms, count]
INFO_USABLE, INFO_SUM_SQ, INFO_COUNT = 0, 1, 2  # columns of INFO_ROW
MODEL_ROWS = INFO_ROW + 1
"""Rows of one visible-marker-set block of ``model`` (see the module docstring)."""
PLANE_NX, PLANE_NY, PLANE_NZ, PLANE_D, PLANE_MAX_RMS = range(5)
PLANE_SIZE = 5
"""Entries of ``plane``: unit normal, offset d [m], largest RMS fit residual [m]."""
OUT_CLEARANCE, OUT_VALID = 0, 1
OUT_SIZE = 2
"""Entries of ``out``: clearance [m] (NaN when invalid), validity (0/1)."""


def pack_model(
    model_points: np.ndarray, coordinate_bases: list[int], min_markers: int
) -> tuple[np.ndarray, np.ndarray]:
    """``(bases, model)`` arrays of the module docstring, from the shoe's marker model.

    ``model_points`` (4, 3) [m], NaN rows for markers the shoe model does not know;
    ``coordinate_bases``: first coordinate of each shoe marker in the 30-vector; sets with
    fewer than ``min_markers`` known, visible markers are left unusable (invalid clearance).
    """
    known = ~np.isnan(model_points).any(axis=1)
    bases = np.array(
        [base if known[j] else -1 for j, base in enumerate(coordinate_bases)], dtype=np.int64
    )
    model = np.zeros((1 << NUM_SHOE_MARKERS, MODEL_ROWS, 3))
    for mask in range(1 << NUM_SHOE_MARKERS):
        rows = [j for j in range(NUM_SHOE_MARKERS) if mask >> j & 1]
        if len(rows) < min_markers or not all(known[rows]):
            continue
        pts = model_points[rows]
        centroid = pts.mean(axis=0)
        centred = pts - centroid
        model[mask, : len(rows)] = centred
        model[mask, CENTROID_ROW] = centroid
        info = model[mask, INFO_ROW]
        info[INFO_USABLE] = 1.0
        info[INFO_SUM_SQ] = float(np.sum(centred * centred))
        info[INFO_COUNT] = float(len(rows))
    return bases, model


@njit(cache=True)
def _cofactors(
    a0: float, a1: float, a2: float, a3: float,
    b0: float, b1: float, b2: float, b3: float,
    c0: float, c1: float, c2: float, c3: float,
) -> tuple[float, float, float, float]:
    """Signed 3x3 minors of the 3x4 matrix [a; b; c] (a column of an adjugate, up to sign)."""
    m01 = b0 * c1 - b1 * c0
    m02 = b0 * c2 - b2 * c0
    m03 = b0 * c3 - b3 * c0
    m12 = b1 * c2 - b2 * c1
    m13 = b1 * c3 - b3 * c1
    m23 = b2 * c3 - b3 * c2
    return (
        a1 * m23 - a2 * m13 + a3 * m12,
        -(a0 * m23 - a2 * m03 + a3 * m02),
        a0 * m13 - a1 * m03 + a3 * m01,
        -(a0 * m12 - a1 * m02 + a2 * m01),
    )


@njit("(float64[:, ::1], float64, int64, float64[:, ::1])", cache=True)
def horn_fit(
    centred: np.ndarray, a_sq: float, k: int, meas: np.ndarray
) -> tuple[bool, float, float, float, float, float, float, float, float, float]:
    """Least-squares rotation taking ``k`` (>= 3) centred model points onto measured points.

    ``centred`` rows 0..k-1: the model points minus their centroid [m]; ``a_sq``: the sum of
    their squared norms [m^2]; ``meas`` rows 0..k-1: the measured points [m], same order.
    Returns ``(ok, q0, q1, q2, q3, qq, sum_sq, bx, by, bz)``: an unnormalised rotation
    quaternion q (``qq = |q|^2``, scalar first), the summed squared residual of the best rigid
    fit [m^2] and the measured centroid b [m]; ``ok`` is False when the best rotation is not
    unique (degenerate point sets).

    The quaternion form of the problem (Horn 1987; QCP, Theobald 2005): with ``S = sum a_i
    b_i^T`` (a centred, so b need not be), the best rotation is the unit quaternion of the
    largest eigenvalue ``lambda`` of the symmetric 4x4 key matrix K(S), found by Newton's
    method on its characteristic polynomial from the upper bound ``(|a|^2 + |b|^2) / 2``; q is
    a column of the adjugate of ``K - lambda I`` (``= c q q^T``), the one with the largest
    diagonal entry (its ``|q_i| >= 1/2``, so it is never a roundoff-level column); the summed
    squared residual is ``|a|^2 + |b|^2 - 2 lambda``. Equal to the SVD (Kabsch) fit.

    Long: one compiled kernel, called once per frame: the centring, the 4x4 Horn matrix, its
    eigen-solve and the rotation inline, with no Python call between them.
    """
    inv = 1.0 / k
    yx = yy = yz = 0.0
    for i in range(k):
        yx += meas[i, 0]
        yy += meas[i, 1]
        yz += meas[i, 2]
    yx *= inv
    yy *= inv
    yz *= inv
    sxx = sxy = sxz = syx = syy = syz = szx = szy = szz = b_sq = 0.0
    for i in range(k):
        ax, ay, az = centred[i, 0], centred[i, 1], centred[i, 2]
        bx = meas[i, 0] - yx
        by = meas[i, 1] - yy
        bz = meas[i, 2] - yz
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
        q0, q1, q2, q3 = _cofactors(
            k01, m11, k12, k13, k02, k12, m22, k23, k03, k13, k23, m33
        )
    elif e1 >= e2 and e1 >= e3:
        q0, q1, q2, q3 = _cofactors(
            m00, k01, k02, k03, k02, k12, m22, k23, k03, k13, k23, m33
        )
    elif e2 >= e3:
        q0, q1, q2, q3 = _cofactors(
            m00, k01, k02, k03, k01, m11, k12, k13, k03, k13, k23, m33
        )
    else:
        q0, q1, q2, q3 = _cofactors(
            m00, k01, k02, k03, k01, m11, k12, k13, k02, k12, m22, k23
        )
    qq = q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3
    scale = lam * lam * lam
    ok = qq > 1e-20 * scale * scale and math.isfinite(qq)
    return ok, q0, q1, q2, q3, qq, g - 2.0 * lam, yx, yy, yz


@njit(
    "void(float64[::1], int64[::1], float64[:, :, ::1], float64[::1], float64[:, ::1], "
    "float64[::1])",
    cache=True,
)
def clearance_from_markers(
    markers: np.ndarray,
    bases: np.ndarray,
    model: np.ndarray,
    plane: np.ndarray,
    sole: np.ndarray,
    out: np.ndarray,
) -> None:
    """Write ``[clearance (m) or NaN, valid (0/1)]`` of one frame into ``out`` (2,).

    ``markers`` (30,) [m], NaN = occluded. With the fit ``p_measured ~ R (p_model - a_mean) +
    b_mean``, the clearance is ``min_i p_i . m + n . b_mean - m . a_mean - d`` with
    ``m = R^T n`` (the estimator's equation, :mod:`systems.clearance_estimator`). Invalid
    (NaN, 0) when fewer than ``min_markers`` markers are visible, the geometry is degenerate
    or the RMS residual exceeds the threshold.
    """
    meas = np.empty((NUM_SHOE_MARKERS, 3))
    mask = 0
    k = 0
    for j in range(NUM_SHOE_MARKERS):
        base = bases[j]
        if base < 0:
            continue
        x, y, z = markers[base], markers[base + 1], markers[base + 2]
        if x == x and y == y and z == z:  # not NaN
            mask |= 1 << j
            meas[k, 0] = x
            meas[k, 1] = y
            meas[k, 2] = z
            k += 1
    block = model[mask]
    if block[INFO_ROW, INFO_USABLE] == 0.0:  # fewer than min_markers visible
        out[OUT_CLEARANCE] = np.nan
        out[OUT_VALID] = 0.0
        return
    ok, q0, q1, q2, q3, qq, sum_sq, bx, by, bz = horn_fit(
        block, block[INFO_ROW, INFO_SUM_SQ], k, meas
    )
    if not ok:  # degenerate geometry (e.g. every marker at one point)
        out[OUT_CLEARANCE] = np.nan
        out[OUT_VALID] = 0.0
        return
    rms = math.sqrt(max(sum_sq, 0.0) / k)
    if not rms <= plane[PLANE_MAX_RMS]:
        out[OUT_CLEARANCE] = np.nan
        out[OUT_VALID] = 0.0
        return
    nx, ny, nz = plane[PLANE_NX], plane[PLANE_NY], plane[PLANE_NZ]
    # m = R^T n with R the rotation of the unnormalised quaternion q (|q|^2 = qq): the
    # columns of qq * R dotted with n
    w = 1.0 / qq
    q00, q11, q22, q33 = q0 * q0, q1 * q1, q2 * q2, q3 * q3
    q01, q02, q03 = q0 * q1, q0 * q2, q0 * q3
    q12, q13, q23 = q1 * q2, q1 * q3, q2 * q3
    dx = ((q00 + q11 - q22 - q33) * nx + 2.0 * ((q12 + q03) * ny + (q13 - q02) * nz)) * w
    dy = ((q00 - q11 + q22 - q33) * ny + 2.0 * ((q12 - q03) * nx + (q23 + q01) * nz)) * w
    dz = ((q00 - q11 - q22 + q33) * nz + 2.0 * ((q13 + q02) * nx + (q23 - q01) * ny)) * w
    low = np.inf
    for i in range(sole.shape[0]):
        v = sole[i, 0] * dx + sole[i, 1] * dy + sole[i, 2] * dz
        if v < low:
            low = v
    # n . t - d with t = b_mean - R a_mean, and n . R a_mean = m . a_mean
    c = block[CENTROID_ROW]
    offset = nx * bx + ny * by + nz * bz - (dx * c[0] + dy * c[1] + dz * c[2]) - plane[PLANE_D]
    out[OUT_CLEARANCE] = low + offset
    out[OUT_VALID] = 1.0


@njit(
    "void(float64[::1], int64[:, ::1], float64[:, :, :, ::1], float64[:, ::1], float64[:, ::1], "
    "int64[::1], float64[::1])",
    cache=True,
)
def clearance_batch(
    markers: np.ndarray,
    bases: np.ndarray,
    model: np.ndarray,
    plane: np.ndarray,
    sole: np.ndarray,
    sole_start: np.ndarray,
    out: np.ndarray,
) -> None:
    """:func:`clearance_from_markers` for each of N estimators: instance ``i`` reads its 30
    markers from ``markers[30 i:]`` (the marker layout's size, ``markers.shape[0] // N``) with
    its ``bases[i]``, ``model[i]``, ``plane[i]`` and sole points ``sole[sole_start[i]:
    sole_start[i + 1]]`` (each instance's hull, stacked), and writes its ``[clearance,
    valid]`` to ``out[2 i:2 i + 2]``."""
    batch = bases.shape[0]
    k = markers.shape[0] // batch
    for i in range(batch):
        clearance_from_markers(
            markers[k * i : k * i + k], bases[i], model[i], plane[i],
            sole[sole_start[i] : sole_start[i + 1]], out[OUT_SIZE * i : OUT_SIZE * i + OUT_SIZE],
        )
