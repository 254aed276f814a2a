"""The shoe-fit kernels, compiled: the clearance estimator's per-frame math and the per-frame
checks of the two monitors that read the same fit (the ground monitor's foot-flat belt slope,
the marker monitor's slip and swap tests).

Every kernel here calls the one rigid fit of the shoe markers, Horn's quaternion method
(:func:`horn_fit`, the fast path of ``systems/rigid_fit.py``, tested against its SVD reference
in ``tests/systems/test_rigid_fit.py``). They live in one file because numba's on-disk cache is
keyed on a kernel's own file: a kernel in another file calling :func:`horn_fit` would keep stale
machine code after a change here.

- :func:`clearance_from_markers`: the lowest registered sole point over the ground plane
  (:class:`~systems.clearance_estimator.ClearanceEstimator`, one call per frame);
- :func:`ground_step`: one step of :class:`~systems.ground_monitor.GroundMonitor` (the slope
  of the feet's foot-flat path along the belt against the ground plane);
- :func:`marker_step`: one step of :class:`~systems.marker_monitor.MarkerMonitor` (a slipped
  marker by the leave-one-out fits, swapped labels by the swapped fits and the feet's sides).

Each is numba ``njit``, cached on disk after the first compilation; ``NUMBA_DISABLE_JIT=1``
runs the very same source as plain Python; the tests compare the two bit for bit
(``tests/interpreted.py``).

Array layouts of the fit (built once per shoe by :func:`pack_model`):

* ``bases`` (4,) int64: first coordinate in the marker vector of each of the leg's four shoe
  markers, -1 where the shoe model does not know that marker;
* ``model`` (16, 6, 3) float64, one block per set of visible markers (bit ``j`` = marker ``j``):
  rows 0-3 the model points of the visible markers (in marker order) minus their centroid,
  row 4 that centroid, row 5 ``[usable (0/1), sum of the squared norms of rows 0-3, count]``;
* ``plane`` (5,) float64: ``[n_x, n_y, n_z, d, residual_threshold_m]`` (unit normal, offset
  ``d = n . point`` [m], largest RMS fit residual [m]);
* ``sole`` (P, 3) float64: anterior sole points in the shoe frame [m] (hull vertices).

The monitors' layouts are stated with their kernels below.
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
    ``coordinate_bases``: first coordinate of each shoe marker in the marker vector; sets with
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

    ``markers`` (3M,) [m], NaN = occluded. With the fit ``p_measured ~ R (p_model - a_mean) +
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


# --------------------------------------------------------------------------------------------
# The pose of one shoe (the monitors' kernels)
# --------------------------------------------------------------------------------------------


@njit("void(float64[::1], int64[::1], float64[:, ::1])", cache=True)
def gather_shoe(markers: np.ndarray, bases: np.ndarray, meas: np.ndarray) -> None:
    """The leg's four shoe markers from the marker vector ``markers`` (3M) into ``meas``
    (4, 3) [m], in marker order; a marker the shoe model does not know (``bases`` -1) is a
    NaN row."""
    for j in range(NUM_SHOE_MARKERS):
        base = bases[j]
        for a in range(3):
            meas[j, a] = markers[base + a] if base >= 0 else np.nan


@njit("float64(float64[:, ::1], float64[:, :, ::1], float64[:, ::1])", cache=True)
def fit_pose(meas: np.ndarray, model: np.ndarray, pose: np.ndarray) -> float:
    """RMS residual [m] of the rigid fit of a shoe model (``model``, :func:`pack_model`) onto
    ``meas`` (4, 3) [m] (marker order, NaN rows missing); NaN when the visible markers are not
    a usable set or the geometry is degenerate. Writes the pose into ``pose`` (4, 3): rows 0-2
    the rotation R (shoe -> lab), row 3 the translation t (``p_lab = R p_shoe + t``)."""
    pts = np.empty((NUM_SHOE_MARKERS, 3))
    mask = 0
    k = 0
    for j in range(NUM_SHOE_MARKERS):
        x, y, z = meas[j, 0], meas[j, 1], meas[j, 2]
        if x == x and y == y and z == z:  # not NaN
            mask |= 1 << j
            pts[k, 0] = x
            pts[k, 1] = y
            pts[k, 2] = z
            k += 1
    block = model[mask]
    if block[INFO_ROW, INFO_USABLE] == 0.0:
        return np.nan
    ok, q0, q1, q2, q3, qq, sum_sq, bx, by, bz = horn_fit(
        block, block[INFO_ROW, INFO_SUM_SQ], k, pts
    )
    if not ok:
        return np.nan
    w = 1.0 / qq
    q00, q11, q22, q33 = q0 * q0, q1 * q1, q2 * q2, q3 * q3
    q01, q02, q03 = q0 * q1, q0 * q2, q0 * q3
    q12, q13, q23 = q1 * q2, q1 * q3, q2 * q3
    pose[0, 0] = (q00 + q11 - q22 - q33) * w
    pose[0, 1] = 2.0 * (q12 - q03) * w
    pose[0, 2] = 2.0 * (q13 + q02) * w
    pose[1, 0] = 2.0 * (q12 + q03) * w
    pose[1, 1] = (q00 - q11 + q22 - q33) * w
    pose[1, 2] = 2.0 * (q23 - q01) * w
    pose[2, 0] = 2.0 * (q13 - q02) * w
    pose[2, 1] = 2.0 * (q23 + q01) * w
    pose[2, 2] = (q00 - q11 - q22 + q33) * w
    c = block[CENTROID_ROW]
    b = (bx, by, bz)
    for i in range(3):
        pose[3, i] = b[i] - (pose[i, 0] * c[0] + pose[i, 1] * c[1] + pose[i, 2] * c[2])
    return math.sqrt(max(sum_sq, 0.0) / k)


# --------------------------------------------------------------------------------------------
# The ground monitor's step (systems/ground_monitor.py)
# --------------------------------------------------------------------------------------------
#
# Per leg and control step: the shoe's pose from its markers; in stance (the gait-phase input
# not SWING) the sole's pitch against the ground plane, and the height above the plane and the
# travel along it of one point of the sole (``pref``, the shoe-frame reference point) go into a
# ring of the last ``window`` usable frames (a leg's frames count once its gait phase is
# synchronised: its cycle count above 0, before which the phase reads early stance throughout).
# The stance's foot-flat window is the full ring in
# which the pitch varies least (the foot translates with the belt without rotating) and the
# foot travelled at least ``min_travel``; the least-squares slope of height against travel in
# it is the belt's slope against the plane (a treadmill belt carries the stance foot along its
# own surface). At toe-off (SWING) the stance is decided when its window varied by at most
# ``flat_spread``; ``confirm`` consecutive decided stances (either leg) beyond ``max_error``
# latch the mismatch. Overground the stance foot does not travel: nothing is decided.
#
# config (GC_SIZE,) float64; plane (GP_SIZE,) float64: unit normal, offset d, unit forward
# direction in the plane; bases (2, 4) int64 and model (2, 16, 6, 3) float64: per leg the
# arrays of pack_model; pref (2, 3) float64: per leg the reference point in the shoe frame [m];
# gait (4,): the legs' Phase codes, then their cycle counts. State x: the GS_* entries, then
# per leg GL_HEADER entries and a ring of 3 * window values (pitch [deg], height [m], travel
# [m]).

GC_WINDOW = 0  # frames of a foot-flat window
GC_FLAT_SPREAD = 1  # largest range of the sole's pitch in a foot-flat window [deg]
GC_MIN_TRAVEL = 2  # least travel of the reference point along the plane in it [m]
GC_MAX_ERROR = 3  # largest slope error of a decided stance [deg]
GC_CONFIRM = 4  # consecutive decided stances beyond it for a mismatch
GC_MAX_RMS = 5  # largest RMS fit residual of a usable frame [m]
GC_SWING = 6  # the Phase code of swing (passed in: the cache is keyed on this file only)
GC_SIZE = 7
GP_N, GP_D, GP_F = 0, 3, 4  # plane: normal (0..2), offset d, forward direction (4..6)
GP_SIZE = 7
GS_MISMATCH = 0  # latched mismatch (0/1)
GS_CONSECUTIVE = 1  # consecutive decided stances beyond max_error
GS_ERROR = 2  # 2, 3: the last decided slope error of the left, right foot [deg]; NaN before
GS_DECIDED = 4  # stances decided so far
GS_MISMATCH_LEG = 5  # the leg (0 left, 1 right) whose stance latched the mismatch; -1 before
GS_LAST_LEG = 6  # the leg of the last decided stance; -1 before
GS_LEG = 7  # the per-leg blocks start here
GL_IN_STANCE, GL_FILLED, GL_HEAD, GL_BEST_SPREAD, GL_BEST_ERROR = range(5)
GL_HEADER = 5  # then the ring: 3 * window values


def ground_state(window: int) -> np.ndarray:
    """The ground monitor's initial state for a ``window`` of frames (layout above)."""
    leg_size = GL_HEADER + 3 * window
    x = np.zeros(GS_LEG + 2 * leg_size)
    x[GS_ERROR : GS_ERROR + 2] = np.nan
    x[GS_MISMATCH_LEG] = x[GS_LAST_LEG] = -1.0
    for leg in range(2):
        o = GS_LEG + leg * leg_size
        x[o + GL_BEST_SPREAD] = np.inf
        x[o + GL_BEST_ERROR] = np.nan
    return x


@njit("int64(float64[::1], int64, int64, float64[::1])", cache=True)
def _decide_stance(x: np.ndarray, o: int, leg: int, config: np.ndarray) -> int:
    """A stance ends: its foot-flat slope error into the state; 1 when an output changed."""
    if not x[o + GL_BEST_SPREAD] <= config[GC_FLAT_SPREAD]:
        return 0  # no foot-flat window in this stance (or the foot never travelled)
    error = x[o + GL_BEST_ERROR]
    x[GS_ERROR + leg] = error
    x[GS_DECIDED] += 1.0
    x[GS_LAST_LEG] = float(leg)
    if abs(error) > config[GC_MAX_ERROR]:
        x[GS_CONSECUTIVE] += 1.0
    else:
        x[GS_CONSECUTIVE] = 0.0
    if x[GS_CONSECUTIVE] >= config[GC_CONFIRM] and x[GS_MISMATCH] == 0.0:
        x[GS_MISMATCH] = 1.0
        x[GS_MISMATCH_LEG] = float(leg)
    return 1


@njit(
    "int64(float64[::1], float64[::1], float64[::1], float64[::1], int64[:, ::1], "
    "float64[:, :, :, ::1], float64[::1], float64[:, ::1])",
    cache=True,
)
def ground_step(
    x: np.ndarray,
    markers: np.ndarray,
    gait: np.ndarray,
    config: np.ndarray,
    bases: np.ndarray,
    model: np.ndarray,
    plane: np.ndarray,
    pref: np.ndarray,
) -> int:
    """One step of the ground monitor (the layout above): ``x`` advanced in place; returns 1
    when the mismatch flag or a leg's slope error changed, else 0.

    Long: the foot-flat window search and the stance decision of both legs are one compiled
    step by design (one call per control step, the state in the Drake context).
    """
    window = int(config[GC_WINDOW])
    leg_size = GL_HEADER + 3 * window
    nx, ny, nz, d = plane[GP_N], plane[GP_N + 1], plane[GP_N + 2], plane[GP_D]
    fx, fy, fz = plane[GP_F], plane[GP_F + 1], plane[GP_F + 2]
    meas = np.empty((NUM_SHOE_MARKERS, 3))
    pose = np.empty((4, 3))
    changed = 0
    for leg in range(2):
        o = GS_LEG + leg * leg_size
        if gait[leg] == config[GC_SWING] or not gait[2 + leg] > 0.0:
            if x[o + GL_IN_STANCE] > 0.5:
                changed |= _decide_stance(x, o, leg, config)
            x[o + GL_IN_STANCE] = 0.0
            continue
        if x[o + GL_IN_STANCE] < 0.5:  # a stance begins: an empty ring, nothing found yet
            x[o + GL_IN_STANCE] = 1.0
            x[o + GL_FILLED] = 0.0
            x[o + GL_HEAD] = 0.0
            x[o + GL_BEST_SPREAD] = np.inf
            x[o + GL_BEST_ERROR] = np.nan
        gather_shoe(markers, bases[leg], meas)
        rms = fit_pose(meas, model[leg], pose)
        if not rms <= config[GC_MAX_RMS]:
            x[o + GL_FILLED] = 0.0  # an unusable frame breaks the window
            continue
        # the plane's normal in the shoe frame (m = R^T n): the sole's pitch against the plane
        mx = pose[0, 0] * nx + pose[1, 0] * ny + pose[2, 0] * nz
        mz = pose[0, 2] * nx + pose[1, 2] * ny + pose[2, 2] * nz
        pitch = math.degrees(math.atan2(mx, mz))
        px = pose[0, 0] * pref[leg, 0] + pose[0, 1] * pref[leg, 1] + pose[0, 2] * pref[leg, 2]
        py = pose[1, 0] * pref[leg, 0] + pose[1, 1] * pref[leg, 1] + pose[1, 2] * pref[leg, 2]
        pz = pose[2, 0] * pref[leg, 0] + pose[2, 1] * pref[leg, 1] + pose[2, 2] * pref[leg, 2]
        px += pose[3, 0]
        py += pose[3, 1]
        pz += pose[3, 2]
        ring = o + GL_HEADER
        head = int(x[o + GL_HEAD])
        x[ring + 3 * head] = pitch
        x[ring + 3 * head + 1] = nx * px + ny * py + nz * pz - d
        x[ring + 3 * head + 2] = fx * px + fy * py + fz * pz
        x[o + GL_HEAD] = float((head + 1) % window)
        filled = min(window, int(x[o + GL_FILLED]) + 1)
        x[o + GL_FILLED] = float(filled)
        if filled < window:
            continue
        lo, hi, s_lo, s_hi, s_sum, h_sum = np.inf, -np.inf, np.inf, -np.inf, 0.0, 0.0
        for i in range(window):
            p, h, s = x[ring + 3 * i], x[ring + 3 * i + 1], x[ring + 3 * i + 2]
            lo, hi = min(lo, p), max(hi, p)
            s_lo, s_hi = min(s_lo, s), max(s_hi, s)
            s_sum += s
            h_sum += h
        spread = hi - lo
        if not spread < x[o + GL_BEST_SPREAD] or s_hi - s_lo < config[GC_MIN_TRAVEL]:
            continue
        s_mean, h_mean = s_sum / window, h_sum / window
        sxx = sxh = 0.0
        for i in range(window):
            ds = x[ring + 3 * i + 2] - s_mean
            sxx += ds * ds
            sxh += ds * (x[ring + 3 * i + 1] - h_mean)
        x[o + GL_BEST_SPREAD] = spread
        x[o + GL_BEST_ERROR] = math.degrees(math.atan(sxh / sxx))
    return changed


@njit(
    "int64(float64[::1], int64[::1], float64[::1], float64[::1], float64[:, ::1], "
    "int64[:, :, ::1], float64[:, :, :, :, ::1], float64[:, ::1], float64[:, :, ::1])",
    cache=True,
)
def ground_step_batch(
    x: np.ndarray,
    starts: np.ndarray,
    markers: np.ndarray,
    gait: np.ndarray,
    config: np.ndarray,
    bases: np.ndarray,
    model: np.ndarray,
    plane: np.ndarray,
    pref: np.ndarray,
) -> int:
    """:func:`ground_step` for each of N ground monitors: instance ``i`` advances its state
    ``x[starts[i]:starts[i + 1]]`` (each instance's window sets its size) from its markers
    (``markers[k i:k i + k]``, ``k`` the marker layout's size, ``markers.shape[0] // N``) and
    its ``gait[4 i:4 i + 4]`` with its ``config[i]``, ``bases[i]``, ``model[i]``, ``plane[i]``
    and ``pref[i]``; returns 1 when an output of any instance changed."""
    batch = config.shape[0]
    k = markers.shape[0] // batch
    changed = 0
    for i in range(batch):
        changed |= ground_step(
            x[starts[i] : starts[i + 1]], markers[k * i : k * i + k], gait[4 * i : 4 * i + 4],
            config[i], bases[i], model[i], plane[i], pref[i],
        )
    return changed


# --------------------------------------------------------------------------------------------
# The marker monitor's step (systems/marker_monitor.py)
# --------------------------------------------------------------------------------------------
#
# Per control step, on each leg's shoe markers: the labelled fit's RMS residual r. A slip: all
# four markers seen, r >= slip_min and the best of the four fits that leave one marker out at
# most slip_ratio * r (the other three still fit the shoe: that one moved on it); a leaky count
# of such frames naming the same marker reaches slip_frames. A swap: the labelled fit worse
# than bad (or unusable with >= 3 markers seen), and the fit with two of the leg's markers
# exchanged, or one marker exchanged with the other shoe's marker of the same name (both shoes
# then fit), at most good, for swap_frames consecutive frames. The sides: the left shoe's
# markers right of the pelvis midline and the right shoe's left of it (by at least side_min)
# for swap_frames frames. The first confirmed finding of a leg latches its code. Each step also
# says whether each leg's gait markers are there (its PP2, LASI and RASI: what the gait phase
# needs; without them the phase holds, a swing held for seconds while the foot stands).
#
# config (MC_SIZE,) float64; layout (4,) int64: first coordinates of LASI, RASI, LPP2, RPP2 in
# the marker vector; bases (2, 4) int64 and model (2, 16, 6, 3) float64 as for the ground monitor.
# State x: the MS_* entries, then per leg ML_SIZE entries.

MC_SLIP_MIN = 0  # least labelled residual of a slip frame [m]
MC_SLIP_RATIO = 1  # the best leave-one-out residual at most this fraction of it
MC_SLIP_FRAMES = 2  # net slip frames naming one marker for a slip
MC_BAD = 3  # labelled residual above which swaps are tried [m]
MC_GOOD = 4  # a swapped fit at most this [m]
MC_SWAP_FRAMES = 5  # consecutive frames of one swap (or of the sides) for a swap
MC_SIDE_MIN = 6  # least distance of each foot from the pelvis midline for the sides [m]
MC_SIZE = 7
CODE_SLIP = 16  # + j: marker j (FOOT_MARKERS order) slipped on the shoe
CODE_PAIR = 32  # + 4 a + b (a < b): markers a and b of the shoe exchanged
CODE_CROSS = 64  # + j: marker j exchanged with the other shoe's marker j
CODE_SIDES = 128  # the left and right shoes' markers exchanged
MS_SWAP, MS_SLIP, MS_SIDES_COUNT = 0, 1, 2  # latched swap and slip flags (0/1), sides count
MS_LEG = 3  # the per-leg blocks start here
ML_CODE, ML_RESIDUAL, ML_SLIP_MARKER, ML_SLIP_COUNT, ML_SWAP_CODE, ML_SWAP_COUNT = range(6)
ML_GAIT = 6  # 1 when the leg's gait markers (its PP2, LASI, RASI) are all seen this step
ML_SIZE = 7
ML_LASI, ML_RASI, ML_PP2 = 0, 1, 2  # layout: LASI, RASI, then PP2 of the left, right leg


def marker_state() -> np.ndarray:
    """The marker monitor's initial state (layout above)."""
    x = np.zeros(MS_LEG + 2 * ML_SIZE)
    for leg in range(2):
        o = MS_LEG + leg * ML_SIZE
        x[o + ML_RESIDUAL] = np.nan
        x[o + ML_SLIP_MARKER] = -1.0
        x[o + ML_GAIT] = 1.0  # until a step says otherwise
    return x


@njit("float64(float64[:, ::1], int64, float64[:, :, ::1], float64[:, ::1])", cache=True)
def _without(meas: np.ndarray, j: int, model: np.ndarray, pose: np.ndarray) -> float:
    """The fit's RMS residual [m] with marker ``j`` left out."""
    trial = meas.copy()
    trial[j, 0] = trial[j, 1] = trial[j, 2] = np.nan
    return fit_pose(trial, model, pose)


@njit("int64(float64[:, :, ::1], float64[::1], float64[:, :, :, ::1], float64[::1], int64, "
      "float64[:, ::1])", cache=True)
def _swap_hypothesis(meas: np.ndarray, r: np.ndarray, model: np.ndarray, config: np.ndarray,
                     leg: int, pose: np.ndarray) -> int:
    """The swap code that explains leg ``leg``'s bad fit this frame (0: none): two of its
    markers exchanged, or one exchanged with the other shoe's (both shoes then fit)."""
    good = config[MC_GOOD]
    best, code = good, 0
    for a in range(NUM_SHOE_MARKERS):
        if meas[leg, a, 0] != meas[leg, a, 0]:
            continue
        for b in range(a + 1, NUM_SHOE_MARKERS):
            if meas[leg, b, 0] != meas[leg, b, 0]:
                continue
            trial = meas[leg].copy()
            for i in range(3):
                trial[a, i], trial[b, i] = meas[leg, b, i], meas[leg, a, i]
            rr = fit_pose(trial, model[leg], pose)
            if rr <= best:
                best, code = rr, CODE_PAIR + 4 * a + b
    other = 1 - leg
    for j in range(NUM_SHOE_MARKERS):
        if meas[leg, j, 0] != meas[leg, j, 0] or meas[other, j, 0] != meas[other, j, 0]:
            continue
        mine = meas[leg].copy()
        theirs = meas[other].copy()
        for i in range(3):
            mine[j, i], theirs[j, i] = meas[other, j, i], meas[leg, j, i]
        r_mine = fit_pose(mine, model[leg], pose)
        r_theirs = fit_pose(theirs, model[other], pose)
        worst = max(r_mine, r_theirs)
        if worst <= best:
            best, code = worst, CODE_CROSS + j
    return code


@njit("int64(float64[::1], float64[::1], float64[::1], int64[::1], int64[:, ::1], "
      "float64[:, :, :, ::1])", cache=True)
def marker_step(x: np.ndarray, markers: np.ndarray, config: np.ndarray, layout: np.ndarray,
                bases: np.ndarray, model: np.ndarray) -> int:
    """One step of the marker monitor (the layout above): ``x`` advanced in place; returns 1
    when a flag, a leg's code or its gait markers' presence changed, else 0 (the residuals
    change every step).

    Long: the slip, swap and sides tests of both legs are one compiled step by design (one
    call per control step, the state in the Drake context).
    """
    meas = np.empty((2, NUM_SHOE_MARKERS, 3))
    pose = np.empty((4, 3))
    r = np.empty(2)
    seen = np.zeros(2, dtype=np.int64)
    changed = 0
    pelvis_seen = True
    for i in (layout[ML_LASI], layout[ML_RASI]):
        pelvis_seen &= markers[i] == markers[i] and markers[i + 2] == markers[i + 2]
    for leg in range(2):
        gather_shoe(markers, bases[leg], meas[leg])
        for j in range(NUM_SHOE_MARKERS):
            seen[leg] += meas[leg, j, 0] == meas[leg, j, 0]
        r[leg] = fit_pose(meas[leg], model[leg], pose)
        o = MS_LEG + leg * ML_SIZE
        x[o + ML_RESIDUAL] = r[leg]
        i = layout[ML_PP2 + leg]
        gait = 1.0 if pelvis_seen and markers[i] == markers[i] and markers[i + 2] == markers[
            i + 2] else 0.0
        if gait != x[o + ML_GAIT]:
            x[o + ML_GAIT] = gait
            changed = 1
    for leg in range(2):
        o = MS_LEG + leg * ML_SIZE
        swap = 0
        if seen[leg] >= 3 and not r[leg] <= config[MC_BAD]:
            swap = _swap_hypothesis(meas, r, model, config, leg, pose)
        if swap != 0 and swap == x[o + ML_SWAP_CODE]:
            x[o + ML_SWAP_COUNT] += 1.0
        elif swap != 0:
            x[o + ML_SWAP_CODE], x[o + ML_SWAP_COUNT] = float(swap), 1.0
        elif seen[leg] >= 3:  # evidence against a swap (markers seen, none explains them)
            x[o + ML_SWAP_CODE], x[o + ML_SWAP_COUNT] = 0.0, 0.0
        # a slip: four markers, a residual, and three of them fitting without the fourth
        if seen[leg] == 4 and r[leg] == r[leg] and swap == 0:
            marker = -1
            if r[leg] >= config[MC_SLIP_MIN]:
                best = np.inf
                for j in range(NUM_SHOE_MARKERS):
                    rj = _without(meas[leg], j, model[leg], pose)
                    if rj < best:
                        best, marker = rj, j
                if not best <= config[MC_SLIP_RATIO] * r[leg]:
                    marker = -1
            count = x[o + ML_SLIP_COUNT]
            if marker >= 0 and marker == x[o + ML_SLIP_MARKER]:
                count += 1.0
            elif marker >= 0:
                count -= 1.0
                if count <= 0.0:
                    x[o + ML_SLIP_MARKER], count = float(marker), 1.0
            else:
                count = max(0.0, count - 1.0)
            x[o + ML_SLIP_COUNT] = count
        if x[o + ML_CODE] != 0.0:
            continue
        if x[o + ML_SWAP_COUNT] >= config[MC_SWAP_FRAMES]:
            x[o + ML_CODE] = x[o + ML_SWAP_CODE]
            x[MS_SWAP] = 1.0
            changed = 1
        elif x[o + ML_SLIP_COUNT] >= config[MC_SLIP_FRAMES]:
            x[o + ML_CODE] = float(CODE_SLIP + int(x[o + ML_SLIP_MARKER]))
            x[MS_SLIP] = 1.0
            changed = 1
    # the sides: each shoe's markers on the other side of the pelvis midline
    ia, ib = layout[ML_LASI], layout[ML_RASI]
    ux, uy, uz = markers[ia] - markers[ib], markers[ia + 1] - markers[ib + 1], \
        markers[ia + 2] - markers[ib + 2]
    norm = math.sqrt(ux * ux + uy * uy + uz * uz)
    if norm == norm and norm > 0.0 and seen[0] > 0 and seen[1] > 0:
        side = np.zeros(2)
        for leg in range(2):
            acc = 0.0
            for j in range(NUM_SHOE_MARKERS):
                if meas[leg, j, 0] == meas[leg, j, 0]:
                    acc += ((meas[leg, j, 0] - 0.5 * (markers[ia] + markers[ib])) * ux
                            + (meas[leg, j, 1] - 0.5 * (markers[ia + 1] + markers[ib + 1])) * uy
                            + (meas[leg, j, 2] - 0.5 * (markers[ia + 2] + markers[ib + 2])) * uz)
            side[leg] = acc / (norm * seen[leg])  # > 0: left of the midline
        if side[0] < -config[MC_SIDE_MIN] and side[1] > config[MC_SIDE_MIN]:
            x[MS_SIDES_COUNT] += 1.0
        else:
            x[MS_SIDES_COUNT] = 0.0
        if x[MS_SIDES_COUNT] >= config[MC_SWAP_FRAMES] and x[MS_SWAP] == 0.0:
            for leg in range(2):
                x[MS_LEG + leg * ML_SIZE + ML_CODE] = float(CODE_SIDES)
            x[MS_SWAP] = 1.0
            changed = 1
    return changed


@njit(
    "int64(float64[::1], float64[::1], float64[:, ::1], int64[::1], int64[:, :, ::1], "
    "float64[:, :, :, :, ::1])",
    cache=True,
)
def marker_step_batch(x: np.ndarray, markers: np.ndarray, config: np.ndarray,
                      layout: np.ndarray, bases: np.ndarray, model: np.ndarray) -> int:
    """:func:`marker_step` for each of N marker monitors: instance ``i`` advances its state
    ``x[s i:s i + s]`` (``s`` the state size of :func:`marker_state`) from its markers
    (``markers[k i:k i + k]``, ``k`` the marker layout's size) with its ``config[i]``,
    ``bases[i]`` and ``model[i]`` (the ``layout`` is the marker layout's, one for all);
    returns 1 when a flag, a code or a gait-marker presence of any instance changed."""
    batch = config.shape[0]
    k = markers.shape[0] // batch
    s = x.shape[0] // batch
    changed = 0
    for i in range(batch):
        changed |= marker_step(
            x[s * i : s * i + s], markers[k * i : k * i + k], config[i], layout, bases[i],
            model[i],
        )
    return changed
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
    """:func:`clearance_from_markers` for each of N estimators: instance ``i`` reads its
    marker vector from ``markers[3M i:]`` (3M the marker layout's size, ``markers.shape[0] //
    N``) with its ``bases[i]``, ``model[i]``, ``plane[i]`` and sole points ``sole[sole_start[i]:
    sole_start[i + 1]]`` (each instance's hull, stacked), and writes its ``[clearance,
    valid]`` to ``out[2 i:2 i + 2]``."""
    batch = bases.shape[0]
    k = markers.shape[0] // batch
    for i in range(batch):
        clearance_from_markers(
            markers[k * i : k * i + k], bases[i], model[i], plane[i],
            sole[sole_start[i] : sole_start[i + 1]], out[OUT_SIZE * i : OUT_SIZE * i + OUT_SIZE],
        )
