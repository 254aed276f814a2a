"""ImuSensor: a foot-worn IMU as a Drake block, and the same model offline.

``ImuSensor(spec, mount, seed=...)`` reads the shoe's rigid-body motion (``shoe_kinematics``,
``systems/imu/kinematics.py``) and writes what an IMU at ``mount`` reads (``imu``): specific
force and angular velocity in the sensor frame, with the error model of
``systems/imu/sensor_kernel.py`` (white noise, Gauss-Markov bias instability, bias random walk,
turn-on bias, scale and cross-axis errors drawn once per run, saturation, quantisation).

**Batch.** ``batch = N`` stacks N independent sensors (one per recording, or the two feet of a
walk): every port carries the N instances one after another (instance-major), each its K
samples of the tick (K = ``spec.rate_hz * period_s``), each sample its values. Instance ``i``
with seed ``s_i`` reads exactly what a solo sensor with seed ``s_i`` reads (tested bit for bit).

**Timing.** The K samples on the port during tick ``k`` are the motion of the K samples on the
input, oldest first (the input carries the motion at ``t_k - (K - 1 - j) / rate_hz``, j = 0..K-1):
the output is direct feedthrough (an instantaneous reading), and the periodic update at the
tick's ``offset_s`` only steps the sensor's clock and drifting biases past those samples.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TypeVar

import numpy as np
from pydrake.systems.framework import BasicVector, Context, DiscreteValues, LeafSystem

from systems.channels import CONTROL_PERIOD_S
from systems.control_stages import check_offset
from systems.imu.kinematics import IMU_SIZE, KINEMATICS_SIZE
from systems.imu.sensor_kernel import (
    SENSOR_PARAM_SIZE,
    SENSOR_STATE_SIZE,
    SP_ERROR,
    SP_GM_PHI,
    SP_GM_SD,
    SP_GRAVITY,
    SP_HALF_WORDS,
    SP_LSB,
    SP_MOUNT_P,
    SP_MOUNT_R,
    SP_RANGE,
    SP_RW_SD,
    SP_SEED,
    SP_TURN_ON,
    SP_WHITE_SD,
    SS_GM,
    STREAM_CROSS,
    STREAM_SCALE,
    STREAM_TURN_ON,
    gaussian,
    sensor_tick,
)
from systems.imu.spec import GRAVITY_M_S2, ImuSpec, SensorMount

T = TypeVar("T")
STREAM_GM_INIT = 36
"""Random stream of the Gauss-Markov biases' initial values (stationary start)."""
MAX_SEED = 2**32
"""Seeds are integers in [0, MAX_SEED)."""


def per_instance(name: str, value: T | Sequence[T], batch: int, kind: type) -> list[T]:
    """``value`` for each of ``batch`` instances: one ``kind`` shared by all, or a sequence of
    exactly ``batch`` of them (raises ``ValueError`` naming ``name`` otherwise)."""
    if not (isinstance(batch, int) and batch >= 1):
        raise ValueError(f"batch: got {batch!r}, must be an int >= 1")
    if isinstance(value, kind):
        return [value] * batch
    values = list(value)  # type: ignore[arg-type]
    if len(values) != batch or not all(isinstance(v, kind) for v in values):
        raise ValueError(
            f"{name}: got {value!r}; must be one {kind.__name__} or a sequence of batch "
            f"({batch}) of them"
        )
    return values


def check_seed(seed: int) -> int:
    """``seed`` if it is an int in [0, 2**32), else ``ValueError``."""
    if not (isinstance(seed, int | np.integer) and 0 <= int(seed) < MAX_SEED):
        raise ValueError(f"seed: got {seed!r}, must be an int in [0, 2**32)")
    return int(seed)


def pack_sensor(
    spec: ImuSpec, mount: SensorMount, seed: int, gravity_m_s2: float = GRAVITY_M_S2
) -> tuple[np.ndarray, np.ndarray]:
    """``(params (SENSOR_PARAM_SIZE,), initial state (SENSOR_STATE_SIZE,))`` of one sensor: the
    per-run draws (turn-on biases, scale and cross-axis errors, the biases' stationary start)
    come from the sensor's own random streams, so a seed fixes the whole sensor."""
    seed = check_seed(seed)
    dt = 1.0 / spec.rate_hz
    p = np.zeros(SENSOR_PARAM_SIZE)
    p[SP_MOUNT_R:SP_MOUNT_R + 9] = mount.rotation
    p[SP_MOUNT_P:SP_MOUNT_P + 3] = mount.position_m
    p[SP_GRAVITY] = gravity_m_s2
    x0 = np.zeros(SENSOR_STATE_SIZE)
    phi = math.exp(-dt / spec.bias_correlation_time_s)
    for sensor, prefix in enumerate(("accel", "gyro")):
        scale = getattr(spec, f"{prefix}_scale_error")
        cross = getattr(spec, f"{prefix}_cross_axis")
        err = np.eye(3)
        for a in range(3):
            c = 3 * sensor + a
            err[a, a] += scale * gaussian(seed, c, STREAM_SCALE)
            for b in range(3):
                if a != b:
                    err[a, b] = cross * gaussian(seed, 9 * sensor + 3 * a + b, STREAM_CROSS)
            p[SP_TURN_ON + c] = getattr(spec, f"{prefix}_turn_on_bias") * gaussian(
                seed, c, STREAM_TURN_ON)
            p[SP_WHITE_SD + c] = getattr(spec, f"{prefix}_noise_density") * math.sqrt(
                spec.rate_hz)
            instability = getattr(spec, f"{prefix}_bias_instability")
            p[SP_GM_PHI + c] = phi
            p[SP_GM_SD + c] = instability * math.sqrt(1.0 - phi * phi)
            p[SP_RW_SD + c] = getattr(spec, f"{prefix}_bias_random_walk") * math.sqrt(dt)
            full = spec.accel_range_m_s2 if sensor == 0 else spec.gyro_range_rad_s
            bits = spec.accel_bits if sensor == 0 else spec.gyro_bits
            p[SP_RANGE + c] = full
            p[SP_LSB + c] = 2.0 * full / 2.0**bits
            p[SP_HALF_WORDS + c] = 2.0 ** (bits - 1)
            x0[SS_GM + c] = instability * gaussian(seed, c, STREAM_GM_INIT)
        p[SP_ERROR + 9 * sensor:SP_ERROR + 9 * sensor + 9] = err.ravel()
    p[SP_SEED] = float(seed)
    return p, x0


def simulate_imu(
    kinematics: np.ndarray,
    spec: ImuSpec,
    mount: SensorMount,
    seed: int,
    gravity_m_s2: float = GRAVITY_M_S2,
) -> np.ndarray:
    """(S, 6) IMU samples of one sensor for (S, 18) kinematics rows, one per sample at
    ``spec.rate_hz`` (NaN rows: motion unknown, sample lost): the same numbers the block
    writes for the same rows and seed."""
    rows = np.ascontiguousarray(kinematics, dtype=float)
    if rows.ndim != 2 or rows.shape[1] != KINEMATICS_SIZE:
        raise ValueError(f"kinematics: got shape {rows.shape}, must be (S, {KINEMATICS_SIZE})")
    params, state = pack_sensor(spec, mount, seed, gravity_m_s2)
    out = np.empty((len(rows), IMU_SIZE))
    sensor_tick(state, rows.ravel(), params[None, :], out.ravel(), len(rows), True)
    return out


class ImuSensor(LeafSystem):
    """A foot-worn IMU (or ``batch`` of them) on the shoe, reading the shoe's motion.

    Ports (module docstring for the stacking):
        in ``shoe_kinematics`` (N * K * 18): per sample ``[R (9, shoe -> lab, row-major),
        omega (3) rad/s, alpha (3) rad/s^2, a_o (3) m/s^2]``, lab frame; NaN = motion unknown.
        out ``imu`` (N * K * 6): per sample ``[f (3) m/s^2, w (3) rad/s]``, sensor frame; NaN
        where the input was NaN.

    ``spec``, ``mount`` and ``seed`` are one value for all instances or a sequence of N.
    State: per instance the sample counter and the drifting biases (discrete, stepped every
    ``period_s`` at ``offset_s``). ``prelude``: kinematics rows (N, S, 18) of the motion
    before t = 0 (a session's static pose), read at construction: the block starts where
    they end, and :attr:`prelude_imu` (N, S, 6) holds what the sensors read (the estimator's
    ``prelude_imu``).
    """

    def __init__(
        self,
        spec: ImuSpec | Sequence[ImuSpec],
        mount: SensorMount | Sequence[SensorMount],
        *,
        seed: int | Sequence[int],
        batch: int = 1,
        period_s: float = CONTROL_PERIOD_S,
        offset_s: float = 0.0,
        gravity_m_s2: float = GRAVITY_M_S2,
        prelude: np.ndarray | None = None,
        name: str = "imu",
    ) -> None:
        super().__init__()
        specs = per_instance("spec", spec, batch, ImuSpec)
        mounts = per_instance("mount", mount, batch, SensorMount)
        seeds = [check_seed(s) for s in per_instance("seed", seed, batch, int)]
        rates = {s.rate_hz for s in specs}
        if len(rates) != 1:
            raise ValueError(f"spec: got rates {sorted(rates)} Hz; a batch shares one rate")
        check_offset("offset_s", offset_s, period_s)
        self.set_name(name)
        self.batch = batch
        self.specs, self.mounts, self.seeds = specs, mounts, seeds
        self.samples_per_tick = specs[0].samples_per_tick(period_s)
        packed = [pack_sensor(s, m, seed, gravity_m_s2)
                  for s, m, seed in zip(specs, mounts, seeds, strict=True)]
        self._params = np.ascontiguousarray(np.array([p for p, _ in packed]))
        x0 = np.concatenate([x for _, x in packed])
        self.prelude_imu = self._run_prelude(prelude, x0)
        k = self.samples_per_tick
        self._kin = self.DeclareVectorInputPort("shoe_kinematics", batch * k * KINEMATICS_SIZE)
        group = self.DeclareDiscreteState(x0)
        self._xd = int(group)
        self.DeclareVectorOutputPort(
            "imu", batch * k * IMU_SIZE, self._calc_imu,
            prerequisites_of_calc={self._kin.ticket(), self.discrete_state_ticket(group)},
        )
        self.DeclarePeriodicDiscreteUpdateEvent(period_s, offset_s, self._update)

    def _run_prelude(self, prelude: np.ndarray | None, x0: np.ndarray) -> np.ndarray:
        """What the sensors read over ``prelude`` (N, S, 18) (or (S, 18) for one sensor):
        the motion before t = 0 (a session's static pose), through the same kernel; ``x0``
        is stepped past it in place (the block starts where the prelude ends). Returns the
        readings (N, S, 6) (S = 0 without a prelude)."""
        if prelude is None:
            return np.empty((self.batch, 0, IMU_SIZE))
        rows = np.asarray(prelude, dtype=float)
        if rows.ndim == 2:
            rows = rows[None]
        if rows.ndim != 3 or rows.shape[0] != self.batch or rows.shape[2] != KINEMATICS_SIZE:
            raise ValueError(f"prelude: got shape {np.shape(prelude)}, must be ({self.batch}, "
                             f"S, {KINEMATICS_SIZE})")
        out = np.empty((self.batch, rows.shape[1], IMU_SIZE))
        sensor_tick(x0, np.ascontiguousarray(rows).ravel(), self._params, out.ravel(),
                    rows.shape[1], True)
        return out

    def _calc_imu(self, context: Context, output: BasicVector) -> None:
        state = np.array(context.get_discrete_state(self._xd).value())  # not stepped here
        sensor_tick(state, self._kin.Eval(context), self._params, output.get_mutable_value(),
                    self.samples_per_tick, False)

    def _update(self, context: Context, discrete_state: DiscreteValues) -> None:
        scratch = np.empty(self.batch * self.samples_per_tick * IMU_SIZE)
        sensor_tick(discrete_state.get_mutable_value(self._xd), self._kin.Eval(context),
                    self._params, scratch, self.samples_per_tick, True)


class SensorStream:
    """Sensors read one sample at a time, outside a Diagram (a simulated lab's live stream:
    ``fesdiagram/lab/sim_lab.py``): the same kernel and numbers as :class:`ImuSensor` and
    :func:`simulate_imu` for the same rows and seeds. ``spec``, ``mount``, ``seed``: one per
    sensor (N)."""

    def __init__(self, spec: Sequence[ImuSpec], mount: Sequence[SensorMount],
                 seed: Sequence[int], gravity_m_s2: float = GRAVITY_M_S2) -> None:
        packed = [pack_sensor(s, m, sd, gravity_m_s2)
                  for s, m, sd in zip(spec, mount, seed, strict=True)]
        self._params = np.ascontiguousarray(np.array([p for p, _ in packed]))
        self._state = np.concatenate([x for _, x in packed])
        self.count = len(packed)

    def read(self, rows: np.ndarray) -> np.ndarray:
        """One sample (N, 6) of each sensor for kinematics rows (N, 18) (NaN: unknown)."""
        kin = np.ascontiguousarray(rows, dtype=float).reshape(self.count * KINEMATICS_SIZE)
        out = np.empty(self.count * IMU_SIZE)
        sensor_tick(self._state, kin, self._params, out, 1, True)
        return out.reshape(self.count, IMU_SIZE)
