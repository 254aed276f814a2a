"""Foot-worn IMU: the sensor model and toe clearance from it (``docs/imu.md``).

Public API::

    from systems.imu import (BMI270, MTW_AWINDA, ImuClearanceEstimator, ImuClearanceParams,
                             ImuSensor, ImuSpec, SensorMount)

* :class:`ImuSpec`, :data:`BMI270`, :data:`MTW_AWINDA`: a sensor's error figures
  (``spec.py``); :class:`SensorMount`: where it sits on the shoe.
* :class:`ImuSensor`: the sensor as a Drake block (``sensor.py``; shoe kinematics in, specific
  force and angular velocity out); :func:`simulate_imu`: the same model offline.
* :class:`ImuClearanceEstimator`: toe clearance from the IMU, with the marker estimator's
  ``estimate`` port (``clearance_estimator.py``).
* :func:`trajectory_from_poses`, :func:`imu_from_markers`: the motion from poses and the
  synthetic IMU of a marker recording (``kinematics.py``, ``from_markers.py``);
  :func:`calibrate_mount`: the mount from a static pose and a few steps (``calibration.py``).
"""

from systems.imu.calibration import (
    MountCalibration,
    calibrate_mount,
    level_mount,
    mount_from_angular_velocity,
)
from systems.imu.clearance_estimator import (
    FLAG_NAMES,
    STATUS_FIELDS,
    ImuClearanceEstimator,
    ImuClearanceParams,
)
from systems.imu.from_markers import MarkerImu, imu_from_markers, shoe_poses
from systems.imu.kinematics import (
    IMU_SIZE,
    KINEMATICS_SIZE,
    ShoeTrajectory,
    ideal_imu,
    standing_prelude,
    trajectory_from_poses,
)
from systems.imu.sensor import ImuSensor, SensorStream, simulate_imu
from systems.imu.spec import (
    BMI270,
    GRAVITY_M_S2,
    IMU_PRESETS,
    MTW_AWINDA,
    ImuSpec,
    SensorMount,
    imu_preset,
)

__all__ = [
    "BMI270",
    "FLAG_NAMES",
    "GRAVITY_M_S2",
    "IMU_PRESETS",
    "IMU_SIZE",
    "KINEMATICS_SIZE",
    "MTW_AWINDA",
    "STATUS_FIELDS",
    "ImuClearanceEstimator",
    "ImuClearanceParams",
    "ImuSensor",
    "ImuSpec",
    "MarkerImu",
    "MountCalibration",
    "SensorMount",
    "SensorStream",
    "ShoeTrajectory",
    "calibrate_mount",
    "ideal_imu",
    "imu_from_markers",
    "imu_preset",
    "level_mount",
    "mount_from_angular_velocity",
    "shoe_poses",
    "simulate_imu",
    "standing_prelude",
    "trajectory_from_poses",
]
