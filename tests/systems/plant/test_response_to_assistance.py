"""The simulated person's answer to assistance (issue 23): slacking both ways, anticipation that
grows with the experienced perturbation, FES on top of voluntary muscle.

Each test runs one of :mod:`systems.plant.assistance_experiments`' experiments (shortened) on
one participant, or one kernel update on a prepared state vector, and checks the mechanism's
direction and size against its source (``docs/plant.md``, "Response to assistance").
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from systems.plant import Treadmill, WalkerOptions, load_participant, make_walker_core
from systems.plant import walker_kernel as kernel
from systems.plant.assistance_experiments import (
    constant_assist,
    random_perturbations,
    superposition,
)
from systems.plant.participant import ResponseParams


def _mtc_mm(strides) -> np.ndarray:
    return 1000.0 * np.array([s.mtc_m for s in strides])


@pytest.fixture(scope="module")
def assisted():
    # 20 s unassisted, 70 s with the right TA trapezoid on every stride, 30 s of catch strides
    return constant_assist(load_participant("P01"), baseline_s=20.0, assist_s=70.0, catch_s=30.0)


def test_a_held_assist_is_met_by_slacking(assisted):
    base, on = assisted.phase("baseline"), assisted.phase("assist")
    assert len(on) >= 55  # about 60 strides of 1.18 s
    # The TA assist lifts the toe well above the participant's own MTC at first (measured
    # 13.7 -> 25 mm on the first 5 strides) ...
    assert np.nanmean(_mtc_mm(on[:5])) > np.nanmean(_mtc_mm(base)) + 6.0
    # ... and over tens of strides the participant gives up part of its own contribution
    # (Emken 2007's error-effort update, Noel 2009's tens of strides): measured -9 mm of MTC
    # after 60 strides, bounded by its TA drive floor and hip/knee slack
    assert on[-1].contribution_m < -0.004
    assert np.nanmean(_mtc_mm(on[-15:])) < np.nanmean(_mtc_mm(on[:5])) - 4.0
    # It gave up hip and knee flexion (the swing hip falls, measured ~2 deg) ...
    hip = [s.hip_deg for s in base], [s.hip_deg for s in on[-15:]]
    assert np.mean(hip[1]) < np.mean(hip[0]) - 0.5
    # ... and voluntary TA drive: the swing's voluntary TA activation falls (Kao & Ferris 2009:
    # -28 % at heel strike with a TA exoskeleton; measured x0.5 here, the feedback also
    # relaxing against the stimulated dorsiflexion)
    ta = np.mean([s.ta_voluntary for s in base]), np.mean([s.ta_voluntary for s in on[-15:]])
    assert ta[1] < 0.8 * ta[0]


def test_catch_strides_show_the_after_effect_and_it_washes_out(assisted):
    base, catch = assisted.phase("baseline"), assisted.phase("catch")
    baseline = np.nanmean(_mtc_mm(base))
    # The first strides without the assist keep the slacked contribution: the toe is lower
    # than before the assist (Noel 2009: after-effects on catch strides; measured 5-8 mm) ...
    assert np.nanmean(_mtc_mm(catch[:3])) < baseline - 2.0
    assert catch[0].contribution_m < -0.004
    # ... and washes out over tens of strides (Noel 2009; the regulation's time constant
    # 1 / (gain + forgetting) = 18 strides, helped by issue 11's fast correction of a
    # shortfall): after 15 strides the toe is well on its way back (measured 6.5 -> 10 mm,
    # baseline 13 mm; the cohort is back within 25 strides, fesdiagram validate)
    assert abs(catch[-1].contribution_m) < 0.7 * abs(catch[0].contribution_m)
    assert np.nanmean(_mtc_mm(catch[15:])) > np.nanmean(_mtc_mm(catch[:3])) + 1.5


def test_without_regulation_nothing_is_given_up():
    person = load_participant("P01")
    fixed = person.replace(response=ResponseParams(regulation_gain=0.0,
                                                   regulation_forgetting=0.0))
    walk = constant_assist(fixed, baseline_s=10.0, assist_s=40.0, catch_s=5.0)
    on = walk.phase("assist")
    # the own contribution never moves: the toe stays high under the assist (no slacking)
    assert all(s.contribution_m == 0.0 for s in walk.strides)
    assert abs(np.nanmean(_mtc_mm(on[-10:])) - np.nanmean(_mtc_mm(on[:10]))) < 3.0


def _core(name: str = "P01"):
    return make_walker_core(load_participant(name), Treadmill(1.2, 0.0), seed=1,
                            options=WalkerOptions(marker_noise_m=0.0))


def test_one_regulation_update_is_emken_s_rule():
    core = _core()
    fp = core.fparams
    r = core.participant.response
    x = core.initial_state()
    leg = kernel.RIGHT
    target = core.target_mtc_m
    # a swing that felt stimulation (no evoked torque in it: no surprise, no margin) and
    # cleared the belt 10 mm above the preferred MTC
    x[kernel.I_FELT + leg] = 1.0
    x[kernel.I_MTC_RUN + leg] = target + 0.010
    kernel._regulate(x, fp, leg)
    # x(1) = f x(0) + g (MTC_pref - MTC) = 0 + 0.04 * (-0.010)
    assert x[kernel.I_REG + leg] == pytest.approx(-r.regulation_gain * 0.010, rel=1e-12)
    # split: the ankle takes its share first, as a fraction of the TA drive; hip and knee
    # the rest, in radians of the flexion command (each contribution / its MTC sensitivity)
    sig, hk = x[kernel.I_SIG + leg], x[kernel.I_HSLK + leg]
    assert sig * core.ta_drive_mtc_m == pytest.approx(r.ankle_share * x[kernel.I_REG + leg])
    assert sig * core.ta_drive_mtc_m + hk * core.strategy_mtc_per_rad == pytest.approx(
        x[kernel.I_REG + leg])
    assert x[kernel.I_FELT + leg] == 0.0  # cleared for the next cycle
    # the same surplus stride after stride: x -> f x + g e converges to the floors (the TA
    # drive floor and the hip/knee slack), never below
    for _ in range(400):
        x[kernel.I_MTC_RUN + leg] = target + 0.010
        kernel._regulate(x, fp, leg)
    assert x[kernel.I_SIG + leg] == pytest.approx(r.ta_drive_floor - 1.0)
    assert x[kernel.I_HSLK + leg] == pytest.approx(-math.radians(r.hip_knee_slack_deg))


def test_a_leg_never_stimulated_stays_at_rest():
    core = _core()
    x = core.initial_state()
    before = x.copy()
    leg = kernel.LEFT
    x[kernel.I_MTC_RUN + leg] = 0.030  # a high swing without stimulation: nothing to answer
    kernel._regulate(x, core.fparams, leg)
    for i in (kernel.I_REG, kernel.I_PHAT, kernel.I_SURP, kernel.I_SIG, kernel.I_HSLK,
              kernel.I_LEVEL):
        assert x[i + leg] == before[i + leg] == 0.0


@pytest.fixture(scope="module")
def perturbed():
    return random_perturbations(load_participant("P02"), (0.0, 0.25, 0.5, 1.0), seconds=90.0)


def _late(strides, gs):
    return [s.mtc_m for s in strides if s.gs == gs and s.end_s > 20.0]


def test_anticipation_grows_with_the_experienced_share_of_perturbed_strides(perturbed):
    ref = np.nanmean(_late(perturbed[0.0], False))
    comp = {p: 1000.0 * (np.nanmean(_late(perturbed[p], False)) - ref) for p in (0.0, 0.25, 0.5)}
    # nothing to anticipate at p = 0: the walk is the unperturbed one exactly
    assert comp[0.0] == 0.0
    assert all(s.contribution_m == 0.0 and s.impedance_level == 0 for s in perturbed[0.0])
    # people compensate for about the perturbation's mean on every stride (Scheidt et al.
    # 2001): the unperturbed strides clear the belt higher the more often the perturbation
    # came (measured +1.7 and +2.8 mm at p = 0.25 and 0.5, cohort)
    assert 0.3 < comp[0.25] < comp[0.5]
    own = {p: np.mean([s.contribution_m for s in perturbed[p]]) for p in (0.25, 0.5, 1.0)}
    assert 0.0 < own[0.25] < own[0.5] < own[1.0]


def test_perturbed_strides_fall_short_less_the_more_often_they_come(perturbed):
    ref = np.nanmean(_late(perturbed[0.0], False))
    short = {p: 1000.0 * (ref - np.nanmean(_late(perturbed[p], True))) for p in (0.25, 0.5, 1.0)}
    # a perturbation still lowers the toe (measured 4.4, 2.7, 2.0 mm, cohort) ...
    assert short[1.0] > 0.0
    # ... by less the more of it the participant expects
    assert short[0.25] > short[0.5] > short[1.0]


def test_impedance_answers_the_unexpected_part(perturbed):
    # co-contraction against what cannot be predicted (Takahashi et al. 2001): a random
    # perturbation keeps the impedance raised; one on every stride is learnt, and the
    # impedance relaxes back to the participant's own (the surprise memory decays)
    late = {p: [s.impedance_level for s in perturbed[p] if s.end_s > 30.0] for p in (0.5, 1.0)}
    assert np.mean(late[0.5]) >= 1.0
    assert np.mean(late[1.0]) < 0.5


def test_stimulation_on_voluntary_muscle_adds_less_and_never_more_than_all_of_it():
    result = superposition(load_participant("P03"), efforts=(0.0, 0.2, 0.5, 0.8))
    rest = result.superimposed_nm[0]
    # the evoked torque at rest: u_max recruits the channel's full evoked torque, less the
    # fatigue of the 1 s burst (about 3 % with T_fat 25 s)
    assert rest == pytest.approx(load_participant("P03").ta_right.max_torque_nm, rel=0.05)
    # sub-additive: on top of voluntary effort the stimulation adds less, linearly less
    # (Langzam 2007; Kooistra 2007: the superimposed response shrinks as effort rises)
    for effort, rel in zip(result.efforts, result.relative, strict=True):
        assert rel == pytest.approx(1.0 - effort, abs=1e-9)
        assert result.total_nm[result.efforts.index(effort)] <= result.maximum_nm


@settings(max_examples=300, deadline=None)
@given(effort=st.floats(0.0, 1.0), overlap=st.floats(0.0, 1.0), evoked=st.floats(0.0, 35.0),
       maximum=st.floats(35.0, 100.0))
def test_combined_torque_is_bounded(effort, overlap, evoked, maximum):
    # the muscle group's maximum T_vol bounds the combination whenever the evoked torque
    # (a part of the muscle) is below it: T_vol a_v + T_FES (1 - overlap a_v) <= T_vol only
    # holds for full overlap; with less, the sum is at most voluntary + evoked
    share = kernel.fes_share(overlap, effort)
    total = maximum * effort + evoked * share
    assert 0.0 <= share <= 1.0
    assert total <= maximum * effort + evoked + 1e-9
    if overlap == 1.0:
        assert total <= maximum + 1e-9


def test_overlap_lowers_the_evoked_swing_dorsiflexion():
    # The same TA stimulation in swing dorsiflexes the ankle less when the person's own TA is
    # active: with overlap 1 the evoked torque is scaled by 1 - a_v (about 4 % of the
    # maximal dorsiflexion torque in swing here, more where the ankle's feedback works).
    from tests.systems.plant.walk_helpers import walk

    person = load_participant("P01")
    additive = person.replace(response=ResponseParams(overlap=0.0))
    ta = (person.ta_left.u_max_us, person.ta_right.u_max_us)
    full = walk(person, 1.2, 8.0, ta_us=ta)
    added = walk(additive, 1.2, 8.0, ta_us=ta)
    swing = full.events[:, 5] > 0.5
    # the first stimulated swings, before any regulation: the ankle deviation is smaller
    assert np.mean(full.angles[swing, 5]) < np.mean(added.angles[swing, 5]) - 0.1
