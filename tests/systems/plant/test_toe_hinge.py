"""The shoe's toe hinge and the stance contact: no stance foot passes through the belt."""

from __future__ import annotations

import math

import numpy as np
import pytest

from systems.markers import NUM_MARKERS
from systems.plant import Treadmill, load_participant, make_walker_core, walker_kernel
from systems.plant.walker_core import LEFT, RIGHT
from tests.systems.plant.walk_helpers import mtc_both, walk


@pytest.fixture(scope="module")
def core():
    return make_walker_core(load_participant("P01"), Treadmill(1.2, 0.0), seed=1)


def _frame(core, gamma: float) -> tuple[int, float, float]:
    k = int((gamma + math.pi) * (2048 / (2.0 * math.pi))) % 2048
    return k, math.cos(gamma), math.sin(gamma)


def test_split_hull_tables_match_brute_force(core):
    rng = np.random.default_rng(2)
    for leg in (LEFT, RIGHT):
        sp = core.shoe_pts[leg]
        for which, hull in ((2, sp.anterior_rear_hull_xz), (3, sp.toe_hull_xz)):
            for gamma in rng.uniform(-math.pi, math.pi, 300):
                brute = np.min(-math.sin(gamma) * hull[:, 0] + math.cos(gamma) * hull[:, 1])
                # Table lookup of the lowest point == brute-force minimum (to 1 um).
                lowest = walker_kernel.lowest(core.support, leg, which, gamma, 0.0)
                assert lowest == pytest.approx(brute, abs=1e-6)


def test_toe_hinge_is_the_smallest_bend_that_keeps_the_toe_on_the_belt(core):
    rng = np.random.default_rng(3)
    for leg in (LEFT, RIGHT):
        sp = core.shoe_pts[leg]
        hinge, toe, rear = sp.mtp_xz, sp.toe_hull_xz, sp.anterior_rear_hull_xz
        for _ in range(60):
            pitch = math.radians(rng.uniform(-60.0, 10.0))  # heel rise .. heel contact
            gamma = -pitch
            k, cg, sg = _frame(core, gamma)
            # Ankle height with the rear sole on the belt, lifted by 0-30 mm (a stance foot
            # the pelvis keeps on or above the belt).
            rear_sole = walker_kernel.lowest(core.support, leg, 0, gamma, 0.0)
            ankle_h = -rear_sole + rng.uniform(0.0, 0.03)
            got = core._stance_clearance(leg, k, cg, sg, gamma, ankle_h)
            # Brute force: turn the toe up in 0.005 deg steps until no toe point is below.
            h_hinge = ankle_h + cg * hinge[1] - sg * hinge[0]
            rear_min = ankle_h + np.min(cg * rear[:, 1] - sg * rear[:, 0])
            for beta in np.radians(np.arange(0.0, 90.0, 0.005)):
                c, s = math.cos(gamma - beta), math.sin(gamma - beta)
                toe_min = h_hinge + np.min(c * toe[:, 1] - s * toe[:, 0])
                if toe_min >= -1e-9:
                    break
            # Same clearance as the brute-force smallest bend (0.005 deg x 0.1 m < 10 um), and
            # never below the belt: the sole is on or above it.
            assert got == pytest.approx(min(rear_min, toe_min), abs=2e-5)
            assert got >= -1e-9


def _rigid_clearance_from_markers(core, markers: np.ndarray, leg: int) -> float:
    """Clearance of the rigid shoe (toe hinge at 0) posed by its HEEL and MTP1 markers
    (noise-free, level belt): the lowest anterior-sole point's height."""
    q = core.shoe_pts[leg].markers_xz
    m = markers.reshape(NUM_MARKERS, 3)[4 * leg : 4 * leg + 4][:, [0, 2]]
    d_shoe, d_lab = q[0] - q[3], m[0] - m[3]
    pitch = math.atan2(d_lab[1], d_lab[0]) - math.atan2(d_shoe[1], d_shoe[0])
    c, s = math.cos(pitch), math.sin(pitch)
    ankle_z = m[3, 1] - (s * q[3, 0] + c * q[3, 1])
    ant = core.shoe_pts[leg].anterior_hull_xz
    return float(np.min(ankle_z + s * ant[:, 0] + c * ant[:, 1]))


@pytest.mark.parametrize("speed", [0.7, 1.2])
def test_stance_clearance_stays_on_the_belt_and_swing_is_rigid(speed):
    w = walk(load_participant("P01"), speed, 20.0)
    for leg in (LEFT, RIGHT):
        stance = w.events[:, 3 * leg + 2] == 0
        c = w.clearance[:, leg]
        # Stance: the rear sole is on or above the belt and the toe bends up at the MTP line,
        # so the anterior sole never passes through it (the paper: "slightly negative" only
        # in the estimate; the rigid shoe read -25 to -48 mm here). 1 mm allows rounding.
        assert c[stance].min() >= -0.001, c[stance].min()
        # ... and the foot is on it, not floating: in every complete stance phase the anterior
        # sole touches the belt (lowest clearance within 1 mm of 0; flat foot in mid-stance).
        edges = np.flatnonzero(np.diff(stance.astype(int))) + 1
        phases = [p for p in np.split(np.arange(len(c)), edges)[1:-1] if stance[p[0]]]
        assert len(phases) >= 10
        assert max(c[p].min() for p in phases) <= 0.001
        rigid = np.array(
            [_rigid_clearance_from_markers(w.core, w.markers[i], leg) for i in range(len(c))]
        )
        # Swing: hinge at 0, so the clearance is the rigid shoe's posed by its markers (the
        # markers are rigid on the shoe), to float rounding; stance: the bent toe is higher.
        # A toe pulled off the belt (docs/plant.md, "Toe-off") still bends until the rigid toe
        # clears, over the first few ticks of its swing: there the bent toe is on the belt.
        leaving = ~stance & (rigid < -1e-9)
        assert np.max(np.abs(c[~stance & ~leaving] - rigid[~stance & ~leaving])) < 1e-9
        assert np.all(c[leaving] >= -1e-9)
        swing_start = np.flatnonzero(np.diff(stance.astype(int)) == -1) + 1
        since = np.array([i - swing_start[swing_start <= i].max() for i in
                          np.flatnonzero(leaving)])
        assert (since <= 4).all(), since  # at most 40 ms into the swing
        assert np.all(c[stance] >= rigid[stance] - 1e-9)
        # The rigid shoe passes through the belt in pre-swing (what the hinge fixes).
        assert rigid[stance].min() < -0.005
    # Mid-swing clearance is in the healthy range (Winter 1992: 12.9 mm): unchanged by the
    # hinge, which is 0 in swing.
    assert 10.0 <= mtc_both(w).mean() * 1000.0 <= 20.0


@pytest.mark.parametrize(("speed", "slope"), [(0.7, 0.0), (1.2, 0.0), (1.2, 5.0)])
def test_the_belt_never_jerks_a_toe_it_holds_up(speed: float, slope: float) -> None:
    # After foot off the toe stays on the belt bent about its hinge, the bend solved for a toe
    # height of exactly 0 (it reads +-1e-17 m). Until issue 25's closing round a toe read
    # -7e-18 m counted as passing through the belt, and the belt turned the whole foot up by its
    # rigid sole's depth in one tick: more than 0.02 rad at 14-25 % of the toe-offs (measured,
    # 120 s per condition; up to 0.20 rad, 12 deg), a 10-20 mm jump of the shoe's markers. A toe
    # the hinge keeps on the belt is now on it, and the foot is never turned up while it is
    # (unstimulated walks of 20 s: 26-34 toe-offs of both legs per condition; the old code
    # turned 4, 6 and 6 of them)
    core = make_walker_core(load_participant("P01"), Treadmill(speed, slope), seed=3)
    x = core.initial_state()
    stim = np.array([0.0, 0.0, 0.0, 0.0, 25.0, 25.0, 25.0, 25.0])
    toe_offs, turns = 0, []
    for tick in range(round(20.0 / core.h)):
        before = [x[walker_kernel.I_E + 2 * leg] for leg in (LEFT, RIGHT)]
        core.step(x, stim)
        for leg in (LEFT, RIGHT):
            toe_offs += int(x[walker_kernel.O_EVENTS + 3 * leg + 1] > 0.5)
            held = x[walker_kernel.O_CONTACT + leg] == 0.0  # not a scuff in swing
            if held and x[walker_kernel.I_E + 2 * leg] - before[leg] > 0.02:
                turns.append((tick, leg))
    assert toe_offs >= 25, toe_offs
    assert turns == [], turns
