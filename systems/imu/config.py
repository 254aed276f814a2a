"""The scenario's ``imu:`` section: which sensor, where on the shoe, at what rate, from where.

A scenario that names ``imu:`` gets a foot-worn IMU on each shoe: the simulated walker's
(its foot kinematics through :class:`~systems.imu.sensor.ImuSensor`), a replay's (synthesised
from the recording's shoe markers, :func:`~systems.imu.from_markers.imu_from_markers`) or a
live one (``source: !LslImu {name}``); and the IMU clearance estimator
(:class:`~systems.imu.clearance_estimator.ImuClearanceEstimator`) runs beside the marker one,
logged as ``<leg>/imu_clearance_m`` (``docs/logs.md``). The scenario's ``clearance_source``
says which of the two the controller uses (``docs/scenarios.md``, ``docs/imu.md``).

Mutable dataclasses (Drake's ``yaml_load_typed`` fills them); :meth:`ImuConfig.validate` checks
every field and names it, as every block config of the scenario does.
"""

# No ``from __future__ import annotations``: Drake's yaml_load_typed reads the field types.

import math
from dataclasses import dataclass, field

from systems.imu.spec import IMU_PRESETS, SAMPLE_RATES_HZ, ImuSpec, SensorMount
from systems.shoe import ShoeModel


@dataclass
class StationImu:
    """IMU source: the station's own. The simulated walker: its exact foot poses through the
    sensor model; a C3D replay: synthesised from the recording's shoe markers."""


@dataclass
class LslImu:
    """IMU source: a live Lab Streaming Layer stream called ``name``: 12 channels, per foot
    (left, then right) the specific force x, y, z [m/s^2] then the angular velocity x, y, z
    [rad/s] in the sensor frame (``systems/mocap/lsl_imu.py``)."""

    name: str = ""


ImuSource = StationImu | LslImu
"""Where the IMU's samples come from."""


@dataclass
class ImuMountConfig:
    """The sensor's pose on the shoe (the shoe frame of ``docs/blocks/clearance.md``).

    position_m: the sensor's origin [m] (three numbers), or null: on the instep
    (:meth:`SensorMount.on_instep`: on the laces at 48 % of the shoe's length). rpy_deg: roll,
    pitch, yaw of its axes relative to the shoe's [deg] (``SensorMount.from_rpy_deg``)."""

    position_m: list[float] | None = None
    rpy_deg: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])


MAX_NOISE_SCALE = 10.0


@dataclass
class ImuConfig:
    """A foot-worn IMU on each shoe (module docstring).

    source: ``!StationImu {}`` (default: the station's own) or ``!LslImu {name}`` (a live
    stream). preset: the sensor's error figures, one of :data:`IMU_PRESETS` (``docs/imu.md``,
    "Datasheet figures"; default ``mtw_awinda``, the research sensor). rate_hz: its output rate
    (:data:`SAMPLE_RATES_HZ`). noise_scale: every error figure times this (2 = "twice the
    noise model"; a simulated or synthesised IMU only). mount: where it sits on each shoe
    (the right shoe's; the left is its mirror image). seed: the sensor's random errors (null:
    derived from the scenario's ``seed``, recorded in the log)."""

    source: ImuSource = field(default_factory=StationImu)
    preset: str = "mtw_awinda"
    rate_hz: float = 100.0
    noise_scale: float = 1.0
    mount: ImuMountConfig = field(default_factory=ImuMountConfig)
    seed: int | None = None

    def validate(self) -> None:
        """``ValueError`` ``"<field>: got ..., allowed ..."`` for the first bad field."""
        if self.preset not in IMU_PRESETS:
            raise ValueError(f"preset: got {self.preset!r}, allowed one of "
                             f"{', '.join(IMU_PRESETS)}")
        if self.rate_hz not in SAMPLE_RATES_HZ:
            raise ValueError(f"rate_hz: got {self.rate_hz!r}, allowed one of "
                             f"{', '.join(f'{r:g}' for r in SAMPLE_RATES_HZ)} Hz")
        if not (isinstance(self.noise_scale, int | float) and math.isfinite(self.noise_scale)
                and 0.0 <= self.noise_scale <= MAX_NOISE_SCALE):
            raise ValueError(f"noise_scale: got {self.noise_scale!r}, allowed [0, "
                             f"{MAX_NOISE_SCALE:g}]")
        if self.seed is not None and not (0 <= int(self.seed) < 2**32):
            raise ValueError(f"seed: got {self.seed!r}, allowed [0, 4294967295] or null")
        if isinstance(self.source, LslImu) and not self.source.name.strip():
            raise ValueError("source: got !LslImu with an empty name, name the LSL stream")
        rpy = list(self.mount.rpy_deg)
        if len(rpy) != 3 or not all(math.isfinite(v) and abs(v) <= 180.0 for v in rpy):
            raise ValueError(f"mount.rpy_deg: got {rpy!r}, allowed three angles in "
                             "[-180, 180] deg")
        if self.mount.position_m is not None:
            try:
                SensorMount(tuple(self.mount.position_m))
            except ValueError as exc:
                raise ValueError(f"mount.{exc}") from None

    def foot_seeds(self) -> tuple[int, int]:
        """The seeds of the left and the right sensor, from ``seed`` (resolved on loading):
        ``SeedSequence([seed, k])``, k = 0 left, 1 right (two independent sensors)."""
        import numpy as np

        if self.seed is None:
            raise ValueError("seed: null; load the scenario (load_scenario resolves it)")
        return tuple(  # type: ignore[return-value]
            int(np.random.SeedSequence([int(self.seed), k]).generate_state(1, np.uint32)[0])
            for k in (0, 1))

    def spec(self) -> ImuSpec:
        """The sensor's figures: the preset at ``rate_hz``, errors times ``noise_scale``."""
        return IMU_PRESETS[self.preset].with_rate(self.rate_hz).scaled_errors(self.noise_scale)

    def sensor_mount(self, shoe: ShoeModel) -> SensorMount:
        """The mount on ``shoe`` (a left shoe gets the right one's mirror image: y and the
        roll and yaw negated)."""
        roll, pitch, yaw = (float(v) for v in self.mount.rpy_deg)
        if self.mount.position_m is None:
            base = SensorMount.on_instep(shoe)
            position = base.position_m
        else:
            x, y, z = (float(v) for v in self.mount.position_m)
            position = (x, -y, z) if shoe.leg == "left" else (x, y, z)
        if shoe.leg == "left":
            roll, yaw = -roll, -yaw
        return SensorMount.from_rpy_deg(position, roll, pitch, yaw)
