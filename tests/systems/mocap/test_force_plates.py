"""Gait events from force plates (systems/mocap/force_plates.py): threshold crossings, the foot
each event belongs to, and the plates of the shipped recordings against their annotations."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from systems.markers import MARKER_PORT_SIZE, NUM_MARKERS, marker_index
from systems.mocap import C3dReadOptions, read_c3d
from systems.mocap.force_plates import (
    PLACING_MARKERS,
    PLATE_THRESHOLD_N,
    PlateForce,
    contact_events,
    plate_contacts,
    unloaded_level,
)
from tests.systems.mocap.c3d_helpers import raw_points, write_c3d

RATE = 1000.0  # analog rate of the synthetic plate [Hz]
MARKER_RATE = 100.0
PLATE = np.array([[0.0, -0.2, 0.0], [0.0, 0.2, 0.0], [0.6, 0.2, 0.0], [0.6, -0.2, 0.0]])


def _force(loadings: list[tuple[float, float]], seconds: float = 2.0) -> np.ndarray:
    """A plate's Fz [N]: each (on, off) [s] a trapezoid rising 10 kN/s to 700 N and back."""
    t = np.arange(int(seconds * RATE)) / RATE
    fz = np.zeros_like(t)
    for on, off in loadings:
        fz = np.maximum(fz, np.clip(np.minimum(t - on, off - t) * 1e4, 0.0, 700.0))
    return fz


def _frames(seconds: float = 2.0, **feet: tuple[float, float] | None) -> np.ndarray:
    """Marker frames (N, 3M) with each named foot's markers from x = heel to x = toe [m] at
    y = 0 (``left=(x0, x1)``), NaN for a foot not given; everything else NaN."""
    n = int(seconds * MARKER_RATE)
    m = np.full((n, NUM_MARKERS, 3), np.nan)
    for leg, span in feet.items():
        if span is None:
            continue
        p = "L" if leg == "left" else "R"
        xs = np.linspace(span[0], span[1], len(PLACING_MARKERS))
        for x, name in zip(xs, PLACING_MARKERS, strict=True):
            m[:, marker_index(p + name)] = (x, 0.0, 0.05)
    return m.reshape(n, MARKER_PORT_SIZE)


def _plate(fz: np.ndarray) -> PlateForce:
    return PlateForce(1, fz, RATE, PLATE)


def test_a_clean_contact_gives_its_strike_and_foot_off_at_the_threshold_crossings() -> None:
    # the force rises at 10 kN/s from 0.5 s: it crosses 20 N 2 ms later; it falls from 1.1 s
    # and crosses 20 N 2 ms before (interpolated between the 1 kHz samples: exact for a ramp)
    frames = _frames(left=(0.1, 0.35), right=(-0.8, -0.55))
    (c,) = plate_contacts([_plate(_force([(0.5, 1.1)]))], frames, MARKER_RATE)
    assert c.on_s == pytest.approx(0.5 + PLATE_THRESHOLD_N / 1e4, abs=1e-9)
    assert c.off_s == pytest.approx(1.1 - PLATE_THRESHOLD_N / 1e4, abs=1e-9)
    assert (c.strike_leg, c.off_leg) == ("left", "left"), c.note
    assert contact_events([c]) == {"left": ((c.on_s,), (c.off_s,)), "right": ((), ())}


def test_a_heel_landing_behind_the_plate_gives_no_strike_but_its_foot_off() -> None:
    # the forefoot loads the plate while the heel is 10 cm behind its edge (the strike was on
    # the floor: OpenSim's walking2 left foot, 165 mm); the toe leaves from the plate
    frames = _frames(left=(-0.1, 0.15), right=(-0.9, -0.65))
    (c,) = plate_contacts([_plate(_force([(0.5, 1.1)]))], frames, MARKER_RATE)
    assert c.strike_leg is None and "heel end is off the plate" in c.note, c.note
    assert c.off_leg == "left", c.note


def test_both_feet_on_the_plate_gives_no_event() -> None:
    # the other foot stands clearly on the plate (inside it by more than the margin) at the
    # crossings: the loading and unloading mix two feet
    frames = _frames(left=(0.05, 0.3), right=(0.3, 0.55))
    (c,) = plate_contacts([_plate(_force([(0.5, 1.1)]))], frames, MARKER_RATE)
    assert not c.used and "both feet" in c.note, c.note


def test_blips_loadings_at_the_edges_and_inverted_plates() -> None:
    frames = _frames(left=(0.1, 0.35), right=(-0.8, -0.55))
    # a 50 ms loading is noise (a stance lasts 0.4-0.9 s), not a contact
    assert plate_contacts([_plate(_force([(0.5, 0.55)]))], frames, MARKER_RATE) == ()
    # loaded from the first sample: a foot off, no strike
    (c,) = plate_contacts([_plate(_force([(-0.5, 0.6)]))], frames, MARKER_RATE)
    assert c.on_s is None and c.strike_leg is None and c.off_leg == "left", c.note
    # a plate that is never unloaded (an offset it was not zeroed for) gives nothing
    (c,) = plate_contacts([_plate(np.full(2000, 33.0))], frames, MARKER_RATE)
    assert not c.used and "loaded throughout" in c.note, c.note


def test_the_unloaded_reading_is_taken_from_quiet_ends_only() -> None:
    rng = np.random.default_rng(3)
    quiet = -18.0 + rng.normal(0.0, 1.5, 2000)  # a plate not zeroed: -18 N +- 1.5 N
    assert unloaded_level(quiet, RATE) == pytest.approx(-18.0, abs=0.3)
    # a foot on the plate at the start: the ends disagree, the reading is taken as zeroed
    loaded_start = quiet.copy()
    loaded_start[:300] += 600.0
    assert unloaded_level(loaded_start, RATE) == 0.0
    # a drifting plate (the ends 12 N apart) is not corrected either
    assert unloaded_level(np.linspace(-6.0, 6.0, 2000), RATE) == 0.0


def test_walking_hybrid_gets_its_events_from_its_two_plates(real_data: Path) -> None:
    # c3d.org sample 26 has no EVENT group; its two plates (Type 3, 240 Hz) give one clean
    # contact each: right foot on plate 1, left on plate 2 (the swing foot passes over each
    # plate in mid-stance and is ignored); times read off the 20 N crossings
    rec = read_c3d(real_data / "c3d-c3dorg-gait/Walking_Hybrid_1_1.c3d",
                   C3dReadOptions(events="force_plates"))
    assert rec.events["right"].heel_strike == pytest.approx((0.652,), abs=1e-3)
    assert rec.events["right"].toe_off == pytest.approx((1.270,), abs=1e-3)
    assert rec.events["left"].heel_strike == pytest.approx((1.169,), abs=1e-3)
    assert rec.events["left"].toe_off == pytest.approx((1.788,), abs=1e-3)
    assert any("2 of 2 contact(s) give events" in n for n in rec.notes), rec.notes


def test_opensim_walking2_strikes_land_off_its_plates(real_data: Path) -> None:
    # both plates are loaded by a forefoot: at the loading the left heel is 165 mm behind plate 2
    # and the right 35 mm behind plate 1 (the left heel has stopped against the floor 80 ms
    # before plate 2 loads: a plate-based strike there would be 80 ms late), so no strike is
    # used; both foot offs are the toes leaving the plates. The plates read -20 and -14 N
    # unloaded (not zeroed): the crossings are taken 20 N above that (6 ms later at the foot
    # offs than 20 N above zero would be: 2.751 and 3.244 s)
    rec = read_c3d(real_data / "c3d-opensim-walking/walking2.c3d",
                   C3dReadOptions(events="force_plates"))
    assert rec.events["left"].heel_strike == () and rec.events["right"].heel_strike == ()
    assert rec.events["left"].toe_off == pytest.approx((2.757,), abs=1e-3)
    assert rec.events["right"].toe_off == pytest.approx((3.249,), abs=1e-3)
    assert sum("heel end is off the plate" in n for n in rec.notes) == 2, rec.notes


def test_a_file_without_force_plates_is_refused_with_its_name(tmp_path: Path,
                                                              real_data: Path) -> None:
    labels, points, rate = raw_points(real_data / "c3d-gaitalytics-pig/test_small.c3d")
    path = write_c3d(tmp_path / "no_plates.c3d", labels, points, rate)
    with pytest.raises(ValueError, match=r"no_plates\.c3d: .*no force plate"):
        read_c3d(path, C3dReadOptions(events="force_plates"))
    with pytest.raises(ValueError, match="events: got 'plates'"):
        C3dReadOptions(events="plates")


# Annotated minus plate event [ms] where a recording has both (the annotation nearest each
# plate event; measured with benchmarks/events.py --cross-validate): most annotations ARE the
# plates' crossings (within 8 ms: the capture software's own threshold), some were set later.
AGREEMENT_MS: dict[str, tuple[float, float]] = {
    "Qualisys.c3d": (-8.0, 24.0),  # strikes 4-8 ms before the plates, toe-offs 12 and 23 after
    "test_small.c3d": (-3.0, 7.0),
    "walk.c3d": (-8.0, 2.0),
    "PlugInC3D.c3d": (4.0, 23.0),  # every mark 5-22 ms after its plate
    "gait-pig.c3d": (-1.0, 3.0),
    "Vicon_analysis.c3d": (-2.0, 6.0),
    "2198928.c3d": (-2.0, 4.0),
    "gait-pig-nz.c3d": (5.0, 17.0),  # the strike 6 ms, the foot off 16 ms after plate 2
    "sub_labels.c3d": (-1.0, 63.0),  # its plates lead its markers: marks 42-62 ms after them,
    # but the left strike 1.041 s (left out as wrong) on plate 2's loading
}


def test_the_plates_check_the_annotations(real_data: Path) -> None:
    from dataclasses import replace

    from fesdiagram.studies.event_validation import (
        ANNOTATED_RECORDINGS,
        load_walk,
        plate_agreement,
    )

    for spec in ANNOTATED_RECORDINGS:
        if spec.events_from != "annotations":
            continue
        walk = load_walk(replace(spec, events_from="force_plates", wrong={}), real_data)
        diffs = [(near - plate) * 1e3 for *_, plate, near in plate_agreement(walk, real_data)
                 if near is not None]
        lo, hi = AGREEMENT_MS[spec.file]
        assert len(diffs) >= 2, (spec.file, diffs)
        assert lo <= min(diffs) and max(diffs) <= hi, (spec.file, diffs)


@settings(max_examples=60, deadline=None)
@given(
    loadings=st.lists(st.tuples(st.floats(-0.2, 1.9), st.floats(0.0, 0.9)), max_size=4),
    gaps=st.lists(st.integers(0, 1999), max_size=20),
    offset=st.floats(-30.0, 30.0),
    left=st.floats(-1.0, 1.0),
)
def test_any_trace_gives_ordered_events_inside_its_loadings(loadings, gaps, offset, left):
    # whatever the plate reads (overlapping loadings, an offset, NaN samples) and wherever the
    # foot is: every contact's strike comes before its foot off, each event lies inside the
    # trace, belongs to at most one leg, and is a time (never NaN)
    fz = _force([(on, on + length) for on, length in loadings]) + offset
    fz[np.asarray(gaps, dtype=int)] = np.nan
    frames = _frames(left=(left, left + 0.25), right=(left - 0.7, left - 0.45))
    for c in plate_contacts([_plate(fz)], frames, MARKER_RATE):
        times = [t for t in (c.on_s, c.off_s) if t is not None]
        assert all(np.isfinite(t) and 0.0 <= t <= 2.0 for t in times), c
        if c.on_s is not None and c.off_s is not None:
            assert c.on_s < c.off_s, c
        assert c.strike_leg in (None, "left", "right") and c.off_leg in (None, "left", "right")
    events = contact_events(plate_contacts([_plate(fz)], frames, MARKER_RATE))
    assert set(events) == {"left", "right"}
