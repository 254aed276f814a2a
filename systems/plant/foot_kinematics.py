"""FootKinematics: the walker's shoes as rigid bodies in motion, for a simulated foot-worn IMU.

The walker (``systems/plant/walker_kernel.py``) is a sagittal chain evaluated once per 10 ms
tick: each tick it puts each shoe at the ankle joint centre ``A = (a_x, y_0, a_z)`` pitched by
``phi`` (toe up positive; ``systems/plant/leg_geometry.py``: a shoe point ``s`` is at
``A + R(phi) (s - s_ankle)``). :func:`~systems.plant.walker_kernel.foot_pose` gives that pose
without the markers' measurement noise. This block turns the poses into the
``shoe_kinematics`` rows :class:`~systems.imu.sensor.ImuSensor` reads (``docs/imu.md``)::

    R     = R_y(-phi)                                     shoe -> lab (pitch up = about -y)
    o     = A + R (-s_ankle)                              the shoe frame's origin [m]
    w     = (0, -phi', 0),  alpha = (0, -phi'', 0)        [rad/s], [rad/s^2]
    a_o   = o''                                           [m/s^2]

The walker's motion exists at its ticks only, so the derivatives come from the tick poses,
centred on pose ``k`` (``h`` the tick): the pitch's by central differences, the origin's
acceleration by the 5-point quadratic Savitzky-Golay stencil (Savitzky & Golay 1964, Anal
Chem 36:1627)::

    phi'  = (phi_{k+1} - phi_{k-1}) / (2 h)
    phi'' = (phi_{k+2} - 2 phi_k + phi_{k-2}) / (4 h^2)          (the central difference of phi')
    o''   = (2 o_{k-2} - o_{k-1} - 2 o_k - o_{k+1} + 2 o_{k+2}) / (7 h^2)

The rate summed over the ticks gives back the pitch the rotation ``R`` is made from, so the
strapdown's attitude follows the poses the true clearance is made from (the stencil's rate,
used before, smoothed the turn unlike ``R``: a perfect sensor then read the walker's MTC 2-3 mm
high, ``tests/systems/plant/test_foot_kinematics.py``). The origin keeps the stencil, a
least-squares smoothing over 40 ms whose double sum is the smoothed origin: the walker's pose
steps by a few mm in one tick where its contact changes (the toe leaving the belt, a heel
strike), which the three-point second difference reads as spikes (at 1.2 m/s, 9-11 ticks per
leg in 25 s above 8 g, 99.9th percentile 10-14 g, hundreds of g on the walk's first ticks)
that saturate the sensors' 16 g and re-anchor the estimator
(in the protocol's IMU loop the valid share fell from 99.9 to 91 %); the stencil reads them as
a few g (real foot IMUs read 2-10 g at heel strike, ``docs/imu.md``).

The row on the port while the walker shows pose ``k + 2`` is the motion at pose ``k``: **two
ticks (20 ms) older than the markers** (a wireless IMU's own latency is 10-30 ms). Before four
poses are known the row is NaN (motion unknown). One sample per tick: a 100 Hz IMU.

**Batch.** ``batch = N`` walkers (``walker_state`` N x ``STATE_SIZE``, instance-major, as the
batched walker's ``WalkerPlant``); out ``foot_kinematics`` N x 2 legs x 18.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numba import njit
from pydrake.systems.framework import BasicVector, Context, DiscreteValues, LeafSystem

from systems.imu.kinematics import KINEMATICS_SIZE
from systems.plant import walker_kernel as wk
from systems.plant.walker_core import STATE_SIZE, WalkerCore

LEGS_PER_WALKER = 2
LAG_TICKS = 2
"""Ticks between the pose the markers show and the one the kinematics row describes."""
_KEPT = 2 * LAG_TICKS
_HISTORY = _KEPT * wk.FOOT_POSE_SIZE + 1
"""Per instance: the last four poses (the newest first) and how many were seen (0-4)."""
_RATE = np.array([0.0, 1.0, 0.0, -1.0, 0.0]) / 2.0  # poses k+2 .. k-2 (newest first), x 1/h
_PITCH_ACCEL = np.array([1.0, 0.0, -2.0, 0.0, 1.0]) / 4.0  # x 1/h^2
_ACCEL = np.array([2.0, -1.0, -2.0, -1.0, 2.0]) / 7.0  # Savitzky-Golay, x 1/h^2


@njit(cache=True)
def _origin(pose: np.ndarray, leg: int, ankle_xz: np.ndarray) -> tuple[float, float]:
    """The lab (x, z) [m] of ``leg``'s shoe-frame origin in ``pose`` (6): ``A + R (-s_ankle)``."""
    ax, az, phi = pose[3 * leg], pose[3 * leg + 1], pose[3 * leg + 2]
    c, s = math.cos(phi), math.sin(phi)
    rx, rz = -ankle_xz[leg, 0], -ankle_xz[leg, 1]
    return ax + c * rx - s * rz, az + s * rx + c * rz


def _rotation(phi: float) -> tuple[float, ...]:
    """``R_y(-phi)`` row-major: the shoe (pitched toe-up by ``phi``) -> lab."""
    c, s = math.cos(phi), math.sin(phi)
    return (c, 0.0, -s, 0.0, 1.0, 0.0, s, 0.0, c)


@njit(cache=True)
def _rows_into(poses: np.ndarray, h: float, ankle_xz: np.ndarray, out: np.ndarray) -> None:
    """:func:`kinematics_rows` into ``out`` (2, 18), compiled (one call per walker and tick)."""
    for leg in range(LEGS_PER_WALKER):
        rate = 0.0
        accel = 0.0
        ax = 0.0
        az = 0.0
        for k in range(2 * LAG_TICKS + 1):
            ox, oz = _origin(poses[k], leg, ankle_xz)
            pitch = poses[k, 3 * leg + 2]
            rate += _RATE[k] * pitch
            accel += _PITCH_ACCEL[k] * pitch
            ax += _ACCEL[k] * ox
            az += _ACCEL[k] * oz
        rate /= h
        accel /= h * h
        phi = poses[LAG_TICKS, 3 * leg + 2]
        c, s = math.cos(phi), math.sin(phi)
        row = out[leg]
        row[:] = 0.0
        row[0], row[2], row[4], row[6], row[8] = c, -s, 1.0, s, c  # R_y(-phi), row-major
        row[10] = -rate
        row[13] = -accel
        # the lateral position is constant: no acceleration along y
        row[15] = ax / (h * h)
        row[17] = az / (h * h)


def kinematics_rows(poses: np.ndarray, h: float, ankle_xz: np.ndarray) -> np.ndarray:
    """Kinematics rows (2, 18) at the middle of five consecutive poses (5, 6), the newest
    first, ``h`` [s] apart (module docstring); ``ankle_xz`` (2, 2): the ankle in each shoe's
    frame [m]."""
    out = np.empty((LEGS_PER_WALKER, KINEMATICS_SIZE))
    _rows_into(np.ascontiguousarray(poses, dtype=float), float(h),
               np.ascontiguousarray(ankle_xz, dtype=float), out)
    return out


class FootKinematics(LeafSystem):
    """The shoes' rigid-body motion of ``batch`` walkers (module docstring).

    ``cores``: each walker's :class:`WalkerCore` (``WalkerPlant.cores``); ``shoes``: each
    walker's ``(left, right)`` shoes (what it was built with: ``default_shoes``), one pair or
    one per instance. In ``walker_state`` (N x STATE_SIZE); out ``foot_kinematics`` (N x 2 x
    18, rows ``[R (9), w (3), alpha (3), a_o (3)]``) and ``shoe_pose`` (N x 2 x 12: the
    pose the rows describe, ``[R (9), o (3)]``, for tests and views).
    """

    def __init__(self, cores: WalkerCore | Sequence[WalkerCore],
                 shoes: Sequence[object], *, batch: int = 1,
                 name: str = "foot_kinematics") -> None:
        super().__init__()
        from systems.imu.sensor import per_instance

        core_list = per_instance("cores", cores, batch, WalkerCore)
        pairs = [tuple(shoes)] * batch if len(shoes) == 2 and not isinstance(
            shoes[0], tuple) else [tuple(p) for p in shoes]
        if len(pairs) != batch or any(len(p) != 2 for p in pairs):
            raise ValueError(f"shoes: got {len(pairs)} pairs, must be one (left, right) pair "
                             f"or batch ({batch}) of them")
        periods = {c.h for c in core_list}
        if len(periods) != 1:
            raise ValueError(f"cores: got periods {sorted(periods)} s; a batch shares one")
        self.set_name(name)
        self.batch = batch
        self.h = periods.pop()
        self._args = [(c.kernel_args[0], c.kernel_args[1], c.kernel_args[4], c.kernel_args[5])
                      for c in core_list]
        self._ankle = []
        self._y0 = []
        for core, pair in zip(core_list, pairs, strict=True):
            ankle = np.array([np.asarray(s.ankle_position, dtype=float) for s in pair])
            self._ankle.append(np.ascontiguousarray(ankle[:, [0, 2]]))
            marker_y = np.array([np.asarray(s.marker_positions, dtype=float)[0, 1]
                                 for s in pair])
            template_y = core.marker_template[[0, 4], 1]  # each shoe's first marker
            self._y0.append(template_y - marker_y)
        self._scratch = np.empty(STATE_SIZE)
        # per-call work arrays (overwritten before every read: no state lives in them)
        self._poses = np.empty((_KEPT + 1, wk.FOOT_POSE_SIZE))
        self._rows = np.empty((LEGS_PER_WALKER, KINEMATICS_SIZE))
        self._state_in = self.DeclareVectorInputPort("walker_state", batch * STATE_SIZE)
        self._hist = int(self.DeclareDiscreteState(np.zeros(batch * _HISTORY)))
        self.DeclareVectorOutputPort("foot_kinematics",
                                     batch * LEGS_PER_WALKER * KINEMATICS_SIZE, self._calc)
        self.DeclareVectorOutputPort("shoe_pose", batch * LEGS_PER_WALKER * 12, self._calc_pose)
        self.DeclarePeriodicDiscreteUpdateEvent(self.h, 0.0, self._update)

    def _pose(self, x: np.ndarray, i: int) -> np.ndarray:
        out = np.empty(wk.FOOT_POSE_SIZE)
        state = np.ascontiguousarray(x[i * STATE_SIZE:(i + 1) * STATE_SIZE])
        wk.foot_pose(state, *self._args[i], self._scratch, out)
        return out

    def _calc(self, context: Context, output: BasicVector) -> None:
        x = self._state_in.Eval(context)
        hist = context.get_discrete_state(self._hist).value()
        out = output.get_mutable_value().reshape(self.batch, LEGS_PER_WALKER, KINEMATICS_SIZE)
        for i in range(self.batch):
            h = hist[i * _HISTORY:(i + 1) * _HISTORY]
            if h[-1] < _KEPT:
                out[i] = np.nan  # motion unknown until four poses are known
                continue
            poses = self._poses
            poses[0] = self._pose(x, i)
            poses[1:] = h[:-1].reshape(_KEPT, -1)
            _rows_into(poses, self.h, self._ankle[i], self._rows)
            out[i] = self._rows

    def _calc_pose(self, context: Context, output: BasicVector) -> None:
        hist = context.get_discrete_state(self._hist).value()
        out = output.get_mutable_value().reshape(self.batch, LEGS_PER_WALKER, 12)
        for i in range(self.batch):
            # the pose the kinematics describe: the second newest kept (newest first)
            start = i * _HISTORY + (LAG_TICKS - 1) * wk.FOOT_POSE_SIZE
            middle = hist[start:start + wk.FOOT_POSE_SIZE]
            for leg in range(LEGS_PER_WALKER):
                ox, oz = _origin(middle, leg, self._ankle[i])
                out[i, leg, :9] = _rotation(middle[3 * leg + 2])
                out[i, leg, 9:] = (ox, self._y0[i][leg], oz)

    def _update(self, context: Context, discrete_state: DiscreteValues) -> None:
        x = self._state_in.Eval(context)
        hist = discrete_state.get_mutable_value(self._hist)
        for i in range(self.batch):
            h = hist[i * _HISTORY:(i + 1) * _HISTORY]
            size = wk.FOOT_POSE_SIZE
            h[size:_KEPT * size] = h[:(_KEPT - 1) * size].copy()
            h[:size] = self._pose(x, i)
            h[-1] = min(float(_KEPT), h[-1] + 1.0)
