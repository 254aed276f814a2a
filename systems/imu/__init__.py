"""Foot-worn IMU: the sensor model and toe clearance from it (``docs/imu.md``)."""
