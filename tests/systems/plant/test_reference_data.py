"""The reference tables in the package equal the real data they were copied from (tests/data)."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from systems.plant import reference_data as rd
from systems.plant.reference_gait import (
    fourier_fit,
    make_reference_gait,
    stride_time_s,
)


def _mot(path):
    text = path.read_text().split("endheader")[1].strip().splitlines()
    header = text[0].split()
    data = np.array([row.split() for row in text[1:]], dtype=float)
    return {h: data[:, i] for i, h in enumerate(header)}


def test_adult_curves_equal_opensim_normal_gait(real_data):
    mot = _mot(real_data / "normative-kinematics-opensim" / "normal.mot")
    np.testing.assert_allclose(rd.ADULT_HIP_FLEXION_DEG, mot["hip_flexion_r"], atol=1e-9)
    np.testing.assert_allclose(rd.ADULT_PELVIS_TILT_DEG, mot["pelvis_tilt"], atol=1e-9)
    # Stored with flexion positive (OpenSim's knee angle is negative in flexion).
    np.testing.assert_allclose(rd.ADULT_KNEE_FLEXION_DEG, -mot["knee_angle_r"], atol=1e-9)
    np.testing.assert_allclose(rd.ADULT_ANKLE_DORSIFLEXION_DEG, mot["ankle_angle_r"], atol=1e-9)


def test_schwartz_tables_equal_source_csv(real_data):
    path = real_data / "normative-kinematics" / "schwartz2008_sagittal_angles_by_speed.csv"
    n = 0
    for row in csv.DictReader(path.open()):
        if row["angle"] not in rd.SCHWARTZ_ANGLES:
            continue
        i = round(float(row["pct_gait_cycle"]) / 2)
        cls, ang = row["speed_class"], row["angle"]
        assert rd.SCHWARTZ_MEAN_DEG[cls][ang][i] == pytest.approx(float(row["mean_deg"]), abs=1e-4)
        assert rd.SCHWARTZ_SD_DEG[cls][ang][i] == pytest.approx(float(row["sd_deg"]), abs=1e-4)
        n += 1
    assert n == 5 * 4 * 51


def test_fourier_series_reproduce_the_tables():
    for curve in (rd.ADULT_KNEE_FLEXION_DEG, rd.ADULT_ANKLE_DORSIFLEXION_DEG):
        c = fourier_fit(curve)
        phi = np.arange(50) / 50.0
        k = np.arange(1, (len(c) - 1) // 2 + 1)
        y = (
            c[0]
            + np.cos(2 * np.pi * np.outer(phi, k)) @ c[1::2]
            + np.sin(2 * np.pi * np.outer(phi, k)) @ c[2::2]
        )
        # 20 harmonics reproduce the 2 %-sampled curves within 0.1 deg.
        assert np.max(np.abs(y - np.asarray(curve)[:50])) < 0.1


def test_speed_dependence_follows_schwartz():
    slow = make_reference_gait(0.5, 0.0, 0.93).samples_deg()
    fast = make_reference_gait(1.5, 0.0, 0.93).samples_deg()
    # Schwartz 2008: peak swing knee flexion rises with speed (44.7 deg very slow -> 61.9 deg
    # very fast); foot off comes earlier at higher speed (0.68 -> 0.56 of the cycle).
    assert fast["knee"].max() > slow["knee"].max() + 5.0
    assert (
        make_reference_gait(1.5, 0.0, 0.93).foot_off < make_reference_gait(0.5, 0.0, 0.93).foot_off
    )
    # Cadence: stride time falls with speed (power-law step length).
    assert stride_time_s(1.5, 0.93) < stride_time_s(0.5, 0.93)


def test_slope_raises_hip_flexion_uphill():
    level = make_reference_gait(1.0, 0.0, 0.93).samples_deg()
    up = make_reference_gait(1.0, 10.0, 0.93).samples_deg()
    down = make_reference_gait(1.0, -10.0, 0.93).samples_deg()
    # Uphill walking flexes the hip more through the cycle (McIntosh 2006; Lay 2006).
    assert np.all(up["thigh"] > level["thigh"])
    assert np.all(down["thigh"] < level["thigh"])
