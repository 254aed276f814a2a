"""What a foot-worn IMU is: its error figures (:class:`ImuSpec`, two datasheet presets) and where
it sits on the shoe (:class:`SensorMount`).

Conventions (``docs/imu.md``, "Sensor model"):

* **Specific force** ``f = R^T (a - g)`` [m/s^2] and **angular velocity** ``omega`` [rad/s], both
  in the sensor frame; ``a`` is the sensor's acceleration in the lab frame, ``g = (0, 0, -G)``
  gravity, so a sensor at rest reads ``+G`` along the lab's up direction.
* **Per-axis 1-sigma figures.** A datasheet's "typical" value is taken as one standard
  deviation over parts (a turn-on bias, a scale error or a cross-axis term is drawn once per
  run from it); noise densities are one-sided, continuous-time: white noise of density ``N``
  sampled at ``rate`` has a per-sample SD of ``N sqrt(rate)`` (the navigation convention: the
  Allan deviation at averaging time ``tau`` is ``N / sqrt(tau)``).
* **Bias drift** is a first-order Gauss-Markov process whose stationary SD is the in-run bias
  instability (time constant :attr:`ImuSpec.bias_correlation_time_s`) plus a random walk.

The figures of the two presets and where each comes from are listed in ``docs/imu.md``
("Datasheet figures"); the ones marked *assumed* are not on the datasheet.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import numpy as np

from systems.shoe import ShoeModel

GRAVITY_M_S2: float = 9.81
"""Magnitude of gravity [m/s^2] the sensor model and the estimator share: the walker's value
(``systems/plant/leg_geometry.G``; tested equal), within 0.1 % of any lab's local gravity."""
STANDARD_GRAVITY_M_S2: float = 9.80665
"""The ``g`` of datasheets (mg, g ranges) [m/s^2]."""
DEG = math.pi / 180.0

SAMPLE_RATES_HZ: tuple[float, ...] = (100.0, 200.0, 300.0, 400.0)
"""IMU rates the blocks accept: a whole number of samples (1-4) per 10 ms control tick, so every
tick's port carries the same number of samples. Streams at other rates (e.g. 120 or 128 Hz
wireless sensors) are resampled by their source to one of these."""

# The error figures scaled by ImuSpec.scaled_errors ("the noise model at twice its defaults").
_ERROR_FIELDS: tuple[str, ...] = (
    "accel_noise_density",
    "gyro_noise_density",
    "accel_bias_instability",
    "gyro_bias_instability",
    "accel_bias_random_walk",
    "gyro_bias_random_walk",
    "accel_turn_on_bias",
    "gyro_turn_on_bias",
    "accel_scale_error",
    "gyro_scale_error",
    "accel_cross_axis",
    "gyro_cross_axis",
)


def check_ranges(obj: object, ranges: tuple[tuple[str, float, float, str], ...]) -> None:
    """``ValueError`` naming the first field of ``obj`` (a parameters dataclass) that is not a
    finite number within its ``(name, low, high, unit)`` range (the IMU blocks' parameters)."""
    for name, low, high, unit in ranges:
        value = getattr(obj, name)
        if not (isinstance(value, int | float) and math.isfinite(value) and low <= value <= high):
            raise ValueError(f"{name}: got {value!r}, must be in [{low:g}, {high:g}] {unit}")


@dataclass(frozen=True)
class ImuSpec:
    """Error figures of a 6-axis IMU, per axis, 1 sigma, SI units (module docstring).

    Attributes:
        name: what the figures describe (a part number or "custom"), for logs.
        rate_hz: output data rate [Hz], one of :data:`SAMPLE_RATES_HZ`.
        accel_range_m_s2: full scale of the accelerometer [m/s^2]; readings clip at +-range.
        gyro_range_rad_s: full scale of the gyroscope [rad/s].
        accel_bits, gyro_bits: resolution of the output words (16 = 65536 steps over 2 ranges).
        accel_noise_density: white noise [m/s^2/sqrt(Hz)].
        gyro_noise_density: white noise [rad/s/sqrt(Hz)] (angle random walk).
        accel_bias_instability, gyro_bias_instability: in-run bias instability, the stationary
            SD of the Gauss-Markov bias [m/s^2], [rad/s].
        bias_correlation_time_s: its correlation time [s].
        accel_bias_random_walk, gyro_bias_random_walk: bias random walk [m/s^2/sqrt(s)],
            [rad/s/sqrt(s)].
        accel_turn_on_bias, gyro_turn_on_bias: the constant bias left at switch-on [m/s^2],
            [rad/s] (the datasheet's offset: zero-g offset, zero-rate offset).
        accel_scale_error, gyro_scale_error: sensitivity error, a fraction (0.004 = 0.4 %).
        accel_cross_axis, gyro_cross_axis: cross-axis sensitivity (axis non-orthogonality and
            misalignment of the sensing axes to the package), per off-diagonal term, a fraction.
    """

    name: str
    rate_hz: float
    accel_range_m_s2: float
    gyro_range_rad_s: float
    accel_bits: int
    gyro_bits: int
    accel_noise_density: float
    gyro_noise_density: float
    accel_bias_instability: float
    gyro_bias_instability: float
    bias_correlation_time_s: float
    accel_bias_random_walk: float
    gyro_bias_random_walk: float
    accel_turn_on_bias: float
    gyro_turn_on_bias: float
    accel_scale_error: float
    gyro_scale_error: float
    accel_cross_axis: float
    gyro_cross_axis: float

    def __post_init__(self) -> None:
        if self.rate_hz not in SAMPLE_RATES_HZ:
            raise ValueError(
                f"rate_hz: got {self.rate_hz!r}, allowed values are {SAMPLE_RATES_HZ} Hz "
                "(a whole number of samples per 10 ms control tick)"
            )
        for name, low, high in (
            ("accel_range_m_s2", 2 * STANDARD_GRAVITY_M_S2 - 1e-9, 64 * STANDARD_GRAVITY_M_S2),
            ("gyro_range_rad_s", 100 * DEG, 5000 * DEG),
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and low <= value <= high):
                raise ValueError(f"{name}: got {value!r}, must be in [{low:.4g}, {high:.4g}]")
        for name in ("accel_bits", "gyro_bits"):
            value = getattr(self, name)
            if not (isinstance(value, int) and 8 <= value <= 32):
                raise ValueError(f"{name}: got {value!r}, must be an int in [8, 32]")
        for name in _ERROR_FIELDS:
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name}: got {value!r}, must be a finite number >= 0")
        for name in ("accel_scale_error", "gyro_scale_error", "accel_cross_axis",
                     "gyro_cross_axis"):
            if getattr(self, name) > 0.1:
                raise ValueError(f"{name}: got {getattr(self, name)!r}, must be in [0, 0.1]")
        if not (math.isfinite(self.bias_correlation_time_s)
                and 1.0 <= self.bias_correlation_time_s <= 1e5):
            raise ValueError(
                f"bias_correlation_time_s: got {self.bias_correlation_time_s!r}, must be in "
                "[1, 1e5] s"
            )

    def samples_per_tick(self, period_s: float = 0.01) -> int:
        """Samples per control tick of ``period_s`` [s] (1 at 100 Hz, 2 at 200 Hz)."""
        k = self.rate_hz * period_s
        if abs(k - round(k)) > 1e-9 or round(k) < 1:
            raise ValueError(
                f"rate_hz: {self.rate_hz} Hz gives {k:g} samples per {period_s} s tick; it "
                "must be a whole number >= 1"
            )
        return int(round(k))

    @property
    def accel_lsb_m_s2(self) -> float:
        """One step of the accelerometer's output [m/s^2]."""
        return 2.0 * self.accel_range_m_s2 / 2.0**self.accel_bits

    @property
    def gyro_lsb_rad_s(self) -> float:
        """One step of the gyroscope's output [rad/s]."""
        return 2.0 * self.gyro_range_rad_s / 2.0**self.gyro_bits

    def scaled_errors(self, factor: float) -> ImuSpec:
        """The same sensor with every error figure (noise densities, bias terms, scale and
        cross-axis errors) times ``factor``; ranges, resolution and rate unchanged. ``factor``
        2 is "the noise model at twice its defaults"."""
        if not (math.isfinite(factor) and 0.0 <= factor <= 10.0):
            raise ValueError(f"factor: got {factor!r}, must be in [0, 10]")
        scaled = {name: getattr(self, name) * factor for name in _ERROR_FIELDS}
        name = self.name if factor == 1.0 else f"{self.name} x{factor:g}"
        return replace(self, name=name, **scaled)

    def with_rate(self, rate_hz: float) -> ImuSpec:
        """The same sensor at another output rate (one of :data:`SAMPLE_RATES_HZ`)."""
        return replace(self, rate_hz=float(rate_hz))

    def as_dict(self) -> dict[str, float | int | str]:
        """Every field (for logs and reports)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


_MG = 1e-3 * STANDARD_GRAVITY_M_S2
_UG = 1e-6 * STANDARD_GRAVITY_M_S2
_DEG_H = DEG / 3600.0

BMI270 = ImuSpec(
    # Bosch Sensortec BMI270 datasheet (BST-BMI270-DS000); see docs/imu.md for each figure.
    name="Bosch BMI270",
    rate_hz=100.0,
    accel_range_m_s2=16.0 * STANDARD_GRAVITY_M_S2,  # +-16 g, the largest range
    gyro_range_rad_s=2000.0 * DEG,  # +-2000 deg/s, the largest range
    accel_bits=16,
    gyro_bits=16,
    accel_noise_density=160.0 * _UG,  # 160 ug/sqrt(Hz) (performance mode)
    gyro_noise_density=0.008 * DEG,  # 0.008 deg/s/sqrt(Hz)
    accel_bias_instability=100.0 * _UG,  # assumed: not on the datasheet
    gyro_bias_instability=10.0 * _DEG_H,  # assumed: not on the datasheet
    bias_correlation_time_s=100.0,  # assumed
    accel_bias_random_walk=10.0 * _UG,  # assumed, per sqrt(s)
    gyro_bias_random_walk=0.5 * _DEG_H,  # assumed, per sqrt(s)
    accel_turn_on_bias=20.0 * _MG,  # zero-g offset +-20 mg (typ.)
    gyro_turn_on_bias=0.5 * DEG,  # zero-rate offset +-0.5 deg/s (typ.)
    accel_scale_error=0.004,  # sensitivity error +-0.4 % (typ.; recalled, unsure)
    gyro_scale_error=0.004,  # sensitivity error +-0.4 % (typ.; recalled, unsure)
    accel_cross_axis=0.01,  # cross-axis sensitivity 1 % (typ.; recalled, unsure)
    gyro_cross_axis=0.01,  # cross-axis sensitivity 1 % (typ.; recalled, unsure)
)
"""A consumer IMU (shoe pods, phones, wearables), unit as delivered: no user calibration."""

MTW_AWINDA = ImuSpec(
    # Xsens MTw Awinda user manual (MW0502P); see docs/imu.md for each figure.
    name="Xsens MTw Awinda",
    rate_hz=100.0,
    accel_range_m_s2=160.0,  # +-160 m/s^2
    gyro_range_rad_s=2000.0 * DEG,  # +-2000 deg/s
    accel_bits=16,
    gyro_bits=16,
    accel_noise_density=200.0 * _UG,  # 200 ug/sqrt(Hz)
    gyro_noise_density=0.01 * DEG,  # 0.01 deg/s/sqrt(Hz)
    accel_bias_instability=100.0 * _UG,  # in-run bias stability 0.1 mg (recalled, unsure)
    gyro_bias_instability=10.0 * _DEG_H,  # in-run bias stability 10 deg/h
    bias_correlation_time_s=100.0,  # assumed
    accel_bias_random_walk=5.0 * _UG,  # assumed, per sqrt(s)
    gyro_bias_random_walk=0.2 * _DEG_H,  # assumed, per sqrt(s)
    accel_turn_on_bias=3.0 * _MG,  # bias repeatability (recalled, unsure)
    gyro_turn_on_bias=0.2 * DEG,  # bias repeatability (recalled, unsure)
    accel_scale_error=0.001,  # individually calibrated: residual 0.1 % (assumed)
    gyro_scale_error=0.001,  # individually calibrated: residual 0.1 % (assumed)
    accel_cross_axis=0.0017,  # alignment error 0.1 deg (recalled, unsure)
    gyro_cross_axis=0.0017,  # alignment error 0.1 deg (recalled, unsure)
)
"""A research IMU (individually calibrated by its maker: scale and alignment residuals small)."""

IMU_PRESETS: dict[str, ImuSpec] = {"bmi270": BMI270, "mtw_awinda": MTW_AWINDA}
"""The named presets (scenario spelling -> spec)."""


def imu_preset(name: str) -> ImuSpec:
    """The preset named ``name`` (one of :data:`IMU_PRESETS`)."""
    try:
        return IMU_PRESETS[name]
    except KeyError:
        raise ValueError(f"imu: got {name!r}, allowed presets are {tuple(IMU_PRESETS)}") from None


def _rotation_from_rpy(roll_deg: float, pitch_deg: float, yaw_deg: float) -> np.ndarray:
    """``Rz(yaw) Ry(pitch) Rx(roll)`` (angles in degrees)."""
    r, p, y = (math.radians(v) for v in (roll_deg, pitch_deg, yaw_deg))
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), \
        math.sin(y)
    rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    return rz @ ry @ rx


@dataclass(frozen=True)
class SensorMount:
    """Where the IMU sits on the shoe: its pose in the shoe frame (``docs/blocks/clearance.md``,
    "The shoe frame": x forward, y left, z up, origin at the heel end of the sole).

    Attributes:
        position_m: the sensor's origin (its accelerometer's centre) in the shoe frame [m].
        rotation: row-major 3x3 rotation, sensor frame -> shoe frame (its columns are the
            sensor's axes in shoe coordinates): ``p_shoe = R p_sensor + position``.
    """

    position_m: tuple[float, float, float]
    rotation: tuple[float, ...] = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)

    def __post_init__(self) -> None:
        pos = np.asarray(self.position_m, dtype=float)
        if pos.shape != (3,) or not np.all(np.isfinite(pos)) or np.abs(pos).max() > 0.6:
            raise ValueError(
                f"position_m: got {self.position_m!r}, must be three finite numbers within "
                "+-0.6 m of the shoe frame's origin"
            )
        rot = np.asarray(self.rotation, dtype=float)
        if rot.shape != (9,) or not np.all(np.isfinite(rot)):
            raise ValueError(f"rotation: got {self.rotation!r}, must be 9 finite numbers")
        m = rot.reshape(3, 3)
        if np.abs(m @ m.T - np.eye(3)).max() > 1e-6 or np.linalg.det(m) < 0.0:
            raise ValueError(
                f"rotation: got {self.rotation!r}, must be a rotation matrix (orthonormal "
                "within 1e-6, determinant +1)"
            )
        object.__setattr__(self, "position_m", tuple(float(v) for v in pos))
        object.__setattr__(self, "rotation", tuple(float(v) for v in rot))

    @classmethod
    def from_rpy_deg(
        cls, position_m: tuple[float, float, float], roll_deg: float = 0.0,
        pitch_deg: float = 0.0, yaw_deg: float = 0.0,
    ) -> SensorMount:
        """A mount from roll, pitch, yaw [deg] of the sensor axes relative to the shoe axes
        (``R = Rz(yaw) Ry(pitch) Rx(roll)``; pitch > 0 turns the sensor's x axis down)."""
        rot = _rotation_from_rpy(roll_deg, pitch_deg, yaw_deg)
        return cls(tuple(position_m), tuple(rot.ravel()))

    @classmethod
    def on_instep(cls, shoe: ShoeModel, fraction: float = 0.48,
                  height_above_m: float = 0.005) -> SensorMount:
        """The default placement: on the laces, on the shoe's centre line at ``fraction`` of
        its length from the heel end, ``height_above_m`` above the upper (half a sensor
        housing), axes aligned with the shoe's. The instep is where the foot-worn IMUs of the
        anchors sit (Mariani 2012, Fehr 2024: on the dorsum of the shoe)."""
        if not (0.2 <= fraction <= 0.8):
            raise ValueError(f"fraction: got {fraction!r}, must be in [0.2, 0.8]")
        v = shoe.vertices
        x = float(v[:, 0].min()) + fraction * shoe.length_m
        near = (np.abs(v[:, 0] - x) < 0.01) & (np.abs(v[:, 1]) < 0.015)
        if not near.any():
            raise ValueError(f"{shoe.source}: no upper surface found at x = {x:.3f} m")
        return cls((x, 0.0, float(v[near, 2].max()) + height_above_m))

    @property
    def rotation_matrix(self) -> np.ndarray:
        """The rotation (3, 3), sensor -> shoe."""
        return np.array(self.rotation).reshape(3, 3)

    @property
    def position(self) -> np.ndarray:
        """``position_m`` as an array (3,) [m]."""
        return np.array(self.position_m)

    def rotated(self, roll_deg: float = 0.0, pitch_deg: float = 0.0,
                yaw_deg: float = 0.0) -> SensorMount:
        """This mount with its sensor turned further by roll, pitch, yaw [deg] about the shoe
        axes (a calibration error, a strap that slipped)."""
        rot = _rotation_from_rpy(roll_deg, pitch_deg, yaw_deg) @ self.rotation_matrix
        return SensorMount(self.position_m, tuple(rot.ravel()))
