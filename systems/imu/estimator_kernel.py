"""The IMU clearance estimator's per-tick arithmetic, compiled with numba: a zero-velocity-aided
strapdown error-state Kalman filter with the foot-flat ground constraint, and the clearance of
the shoe's anterior sole from it.

One call of :func:`estimator_tick` consumes one control tick's K IMU samples of every instance
and steps the state vector in place; the equations are in ``docs/imu.md`` ("The estimator") and
:mod:`systems.imu.clearance_estimator`'s docstring. ``NUMBA_DISABLE_JIT=1`` runs the same source
as plain Python; the tests compare the two bit for bit (``tests/interpreted.py``).

Array layouts (built once per block by :func:`systems.imu.clearance_estimator.pack_instance`):

* ``state`` (N * :data:`STATE_SIZE`): per instance the nominal state ``[p (3) m, v (3) m/s,
  q (4) sensor -> lab, scalar first, b_a (3) m/s^2, b_g (3) rad/s, eps (2) rad]``, the error
  covariance (17 x 17, row-major), the detector's window of the last samples, the previous
  sample, the flags and counters, and the outputs (offsets ``ES_*``).
* ``imu`` (N * K * 6): per instance K samples ``[f (3) m/s^2, w (3) rad/s]``, sensor frame,
  oldest first; a NaN sample is a lost one.
* ``params`` (N, :data:`PARAM_SIZE`) float64, offsets ``EP_*``.
* ``sole`` (N, P, 3): per instance the anterior sole's hull vertices in the shoe frame [m] (the
  clearance's points: the first ``EP_SOLE_ANTERIOR`` rows), then the whole sole's (the stance
  contact's candidates), each padded by repeating a point (a repeated point changes no
  minimum).

Error state (17): ``dp (0-2), dv (3-5), dtheta (6-8, lab frame: R_true = Exp(dtheta) R),
db_a (9-11), db_g (12-14), deps (15-16, the mount's roll and pitch error in the shoe frame:
M_true = Exp([deps, 0]) M)``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# ------------------------------------------------------------------ state layout (plain ints)
NX = 17  # error-state size
ES_P, ES_V, ES_Q, ES_BA, ES_BG, ES_EPS = 0, 3, 6, 10, 13, 16
ES_COV = 18
WINDOW_MAX = 16  # the longest stance-detector window [samples]
ES_WIN = ES_COV + NX * NX  # WINDOW_MAX rows of 6
ES_WIN_POS = ES_WIN + 6 * WINDOW_MAX
ES_WIN_COUNT = ES_WIN_POS + 1
ES_PREV = ES_WIN_COUNT + 1  # 6: the previous sample (bias not removed)
ES_PREV2 = ES_PREV + 6  # 6: the one before it
ES_ACC1 = ES_PREV2 + 6  # 3: lab acceleration R (f - b_a) + g at the previous sample
ES_ACC2 = ES_ACC1 + 3  # 3: at the one before it
ES_HISTORY = ES_ACC2 + 3  # samples of history the strapdown has (0, 1, 2)
ES_INIT = ES_HISTORY + 1  # 1 once the first stance has initialised the filter
ES_SAT = ES_INIT + 1  # 1: a saturated sample since the last zero-velocity update
ES_LOST = ES_SAT + 1  # 1: a gap longer than max_gap since the last zero-velocity update
ES_GAP = ES_LOST + 1  # consecutive lost samples
ES_UNAIDED = ES_GAP + 1  # time since the last zero-velocity update [s]
ES_STANCE = ES_UNAIDED + 1  # 1: the last sample was a detected stance
ES_ANCHOR = ES_STANCE + 1  # 1: the next stance re-anchors (after a fault)
ES_STANCES = ES_ANCHOR + 1  # stance samples seen (all time)
ES_COLD = ES_STANCES + 1  # 1: in the stance that re-anchored (until SWING_MIN_S unaided)
ES_FRESH = ES_COLD + 1  # 1: from a re-anchoring until the next stance after it is accepted
ES_REFUSED = ES_FRESH + 1  # consecutive still, flat samples the stance gates refused
ES_OUT_C = ES_REFUSED + 1
ES_OUT_VALID = ES_OUT_C + 1
ES_OUT_SD = ES_OUT_VALID + 1
ES_OUT_FLAGS = ES_OUT_SD + 1
STATE_SIZE = ES_OUT_FLAGS + 1

# status flags (the ``status`` port's last entry; a valid clearance has none)
FLAG_NOT_INITIALISED = 1
FLAG_ZUPT_MISSED = 2
FLAG_DRIFT = 4
FLAG_SATURATED = 8
FLAG_DROPOUT = 16
FLAG_REANCHORED = 32

SWING_MIN_S = 0.3
"""The shortest unaided interval that is a swing [s] (the walker's and the anchors' swings last
0.35-0.5 s, the quiet gaps within one stance 10-50 ms): after a re-anchoring, the stance it
happened in lasts until the foot has been unaided this long, and the next accepted stance after
that, whose velocity shows the anchored tilt's error (``G T dtheta``), ends the re-anchored
stride (``FLAG_REANCHORED``)."""

# ------------------------------------------------------------------ parameter layout
EP_DT = 0
EP_GRAVITY = 1
EP_N = 2  # 3: ground normal (lab)
EP_D = 5  # ground offset n . x = d [m]
EP_VG = 6  # 3: the ground's velocity (a treadmill belt) [m/s]
EP_A1 = 9  # 3: unit vector in the ground plane
EP_A2 = 12  # 3: n x a1
EP_HEADING = 15  # 3: lab direction the shoe's x axis is assumed along at initialisation
EP_MOUNT_R = 18  # 9: sensor -> shoe, row-major (the calibrated mount)
EP_MOUNT_P = 27  # 3: the sensor's position in the shoe frame [m]
EP_ACC_SAT = 30  # readings at or beyond these are saturated
EP_ACC_SAT_LOW = 31
EP_GYR_SAT = 32
EP_GYR_SAT_LOW = 33
EP_Q_ACC = 34  # accelerometer white noise density^2 [(m/s^2)^2/Hz]
EP_Q_GYR = 35
EP_Q_BA = 36  # bias drift rates [(m/s^2)^2/s], [(rad/s)^2/s]
EP_Q_BG = 37
EP_P0_BA = 38  # prior variances
EP_P0_BG = 39
EP_P0_EPS = 40
EP_P0_POS = 41
EP_P0_VEL = 42
EP_P0_TILT = 43
EP_P0_YAW = 44
EP_WINDOW = 45  # detector window [samples]
EP_DET_ACC = 46  # detector tolerances^2
EP_DET_GYR = 47
EP_R_ZUPT = 48  # zero-velocity noise^2 at rest [(m/s)^2]
EP_ZUPT_LEVER = 49  # lever^2 of the rotation-dependent part [m^2]
EP_R_GROUND = 50  # in-plane ground-speed variance [(m/s)^2]
EP_R_ZARU = 51
EP_R_TILT = 52
EP_R_HEIGHT = 53
EP_MAX_UNAIDED = 54  # [s]
EP_MAX_GAP = 55  # [samples]
EP_MAX_SD = 56  # [m]
EP_ZUPT_GATE = 57  # the zero-velocity gate [Mahalanobis distance]
EP_GATE_FLOOR = 58  # the gate's velocity tolerance^2 [(m/s)^2]
EP_FLAT_TILT_MAX = 59  # a gated foot flat's largest predicted tilt [rad]
EP_FLAT_HEIGHT_MAX = 60  # and sole height [m]
EP_SOLE_ANTERIOR = 61  # rows of ``sole`` that are the anterior hull (the rest: the whole sole)
EP_CONTACT = 62  # 1: the stance contact is the lowest sole point (rolling); 0: under the sensor
PARAM_SIZE = 63


# ------------------------------------------------------------------ small rotation helpers
@njit(cache=True)
def _rot(q0: float, q1: float, q2: float, q3: float, r: np.ndarray) -> None:
    """Rotation matrix of the unit quaternion (scalar first) into ``r`` (3, 3)."""
    r[0, 0] = q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3
    r[0, 1] = 2.0 * (q1 * q2 - q0 * q3)
    r[0, 2] = 2.0 * (q1 * q3 + q0 * q2)
    r[1, 0] = 2.0 * (q1 * q2 + q0 * q3)
    r[1, 1] = q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3
    r[1, 2] = 2.0 * (q2 * q3 - q0 * q1)
    r[2, 0] = 2.0 * (q1 * q3 - q0 * q2)
    r[2, 1] = 2.0 * (q2 * q3 + q0 * q1)
    r[2, 2] = q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3


@njit(cache=True)
def _exp_quat(x: float, y: float, z: float) -> tuple[float, float, float, float]:
    """The unit quaternion of the rotation vector (x, y, z) [rad]."""
    angle = math.sqrt(x * x + y * y + z * z)
    if angle < 1e-12:
        return 1.0, 0.5 * x, 0.5 * y, 0.5 * z
    s = math.sin(0.5 * angle) / angle
    return math.cos(0.5 * angle), s * x, s * y, s * z


@njit(cache=True)
def _qmul(a0: float, a1: float, a2: float, a3: float,
          b0: float, b1: float, b2: float, b3: float) -> tuple[float, float, float, float]:
    """Quaternion product a b (scalar first)."""
    return (
        a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3,
        a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
        a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1,
        a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0,
    )


@njit(cache=True)
def _normalise_into(x: np.ndarray, o: int, q0: float, q1: float, q2: float, q3: float) -> None:
    s = 1.0 / math.sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
    if q0 < 0.0:
        s = -s
    x[o] = q0 * s
    x[o + 1] = q1 * s
    x[o + 2] = q2 * s
    x[o + 3] = q3 * s


@njit(cache=True)
def _quat_from_rot(r: np.ndarray) -> tuple[float, float, float, float]:
    """Unit quaternion (scalar first) of a rotation matrix (Shepperd's method)."""
    tr = r[0, 0] + r[1, 1] + r[2, 2]
    if tr >= r[0, 0] and tr >= r[1, 1] and tr >= r[2, 2]:
        s = math.sqrt(1.0 + tr) * 2.0
        return 0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s
    if r[0, 0] >= r[1, 1] and r[0, 0] >= r[2, 2]:
        s = math.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2]) * 2.0
        return (r[2, 1] - r[1, 2]) / s, 0.25 * s, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s
    if r[1, 1] >= r[2, 2]:
        s = math.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2]) * 2.0
        return (r[0, 2] - r[2, 0]) / s, (r[0, 1] + r[1, 0]) / s, 0.25 * s, (r[1, 2] + r[2, 1]) / s
    s = math.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1]) * 2.0
    return (r[1, 0] - r[0, 1]) / s, (r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, 0.25 * s


@njit(cache=True)
def _frames(x: np.ndarray, p: np.ndarray, rs: np.ndarray, mount: np.ndarray,
            shoe: np.ndarray) -> None:
    """The sensor's attitude ``rs`` (sensor -> lab), the mount with its estimated correction
    ``mount`` = Exp([eps, 0]) M0 (sensor -> shoe) and the shoe's attitude ``shoe`` = rs mount^T
    (shoe -> lab), all (3, 3)."""
    _rot(x[ES_Q], x[ES_Q + 1], x[ES_Q + 2], x[ES_Q + 3], rs)
    e0, e1, e2, e3 = _exp_quat(x[ES_EPS], x[ES_EPS + 1], 0.0)
    corr = np.empty((3, 3))
    _rot(e0, e1, e2, e3, corr)
    for a in range(3):
        for b in range(3):
            mount[a, b] = (corr[a, 0] * p[EP_MOUNT_R + b] + corr[a, 1] * p[EP_MOUNT_R + 3 + b]
                           + corr[a, 2] * p[EP_MOUNT_R + 6 + b])
    for a in range(3):
        for b in range(3):
            shoe[a, b] = rs[a, 0] * mount[b, 0] + rs[a, 1] * mount[b, 1] + rs[a, 2] * mount[b, 2]


@njit(cache=True)
def _shoe_jacobian(shoe: np.ndarray, wx: float, wy: float, wz: float,
                   bx: float, by: float, bz: float, h: np.ndarray) -> tuple[float, float, float]:
    """For a shoe-frame vector w and a lab vector b, the error-state gradient of
    ``b . (R_shoe w)``: adds the attitude part ``(R_shoe w) x b`` to h[6:9] and the mount part
    ``[b . R_shoe (w x e_x), b . R_shoe (w x e_y)]`` to h[15:17]; returns ``R_shoe w``."""
    rx = shoe[0, 0] * wx + shoe[0, 1] * wy + shoe[0, 2] * wz
    ry = shoe[1, 0] * wx + shoe[1, 1] * wy + shoe[1, 2] * wz
    rz = shoe[2, 0] * wx + shoe[2, 1] * wy + shoe[2, 2] * wz
    h[6] += ry * bz - rz * by
    h[7] += rz * bx - rx * bz
    h[8] += rx * by - ry * bx
    # w x e_x = (0, wz, -wy); w x e_y = (-wz, 0, wx)
    for col in range(3):
        lab = bx * shoe[0, col] + by * shoe[1, col] + bz * shoe[2, col]  # b . R_shoe e_col
        if col == 1:
            h[15] += wz * lab
        elif col == 2:
            h[15] -= wy * lab
            h[16] += wx * lab
        else:
            h[16] -= wz * lab
    return rx, ry, rz


# ------------------------------------------------------------------ the filter
@njit(cache=True)
def _cov(x: np.ndarray) -> np.ndarray:
    return x[ES_COV:ES_COV + NX * NX].reshape((NX, NX))


@njit(cache=True)
def _apply_f(m: np.ndarray, out: np.ndarray, rf: np.ndarray, rs: np.ndarray, dt: float) -> None:
    """``out = (I + A dt) m`` for the error dynamics A (module docstring): dp' = dv,
    dv' = -[R f]x dtheta - R db_a, dtheta' = -R db_g."""
    for j in range(NX):
        for i in range(NX):
            out[i, j] = m[i, j]
        for i in range(3):
            out[i, j] += dt * m[3 + i, j]
        t0, t1, t2 = m[6, j], m[7, j], m[8, j]
        # -[rf]x t = t x rf
        c0 = t1 * rf[2] - t2 * rf[1]
        c1 = t2 * rf[0] - t0 * rf[2]
        c2 = t0 * rf[1] - t1 * rf[0]
        b0, b1, b2 = m[9, j], m[10, j], m[11, j]
        g0, g1, g2 = m[12, j], m[13, j], m[14, j]
        out[3, j] += dt * (c0 - (rs[0, 0] * b0 + rs[0, 1] * b1 + rs[0, 2] * b2))
        out[4, j] += dt * (c1 - (rs[1, 0] * b0 + rs[1, 1] * b1 + rs[1, 2] * b2))
        out[5, j] += dt * (c2 - (rs[2, 0] * b0 + rs[2, 1] * b1 + rs[2, 2] * b2))
        out[6, j] -= dt * (rs[0, 0] * g0 + rs[0, 1] * g1 + rs[0, 2] * g2)
        out[7, j] -= dt * (rs[1, 0] * g0 + rs[1, 1] * g1 + rs[1, 2] * g2)
        out[8, j] -= dt * (rs[2, 0] * g0 + rs[2, 1] * g1 + rs[2, 2] * g2)


@njit(cache=True)
def _accel(x: np.ndarray, p: np.ndarray, rs: np.ndarray, f: np.ndarray, out: np.ndarray,
           o: int) -> None:
    """``out[o:o + 3] = R (f - b_a) + g``, the lab acceleration of a sample."""
    for a in range(3):
        acc = 0.0
        for b in range(3):
            acc += rs[a, b] * (f[b] - x[ES_BA + b])
        out[o + a] = acc
    out[o + 2] -= p[EP_GRAVITY]


@njit(cache=True)
def _propagate(x: np.ndarray, p: np.ndarray, f: np.ndarray, w: np.ndarray) -> None:
    """Strapdown over one sample period, and the covariance.

    With two samples of history the increments are those of the quadratic through the last
    three samples (third order; exact for readings quadratic in time), with the two-sample
    coning correction::

        dtheta = dt (-w_{k-2} + 8 w_{k-1} + 5 w_k) / 12 + dt^2 (w_{k-1} x w_k) / 12
        v_k    = v_{k-1} + dt (-a_{k-2} + 8 a_{k-1} + 5 a_k) / 12
        p_k    = p_{k-1} + v_{k-1} dt + dt^2 (-a_{k-2} / 24 + 5 a_{k-1} / 12 + a_k / 8)

    (``w`` bias-corrected, ``a = R (f - b_a) + g``); with one, the trapezoid."""
    dt = p[EP_DT]
    high = x[ES_HISTORY] >= 2.0
    wc = np.empty(3)
    w1 = np.empty(3)
    inc = np.empty(3)
    for a in range(3):
        wc[a] = w[a] - x[ES_BG + a]
        w1[a] = x[ES_PREV + 3 + a] - x[ES_BG + a]
        if high:
            w2 = x[ES_PREV2 + 3 + a] - x[ES_BG + a]
            inc[a] = dt * (-w2 + 8.0 * w1[a] + 5.0 * wc[a]) / 12.0
        else:
            inc[a] = 0.5 * dt * (w1[a] + wc[a])
    if high:
        k = dt * dt / 12.0
        inc[0] += k * (w1[1] * wc[2] - w1[2] * wc[1])
        inc[1] += k * (w1[2] * wc[0] - w1[0] * wc[2])
        inc[2] += k * (w1[0] * wc[1] - w1[1] * wc[0])
    d0, d1, d2, d3 = _exp_quat(inc[0], inc[1], inc[2])
    n0, n1, n2, n3 = _qmul(x[ES_Q], x[ES_Q + 1], x[ES_Q + 2], x[ES_Q + 3], d0, d1, d2, d3)
    _normalise_into(x, ES_Q, n0, n1, n2, n3)
    rs = np.empty((3, 3))
    _rot(x[ES_Q], x[ES_Q + 1], x[ES_Q + 2], x[ES_Q + 3], rs)
    acc = np.empty(3)
    _accel(x, p, rs, f, acc, 0)
    for a in range(3):
        a1, a0 = x[ES_ACC1 + a], acc[a]
        if high:
            a2 = x[ES_ACC2 + a]
            x[ES_P + a] += x[ES_V + a] * dt + dt * dt * (
                -a2 / 24.0 + 5.0 * a1 / 12.0 + a0 / 8.0)
            x[ES_V + a] += dt * (-a2 + 8.0 * a1 + 5.0 * a0) / 12.0
        else:
            x[ES_P + a] += x[ES_V + a] * dt + (2.0 * a1 + a0) * (dt * dt / 6.0)
            x[ES_V + a] += 0.5 * (a1 + a0) * dt
        x[ES_ACC2 + a] = a1
        x[ES_ACC1 + a] = a0
    x[ES_HISTORY] = min(x[ES_HISTORY] + 1.0, 2.0)
    # covariance: P = F P F^T + Q dt, with R and f at the period's end
    rf = np.empty(3)
    for a in range(3):
        rf[a] = acc[a] + (p[EP_GRAVITY] if a == 2 else 0.0)  # R (f - b_a)
    cov = _cov(x)
    tmp = np.empty((NX, NX))
    _apply_f(cov, tmp, rf, rs, dt)
    tmp_t = np.ascontiguousarray(tmp.T)
    _apply_f(tmp_t, tmp, rf, rs, dt)
    qv = p[EP_Q_ACC] * dt
    qt = p[EP_Q_GYR] * dt
    for i in range(NX):
        for j in range(i, NX):
            v = 0.5 * (tmp[i, j] + tmp[j, i])
            cov[i, j] = v
            cov[j, i] = v
    for a in range(3):
        cov[3 + a, 3 + a] += qv
        cov[6 + a, 6 + a] += qt
        cov[9 + a, 9 + a] += p[EP_Q_BA] * dt
        cov[12 + a, 12 + a] += p[EP_Q_BG] * dt


@njit(cache=True)
def _scalar_update(cov: np.ndarray, dx: np.ndarray, h: np.ndarray, y: float, r: float) -> None:
    """One scalar measurement ``y = h . dx + noise(r)`` into the accumulated correction ``dx``
    and the covariance (sequential processing: the measurements of one sample are independent
    and linearised about the same prior)."""
    ph = np.empty(NX)
    for i in range(NX):
        acc = 0.0
        for j in range(NX):
            acc += cov[i, j] * h[j]
        ph[i] = acc
    s = r
    innov = y
    for i in range(NX):
        s += h[i] * ph[i]
        innov -= h[i] * dx[i]
    if not (s > 0.0):
        return
    for i in range(NX):
        dx[i] += ph[i] * (innov / s)
    for i in range(NX):
        for j in range(NX):
            cov[i, j] -= (ph[i] * ph[j]) / s


@njit(cache=True)
def _inject(x: np.ndarray, dx: np.ndarray) -> None:
    """Add the correction to the nominal state (attitude: q <- Exp(dtheta) q)."""
    for a in range(3):
        x[ES_P + a] += dx[a]
        x[ES_V + a] += dx[3 + a]
        x[ES_BA + a] += dx[9 + a]
        x[ES_BG + a] += dx[12 + a]
    x[ES_EPS] += dx[15]
    x[ES_EPS + 1] += dx[16]
    e0, e1, e2, e3 = _exp_quat(dx[6], dx[7], dx[8])
    n0, n1, n2, n3 = _qmul(e0, e1, e2, e3, x[ES_Q], x[ES_Q + 1], x[ES_Q + 2], x[ES_Q + 3])
    _normalise_into(x, ES_Q, n0, n1, n2, n3)


@njit(cache=True)
def _quadratic(cov: np.ndarray, h: np.ndarray) -> float:
    """``h P h^T``."""
    acc = 0.0
    for i in range(NX):
        row = 0.0
        for j in range(NX):
            row += cov[i, j] * h[j]
        acc += h[i] * row
    return acc


@njit(cache=True)
def _velocity_consistent(x: np.ndarray, p: np.ndarray, r_rest: float, vc: np.ndarray) -> bool:
    """The zero-velocity hypothesis's gate: the Mahalanobis distance of ``v_ground - v`` (in
    the basis n, a1, a2, innovation covariance ``B P_vv B^T + R + floor^2 I``) below
    ``zupt_gate``. A foot
    that is still in the IMU's eyes (no rotation, no acceleration) but moves against the
    ground, e.g. gliding at constant velocity, fails it. ``vc``: the predicted velocity of the
    contact point (the sensor's plus the rotation about it)."""
    cov = _cov(x)
    basis = np.empty((3, 3))
    for a in range(3):
        basis[0, a] = p[EP_N + a]
        basis[1, a] = p[EP_A1 + a]
        basis[2, a] = p[EP_A2 + a]
    y = np.empty(3)
    s = np.empty((3, 3))
    for i in range(3):
        acc = 0.0
        for a in range(3):
            acc += basis[i, a] * (p[EP_VG + a] - vc[a])
        y[i] = acc
        for j in range(3):
            acc = 0.0
            for a in range(3):
                for b in range(3):
                    acc += basis[i, a] * cov[3 + a, 3 + b] * basis[j, b]
            s[i, j] = acc
    s[0, 0] += r_rest + p[EP_GATE_FLOOR]
    s[1, 1] += r_rest + p[EP_R_GROUND] + p[EP_GATE_FLOOR]
    s[2, 2] += r_rest + p[EP_R_GROUND] + p[EP_GATE_FLOOR]
    # y^T S^-1 y by the adjugate (S symmetric positive definite)
    c00 = s[1, 1] * s[2, 2] - s[1, 2] * s[2, 1]
    c01 = s[1, 2] * s[2, 0] - s[1, 0] * s[2, 2]
    c02 = s[1, 0] * s[2, 1] - s[1, 1] * s[2, 0]
    c11 = s[0, 0] * s[2, 2] - s[0, 2] * s[2, 0]
    c12 = s[0, 2] * s[1, 0] - s[0, 0] * s[1, 2]
    c22 = s[0, 0] * s[1, 1] - s[0, 1] * s[1, 0]
    det = s[0, 0] * c00 + s[0, 1] * c01 + s[0, 2] * c02
    if not (det > 0.0):
        return False
    d2 = (y[0] * (c00 * y[0] + c01 * y[1] + c02 * y[2])
          + y[1] * (c01 * y[0] + c11 * y[1] + c12 * y[2])
          + y[2] * (c02 * y[0] + c12 * y[1] + c22 * y[2])) / det
    return d2 <= p[EP_ZUPT_GATE] * p[EP_ZUPT_GATE]


@njit(cache=True)
def _contact(p: np.ndarray, shoe: np.ndarray, sole: np.ndarray) -> tuple[float, float, float]:
    """The stance's contact point in the shoe frame, relative to the sensor (``q - s``): the
    whole sole's lowest point over the plane at the attitude ``shoe`` (a rolling foot's pivot:
    the heel after heel strike, the sole in foot flat, the toes in heel rise), or the sole under
    the sensor (``EP_CONTACT`` 0)."""
    sx, sy, sz = p[EP_MOUNT_P], p[EP_MOUNT_P + 1], p[EP_MOUNT_P + 2]
    if p[EP_CONTACT] == 0.0:
        return 0.0, 0.0, -sz
    nx, ny, nz = p[EP_N], p[EP_N + 1], p[EP_N + 2]
    mx = shoe[0, 0] * nx + shoe[1, 0] * ny + shoe[2, 0] * nz  # R_shoe^T n
    my = shoe[0, 1] * nx + shoe[1, 1] * ny + shoe[2, 1] * nz
    mz = shoe[0, 2] * nx + shoe[1, 2] * ny + shoe[2, 2] * nz
    low = np.inf
    best = int(p[EP_SOLE_ANTERIOR])
    for i in range(int(p[EP_SOLE_ANTERIOR]), sole.shape[0]):
        v = sole[i, 0] * mx + sole[i, 1] * my + sole[i, 2] * mz
        if v < low:
            low = v
            best = i
    return sole[best, 0] - sx, sole[best, 1] - sy, sole[best, 2] - sz


@njit(cache=True)
def _contact_velocity(x: np.ndarray, p: np.ndarray, w: np.ndarray, rs: np.ndarray,
                      shoe: np.ndarray, cx: float, cy: float, cz: float) -> np.ndarray:
    """The contact point's predicted velocity (lab) [m/s]: the sensor's plus the rotation
    about it, ``v + (R (w - b_g)) x R_shoe (q - s)``; the sensor's own (``EP_CONTACT`` 0: the
    lever's rotation is noise)."""
    vc = np.empty(3)
    if p[EP_CONTACT] == 0.0:
        for a in range(3):
            vc[a] = x[ES_V + a]
        return vc
    lx = shoe[0, 0] * cx + shoe[0, 1] * cy + shoe[0, 2] * cz  # the lever, lab
    ly = shoe[1, 0] * cx + shoe[1, 1] * cy + shoe[1, 2] * cz
    lz = shoe[2, 0] * cx + shoe[2, 1] * cy + shoe[2, 2] * cz
    wl = np.empty(3)
    for a in range(3):
        wl[a] = (rs[a, 0] * (w[0] - x[ES_BG]) + rs[a, 1] * (w[1] - x[ES_BG + 1])
                 + rs[a, 2] * (w[2] - x[ES_BG + 2]))
    vc[0] = x[ES_V] + wl[1] * lz - wl[2] * ly
    vc[1] = x[ES_V + 1] + wl[2] * lx - wl[0] * lz
    vc[2] = x[ES_V + 2] + wl[0] * ly - wl[1] * lx
    return vc


@njit(cache=True)
def _stance_updates(x: np.ndarray, p: np.ndarray, f: np.ndarray, w: np.ndarray,
                    sole: np.ndarray, gated: bool) -> bool:
    """The stance measurements of one sample: the contact point (:func:`_contact`) still
    against the ground and on the plane, zero angular rate, and the shoe's z axis along the
    ground normal.

    The contact point's velocity is the sensor's plus the foot's rotation about it,
    ``v + (R (w - b_g)) x r`` with ``r = R_shoe (q - s)`` the lever from the sensor (its
    attitude and bias partials are second order and left out): a foot rolling on its heel or
    toes pivots about its lowest point, it is not a still sensor. The tilt's noise grows with
    the predicted tilt (``tilt_sd^2 + theta^2``): a shoe seen pitched is flat only as far as a
    rolling foot passes through flat. ``EP_CONTACT`` 0 is the estimator before the rolling
    contact (the sole under the sensor, the sensor still, the tilt's noise fixed). In the
    stance that re-anchored after a fault (``ES_COLD``) the tilt constraint is not taken: the
    tilt is the anchoring window's accelerometer reading until a swing's velocity shows its
    error, and a rolling foot's samples taken as independent measurements of "flat" made the
    filter sure of a pitch 2-3 deg off (``docs/imu.md``, "Anchoring").

    With ``gated``, nothing is updated (False returned) unless the foot is where a foot flat
    puts it: the contact's velocity passes its gate (:func:`_velocity_consistent`), and so do
    the predicted shoe's tilt and the contact's height over the plane, each within
    ``zupt_gate`` standard deviations of its innovation (``h P h^T + r``, widened by a floor:
    ``flat_tilt_max``, ``flat_height_max``). A foot that is still but on its toes, on an
    obstacle or hovering is not flat.

    Long: one compiled stance sample, its gates and its seven scalar updates in the order they
    apply, linearised about the same prior.
    """
    rate2 = 0.0
    for a in range(3):
        rate2 += (w[a] - x[ES_BG + a]) ** 2
    r_rest = p[EP_R_ZUPT] + p[EP_ZUPT_LEVER] * rate2
    rs = np.empty((3, 3))
    mount = np.empty((3, 3))
    shoe = np.empty((3, 3))
    _frames(x, p, rs, mount, shoe)
    cx, cy, cz = _contact(p, shoe, sole)
    vc = _contact_velocity(x, p, w, rs, shoe, cx, cy, cz)
    if gated and not _velocity_consistent(x, p, r_rest, vc):
        return False
    # the shoe's z axis along n: a1 . u = a2 . u = 0 with u = R_shoe e_z (prior innovations)
    h_tilt = np.zeros((2, NX))
    y_tilt = np.empty(2)
    for basis in range(2):
        o = EP_A1 if basis == 0 else EP_A2
        ux, uy, uz = _shoe_jacobian(shoe, 0.0, 0.0, 1.0, p[o], p[o + 1], p[o + 2],
                                    h_tilt[basis])
        y_tilt[basis] = -(p[o] * ux + p[o + 1] * uy + p[o + 2] * uz)
    # the contact on the plane: n . (p + R_shoe (q - s)) = d
    h_height = np.zeros(NX)
    nx, ny, nz = p[EP_N], p[EP_N + 1], p[EP_N + 2]
    h_height[0], h_height[1], h_height[2] = nx, ny, nz
    ox, oy, oz = _shoe_jacobian(shoe, cx, cy, cz, nx, ny, nz, h_height)
    height = nx * (x[ES_P] + ox) + ny * (x[ES_P + 1] + oy) + nz * (x[ES_P + 2] + oz) - p[EP_D]
    cov = _cov(x)
    if gated:
        gate2 = p[EP_ZUPT_GATE] * p[EP_ZUPT_GATE]
        tilt_floor = p[EP_FLAT_TILT_MAX] * p[EP_FLAT_TILT_MAX]
        for basis in range(2):
            s = _quadratic(cov, h_tilt[basis]) + p[EP_R_TILT] + tilt_floor
            if y_tilt[basis] * y_tilt[basis] > gate2 * s:
                return False
        s = _quadratic(cov, h_height) + p[EP_R_HEIGHT] + \
            p[EP_FLAT_HEIGHT_MAX] * p[EP_FLAT_HEIGHT_MAX]
        if height * height > gate2 * s:
            return False
    dx = np.zeros(NX)
    h = np.empty(NX)
    # the contact still against the ground along n, a1, a2
    for basis in range(3):
        o = EP_N if basis == 0 else (EP_A1 if basis == 1 else EP_A2)
        b0, b1, b2 = p[o], p[o + 1], p[o + 2]
        h[:] = 0.0
        h[3], h[4], h[5] = b0, b1, b2
        y = (b0 * (p[EP_VG] - vc[0]) + b1 * (p[EP_VG + 1] - vc[1])
             + b2 * (p[EP_VG + 2] - vc[2]))
        r = r_rest if basis == 0 else r_rest + p[EP_R_GROUND]
        _scalar_update(cov, dx, h, y, r)
    # zero angular rate: the gyroscope reads its bias
    for a in range(3):
        h[:] = 0.0
        h[12 + a] = 1.0
        _scalar_update(cov, dx, h, w[a] - x[ES_BG + a], p[EP_R_ZARU])
    r_tilt = p[EP_R_TILT]
    if p[EP_CONTACT] != 0.0:  # a foot seen pitched is less likely flat: the noise grows
        r_tilt += y_tilt[0] * y_tilt[0] + y_tilt[1] * y_tilt[1]
    if x[ES_COLD] == 0.0:  # the stance that re-anchored: its tilt is the accelerometer's
        for basis in range(2):
            _scalar_update(cov, dx, h_tilt[basis], y_tilt[basis], r_tilt)
    _scalar_update(cov, dx, h_height, -height, p[EP_R_HEIGHT])
    _inject(x, dx)
    for i in range(NX):
        for j in range(i + 1, NX):
            v = 0.5 * (cov[i, j] + cov[j, i])
            cov[i, j] = v
            cov[j, i] = v
    return True


@njit(cache=True)
def _up(x: np.ndarray, fbar: np.ndarray) -> tuple[float, float, float]:
    """The measured up direction in the sensor frame: the bias-corrected mean specific force
    of a still window, as a unit vector (NaN when it is zero)."""
    u0, u1, u2 = fbar[0] - x[ES_BA], fbar[1] - x[ES_BA + 1], fbar[2] - x[ES_BA + 2]
    un = math.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
    if not (un > 0.0):
        return np.nan, np.nan, np.nan
    return u0 / un, u1 / un, u2 / un


@njit(cache=True)
def _flat_at_rest(x: np.ndarray, p: np.ndarray, fbar: np.ndarray) -> bool:
    """Whether a still foot can be flat, judged from the accelerometer alone (before an
    anchoring, when the filter's prediction is not trusted): the angle between the shoe's z
    axis (the mount's, in the sensor frame) and the measured up direction must match the
    ground's slope (the angle between its normal and the vertical) within ``flat_tilt_max``
    plus three standard deviations of the accelerometer bias (as an angle, ``b / G``) and of
    the mount's tilt."""
    rs = np.empty((3, 3))
    mount = np.empty((3, 3))
    shoe = np.empty((3, 3))
    _frames(x, p, rs, mount, shoe)
    u0, u1, u2 = _up(x, fbar)
    if not (u0 == u0):
        return False
    cos_foot = mount[2, 0] * u0 + mount[2, 1] * u1 + mount[2, 2] * u2
    foot = math.acos(max(-1.0, min(1.0, cos_foot)))
    slope = math.acos(max(-1.0, min(1.0, p[EP_N + 2])))
    # what the filter does not know yet widens the tolerance: an accelerometer bias across
    # gravity reads as a tilt (b / G), so does a mount error (3 sigma of each)
    cov = _cov(x)
    var_b = max(cov[9, 9], cov[10, 10], cov[11, 11])
    var_e = max(cov[15, 15], cov[16, 16])
    tol = p[EP_FLAT_TILT_MAX] + 3.0 * (math.sqrt(var_b) / p[EP_GRAVITY] + math.sqrt(var_e))
    return abs(foot - slope) <= tol


@njit(cache=True)
def _anchor(x: np.ndarray, p: np.ndarray, fbar: np.ndarray, first: bool) -> None:
    """(Re)start the strapdown at a detected stance: attitude from the mean specific force
    (tilt) and the heading (the shoe's x axis along ``EP_HEADING`` at the first stance, its
    current heading later), velocity = the ground's, the sole on the plane; the position,
    velocity and attitude covariances restart from their priors (biases and mount kept)."""
    rs = np.empty((3, 3))
    mount = np.empty((3, 3))
    shoe = np.empty((3, 3))
    _frames(x, p, rs, mount, shoe)
    u0, u1, u2 = _up(x, fbar)
    # heading: the shoe's x axis, in the sensor frame (mount row 0) and in the lab
    hx, hy = p[EP_HEADING], p[EP_HEADING + 1]
    if not first:
        cx, cy = shoe[0, 0], shoe[1, 0]
        if cx * cx + cy * cy > 1e-6:
            hx, hy = cx, cy
    hn = math.sqrt(hx * hx + hy * hy)
    hx, hy = hx / hn, hy / hn
    s0, s1, s2 = mount[0, 0], mount[0, 1], mount[0, 2]
    dot = s0 * u0 + s1 * u1 + s2 * u2
    s0, s1, s2 = s0 - dot * u0, s1 - dot * u1, s2 - dot * u2
    sn = math.sqrt(s0 * s0 + s1 * s1 + s2 * s2)
    s0, s1, s2 = s0 / sn, s1 / sn, s2 / sn
    t0, t1, t2 = u1 * s2 - u2 * s1, u2 * s0 - u0 * s2, u0 * s1 - u1 * s0  # up x heading
    # R = L S^T with S = [up, heading, up x heading] (sensor), L = [Z, H, Z x H] (lab)
    lab = np.array([[0.0, hx, -hy], [0.0, hy, hx], [1.0, 0.0, 0.0]])
    sen = np.array([[u0, s0, t0], [u1, s1, t1], [u2, s2, t2]])
    for a in range(3):
        for b in range(3):
            rs[a, b] = lab[a, 0] * sen[b, 0] + lab[a, 1] * sen[b, 1] + lab[a, 2] * sen[b, 2]
    q0, q1, q2, q3 = _quat_from_rot(rs)
    _normalise_into(x, ES_Q, q0, q1, q2, q3)
    _frames(x, p, rs, mount, shoe)
    for a in range(3):
        x[ES_V + a] = p[EP_VG + a]
    sz = -p[EP_MOUNT_P + 2]
    height = -p[EP_D]
    for a in range(3):
        height += p[EP_N + a] * (x[ES_P + a] + shoe[a, 2] * sz)
    for a in range(3):
        x[ES_P + a] -= height * p[EP_N + a]
    cov = _cov(x)
    for i in range(9):
        for j in range(NX):
            cov[i, j] = 0.0
            cov[j, i] = 0.0
    for a in range(3):
        cov[a, a] = p[EP_P0_POS]
        cov[3 + a, 3 + a] = p[EP_P0_VEL]
    cov[6, 6] = p[EP_P0_TILT]
    cov[7, 7] = p[EP_P0_TILT]
    cov[8, 8] = p[EP_P0_YAW]


@njit(cache=True)
def _stationary(x: np.ndarray, p: np.ndarray, fbar: np.ndarray) -> bool:
    """The stance detector over the trailing window (causal): mean over the window of
    ``|f - G f_mean/|f_mean||^2 / tol_a^2 + |w - b_g|^2 / tol_w^2`` below 1. Writes the
    window's mean specific force into ``fbar``."""
    win = int(p[EP_WINDOW])
    if x[ES_WIN_COUNT] < win:
        return False
    pos = int(x[ES_WIN_POS])
    for a in range(3):
        fbar[a] = 0.0
    for k in range(win):
        row = ES_WIN + 6 * ((pos - 1 - k) % WINDOW_MAX)
        for a in range(3):
            fbar[a] += x[row + a]
    for a in range(3):
        fbar[a] /= win
    fn = math.sqrt(fbar[0] ** 2 + fbar[1] ** 2 + fbar[2] ** 2)
    if not (fn > 0.0):
        return False
    scale = p[EP_GRAVITY] / fn
    stat = 0.0
    for k in range(win):
        row = ES_WIN + 6 * ((pos - 1 - k) % WINDOW_MAX)
        da = 0.0
        dw = 0.0
        for a in range(3):
            da += (x[row + a] - scale * fbar[a]) ** 2
            dw += (x[row + 3 + a] - x[ES_BG + a]) ** 2
        stat += da / p[EP_DET_ACC] + dw / p[EP_DET_GYR]
    return stat < win


@njit(cache=True)
def _clearance(x: np.ndarray, p: np.ndarray, sole: np.ndarray, cov: np.ndarray
               ) -> tuple[float, float]:
    """(clearance [m], its predicted SD [m]): the lowest anterior sole point over the plane,
    ``min_i n . (p + R_shoe (q_i - s)) - d``, and ``sqrt(J P J^T)`` at that point."""
    rs = np.empty((3, 3))
    mount = np.empty((3, 3))
    shoe = np.empty((3, 3))
    _frames(x, p, rs, mount, shoe)
    nx, ny, nz = p[EP_N], p[EP_N + 1], p[EP_N + 2]
    mx = shoe[0, 0] * nx + shoe[1, 0] * ny + shoe[2, 0] * nz  # R_shoe^T n
    my = shoe[0, 1] * nx + shoe[1, 1] * ny + shoe[2, 1] * nz
    mz = shoe[0, 2] * nx + shoe[1, 2] * ny + shoe[2, 2] * nz
    low = np.inf
    best = 0
    for i in range(int(p[EP_SOLE_ANTERIOR])):
        v = sole[i, 0] * mx + sole[i, 1] * my + sole[i, 2] * mz
        if v < low:
            low = v
            best = i
    sx, sy, sz = p[EP_MOUNT_P], p[EP_MOUNT_P + 1], p[EP_MOUNT_P + 2]
    c = (low - (sx * mx + sy * my + sz * mz) + nx * x[ES_P] + ny * x[ES_P + 1]
         + nz * x[ES_P + 2] - p[EP_D])
    h = np.zeros(NX)
    h[0], h[1], h[2] = nx, ny, nz
    _shoe_jacobian(shoe, sole[best, 0] - sx, sole[best, 1] - sy, sole[best, 2] - sz,
                   nx, ny, nz, h)
    return c, math.sqrt(max(_quadratic(cov, h), 0.0))


@njit(cache=True)
def _restart_history(x: np.ndarray, p: np.ndarray, f: np.ndarray, w: np.ndarray) -> None:
    """The strapdown's history after an anchoring: this sample only, at the new attitude."""
    rs = np.empty((3, 3))
    _rot(x[ES_Q], x[ES_Q + 1], x[ES_Q + 2], x[ES_Q + 3], rs)
    _accel(x, p, rs, f, x, ES_ACC1)
    for a in range(3):
        x[ES_PREV + a] = f[a]
        x[ES_PREV + 3 + a] = w[a]
    x[ES_HISTORY] = 1.0


@njit(cache=True)
def _sample(x: np.ndarray, p: np.ndarray, imu: np.ndarray, o: int, sole: np.ndarray
            ) -> None:
    """One IMU sample ``imu[o:o + 6]`` (NaN = lost) through detector, strapdown and updates.

    Long: one compiled sample of the filter, the detector, the strapdown and the foot-flat
    updates in the order they apply, with no call between them that numba would not inline.
    """
    f = np.empty(3)
    w = np.empty(3)
    known = True
    for a in range(3):
        f[a] = imu[o + a]
        w[a] = imu[o + 3 + a]
        if not (f[a] == f[a] and w[a] == w[a]):
            known = False
    dt = p[EP_DT]
    if not known:
        x[ES_GAP] += 1.0
        x[ES_WIN_COUNT] = 0.0  # no stance is detected across a gap
        x[ES_STANCE] = 0.0
        if x[ES_GAP] > p[EP_MAX_GAP]:
            x[ES_LOST] = 1.0
            x[ES_ANCHOR] = 1.0
        if x[ES_INIT] == 0.0:
            return
        x[ES_UNAIDED] += dt
        for a in range(3):  # bridge the gap by holding the last sample
            f[a] = x[ES_PREV + a]
            w[a] = x[ES_PREV + 3 + a]
    else:
        x[ES_GAP] = 0.0
        for a in range(3):
            if f[a] >= p[EP_ACC_SAT] or f[a] <= p[EP_ACC_SAT_LOW] or w[a] >= p[EP_GYR_SAT] \
                    or w[a] <= p[EP_GYR_SAT_LOW]:
                x[ES_SAT] = 1.0
                x[ES_ANCHOR] = 1.0
        row = ES_WIN + 6 * int(x[ES_WIN_POS])
        for a in range(3):
            x[row + a] = f[a]
            x[row + 3 + a] = w[a]
        x[ES_WIN_POS] = float((int(x[ES_WIN_POS]) + 1) % WINDOW_MAX)
        x[ES_WIN_COUNT] = min(x[ES_WIN_COUNT] + 1.0, float(WINDOW_MAX))
    fbar = np.empty(3)
    stance = known and _stationary(x, p, fbar)
    if x[ES_INIT] == 0.0:
        x[ES_STANCE] = 0.0
        if not stance:
            return
        cov = _cov(x)
        cov[:, :] = 0.0
        for a in range(3):
            cov[9 + a, 9 + a] = p[EP_P0_BA]
            cov[12 + a, 12 + a] = p[EP_P0_BG]
        cov[15, 15] = p[EP_P0_EPS]
        cov[16, 16] = p[EP_P0_EPS]
        if not _flat_at_rest(x, p, fbar):
            return
        win = int(p[EP_WINDOW])
        for a in range(3):  # the gyroscope's bias: what it reads at rest
            acc = 0.0
            for k in range(win):
                acc += x[ES_WIN + 6 * ((int(x[ES_WIN_POS]) - 1 - k) % WINDOW_MAX) + 3 + a]
            x[ES_BG + a] = acc / win
        _anchor(x, p, fbar, True)
        _restart_history(x, p, f, w)
        x[ES_INIT] = 1.0
        x[ES_SAT] = 0.0
        x[ES_LOST] = 0.0
        x[ES_ANCHOR] = 0.0
        x[ES_UNAIDED] = 0.0
        x[ES_STANCE] = 1.0
        x[ES_STANCES] += 1.0
        return
    _propagate(x, p, f, w)
    for a in range(6):
        x[ES_PREV2 + a] = x[ES_PREV + a]
    for a in range(3):
        x[ES_PREV + a] = f[a]
        x[ES_PREV + 3 + a] = w[a]
    refused = False
    if stance:
        anchored = x[ES_ANCHOR] != 0.0 or x[ES_UNAIDED] > p[EP_MAX_UNAIDED]
        if anchored:
            stance = _flat_at_rest(x, p, fbar)
            if stance:
                _anchor(x, p, fbar, False)
                _restart_history(x, p, f, w)
                x[ES_ANCHOR] = 0.0
                x[ES_COLD] = 1.0
                x[ES_FRESH] = 1.0
        if stance:
            accepted = _stance_updates(x, p, f, w, sole, not anchored)
            refused = not accepted and _flat_at_rest(x, p, fbar)
            stance = accepted
    # a still foot, flat by its own readings, whose velocity, tilt or height the gates refuse:
    # the filter is off, not the foot (a swing integrated wrong); after a detector window of
    # them the zero-velocity update counts as missed and the next such sample re-anchors
    x[ES_REFUSED] = x[ES_REFUSED] + 1.0 if refused else 0.0
    if x[ES_REFUSED] >= p[EP_WINDOW]:
        x[ES_ANCHOR] = 1.0
    if stance:
        if x[ES_COLD] == 0.0:  # a stance after the re-anchored one's swing: tilt learnt
            x[ES_FRESH] = 0.0
        x[ES_UNAIDED] = 0.0
        x[ES_SAT] = 0.0
        x[ES_LOST] = 0.0
        x[ES_STANCES] += 1.0
    else:
        if known:
            x[ES_UNAIDED] += dt
        if x[ES_UNAIDED] >= SWING_MIN_S:  # the re-anchored foot has left the floor
            x[ES_COLD] = 0.0
    x[ES_STANCE] = 1.0 if stance else 0.0


@njit(
    "void(float64[::1], float64[::1], float64[:, ::1], float64[:, :, ::1], int64)", cache=True
)
def estimator_tick(
    state: np.ndarray, imu: np.ndarray, params: np.ndarray, sole: np.ndarray,
    samples_per_tick: int,
) -> None:
    """Step every instance's state past one tick's ``samples_per_tick`` IMU samples and write
    its outputs ``[clearance (m, NaN when invalid), valid (0/1), predicted SD (m), flags]``
    (module docstring; flags ``FLAG_*``)."""
    n_inst = params.shape[0]
    k = samples_per_tick
    for i in range(n_inst):
        x = state[i * STATE_SIZE:(i + 1) * STATE_SIZE]
        p = params[i]
        for j in range(k):
            _sample(x, p, imu, (i * k + j) * 6, sole[i])
        flags = 0
        c = np.nan
        sd = np.nan
        if x[ES_INIT] == 0.0:
            flags |= FLAG_NOT_INITIALISED
        else:
            c, sd = _clearance(x, p, sole[i], _cov(x))
            if x[ES_UNAIDED] > p[EP_MAX_UNAIDED]:
                flags |= FLAG_ZUPT_MISSED
                x[ES_ANCHOR] = 1.0
            elif x[ES_ANCHOR] != 0.0 and x[ES_SAT] == 0.0 and x[ES_LOST] == 0.0:
                flags |= FLAG_ZUPT_MISSED  # a still foot's stance refused (ES_REFUSED)
            if not (sd <= p[EP_MAX_SD]):
                flags |= FLAG_DRIFT
            if x[ES_SAT] != 0.0:
                flags |= FLAG_SATURATED
            if x[ES_LOST] != 0.0:
                flags |= FLAG_DROPOUT
            if x[ES_FRESH] != 0.0:
                flags |= FLAG_REANCHORED
        x[ES_OUT_FLAGS] = float(flags)
        x[ES_OUT_SD] = sd
        if flags == 0:
            x[ES_OUT_C] = c
            x[ES_OUT_VALID] = 1.0
        else:
            x[ES_OUT_C] = np.nan
            x[ES_OUT_VALID] = 0.0
