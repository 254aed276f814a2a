"""The walker's swing against real walking (issue 11): clearance shape, events, contacts,
slopes and the voluntary clearance strategy, for every default participant.

Walks use the numpy core (the Drake system calls the same tick); features come from
``fesdiagram.analysis.walk_fidelity`` (what ``fesdiagram validate`` reports).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from fesdiagram.analysis.walk_fidelity import WalkFeatures, mean_profile, walk_features
from systems.clearance_profile import swing_profile_features
from systems.plant import default_participant_names, load_participant
from systems.plant.participant import ResponseParams, SwingParams
from systems.plant.walker_core import I_E, I_FF, I_PHI, RIGHT
from tests.systems.plant.walk_helpers import NO_STIM, walk

PEOPLE = default_participant_names()
SPEEDS = (0.7, 1.2)
SLOPES = (-5.0, 0.0, 5.0)
FD_OFFSET_US = 10.0
"""Induced foot drop as the protocol's default: GS at u_thr + 10 us from mid-stance to heel
strike (scenarios' foot-drop induction; the paper's 10-15 N)."""
NO_STRATEGY = SwingParams(reflex_gain_deg_per_deg=0.0, scuff_flexion_deg=0.0, adaptation_rate=0.0)


def features(w, label: str = "", slope: float = 0.0) -> WalkFeatures:
    return walk_features(w.log_arrays(), label, kind="walker", slope_deg=slope)


def fd_gs(person) -> tuple[float, float]:
    return (person.gs_left.u_thr_us + FD_OFFSET_US, person.gs_right.u_thr_us + FD_OFFSET_US)


@pytest.fixture(scope="module")
def walks() -> dict[tuple[str, float, float, str], tuple[WalkFeatures, float]]:
    """FES OFF and FD walks of every participant, speed and slope: (features, worst true
    clearance [m] over both legs and every sample)."""
    out = {}
    for name in PEOPLE:
        person = load_participant(name)
        for speed in SPEEDS:
            for slope in SLOPES:
                for cond, gs in (("off", (0.0, 0.0)), ("fd", fd_gs(person))):
                    seconds = 40.0 if (slope == 0.0 and cond == "off") else 20.0
                    w = walk(person, speed, seconds, slope=slope, gs_us=gs)
                    out[(name, speed, slope, cond)] = (
                        features(w, name, slope), float(w.clearance.min())
                    )
    return out


@pytest.mark.parametrize("speed", SPEEDS)
@pytest.mark.parametrize("name", PEOPLE)
def test_level_fes_off_swing_has_a_real_toe_clearance_shape(walks, name, speed):
    f, _ = walks[(name, speed, 0.0, "off")]
    mtc = np.asarray(f.mtc_m)
    assert f.swings >= 40
    # A distinct MTC (a local minimum between MX1 and MX2) in >= 97 % of swings (97-98 % in
    # healthy walking: Schulz 2011, J Biomech 44:1277; Santhiranayagam 2015, JNER 12:58).
    assert np.isfinite(mtc).mean() >= 0.97
    # MTC mean 8-22 mm (Winter 1992: 12.9 mm; Schulz 2011: 11.1 +- 5.7 mm) ...
    assert 8.0 <= 1000 * np.nanmean(mtc) <= 22.0
    # ... with a cycle-to-cycle SD of 1.5-6 mm (Winter 1992: ~4 mm) ...
    assert all(1.5 <= 1000 * sd <= 6.0 for sd in f.mtc_sd_per_leg_m)
    # ... at 40-65 % of swing (Moosabhoy & Gard 2006: ~51 %).
    assert 0.40 <= np.nanmean(f.mtc_at) <= 0.65
    # MX1 in early swing (10-35 % of swing) at 20-45 mm; MX2 late at 33-68 mm (issue 11 bands,
    # Winter 1992's toe trajectories).
    assert 20.0 <= 1000 * np.nanmean(f.mx1_m) <= 45.0
    assert 0.10 <= np.nanmean(f.mx1_at) <= 0.35
    assert 33.0 <= 1000 * np.nanmean(f.mx2_m) <= 68.0
    # The mean profile has MX2 > MX1 > MTC.
    prof = swing_profile_features(np.linspace(0, 1, 51), mean_profile(f.swing_profiles))
    assert prof.mx2_m > prof.mx1_m > prof.mtc_m
    # Toe-off (the toe's lift-off) at 59-64 % of the cycle at 1.2 m/s and 61-67 % at 0.7 m/s
    # (Kirtley's regression: stance % = 64.2 - 3.5 v).
    lo, hi = (59.0, 64.0) if speed == 1.2 else (61.0, 67.0)
    assert lo <= np.mean(f.toe_off_pct) <= hi
    # Stride-time CV 1-3 % (Hausdorff 2005).
    assert all(0.01 <= cv <= 0.03 for cv in f.stride_cv)
    # Healthy walking does not scuff.
    assert f.toe_contacts == 0


def test_no_foot_through_the_belt_in_any_condition(walks):
    # True clearance >= -2 mm at every sample of both legs, stance and swing, FES OFF and FD,
    # every speed, slope and participant (a foot cannot pass through the belt).
    worst = {key: c for key, (_, c) in walks.items()}
    assert len(worst) == len(PEOPLE) * len(SPEEDS) * len(SLOPES) * 2
    assert min(worst.values()) >= -0.002, min(worst.items(), key=lambda kv: kv[1])


@pytest.mark.parametrize("speed", SPEEDS)
@pytest.mark.parametrize("name", PEOPLE)
def test_slopes_keep_the_toe_clear_in_the_published_direction(walks, name, speed):
    mtc = {s: 1000 * np.nanmean(walks[(name, speed, s, "off")][0].mtc_m) for s in SLOPES}
    # FES OFF MTC relative to the belt stays positive at +-5 deg, falls uphill and rises
    # downhill (Khandoker 2010, JNER 7:18: -25 % at +3 deg, +33 % at -3 deg) and stays within
    # 0.5-2x of level.
    assert mtc[5.0] > 0.0 and mtc[-5.0] > 0.0
    assert mtc[5.0] < mtc[0.0] < mtc[-5.0]
    for s in (-5.0, 5.0):
        assert 0.5 <= mtc[s] / mtc[0.0] <= 2.0, (s, mtc)


@pytest.mark.parametrize("speed", SPEEDS)
def test_incline_swing_flexes_hip_more_and_decline_less(walks, speed):
    # People on an incline flex the swing hip more (and less on a decline) to keep the toe
    # clear (McIntosh 2006; Lay 2006, recalled): the mean swing hip angle orders with slope.
    hip = {
        s: np.mean(
            [v for n in PEOPLE for v in walks[(n, speed, s, "off")][0].swing_mean_deg["hip"]]
        )
        for s in SLOPES
    }
    assert hip[-5.0] < hip[0.0] < hip[5.0]


@pytest.mark.parametrize("speed", SPEEDS)
@pytest.mark.parametrize("name", PEOPLE)
def test_induced_foot_drop_is_met_with_more_hip_and_knee_flexion(walks, name, speed):
    off, _ = walks[(name, speed, 0.0, "off")]
    fd, _ = walks[(name, speed, 0.0, "fd")]
    for joint in ("hip", "knee"):
        delta = np.mean(fd.swing_mean_deg[joint]) - np.mean(off.swing_mean_deg[joint])
        # A plantarflexed swing ankle is met with more hip and knee flexion, a few degrees
        # (issue 11; Moosabhoy & Gard 2006 sensitivities make it a partial compensation).
        assert 0.2 <= delta <= 10.0, (joint, delta)
    # The compensation is partial: FD still lowers the MTC (the paper's induced foot drop).
    # These walks stimulate GS on every stride, a perturbation the regulation of issue 23
    # learns (Emken 2007: the residual is forgetting / (gain + forgetting) of it): measured
    # 1.5-6.7 mm below FES OFF (20 s walks, the default cohort).
    assert np.nanmean(fd.mtc_m) < np.nanmean(off.mtc_m) - 0.001


def test_strategy_off_is_todays_walker_and_clears_less():
    # issue 11's strategy alone: the response to assistance (issue 23, which also moves hip
    # and knee) off in all three walks
    person = load_participant("P01").replace(response=ResponseParams.none())
    bare = person.replace(swing=NO_STRATEGY)
    gs = fd_gs(person)
    off = walk(bare, 1.2, 20.0)
    fd = walk(bare, 1.2, 20.0, gs_us=gs)
    fd_on = walk(person, 1.2, 20.0, gs_us=gs)
    # With every strategy amount 0 the swing hip and knee do not answer the stimulation at
    # all (the ablation: only the ankle changes), sample for sample (same seed) ... (In stance
    # the stimulated ankle turns the shank over the foot held on the belt, issue 23, so the
    # stance hip follows the ankle whatever the strategy.)
    for leg in (0, 1):
        swing = (fd.events[:, 3 * leg + 2] > 0.5) & (off.events[:, 3 * leg + 2] > 0.5)
        hip_knee = [3 * leg, 3 * leg + 1]
        np.testing.assert_array_equal(fd.angles[swing][:, hip_knee], off.angles[swing][:, hip_knee])
        assert not np.array_equal(fd_on.angles[swing][:, hip_knee], off.angles[swing][:, hip_knee])
    # ... and the toe clears the belt by less than with the strategy on.
    assert np.nanmean(features(fd).mtc_m) < np.nanmean(features(fd_on).mtc_m) - 0.001


def test_reflex_flexes_the_hip_only_after_its_latency():
    person = load_participant("P02")
    reflex_only = dataclasses.replace(person.swing, adaptation_rate=0.0, scuff_flexion_deg=0.0)
    person = person.replace(swing=reflex_only)
    from systems.plant import Treadmill, make_walker_core
    from systems.plant.walker_core import O_ANGLES, O_EVENTS

    cores = [make_walker_core(person, Treadmill(1.2, 0.0), seed=3) for _ in range(2)]
    xs = [c.initial_state() for c in cores]
    fo = cores[0].ref.foot_off
    # Walk 3 s, then from the next right toe-off stimulate the right GS hard in that swing.
    for _ in range(300):
        for c, x in zip(cores, xs, strict=True):
            c.step(x, NO_STIM)
    while not (xs[0][O_EVENTS + 5] > 0):
        for c, x in zip(cores, xs, strict=True):
            c.step(x, NO_STIM)
    stim = NO_STIM.copy()
    stim[3] = person.gs_right.u_max_us
    hip_diff, e_diff = [], []
    for _ in range(35):
        cores[0].step(xs[0], stim)
        cores[1].step(xs[1], NO_STIM)
        hip_diff.append(xs[0][O_ANGLES + 3] - xs[1][O_ANGLES + 3])
        e_diff.append(xs[0][I_E + 2] - xs[1][I_E + 2])
    hip_diff, e_diff = np.asarray(hip_diff), np.asarray(e_diff)
    assert xs[0][I_PHI] >= fo
    # The GS pulls the swing ankle into plantarflexion; the hip answers reflex_latency_s
    # (120 ms) after the ankle first deviates, never before, and then flexes.
    latency_ticks = round(person.swing.reflex_latency_s / cores[0].h)
    first_e = int(np.flatnonzero(e_diff < -1e-9)[0])
    first_hip = int(np.flatnonzero(np.abs(hip_diff) > 1e-12)[0])
    assert first_hip - first_e >= latency_ticks
    assert first_hip - first_e <= latency_ticks + 2
    assert hip_diff[first_hip:].max() > 0.3  # a fraction of a degree or more


def test_feed_forward_adapts_over_strides_and_relaxes_after():
    # issue 11's feed-forward alone (the slower regulation of issue 23 off: it would take
    # over part of the compensation and keep the MTC up after the foot drop ends)
    person = load_participant("P01").replace(response=ResponseParams.none())
    ff_only = dataclasses.replace(person.swing, reflex_gain_deg_per_deg=0.0, scuff_flexion_deg=0.0)
    person = person.replace(swing=ff_only)
    from systems.plant import Treadmill, make_walker_core
    from systems.plant.walker_core import O_EVENTS

    core = make_walker_core(person, Treadmill(1.2, 0.0), seed=5)
    x = core.initial_state()
    amp = []
    gs = NO_STIM.copy()
    gs[3] = person.gs_right.u_thr_us + 25.0
    for k in range(3200):  # 16 s with the foot drop (13-14 strides), then 16 s without
        phase = x[I_PHI]
        stim = gs if (k < 1600 and phase >= 0.3) else NO_STIM
        core.step(x, stim)
        if x[O_EVENTS + 3] > 0:  # right heel strike: the feed-forward was just updated
            amp.append(math.degrees(x[I_FF + RIGHT]))
    amp = np.asarray(amp)
    on = amp[: len(amp) // 2]
    # While the foot drop lasts, the feed-forward flexion builds up over a few strides (time
    # constant ~1/adaptation_rate strides) and levels off at a few degrees ...
    assert 0.0 < on[1] < on[4] <= on[12] + 0.5
    assert 0.5 <= on[-5:].mean() <= person.swing.max_flexion_deg
    # ... and relaxes once the disturbance ends (de-adaptation over several strides).
    assert amp[-1] < 0.3 * on[-5:].mean()


def test_a_toe_that_reaches_the_belt_touches_it_and_is_logged():
    person = load_participant("P01")
    gs = (person.gs_left.u_max_us, person.gs_right.u_max_us)
    w = walk(person, 1.2, 20.0, slope=5.0, gs_us=gs)
    contact = w.contact > 0.5
    # GS at u_max on an incline drives the toe to the belt in swing: a scuff ...
    assert contact.any()
    # ... which is a contact, not a penetration: the clearance stays at the belt ...
    assert w.clearance.min() >= -0.002
    np.testing.assert_allclose(w.clearance[contact], 0.0, atol=0.0005)
    # ... and the contact changes the motion: the belt turns the foot up, so the clearance
    # right after a contact tick is never below it (the foot does not keep going down).
    rows, legs = np.nonzero(contact)
    after = w.clearance[np.minimum(rows + 1, len(w.clearance) - 1), legs]
    assert (after >= -0.0005).all()
    assert features(w, slope=5.0).toe_contacts > 0


@pytest.mark.parametrize("speed", SPEEDS)
def test_mtc_sensitivities_are_the_published_ones(speed):
    from systems.plant import Treadmill, make_walker_core

    core = make_walker_core(load_participant("P01"), Treadmill(speed, 0.0), seed=1)
    phi = np.arange(400) / 400
    swing = (phi >= core.ref.foot_off).astype(float)
    d = math.radians(1.0)

    def sens(**kw_plus_minus) -> float:
        plus = core.nominal_mtc(core.ref, core.normal, **kw_plus_minus["plus"])
        minus = core.nominal_mtc(core.ref, core.normal, **kw_plus_minus["minus"])
        return 1000 * (plus - minus) / 2.0

    ankle = sens(plus={"right_ankle_offset_rad": d}, minus={"right_ankle_offset_rad": -d})
    hip = sens(plus={"right_flexion_rad": (d * swing, 0 * swing)},
               minus={"right_flexion_rad": (-d * swing, 0 * swing)})
    knee = sens(plus={"right_flexion_rad": (0 * swing, d * swing)},
                minus={"right_flexion_rad": (0 * swing, -d * swing)})
    # MTC sensitivity about 3.0 mm/deg of ankle, 1.7 of hip and 0.44 of knee (Moosabhoy & Gard
    # 2006; knee and hip act through the leg's geometry, ankle through the foot's length).
    assert 2.0 <= ankle <= 4.0
    assert 1.0 <= hip <= 3.0
    assert -0.5 <= knee <= 1.5
