"""The sensor's figures and its pose on the shoe: presets, checks, scaling."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from systems.imu.spec import (
    BMI270,
    DEG,
    GRAVITY_M_S2,
    IMU_PRESETS,
    MTW_AWINDA,
    SensorMount,
    imu_preset,
)
from systems.plant.leg_geometry import G
from tests.systems.imu.synthetic import shoe


def test_gravity_is_the_walker_s() -> None:
    # the sensor model and the estimator must use the walker's g, or a simulated still foot
    # would read an acceleration
    assert GRAVITY_M_S2 == G


def test_presets_carry_their_datasheet_figures() -> None:
    assert imu_preset("bmi270") is BMI270 and set(IMU_PRESETS) == {"bmi270", "mtw_awinda"}
    # BMI270 at +-16 g, 16 bit: 2048 LSB per g (the datasheet's sensitivity at that range)
    assert BMI270.accel_lsb_m_s2 == pytest.approx(9.80665 / 2048)
    # +-2000 deg/s, 16 bit: 16.4 LSB per deg/s
    assert 1.0 / (BMI270.gyro_lsb_rad_s / DEG) == pytest.approx(16.384)
    assert BMI270.accel_noise_density == pytest.approx(160e-6 * 9.80665)
    assert MTW_AWINDA.gyro_noise_density == pytest.approx(0.01 * DEG)
    with pytest.raises(ValueError, match="allowed presets"):
        imu_preset("mpu6050")


def test_scaled_errors_scale_the_errors_only() -> None:
    twice = BMI270.scaled_errors(2.0)
    assert twice.accel_noise_density == 2 * BMI270.accel_noise_density
    assert twice.gyro_cross_axis == 2 * BMI270.gyro_cross_axis
    assert twice.accel_range_m_s2 == BMI270.accel_range_m_s2 and twice.rate_hz == 100.0
    assert "x2" in twice.name


@pytest.mark.parametrize(
    ("change", "field"),
    [({"rate_hz": 150.0}, "rate_hz"), ({"accel_range_m_s2": 5.0}, "accel_range_m_s2"),
     ({"gyro_noise_density": -1.0}, "gyro_noise_density"), ({"accel_bits": 4}, "accel_bits"),
     ({"gyro_scale_error": 0.5}, "gyro_scale_error")],
)
def test_bad_figures_name_the_field(change: dict, field: str) -> None:
    with pytest.raises(ValueError, match=field):
        dataclasses.replace(BMI270, **change)


def test_samples_per_tick() -> None:
    assert BMI270.samples_per_tick() == 1 and BMI270.with_rate(200.0).samples_per_tick() == 2
    with pytest.raises(ValueError, match="whole number"):
        BMI270.samples_per_tick(0.015)


def test_mounts() -> None:
    m = SensorMount.from_rpy_deg((0.1, 0.0, 0.08), pitch_deg=90.0)
    # pitch +90 deg turns the sensor's x axis down: it reads -z of the shoe
    np.testing.assert_allclose(m.rotation_matrix @ [1.0, 0.0, 0.0], [0.0, 0.0, -1.0],
                               atol=1e-12)
    instep = SensorMount.on_instep(shoe())
    assert 0.12 < instep.position_m[0] < 0.16 and 0.07 < instep.position_m[2] < 0.11
    with pytest.raises(ValueError, match="rotation"):
        SensorMount((0.1, 0.0, 0.08), (1.0, 0, 0, 0, 1.0, 0, 0, 0, -1.0))
    with pytest.raises(ValueError, match="position_m"):
        SensorMount((1.0, 0.0, 0.08))
