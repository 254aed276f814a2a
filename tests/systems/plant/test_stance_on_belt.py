"""The stance foot stays on the belt (issue 23, item 4): its contact moves with the belt in
foot-flat, no toe-off drags, the step is the body's own and the hip stays over the belt."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fesdiagram.analysis.stance_on_belt import (
    dragged_toe_offs,
    foot_flat_heel_speeds,
    pelvis_excursions,
)
from systems.markers import NUM_MARKERS
from systems.plant import load_participant
from systems.plant import walker_kernel as kernel
from systems.plant.participant import StanceParams
from tests.systems.plant.walk_helpers import walk

CONDITIONS = [(0.7, -5.0), (0.7, 5.0), (1.2, 0.0), (1.2, 5.0)]


def _events(w, leg: int) -> tuple[np.ndarray, np.ndarray]:
    return (np.flatnonzero(w.events[:, 3 * leg] > 0.5),
            np.flatnonzero(w.events[:, 3 * leg + 1] > 0.5))


def _heel_speeds(w, speed: float, slope: float) -> np.ndarray:
    markers = w.markers.reshape(len(w.markers), NUM_MARKERS, 3)
    out = []
    for leg in (0, 1):
        hs, to = _events(w, leg)
        out.append(foot_flat_heel_speeds(markers, leg, hs[1:], to, belt_speed_m_s=speed,
                                         slope_deg=slope, dt=w.core.h))
    return np.concatenate(out)


@pytest.mark.parametrize(("speed", "slope"), CONDITIONS)
def test_the_heel_moves_with_the_belt_in_foot_flat(speed, slope):
    person = load_participant("P03")
    w = walk(person, speed, 15.0, slope=slope)
    v = _heel_speeds(w, speed, slope)
    assert len(v) > 150  # foot-flat of about 20 stances
    # the band: within +-0.05 m/s (p5-p95) of the belt; measured -0.006..+0.016 m/s
    # (noise-free markers; the heel marker sits above the contact, so the foot's slow roll in
    # foot-flat moves it a little)
    assert -0.05 <= np.percentile(v, 5) and np.percentile(v, 95) <= 0.05, np.percentile(v, [5, 95])
    # the reference's stance replayed instead (belt_contact 0, the walker before issue 23)
    # moves the heel by -0.15 to +0.40 m/s relative to the belt: the band is not met by itself
    old = walk(person.replace(stance=StanceParams(belt_contact=0.0)), speed, 15.0, slope=slope)
    u = _heel_speeds(old, speed, slope)
    assert np.percentile(u, 95) - np.percentile(u, 5) > 2.0 * (np.percentile(v, 95)
                                                               - np.percentile(v, 5))


@pytest.mark.parametrize(("speed", "slope"), CONDITIONS)
def test_no_toe_off_drags_and_the_pelvis_stays_put(speed, slope):
    w = walk(load_participant("P01"), speed, 20.0, slope=slope)
    markers = w.markers.reshape(len(w.markers), NUM_MARKERS, 3)
    toe_offs = 0
    for leg in (0, 1):
        hs, to = _events(w, leg)
        # the toe leaves the belt at the latest when it would slide forward on it, so it never
        # moves forward relative to the pelvis before its toe-off (before issue 23: 5 % of the
        # toe-offs, 17-55 mm forward, 30-70 ms late)
        assert dragged_toe_offs(markers, leg, to, w.core.h) == 0
        toe_offs += len(to)
    assert toe_offs >= 20
    # the hip stays at X = 0: the mid-ASIS moves fore-aft only with the pelvic tilt (measured
    # 4-6 mm per stride; people about 10-20 mm, docs/plant.md)
    hs, _ = _events(w, 1)
    assert max(pelvis_excursions(markers, hs, slope)) < 0.040


@pytest.mark.parametrize("name", ["P01", "P05"])
@pytest.mark.parametrize(("speed", "slope"), [(0.7, 0.0), (1.2, -5.0)])
def test_the_step_is_the_body_s_own(name, speed, slope):
    from systems.plant import Treadmill, make_walker_core

    core = make_walker_core(load_participant(name), Treadmill(speed, slope), seed=1)
    # the belt carries the held contact as far as the stance does: T v cos(slope) HOLD_END
    travel = core.stride_time_s * speed * math.cos(math.radians(slope)) * kernel.HOLD_END
    assert travel == pytest.approx(core.stance_travel_m(), rel=1e-12)
    # and the cadence stays near the law's (Grieve 1968 / Kuo 2001): measured +1 to +6 %
    assert 0.95 < core.stride_time_s / core.ref.stride_time_s < 1.10
