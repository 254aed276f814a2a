"""The IMU sensor model's per-tick arithmetic, compiled with numba: the ideal reading of a rigid
body, its errors, and a counter-based random number generator.

One call of :func:`sensor_tick` turns one control tick's shoe kinematics (K samples per
instance, ``systems/imu/kinematics.py``) into K IMU samples per instance and, when asked, steps
the sensor's state (sample counter, drifting biases) in place. ``NUMBA_DISABLE_JIT=1`` runs the
same source as plain Python; the tests compare the two bit for bit (``tests/interpreted.py``).

**Error model** per axis (``docs/imu.md``, "Sensor model")::

    y = Q(sat(E x + b_0 + b_gm[n] + b_rw[n] + sigma_w z_w[n]))
    b_gm[n+1] = phi b_gm[n] + sigma_gm z_gm[n]        (Gauss-Markov, phi = exp(-dt / tau))
    b_rw[n+1] = b_rw[n] + sigma_rw z_rw[n]             (random walk)

``x`` the ideal specific force or angular velocity, ``E = I + S + C`` (scale errors on the
diagonal, cross-axis terms off it), ``b_0`` the turn-on bias, ``z`` standard normal draws,
``sat`` the clip to the output word's range and ``Q`` the rounding to its step. ``E``, ``b_0``
and the per-sample SDs are drawn and computed at construction (:func:`pack_sensor`).

**Random numbers** are a pure function of ``(seed, sample counter, stream)``: a 32-bit integer
hash (the "lowbias32" finaliser, applied in a chain) gives two uniforms and Box-Muller a normal.
So the state holds only the counter: a cloned context, a batch instance and a solo run draw
exactly the same numbers, and nothing is kept outside the Drake context. The hash multiplies
32-bit words in 16-bit halves so that no intermediate exceeds 2**49: the same integers in
numba's int64 and in Python's unbounded ints.

Array layouts:

* ``state`` (N * :data:`SENSOR_STATE_SIZE`): per instance ``[counter, b_gm (6), b_rw (6)]``
  (accelerometer xyz then gyroscope xyz).
* ``params`` (N, :data:`SENSOR_PARAM_SIZE`) float64, offsets ``SP_*``.
* ``kinematics`` (N * K * 18): per instance, K samples of ``systems/imu/kinematics.py``'s row.
* ``out`` (N * K * 6): per instance, K samples ``[f (3) m/s^2, w (3) rad/s]``, NaN where the
  motion was unknown (a lost sample; the sensor's clock and biases still advance).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# ------------------------------------------------------------------ layouts (plain ints)
SS_COUNTER, SS_GM, SS_RW = 0, 1, 7
SENSOR_STATE_SIZE = 13
SP_MOUNT_R = 0  # 9: sensor -> shoe, row-major
SP_MOUNT_P = 9  # 3: sensor position in the shoe frame [m]
SP_GRAVITY = 12  # G [m/s^2]
SP_ERROR = 13  # 18: accelerometer 3x3 then gyroscope 3x3, E = I + S + C, row-major
SP_TURN_ON = 31  # 6: turn-on biases
SP_WHITE_SD = 37  # 6: per-sample white noise SD
SP_GM_PHI = 43  # 6: Gauss-Markov factor per sample
SP_GM_SD = 49  # 6: Gauss-Markov driving SD per sample
SP_RW_SD = 55  # 6: random-walk step SD per sample
SP_RANGE = 61  # 6: full scale (the lowest output word is -range)
SP_LSB = 67  # 6: one output step
SP_HALF_WORDS = 73  # 6: 2**(bits - 1), the number of output words per sign
SP_SEED = 79  # the seed, an integer in [0, 2**32)
SENSOR_PARAM_SIZE = 80
KIN_SIZE = 18  # systems/imu/kinematics.KINEMATICS_SIZE (tested equal)
OUT_SIZE = 6  # systems/imu/kinematics.IMU_SIZE

# streams of the random numbers (per channel c = 0..5: stream base + c)
STREAM_WHITE, STREAM_GM, STREAM_RW = 0, 6, 12
STREAM_TURN_ON, STREAM_SCALE, STREAM_CROSS = 18, 24, 30
_MASK32 = 0xFFFFFFFF
_INV32 = 1.0 / 4294967296.0


@njit("int64(int64, int64)", cache=True)
def _mul32(x: int, c: int) -> int:
    """``x * c mod 2**32`` for 32-bit words, in 16-bit halves (no intermediate above 2**49)."""
    lo = c & 0xFFFF
    hi = c >> 16
    return (x * lo + ((x * hi) & 0xFFFF) * 65536) & 0xFFFFFFFF


@njit("int64(int64)", cache=True)
def _mix32(x: int) -> int:
    """The "lowbias32" integer finaliser (a bijection of 32-bit words with strong avalanche)."""
    x = x & 0xFFFFFFFF
    x ^= x >> 16
    x = _mul32(x, 0x7FEB352D)
    x ^= x >> 15
    x = _mul32(x, 0x846CA68B)
    x ^= x >> 16
    return x


@njit("float64(int64, int64, int64)", cache=True)
def gaussian(seed: int, counter: int, stream: int) -> float:
    """A standard normal number, a pure function of ``(seed, counter, stream)`` (integers,
    ``0 <= seed < 2**32``, ``0 <= counter < 2**53``, ``0 <= stream < 2**30``)."""
    lo = counter & 0xFFFFFFFF
    hi = counter >> 32
    key = _mix32(_mix32(seed) ^ _mix32(lo ^ _mix32(hi ^ 0x68E31DA4)))
    h1 = _mix32(key ^ _mix32(2 * stream))
    h2 = _mix32(key ^ _mix32(2 * stream + 1))
    u1 = (h1 + 0.5) * _INV32
    u2 = (h2 + 0.5) * _INV32
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


@njit(cache=True)
def _quantise(v: float, lsb: float, half_words: float) -> float:
    """Round to the output step and clip to the output word's range."""
    q = math.floor(v / lsb + 0.5)
    if q > half_words - 1.0:
        q = half_words - 1.0
    elif q < -half_words:
        q = -half_words
    return q * lsb


@njit(
    "void(float64[::1], float64[::1], float64[:, ::1], float64[::1], int64, boolean)",
    cache=True,
)
def sensor_tick(
    state: np.ndarray,
    kinematics: np.ndarray,
    params: np.ndarray,
    out: np.ndarray,
    samples_per_tick: int,
    commit: bool,
) -> None:
    """Write one tick's K IMU samples of every instance into ``out``; with ``commit`` also step
    ``state`` past them (the block's update), without it leave ``state`` as it is (the block's
    output, a pure function of state and input).

    Long: one compiled tick of every sensor instance: the rigid-body reading, the error
    model's draws and the output word in one loop, as the block calls it once per tick.
    """
    n_inst = params.shape[0]
    k = samples_per_tick
    ideal = np.empty(6)
    meas = np.empty(6)
    gm = np.empty(6)
    rw = np.empty(6)
    for i in range(n_inst):
        p = params[i]
        xs = state[i * SENSOR_STATE_SIZE:(i + 1) * SENSOR_STATE_SIZE]
        counter = int(xs[SS_COUNTER])
        seed = int(p[SP_SEED])
        for c in range(6):
            gm[c] = xs[SS_GM + c]
            rw[c] = xs[SS_RW + c]
        # the sensor's lever r = R s (lab) and its axes R M (sensor -> lab) need R per sample
        for j in range(k):
            row = (i * k + j) * KIN_SIZE
            o = (i * k + j) * OUT_SIZE
            known = True
            for q in range(KIN_SIZE):
                v = kinematics[row + q]
                if not (v == v):
                    known = False
            if known:
                # r = R s
                sx, sy, sz = p[SP_MOUNT_P], p[SP_MOUNT_P + 1], p[SP_MOUNT_P + 2]
                r00, r01, r02 = kinematics[row], kinematics[row + 1], kinematics[row + 2]
                r10, r11, r12 = kinematics[row + 3], kinematics[row + 4], kinematics[row + 5]
                r20, r21, r22 = kinematics[row + 6], kinematics[row + 7], kinematics[row + 8]
                rx = r00 * sx + r01 * sy + r02 * sz
                ry = r10 * sx + r11 * sy + r12 * sz
                rz = r20 * sx + r21 * sy + r22 * sz
                wx, wy, wz = kinematics[row + 9], kinematics[row + 10], kinematics[row + 11]
                ax, ay, az = kinematics[row + 12], kinematics[row + 13], kinematics[row + 14]
                # alpha x r + omega x (omega x r)
                cx = wy * rz - wz * ry
                cy = wz * rx - wx * rz
                cz = wx * ry - wy * rx
                fx = kinematics[row + 15] + (ay * rz - az * ry) + (wy * cz - wz * cy)
                fy = kinematics[row + 16] + (az * rx - ax * rz) + (wz * cx - wx * cz)
                fz = kinematics[row + 17] + (ax * ry - ay * rx) + (wx * cy - wy * cx)
                fz += p[SP_GRAVITY]  # a - g with g = (0, 0, -G)
                # to the shoe frame (R^T), then the sensor frame (M^T)
                bx = r00 * fx + r10 * fy + r20 * fz
                by = r01 * fx + r11 * fy + r21 * fz
                bz = r02 * fx + r12 * fy + r22 * fz
                ox = r00 * wx + r10 * wy + r20 * wz
                oy = r01 * wx + r11 * wy + r21 * wz
                oz = r02 * wx + r12 * wy + r22 * wz
                m = SP_MOUNT_R
                for a in range(3):
                    ideal[a] = p[m + a] * bx + p[m + 3 + a] * by + p[m + 6 + a] * bz
                    ideal[3 + a] = p[m + a] * ox + p[m + 3 + a] * oy + p[m + 6 + a] * oz
                for c in range(6):
                    e = SP_ERROR + 9 * (c // 3) + 3 * (c % 3)
                    base = 3 * (c // 3)
                    v = (p[e] * ideal[base] + p[e + 1] * ideal[base + 1]
                         + p[e + 2] * ideal[base + 2])
                    v += p[SP_TURN_ON + c] + gm[c] + rw[c]
                    v += p[SP_WHITE_SD + c] * gaussian(seed, counter, STREAM_WHITE + c)
                    meas[c] = _quantise(v, p[SP_LSB + c], p[SP_HALF_WORDS + c])
                for c in range(6):
                    out[o + c] = meas[c]
            else:
                for c in range(6):
                    out[o + c] = np.nan
            # the biases drift sample by sample, seen or not
            for c in range(6):
                gm[c] = p[SP_GM_PHI + c] * gm[c] + p[SP_GM_SD + c] * gaussian(
                    seed, counter, STREAM_GM + c)
                rw[c] = rw[c] + p[SP_RW_SD + c] * gaussian(seed, counter, STREAM_RW + c)
            counter += 1
        if commit:
            xs[SS_COUNTER] = float(counter)
            for c in range(6):
                xs[SS_GM + c] = gm[c]
                xs[SS_RW + c] = rw[c]
