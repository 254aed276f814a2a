"""Participants: the six default files, YAML loading, validation messages."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed

from systems.channels import CHANNELS
from systems.plant import (
    MuscleParams,
    Participant,
    default_participant_names,
    load_participant,
    participant_path,
)
from systems.plant.participant import IDENTIFICATION_STEP_US


def test_six_default_participants_resemble_the_cohort():
    names = default_participant_names()
    assert names == ["P01", "P02", "P03", "P04", "P05", "P06"]
    ps = [load_participant(n) for n in names]
    # The paper's cohort: 4 male, 2 female, age 29 +- 6 years, mass 75 +- 10 kg.
    assert sum(p.sex == "male" for p in ps) == 4
    assert sum(p.sex == "female" for p in ps) == 2
    ages = np.array([p.age_years for p in ps])
    masses = np.array([p.mass_kg for p in ps])
    assert abs(ages.mean() - 29.0) <= 2.0 and 3.0 <= ages.std(ddof=1) <= 9.0
    assert abs(masses.mean() - 75.0) <= 3.0 and 5.0 <= masses.std(ddof=1) <= 15.0
    assert len({p.seed for p in ps}) == 6  # each participant walks differently


@pytest.mark.parametrize("name", ["P01", "P02", "P03", "P04", "P05", "P06"])
def test_default_participant_values_as_identification_finds_them(name):
    p = load_participant(name)
    for ch in CHANNELS:
        m = p.muscle(ch)
        # u_thr and u_max lie on the 50-us identification ladder.
        assert m.u_thr_us % IDENTIFICATION_STEP_US == 0.0
        assert m.u_max_us % IDENTIFICATION_STEP_US == 0.0
        # Maximum evoked torques per the issue: TA 10-25 N*m, GS 10-40 N*m.
        lo, hi = (10.0, 25.0) if ch.startswith("ta") else (10.0, 40.0)
        assert lo <= m.max_torque_nm <= hi
    for ch in ("gs_left", "gs_right"):
        m = p.muscle(ch)
        # GS just above threshold gives 10-15 N at the forefoot (paper's calibration); the
        # forefoot lever is the ankle -> MTP distance of the default shoe, about 0.14 m.
        force_n = m.threshold_torque_nm / 0.14
        assert 9.0 <= force_n <= 16.0, force_n


def test_yaml_round_trip():
    p = load_participant("P03")
    text = yaml_dump_typed(p)
    again = yaml_load_typed(schema=Participant, data=text)
    assert again == p


def test_muscle_lookup_and_errors():
    p = Participant()
    assert p.muscle("gs_right") is p.gs_right
    with pytest.raises(ValueError, match="channel: got 'soleus'"):
        p.muscle("soleus")


def test_validation_names_the_parameter():
    with pytest.raises(ValueError, match=r"u_max_us: got 100.0, must be > u_thr_us \(150.0\)"):
        MuscleParams(u_thr_us=150.0, u_max_us=100.0)
    p = Participant()
    with pytest.raises(ValueError, match=r"delay_s: got 0.5, must be in \[0.0, 0.1\]"):
        dataclasses.replace(p.ta_left, delay_s=0.5)
    # A value set field by field (as yaml_load_typed does) is caught with its path.
    p.gs_right.fatigue_time_s = -1.0
    with pytest.raises(ValueError, match=r"gs_right.fatigue_time_s: got -1.0"):
        p.validate()
    p = Participant()
    with pytest.raises(ValueError, match="sex: got 'x'"):
        p.replace(sex="x")
    with pytest.raises(ValueError, match="height_m"):
        p.replace(height_m=3.0)


def test_file_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="P99"):
        load_participant("P99")
    f = tmp_path / "bad.yaml"
    f.write_text("name: X\nta_left: {u_thr_us: 300.0, u_max_us: 200.0}\n")
    with pytest.raises(ValueError, match="ta_left.u_max_us"):
        load_participant(f)
    assert participant_path("P01").name == "P01.yaml"


def test_segment_fractions_set_the_legs_and_are_checked():
    from systems.shoe import ShoeModel

    shoe = ShoeModel.default("right")
    p = Participant(height_m=1.80)
    # Defaults: Drillis & Contini's 0.245 H and 0.246 H, the walker before the fractions.
    assert p.body_geometry(shoe).thigh_m == 0.245 * 1.80
    assert p.body_geometry(shoe).shank_m == 0.246 * 1.80
    p.segments.thigh_fraction = 0.26
    longer = p.body_geometry(shoe)
    assert longer.thigh_m == pytest.approx(0.468)
    # The hip-to-floor leg length (the gait's dimensionless speed) grows by the thigh's 27 mm.
    assert longer.leg_length_m - Participant(height_m=1.80).body_geometry(shoe).leg_length_m == (
        pytest.approx(0.015 * 1.80))
    p.segments.shank_fraction = 0.35
    with pytest.raises(ValueError, match=r"segments.shank_fraction: got 0.35, must be in \[0.2, "
                                         r"0.3\]"):
        p.validate()
