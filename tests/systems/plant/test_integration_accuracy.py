"""The plant's exact/discrete updates against tight-tolerance scipy ``solve_ivp`` references."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from systems.plant import Treadmill, load_participant, make_walker_core
from systems.plant.participant import SwingParams
from systems.plant.walker_core import (
    GS_R,
    I_E,
    I_LIFT,
    I_PHI,
    I_STRIDE_R,
    I_T,
    O_ACT,
    O_CONTACT,
    O_FAT,
    RIGHT,
    TA_R,
)
from systems.plant.walker_kernel import I_TOE_X, LEAVING

# The reference below integrates the ankle alone: no clearance strategy moving hip and knee,
# and no belt. So the walker's strategy is off here, and each comparison ends at the first
# toe contact (after it the belt, which the reference lacks, turns the foot).
NO_STRATEGY = SwingParams(reflex_gain_deg_per_deg=0.0, scuff_flexion_deg=0.0, adaptation_rate=0.0)

TIGHT = {"method": "DOP853", "rtol": 1e-10, "atol": 1e-12}


def test_activation_update_is_exact():
    p = load_participant("P02")
    core = make_walker_core(p, Treadmill(1.2, 0.0), seed=1)
    bank = core.bank
    c = 0
    tau = float(bank.activation_tau_s[c])
    delay = p.muscle("ta_left").delay_s
    # Recruitment switched on at tick 3 and off at tick 20; the model's delayed ZOH input.
    r_on = float(bank.recruit(np.full(4, 300.0), np.full(4, 25.0))[c])
    h = core.h

    def r_of_t(t: float) -> float:
        return r_on if 3 * h <= t - delay < 20 * h else 0.0

    def rhs(t, y):
        a, ad = y
        return [ad, (r_of_t(t) - a - 2 * tau * ad) / tau**2]

    breaks = sorted({3 * h + delay, 20 * h + delay} | {k * h for k in range(41)})
    y = np.zeros(2)
    ref = []
    for t0, t1 in zip(breaks[:-1], breaks[1:], strict=False):
        sol = solve_ivp(rhs, (t0, t1), y, **TIGHT)
        y = sol.y[:, -1]
        if any(abs(t1 - k * h) < 1e-12 for k in range(1, 41)):
            ref.append(y[0])
    # Same through the plant (channel ta_left stimulated from tick 3 to 19).
    x = core.initial_state()
    got = []
    for k in range(40):
        stim = np.array([300.0 if 3 <= k < 20 else 0.0, 0, 0, 0, 25, 25, 25, 25])
        core.step(x, stim)
        got.append(x[O_ACT + c])
    # Delay + critically damped lag with a zero-order-hold input is integrated exactly
    # (matrix exponential, switch inside the tick): agreement to the reference's tolerance.
    np.testing.assert_allclose(got, ref, atol=1e-8)


def _swing_start(core, stim_off: np.ndarray) -> np.ndarray:
    """State at the first tick of a right swing after 3 s of walking whose toe is off the belt
    (lifted, and no longer leaving it: while it leaves, the belt still turns the foot, which
    the reference below lacks)."""
    x = core.initial_state()
    fo = core.ref.foot_off
    for _ in range(300):
        core.step(x, stim_off)
    while not (x[I_PHI] >= fo and x[I_LIFT + RIGHT] != 0.0
               and x[I_TOE_X + 2 * RIGHT + 1] != LEAVING):
        core.step(x, stim_off)
    return x


@pytest.mark.parametrize(
    ("ta_us", "gs_us", "strength"),
    [
        (0.0, 0.0, 1.0),
        (300.0, 0.0, 1.0),
        (0.0, 200.0, 1.0),
        (350.0, 175.0, 1.0),
        (0.0, 0.0, 0.02),
        (300.0, 0.0, 0.02),
    ],
)
def test_swing_ankle_matches_solve_ivp(ta_us, gs_us, strength):
    base = load_participant("P01")
    p = base.replace(
        ankle=dataclasses.replace(base.ankle, dorsiflexor_strength=strength), swing=NO_STRATEGY
    )
    core = make_walker_core(p, Treadmill(1.2, 0.0), seed=4)
    off = np.array([0, 0, 0, 0, 25, 25, 25, 25.0])
    x = _swing_start(core, off)
    stim = off.copy()
    stim[TA_R], stim[GS_R] = ta_us, gs_us
    fo = core.ref.foot_off
    h = core.h
    t_stride = float(x[I_T])
    stride = int(x[I_STRIDE_R])
    p_start = float(x[I_PHI])
    # Discrete plant over the rest of this swing.
    n = int((1.0 - p_start) * t_stride / h) - 1
    e_plant = []
    for _ in range(n):
        core.step(x, stim)
        if x[O_CONTACT + RIGHT]:
            break
        e_plant.append(x[I_E + 2])
    n = len(e_plant)
    assert n >= 10  # at least 100 ms of free swing to compare
    # Continuous reference: same reference kinematics, activation with its delay, fatigue
    # state, full nonlinear gravity/inertia torque with e not frozen.
    bank = core.bank
    r = bank.recruit(stim[:4], stim[4:])
    chans = (TA_R, GS_R)
    taus = [float(bank.activation_tau_s[c]) for c in chans]
    delays = [p.muscle("ta_right").delay_s, p.muscle("gs_right").delay_s]
    ankle = p.ankle
    k_tot = ankle.passive_stiffness_nm_per_rad + ankle.voluntary_stiffness_nm_per_rad
    b_tot = ankle.passive_damping_nms_per_rad + ankle.voluntary_damping_nms_per_rad
    inertia = core.foot[RIGHT].inertia_about_ankle_kgm2
    tmax = bank.max_torque_nm
    tau_fat, tau_rec, mu_min = bank.fatigue_time_s, bank.recovery_time_s, bank.fatigue_min

    def rhs(t, y):
        e, ed, a1, a1d, a2, a2d, mu1, mu2 = y
        phase = p_start + t / t_stride
        k = core._lookup(RIGHT, phase, stride, t_stride)
        dtau, tff = core._swing_inputs(RIGHT, e, k)
        # Voluntary torque clipped to the participant's strength (exact in e-form: the
        # unclipped feedback part cancels).
        tau_v = (
            tff
            - ankle.voluntary_stiffness_nm_per_rad * e
            - (ankle.voluntary_damping_nms_per_rad * ed)
        )
        clipped = min(max(tau_v, core.tau_lo), core.tau_hi)
        out = [ed, 0.0]
        acts = []
        for j, (a, ad) in enumerate(((a1, a1d), (a2, a2d))):
            u = r[chans[j]] if t >= delays[j] else 0.0
            acts.append((ad, (u - a - 2 * taus[j] * ad) / taus[j] ** 2))
        # Stimulation on top of voluntary muscle: each evoked torque times 1 - overlap a_v,
        # with the voluntary activations of the clipped voluntary torque (continuous here; the
        # plant holds them over each tick).
        a_ta = max(clipped, 0.0) / ankle.max_dorsiflexion_torque_nm
        a_gs = max(-clipped, 0.0) / ankle.max_plantarflexion_torque_nm
        share_ta = 1.0 - p.response.overlap * min(a_ta, 1.0)
        share_gs = 1.0 - p.response.overlap * min(a_gs, 1.0)
        torque = (tmax[TA_R] * mu1 * max(a1, 0.0) * share_ta
                  - tmax[GS_R] * mu2 * max(a2, 0.0) * share_gs)
        out[1] = (-k_tot * e - b_tot * ed + torque + dtau + (clipped - tau_v)) / inertia
        dmu = []
        for j, (mu, a) in enumerate(((mu1, a1), (mu2, a2))):
            c = chans[j]
            am = min(max(a, 0.0), 1.0)
            dmu.append((mu_min[c] - mu) * am / tau_fat[c] + (1 - mu) * (1 - am) / tau_rec[c])
        return [out[0], out[1], acts[0][0], acts[0][1], acts[1][0], acts[1][1], *dmu]

    x0 = _swing_start(core, off)
    y0 = [x0[I_E + 2], x0[I_E + 3], 0, 0, 0, 0, x0[O_FAT + TA_R], x0[O_FAT + GS_R]]
    times = [(k + 1) * h for k in range(n)]
    sol = solve_ivp(
        rhs, (0.0, times[-1]), y0, t_eval=times, max_step=2e-4, **{**TIGHT, "rtol": 1e-9}
    )
    assert sol.success
    err_deg = np.degrees(np.abs(np.array(e_plant) - sol.y[0]))
    swing_range_deg = np.degrees(np.ptp(sol.y[0])) if ta_us or gs_us else 1.0
    print(f"max |e_plant - e_ref| = {err_deg.max():.2e} deg over {n} ticks")
    if strength == 1.0:
        # Exact linear part + first-order-hold inputs: within 0.03 deg of the reference over
        # the whole swing (toe clearance changes ~3 mm/deg, so < 0.1 mm), and tiny against
        # the deviation the stimulation causes. (0.02 before issue 23: the overlap of evoked
        # and voluntary activation is held over each tick at the mean of its two ends;
        # measured 0.028 deg with TA and GS together, 0.018 with TA alone.)
        assert err_deg.max() < 0.03, err_deg.max()
        assert err_deg.max() < 0.01 * max(swing_range_deg, 1.0)
    else:
        # Weak dorsiflexors (strength 2 %): the voluntary torque saturates; the plant decides
        # saturation once per tick, so allow 0.25 deg (< 1 mm of clearance).
        assert err_deg.max() < 0.25, err_deg.max()
        assert np.ptp(np.degrees(sol.y[0])) > 1.0  # the saturation really changed the swing
    assert x0[I_PHI] >= fo and math.isfinite(err_deg.max())
