"""The simulated lab's foot-worn IMUs: one sensor per shoe, published as an LSL stream.

``fesdiagram sim-lab`` publishes, beside its markers, LSL stream ``<name>-imu``: 12 channels at
the sensor's rate (100 Hz), per foot (left, then right) the specific force x, y, z [m/s^2] and
the angular velocity x, y, z [rad/s] in the sensor frame, labelled as
:data:`systems.mocap.lsl_imu.IMU_CHANNEL_LABELS` with their units, which
``fesdiagram run --imu lsl:<name>-imu`` reads (``systems/mocap/lsl_imu.py``).

What the sensors measure: walking, the walker's shoes in motion
(``systems/plant/foot_kinematics.py``: one tick older than the markers, NaN for the first tick
after the walker starts). in every other mode (shoes on the belt, standing, the
dynamometer) a shoe at rest flat on the belt. The sensor model and its figures are the
scenario's ``imu`` section's (its defaults when the scenario has none: ``docs/imu.md``), with
the sensors' seeds from the section (or, without one, from sim-lab's ``--seed``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from systems.imu.config import ImuConfig
from systems.imu.kinematics import standing_prelude
from systems.imu.sensor import SensorStream
from systems.markers import LEGS
from systems.mocap.lsl_imu import IMU_CHANNEL_LABELS


def imu_stream_name(lsl_name: str) -> str:
    """The IMU stream's name beside marker stream ``lsl_name``."""
    return f"{lsl_name}-imu"


class LabImu:
    """Two sensors (left, right shoe) and their LSL outlet (module docstring)."""

    def __init__(self, shoes: dict[str, Any], config: ImuConfig, lsl_name: str,
                 seed: int) -> None:
        from systems.mocap.lsl_library import pylsl as lsl_module

        config.validate()
        spec = config.spec()
        if spec.rate_hz != 100.0:
            raise ValueError(f"imu.rate_hz: got {spec.rate_hz!r}, sim-lab's walker moves once "
                             "per 10 ms tick: 100 Hz")
        if config.seed is None:
            config = ImuConfig(**{**config.__dict__, "seed": int(seed)})
        self.config = config
        self.spec = spec
        self.mounts = [config.sensor_mount(shoes[leg]) for leg in LEGS]
        self.sensors = SensorStream([spec, spec], self.mounts, list(config.foot_seeds()))
        pylsl = lsl_module()
        name = imu_stream_name(lsl_name)
        info = pylsl.StreamInfo(name, "IMU", len(IMU_CHANNEL_LABELS), spec.rate_hz,
                                pylsl.cf_float32, f"fesdiagram-sim-lab-{name}")
        channels = info.desc().append_child("channels")
        for label in IMU_CHANNEL_LABELS:
            ch = channels.append_child("channel")
            ch.append_child_value("label", label)
            ch.append_child_value("unit", "m/s^2" if "_accel_" in label else "rad/s")
        self._outlet = pylsl.StreamOutlet(info)
        self._clock = pylsl.local_clock
        self.samples = 0

    def reading(self, rows: np.ndarray | None, slope_deg: float) -> np.ndarray:
        """The two sensors' sample (2, 6) for the shoes' motion ``rows`` (2, 18), or, None,
        for shoes at rest flat on the belt at ``slope_deg``."""
        if rows is None:
            rest = standing_prelude(slope_deg, self.spec.rate_hz, unseen_s=0.0)[0]
            rows = np.stack([rest, rest])
        return self.sensors.read(rows)

    def publish(self, rows: np.ndarray | None, slope_deg: float, age_s: float = 0.0
                ) -> np.ndarray:
        """Read one sample (:meth:`reading`) and push it stamped ``age_s`` [s] before now on
        LSL's clock (its frame's scheduled time: a sensor's samples are measured on its own
        regular clock, however late the host sends them); returns it (2, 6)."""
        sample = self.reading(rows, slope_deg)
        self._outlet.push_sample(sample.astype(np.float32).ravel().tolist(),
                                 self._clock() - max(0.0, age_s))
        self.samples += 1
        return sample
