"""ImuClearanceEstimator: toe clearance of one shoe from a foot-worn IMU, with the marker
estimator's output (``estimate`` = ``[clearance (m), clearance_valid (0/1)]``).

Causal, per sample (``docs/imu.md``, "The estimator"; compiled in
``systems/imu/estimator_kernel.py``):

1. **Strapdown** of the bias-corrected readings, third order in the last three samples (the
   trapezoid until there are three; the equations in ``_propagate`` and docs/imu.md), with an
   error-state Kalman filter (17 errors: position, velocity, attitude, both biases, and the
   mount's roll and pitch) carrying their covariance.
2. **Stance detection** over the trailing ``zupt_window_s`` (no look-ahead): mean of
   ``|f - G f_mean/|f_mean||^2 / tol_a^2 + |w - b_g|^2 / tol_w^2`` below 1 (the SHOE detector
   of Skog et al. 2010 with interpretable tolerances).
3. **Stance constraints** on each stance sample at the contact point, the whole sole's lowest
   point (the foot rolls over heel, sole and forefoot): its velocity = the ground's (0
   overground, the belt's on a treadmill; the sensor's velocity plus the rotation about it),
   the contact on the ground plane, angular rate = 0, the shoe's z axis along the ground
   normal; used only when the foot is where a stance puts it (gates on the velocity, tilt and
   height innovations). The first stance, and the first after
   a fault, re-anchors the strapdown, if the accelerometer says the foot can be flat.
4. **Clearance** from the shoe model and the sensor's pose on it (the same anterior sole hull
   as the marker estimator, ``systems/clearance_estimator.anterior_sole_hull``)::

       c = min_i n . (p + R M^T (q_i - s)) - d                                  [m]

   ``R`` the sensor's attitude, ``M`` its mount (sensor -> shoe, ``s`` its position), ``q_i``
   the sole points, ``n . x = d`` the ground plane; with its predicted SD ``sqrt(J P J^T)``.

**Validity** (``clearance_valid`` = 1 only when none applies; the ``status`` port says which):
not yet initialised (no stance seen), zero-velocity update missed (no stance for longer than
``max_unaided_s``), drift bound (predicted SD above ``max_clearance_sd_m``), saturation (a
reading at the sensor's range since the last stance), dropout (more than ``max_gap_s`` of lost
samples since the last stance). After a missed update, a saturation or a dropout the next
stance re-anchors the strapdown.

**Batch.** ``batch = N`` estimators in one block (instance-major ports: ``imu`` N x K x 6,
``estimate`` N x 2, ``status`` N x 4); shoe, ground, leg, mount, spec and ground velocity may
differ per instance. Instance ``i`` computes exactly what a solo block with its parameters
computes (tested bit for bit).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
from pydrake.systems.framework import Context, DiscreteValues, LeafSystem

from systems.channels import CONTROL_PERIOD_S
from systems.clearance_estimator import anterior_sole_hull
from systems.control_stages import check_offset
from systems.ground_plane import GroundPlane
from systems.imu import estimator_kernel as ek
from systems.imu.kinematics import IMU_SIZE
from systems.imu.sensor import per_instance
from systems.imu.spec import DEG, GRAVITY_M_S2, ImuSpec, SensorMount, check_ranges
from systems.markers import check_leg
from systems.shoe import ShoeModel, select_anterior_sole

STATUS_FIELDS: tuple[str, ...] = ("stance", "clearance_sd_m", "unaided_s", "flags")
"""Entries of the ``status`` port per instance: the last sample was a detected stance (0/1),
the clearance's predicted SD [m], time since the last zero-velocity update [s], and the
validity flags (``systems.imu.estimator_kernel.FLAG_*``; 0 when valid)."""
FLAG_NAMES: dict[int, str] = {
    ek.FLAG_NOT_INITIALISED: "not initialised",
    ek.FLAG_ZUPT_MISSED: "zero-velocity update missed",
    ek.FLAG_DRIFT: "drift bound exceeded",
    ek.FLAG_SATURATED: "saturated",
    ek.FLAG_DROPOUT: "dropout",
    ek.FLAG_REANCHORED: "re-anchored stride",
}


@dataclass(frozen=True)
class ImuClearanceParams:
    """Settings of the IMU clearance estimator (``docs/imu.md`` gives the reasons).

    Attributes:
        period_s: control period [s]; offset_s: when in it the update runs [s] (the control
            stage, ``systems/control_stages.py``: the phase stage puts the clearance on the
            port in time for the controller of the same step).
        zupt_window_s: the stance detector's trailing window [s] (default 0.03: 3 samples at
            100 Hz; a foot-flat lasts 60-300 ms).
        zupt_accel_tol_m_s2, zupt_gyro_tol_rad_s: the detector's tolerances [m/s^2], [rad/s]
            (defaults 0.5 and 0.5: a foot flat on the floor turns at 0.1-0.3 rad/s, a foot in
            swing at 2-10 rad/s).
        zupt_velocity_sd_m_s: velocity noise of a stance sample at rest [m/s] (default 0.01).
        zupt_lever_m: the velocity noise grows as ``lever * |w|`` [m] (default 0.1: where along
            the rocker the foot really pivots, up to 0.1 m from the modelled lowest point).
        ground_speed_sd_m_s: the in-plane ground speed's uncertainty [m/s] (default 0.03: a
            treadmill belt's speed fluctuates by a few per cent; 0 is exact).
        zupt_gate: a detected stance sample is used only when its velocity against the
            ground is within this many standard deviations (Mahalanobis distance, innovation
            covariance plus ``zupt_gate_floor_m_s`` squared) of the filter's (default 5 and
            0.05 m/s: a foot that looks still to the IMU but glides against the ground at
            0.25 m/s or more fails it). After a fault the next stance is taken ungated (it
            re-anchors).
        zupt_gate_floor_m_s: the gate's velocity tolerance [m/s] (see zupt_gate).
        flat_tilt_max_deg, flat_height_max_m: the floors of the same gate on the predicted
            shoe's tilt [deg] and its sole's height over the plane [m] (defaults 3 deg and
            10 mm, a foot flat's own spread): a still foot on its toes, on an obstacle or
            hovering is not flat.
        zaru_sd_rad_s: angular-rate noise of a stance sample [rad/s] (default 0.05).
        tilt_sd_deg: how flat a foot-flat is, per sample [deg] (default 1).
        height_sd_m: how exactly the sole is on the plane, per sample [m] (default 0.002).
        mount_tilt_sd_deg: prior SD of the calibrated mount's roll and pitch [deg] (default 2).
        initial_position_sd_m, initial_velocity_sd_m_s, initial_tilt_sd_deg,
            initial_yaw_sd_deg: the priors at a (re-)anchoring stance.
        max_unaided_s: longest time without a stance for a valid clearance [s] (default 1.5:
            a stride lasts about 1-1.6 s, of which 0.7-1.2 s off the floor).
        max_gap_s: longest run of lost samples bridged by holding the last sample [s]
            (default 0.02).
        max_clearance_sd_m: drift bound: largest predicted clearance SD for a valid clearance
            [m] (default 0.005).
        stance_contact: where the stance foot touches the ground: ``lowest`` (default: the
            whole sole's lowest point, a rolling contact) or ``under_sensor`` (the sole under
            the sensor, still; the estimator before the rolling contact).
    """

    period_s: float = CONTROL_PERIOD_S
    offset_s: float = 0.0
    zupt_window_s: float = 0.03
    zupt_accel_tol_m_s2: float = 0.5
    zupt_gyro_tol_rad_s: float = 0.5
    zupt_velocity_sd_m_s: float = 0.01
    zupt_lever_m: float = 0.1
    ground_speed_sd_m_s: float = 0.03
    zupt_gate: float = 5.0
    zupt_gate_floor_m_s: float = 0.05
    flat_tilt_max_deg: float = 3.0
    flat_height_max_m: float = 0.01
    zaru_sd_rad_s: float = 0.05
    tilt_sd_deg: float = 1.0
    height_sd_m: float = 0.002
    mount_tilt_sd_deg: float = 2.0
    initial_position_sd_m: float = 0.01
    initial_velocity_sd_m_s: float = 0.05
    initial_tilt_sd_deg: float = 2.0
    initial_yaw_sd_deg: float = 10.0
    max_unaided_s: float = 1.5
    max_gap_s: float = 0.02
    max_clearance_sd_m: float = 0.005
    stance_contact: str = "lowest"

    def __post_init__(self) -> None:
        check_ranges(self, _PARAM_RANGES)
        if self.stance_contact not in STANCE_CONTACTS:
            raise ValueError(f"stance_contact: got {self.stance_contact!r}, allowed values are "
                             f"{STANCE_CONTACTS}")
        check_offset("offset_s", self.offset_s, self.period_s)


_PARAM_RANGES: tuple[tuple[str, float, float, str], ...] = (
    ("period_s", 1e-3, 0.1, "s"),
    ("zupt_window_s", 0.005, 0.1, "s"),
    ("zupt_accel_tol_m_s2", 1e-3, 10.0, "m/s^2"),
    ("zupt_gyro_tol_rad_s", 1e-3, 5.0, "rad/s"),
    ("zupt_velocity_sd_m_s", 1e-4, 1.0, "m/s"),
    ("zupt_lever_m", 0.0, 0.5, "m"),
    ("ground_speed_sd_m_s", 0.0, 1.0, "m/s"),
    ("zupt_gate", 1.0, 1e6, ""),
    ("zupt_gate_floor_m_s", 0.0, 1.0, "m/s"),
    ("flat_tilt_max_deg", 0.1, 90.0, "deg"),
    ("flat_height_max_m", 1e-4, 1.0, "m"),
    ("zaru_sd_rad_s", 1e-4, 1.0, "rad/s"),
    ("tilt_sd_deg", 0.01, 20.0, "deg"),
    ("height_sd_m", 1e-5, 0.05, "m"),
    ("mount_tilt_sd_deg", 0.01, 20.0, "deg"),
    ("initial_position_sd_m", 1e-4, 1.0, "m"),
    ("initial_velocity_sd_m_s", 1e-4, 1.0, "m/s"),
    ("initial_tilt_sd_deg", 0.01, 30.0, "deg"),
    ("initial_yaw_sd_deg", 0.01, 90.0, "deg"),
    ("max_unaided_s", 0.2, 10.0, "s"),
    ("max_gap_s", 0.0, 0.5, "s"),
    ("max_clearance_sd_m", 1e-4, 0.1, "m"),
)
STANCE_CONTACTS: tuple[str, ...] = ("lowest", "under_sensor")
"""Where a stance's foot touches the ground (``ImuClearanceParams.stance_contact``)."""
"""The allowed range of each parameter of :class:`ImuClearanceParams` (name, low, high,
unit)."""


def _plane_basis(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors spanning the plane normal to ``n`` (a1 along lab X projected)."""
    a1 = np.array([1.0, 0.0, 0.0]) - n[0] * n
    a1 /= np.linalg.norm(a1)
    return a1, np.cross(n, a1)


def pack_instance(
    shoe: ShoeModel,
    ground: GroundPlane,
    mount: SensorMount,
    spec: ImuSpec,
    params: ImuClearanceParams,
    ground_velocity_m_s: Sequence[float] = (0.0, 0.0, 0.0),
    heading: Sequence[float] = (1.0, 0.0),
    gravity_m_s2: float = GRAVITY_M_S2,
) -> np.ndarray:
    """The kernel's parameter row (``systems/imu/estimator_kernel.py``, ``EP_*``) of one
    estimator instance."""
    vg = np.asarray(ground_velocity_m_s, dtype=float)
    if vg.shape != (3,) or not np.all(np.isfinite(vg)) or np.linalg.norm(vg) > 5.0:
        raise ValueError(
            f"ground_velocity_m_s: got {ground_velocity_m_s!r}, must be three finite numbers "
            "[m/s] of at most 5 m/s (a treadmill belt's velocity; 0 overground)"
        )
    if abs(float(vg @ ground.normal)) > 1e-6:
        raise ValueError(
            f"ground_velocity_m_s: got {ground_velocity_m_s!r}, must lie in the ground plane "
            f"(normal {ground.normal.tolist()}): a belt moves along its surface"
        )
    hd = np.asarray(heading, dtype=float)
    if hd.shape != (2,) or not np.all(np.isfinite(hd)) or np.linalg.norm(hd) < 0.5:
        raise ValueError(f"heading: got {heading!r}, must be a horizontal direction (x, y)")
    p = np.zeros(ek.PARAM_SIZE)
    dt = 1.0 / spec.rate_hz
    p[ek.EP_DT] = dt
    p[ek.EP_GRAVITY] = gravity_m_s2
    n = ground.normal
    p[ek.EP_N:ek.EP_N + 3] = n
    p[ek.EP_D] = ground.offset_m
    p[ek.EP_VG:ek.EP_VG + 3] = vg
    a1, a2 = _plane_basis(n)
    p[ek.EP_A1:ek.EP_A1 + 3] = a1
    p[ek.EP_A2:ek.EP_A2 + 3] = a2
    p[ek.EP_HEADING:ek.EP_HEADING + 2] = hd / np.linalg.norm(hd)
    p[ek.EP_MOUNT_R:ek.EP_MOUNT_R + 9] = mount.rotation
    p[ek.EP_MOUNT_P:ek.EP_MOUNT_P + 3] = mount.position_m
    p[ek.EP_ACC_SAT] = spec.accel_range_m_s2 - 1.5 * spec.accel_lsb_m_s2
    p[ek.EP_ACC_SAT_LOW] = -spec.accel_range_m_s2 + 0.5 * spec.accel_lsb_m_s2
    p[ek.EP_GYR_SAT] = spec.gyro_range_rad_s - 1.5 * spec.gyro_lsb_rad_s
    p[ek.EP_GYR_SAT_LOW] = -spec.gyro_range_rad_s + 0.5 * spec.gyro_lsb_rad_s
    # white noise (plus the quantisation step's own noise, lsb^2 / 12 per sample)
    p[ek.EP_Q_ACC] = spec.accel_noise_density**2 + spec.accel_lsb_m_s2**2 / 12.0 * dt
    p[ek.EP_Q_GYR] = spec.gyro_noise_density**2 + spec.gyro_lsb_rad_s**2 / 12.0 * dt
    tau = spec.bias_correlation_time_s
    p[ek.EP_Q_BA] = spec.accel_bias_random_walk**2 + 2.0 * spec.accel_bias_instability**2 / tau
    p[ek.EP_Q_BG] = spec.gyro_bias_random_walk**2 + 2.0 * spec.gyro_bias_instability**2 / tau
    p[ek.EP_P0_BA] = spec.accel_turn_on_bias**2 + spec.accel_bias_instability**2 + 1e-8
    p[ek.EP_P0_BG] = spec.gyro_turn_on_bias**2 + spec.gyro_bias_instability**2 + 1e-10
    p[ek.EP_P0_EPS] = (params.mount_tilt_sd_deg * DEG) ** 2
    p[ek.EP_P0_POS] = params.initial_position_sd_m**2
    p[ek.EP_P0_VEL] = params.initial_velocity_sd_m_s**2
    p[ek.EP_P0_TILT] = (params.initial_tilt_sd_deg * DEG) ** 2
    p[ek.EP_P0_YAW] = (params.initial_yaw_sd_deg * DEG) ** 2
    window = max(2, int(round(params.zupt_window_s * spec.rate_hz)))
    if window > ek.WINDOW_MAX:
        raise ValueError(
            f"zupt_window_s: {params.zupt_window_s} s is {window} samples at {spec.rate_hz} Hz; "
            f"at most {ek.WINDOW_MAX}"
        )
    p[ek.EP_WINDOW] = float(window)
    p[ek.EP_DET_ACC] = params.zupt_accel_tol_m_s2**2
    p[ek.EP_DET_GYR] = params.zupt_gyro_tol_rad_s**2
    p[ek.EP_R_ZUPT] = params.zupt_velocity_sd_m_s**2
    p[ek.EP_ZUPT_LEVER] = params.zupt_lever_m**2
    p[ek.EP_R_GROUND] = params.ground_speed_sd_m_s**2
    p[ek.EP_R_ZARU] = params.zaru_sd_rad_s**2
    p[ek.EP_R_TILT] = (params.tilt_sd_deg * DEG) ** 2
    p[ek.EP_R_HEIGHT] = params.height_sd_m**2
    p[ek.EP_MAX_UNAIDED] = params.max_unaided_s
    p[ek.EP_MAX_GAP] = float(int(round(params.max_gap_s * spec.rate_hz)))
    p[ek.EP_MAX_SD] = params.max_clearance_sd_m
    p[ek.EP_ZUPT_GATE], p[ek.EP_GATE_FLOOR] = params.zupt_gate, params.zupt_gate_floor_m_s**2
    p[ek.EP_FLAT_TILT_MAX] = params.flat_tilt_max_deg * DEG
    p[ek.EP_FLAT_HEIGHT_MAX] = params.flat_height_max_m
    p[ek.EP_CONTACT] = 1.0 if params.stance_contact == "lowest" else 0.0
    return p


def whole_sole_points(shoe: ShoeModel) -> np.ndarray:
    """The sole's points from heel to toe (shoe frame [m]): the anterior sole's selection
    (``systems/shoe.select_anterior_sole``) over the whole length."""
    return select_anterior_sole(shoe.vertices, replace(shoe.params, anterior_fraction=1.0),
                                shoe.length_m)


def pack_soles(shoes: Sequence[ShoeModel]) -> tuple[np.ndarray, int]:
    """``(sole (N, A + W, 3), A)``: per shoe its anterior sole hull (the clearance's points)
    padded to ``A`` rows, then its whole sole's hull (the stance's contact candidates) padded to
    ``W``, each padded by repeating its first point (a repeated point changes no minimum)."""
    front = [anterior_sole_hull(s.anterior_sole_points) for s in shoes]
    whole = [anterior_sole_hull(whole_sole_points(s)) for s in shoes]
    size_a = max(len(h) for h in front)
    size_w = max(len(h) for h in whole)
    out = np.empty((len(shoes), size_a + size_w, 3))
    for i, (a, w) in enumerate(zip(front, whole, strict=True)):
        out[i, : len(a)] = a
        out[i, len(a):size_a] = a[0]
        out[i, size_a:size_a + len(w)] = w
        out[i, size_a + len(w):] = w[0]
    return out, size_a


class ImuClearanceEstimator(LeafSystem):
    """Toe clearance [m] of a shoe over the ground plane from a foot-worn IMU (module
    docstring), or ``batch`` of them.

    Ports:
        in ``imu`` (N * K * 6): per instance the tick's K samples ``[f (3) m/s^2, w (3) rad/s]``
        (sensor frame, oldest first; NaN = a lost sample), as :class:`~systems.imu.sensor.
        ImuSensor` writes them.
        out ``estimate`` (N * 2): per instance ``[clearance (m, NaN when invalid),
        clearance_valid (0/1)]``, the marker estimator's layout.
        out ``status`` (N * 4): per instance :data:`STATUS_FIELDS`.

    Both outputs are state (updated every ``params.period_s`` at ``params.offset_s``): the
    clearance of the samples up to a tick is on the port from that tick's update on.
    ``prelude_imu`` (N, S, 6): samples before t = 0 (a session's static pose; the sensor's
    ``prelude_imu``), stepped over at construction: the block starts from the filter they
    leave (:meth:`run` too).
    """

    def __init__(
        self,
        shoe: ShoeModel | Sequence[ShoeModel],
        ground: GroundPlane | Sequence[GroundPlane],
        leg: str | Sequence[str],
        mount: SensorMount | Sequence[SensorMount],
        spec: ImuSpec | Sequence[ImuSpec],
        params: ImuClearanceParams = ImuClearanceParams(),  # noqa: B008 (frozen dataclass)
        *,
        batch: int = 1,
        ground_velocity_m_s: Sequence[float] | Sequence[Sequence[float]] = (0.0, 0.0, 0.0),
        prelude_imu: np.ndarray | None = None,
        name: str | None = None,
    ) -> None:
        super().__init__()
        shoes = per_instance("shoe", shoe, batch, ShoeModel)
        grounds = per_instance("ground", ground, batch, GroundPlane)
        legs = [check_leg(leg_) for leg_ in per_instance("leg", leg, batch, str)]
        mounts = per_instance("mount", mount, batch, SensorMount)
        specs = per_instance("spec", spec, batch, ImuSpec)
        vg = np.asarray(ground_velocity_m_s, dtype=float)
        velocities = [vg] * batch if vg.shape == (3,) else list(vg)
        if len(velocities) != batch or any(np.shape(v) != (3,) for v in velocities):
            raise ValueError(
                f"ground_velocity_m_s: got {ground_velocity_m_s!r}; must be one (x, y, z) "
                f"[m/s] or a sequence of batch ({batch}) of them"
            )
        for i, (s, leg_) in enumerate(zip(shoes, legs, strict=True)):
            if s.leg != leg_:
                raise ValueError(
                    f"shoe: instance {i} got a {s.leg} shoe for leg {leg_!r}; use "
                    f"shoe.mirrored() or ShoeModel.default({leg_!r})"
                )
        rates = {s.rate_hz for s in specs}
        if len(rates) != 1:
            raise ValueError(f"spec: got rates {sorted(rates)} Hz; a batch shares one rate")
        self.set_name(name or (f"imu_clearance_{legs[0]}" if batch == 1 else "imu_clearance"))
        self.batch = batch
        self.legs = legs
        self.params = params
        self.samples_per_tick = specs[0].samples_per_tick(params.period_s)
        self._params = np.ascontiguousarray(np.array([
            pack_instance(s, g, m, sp, params, v)
            for s, g, m, sp, v in zip(shoes, grounds, mounts, specs, velocities, strict=True)
        ]))
        self._sole, anterior = pack_soles(shoes)
        self._params[:, ek.EP_SOLE_ANTERIOR] = float(anterior)
        x0 = np.zeros(batch * ek.STATE_SIZE)
        for i in range(batch):
            x = x0[i * ek.STATE_SIZE:(i + 1) * ek.STATE_SIZE]
            x[ek.ES_OUT_C] = np.nan
            x[ek.ES_OUT_SD] = np.nan
            x[ek.ES_OUT_FLAGS] = float(ek.FLAG_NOT_INITIALISED)
        self._x0 = x0
        self._x_fresh = x0.copy()  # the filter before any sample (set_prelude starts here)
        if prelude_imu is not None:  # the block starts where the prelude leaves the filter
            x0 = self._step_over(x0.copy(), prelude_imu)[0]
            self._x0 = x0
        self._imu = self.DeclareVectorInputPort("imu", batch * self.samples_per_tick * IMU_SIZE)
        self._xd = int(self.DeclareDiscreteState(x0))
        estimate_group = self.DeclareDiscreteState(self._outputs(x0)[0])
        status_group = self.DeclareDiscreteState(self._outputs(x0)[1])
        self.DeclareStateOutputPort("estimate", estimate_group)
        self.DeclareStateOutputPort("status", status_group)
        self._estimate, self._status = int(estimate_group), int(status_group)
        self.DeclarePeriodicDiscreteUpdateEvent(params.period_s, params.offset_s, self._update)

    def _outputs(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The ``estimate`` and ``status`` vectors of a state vector."""
        rows = x.reshape(self.batch, ek.STATE_SIZE)
        estimate = rows[:, [ek.ES_OUT_C, ek.ES_OUT_VALID]].ravel()
        status = rows[:, [ek.ES_STANCE, ek.ES_OUT_SD, ek.ES_UNAIDED, ek.ES_OUT_FLAGS]].ravel()
        return estimate, status

    def _update(self, context: Context, discrete_state: DiscreteValues) -> None:
        x = discrete_state.get_mutable_value(self._xd)
        ek.estimator_tick(x, self._imu.Eval(context), self._params, self._sole,
                          self.samples_per_tick)
        estimate, status = self._outputs(x)
        discrete_state.get_mutable_value(self._estimate)[:] = estimate
        discrete_state.get_mutable_value(self._status)[:] = status

    def _step_over(self, x: np.ndarray, imu: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
        """Step state ``x`` in place over samples ``imu`` ((N, S, 6) or (S, 6) when
        ``batch`` is 1); returns ``(x, estimate (T, N, 2), status (T, N, 4), solo)``."""
        samples = np.asarray(imu, dtype=float)
        solo = samples.ndim == 2
        if solo:
            samples = samples[None]
        k = self.samples_per_tick
        if samples.shape[0] != self.batch or samples.ndim != 3 or samples.shape[2] != IMU_SIZE \
                or samples.shape[1] % k:
            raise ValueError(
                f"imu: got shape {np.shape(imu)}, must be ({self.batch}, S, 6) with S a "
                f"multiple of {k}"
            )
        ticks = samples.shape[1] // k
        per_tick = np.ascontiguousarray(
            samples.reshape(self.batch, ticks, k * IMU_SIZE).transpose(1, 0, 2))
        estimate = np.empty((ticks, self.batch, 2))
        status = np.empty((ticks, self.batch, 4))
        for t in range(ticks):
            ek.estimator_tick(x, per_tick[t].ravel(), self._params, self._sole, k)
            e, s = self._outputs(x)
            estimate[t] = e.reshape(self.batch, 2)
            status[t] = s.reshape(self.batch, 4)
        return x, estimate, status, solo

    def set_prelude(self, context: Context, prelude_imu: np.ndarray) -> None:
        """Start this block in ``context`` from the filter that ``prelude_imu`` (N, S, 6)
        leaves (a live session's static pose, recorded before the run starts): the
        construction argument's effect, set in a context (from the filter before any sample,
        whatever prelude the block was built with)."""
        x, _, _, _ = self._step_over(self._x_fresh.copy(), prelude_imu)
        estimate, status = self._outputs(x)
        context.SetDiscreteState(self._xd, x)
        context.SetDiscreteState(self._estimate, estimate)
        context.SetDiscreteState(self._status, status)

    def run(self, imu: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Step a fresh copy of the initial state over recorded samples: ``imu`` (N, S, 6)
        (or (S, 6) when ``batch`` is 1), S a multiple of the samples per tick. Returns
        ``(estimate (T, N, 2), status (T, N, 4))`` (without the N axis when ``batch`` is 1),
        row ``k`` what the ports show from tick ``k``'s update on: the same compiled kernel as
        the block, for offline evaluation (benchmarks, tests)."""
        _, estimate, status, solo = self._step_over(self._x0.copy(), imu)
        return (estimate[:, 0], status[:, 0]) if solo else (estimate, status)
