"""FES muscle model: recruitment curve, current dependence, fatigue calibration and recovery."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from systems.plant import MuscleParams, Participant, load_participant
from systems.plant.muscle import fatigue_step, make_muscle_bank, recruitment


@pytest.fixture(scope="module")
def ta() -> MuscleParams:
    return load_participant("P01").ta_left


def test_recruitment_threshold_and_saturation(ta):
    # 0 below u_thr - 50 us (the step below the identified threshold shows no torque).
    assert recruitment(ta.u_thr_us - 50.0, 25.0, ta) == 0.0
    # At u_thr the torque is the "just measurable" threshold torque of the participant file.
    assert recruitment(ta.u_thr_us, 25.0, ta) * ta.max_torque_nm == pytest.approx(
        ta.threshold_torque_nm, rel=1e-6
    )
    # Saturates at u_max (all motor units under the electrode recruited) and stays there.
    assert recruitment(ta.u_max_us, 25.0, ta) == pytest.approx(1.0)
    assert recruitment(ta.u_max_us + 200.0, 25.0, ta) == 1.0


def test_recruitment_has_dings_exponential_shape(ta):
    # Ding 2007: force scale ~ 1 - exp(-(pw - pd0)/pdt); ratios of increments over equal
    # pulse-width steps are exp(-step/pdt).
    pw0 = ta.model_threshold_us
    r = [recruitment(pw0 + d, 25.0, ta) for d in (50.0, 100.0, 150.0)]
    ratio = (r[2] - r[1]) / (r[1] - r[0])
    assert ratio == pytest.approx(math.exp(-50.0 / ta.recruitment_tau_us), rel=1e-9)


@given(pw1=st.floats(0.0, 1000.0), pw2=st.floats(0.0, 1000.0), current=st.floats(1.0, 100.0))
def test_recruitment_monotone_and_bounded(pw1, pw2, current):
    m = MuscleParams()
    lo, hi = sorted((pw1, pw2))
    r_lo, r_hi = recruitment(lo, current, m), recruitment(hi, current, m)
    # Safety-relevant invariant: more pulse width never recruits less, and 0 <= r <= 1.
    assert 0.0 <= r_lo <= r_hi <= 1.0


def test_current_scales_charge(ta):
    # Charge per pulse: half the current needs twice the pulse width for the same recruitment;
    # no current, no recruitment.
    pw = ta.u_thr_us + 60.0
    assert recruitment(2 * pw, 12.5, ta) == pytest.approx(recruitment(pw, 25.0, ta))
    assert recruitment(pw, 0.0, ta) == 0.0


def test_bank_matches_scalar_recruitment():
    p = load_participant("P04")
    bank = make_muscle_bank(p, 0.01)
    pw = np.array([180.0, 260.0, 330.0, 700.0])
    cur = np.array([25.0, 20.0, 30.0, 25.0])
    expected = [
        recruitment(pw[i], cur[i], p.muscle(c))
        for i, c in enumerate(("ta_left", "ta_right", "gs_left", "gs_right"))
    ]
    np.testing.assert_allclose(bank.recruit(pw, cur), expected, rtol=1e-12)


def _sustained_contraction_endurance(m: MuscleParams, level: float) -> float:
    """Time [s] an ideal feedback controller can hold ``level`` of the fresh maximal evoked
    torque isometrically (activation = level / fitness until that exceeds 1)."""
    bank = make_muscle_bank(Participant(ta_left=m), 0.01)
    mu, t, dt = np.ones(4), 0.0, 0.01
    while t < 3600.0:
        a = level / mu
        if a[0] > 1.0:
            return t
        mu = fatigue_step(mu, a, bank, dt)
        t += dt
    return math.inf


@pytest.mark.parametrize("name", ["P01", "P02", "P03", "P04", "P05", "P06"])
def test_fatigue_calibrated_to_ta_endurance(name):
    m = load_participant(name).ta_left
    t = _sustained_contraction_endurance(m, 0.20)
    # A sustained 20 % isometric FES contraction of TA fails in about 1.5-5 min (issue; TA
    # endurance under FES 84 +- 19 s (1 intramuscular electrode) to 787 +- 201 s (nerve),
    # S12: surface stimulation in between).
    assert 90.0 <= t <= 300.0, t
