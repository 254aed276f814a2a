"""The adaptive gait-event detector (GaitPhaseEstimator's default ``adaptive_velocity``): accuracy
on every recording in tests/data with annotated events and on the simulated walker against its
own true events, marker gaps, causality, a speed change mid-walk, the toe-off lead, and the
compiled kernel against its plain-Python source.

Detected time = the sample at which the port shows the event (one period after the frame that
decided it), as in ``fesdiagram replay``'s table. Figures measured with ``benchmarks/events.py``.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from fesdiagram.analysis.events import (
    EVENT_MATCH_S,
    accuracy,
    evaluated,
    match_times,
    moving_forward_before,
)
from fesdiagram.studies.event_validation import (
    ANNOTATED_RECORDINGS,
    FITTED,
    cross_validate,
    detected_times,
    event_fit,
    load_walk,
    plate_checks,
    walk_accuracy,
)
from systems.channels import CONTROL_PERIOD_S
from systems.gait_codes import Phase
from systems.gait_events_step import NUM_OUTPUTS, STATE_SIZE, V_WALK, events_step
from systems.gait_phase import GaitPhaseEstimator, GaitPhaseParams, detect_adaptive
from systems.markers import LEGS, MARKER_PORT_SIZE, NUM_MARKERS, marker_slice
from systems.mocap import read_c3d
from tests.interpreted import interpreted_results
from tests.systems.test_gait_phase import kernel_frames

DT = CONTROL_PERIOD_S
KINDS = (("heel_strike", 3), ("toe_off", 2))
LOCK_ON_S = 0.3  # recorded events in the first 0.3 s are lock-on (benchmarks/events.py)


# -- real recordings ------------------------------------------------------------------------------
#
# Every recording in tests/data with reference events (fesdiagram/studies/event_validation.py lists
# them; each one's events and their source in its PROVENANCE.md): nine with annotated events, and
# three without any (c3d.org's Walking_Hybrid at 240 Hz, OpenSim's walking2 and walking5 at 250 Hz,
# one subject), whose force plates give them (systems/mocap/force_plates.py). How each file's
# annotations sit against its plates is asserted in tests/systems/mocap/test_force_plates.py: most
# are the plates' own crossings (within 8 ms); PlugInC3D's come 5-22 ms after them, Qualisys'
# toe-offs 12 and 23 ms, gait-pig-nz's 6 and 16 ms, and sub_labels' plates lead its markers (its
# marks sit 42-62 ms after the plate events, at every plate loading the loading foot still swings
# forward at +0.7 to +1.4 v relative to the pelvis), except the left strike at 1.041 s, which sits
# on plate 2's loading (left out, below).
# Events inside a marker gap (gait-pig: LFS 2.48 s and RFO 2.60 s, the toe and pelvis markers are
# NaN there, the subject leaves the volume) cannot be observed and are left out. Three annotations
# are left out as wrong, each with its evidence (AnnotatedRecording.why, asserted below).

RECORDINGS = {spec.file: spec for spec in ANNOTATED_RECORDINGS}


@pytest.fixture(scope="module")
def cross_validation(real_data: Path):
    """The leave-one-recording-out fit (about 5 s): (all-in values, {file: Validation})."""
    all_in, validations = cross_validate(real_data)
    return all_in, {v.walk.spec.file: v for v in validations}


def test_shipped_defaults_are_the_all_in_fit(cross_validation) -> None:
    # the detector ships what the fit chooses on all twelve recordings (the three with plate
    # events change no choice of the nine annotated ones); every fitted value is also
    # cross-validated (next test)
    all_in, _ = cross_validation
    defaults = GaitPhaseParams()
    assert all_in == {p.name: getattr(defaults, p.name) for p in FITTED}


# Where the cross-validated accuracy misses the target (measured with benchmarks/events.py
# --cross-validate; docs/blocks/gait_phase.md, "Cross-validated accuracy", gives the evidence):
# share within the window at least, |bias| at most, worst error at most [s].
KNOWN_MISSES: dict[tuple[str, str], tuple[float, float, float]] = {
    # on the other eleven recordings a toe-off threshold of -0.25 v with push-off gain 1.0 ties
    # with -0.2 v and 1.5 (the two coincide for a push-off excess of 0.1 v), and the tie goes to
    # the grids' middles: its left toe, with an excess of 0.25 v, then shows 30-33 ms late
    # (and the lift test at 0.3 v: 0.0005 less loss than 0.25 v over the other eleven, a near
    # tie the RMS term decides)
    ("PlugInC3D.c3d", "toe_off"): (0.33, 0.022, 0.034),
    # PP2 (a toe marker, no heel) slows down early: strikes shown 8-38 ms before the marks, on
    # both legs, the plate-checked ones too (fitted without it the toe-only threshold is +0.1 v)
    ("Vicon_analysis.c3d", "heel_strike"): (0.33, 0.022, 0.039),
    # a child's fast walk: at the plates' foot offs its toe marker still moves back at 0.3-0.6 v
    # and has not risen (0-5 mm): toe-offs shown 13-28 ms late
    ("2198928.c3d", "toe_off"): (0.33, 0.023, 0.029),
    # right strikes 12 and 23 ms early, left ones 1-8 ms late: the legs differ
    ("gait-pig-nz.c3d", "heel_strike"): (0.75, 0.007, 0.024),
    # fitted without it the lift threshold is 0.3 v: toe-offs 10-13 ms late (bias +12 ms)
    ("gait-pig-nz.c3d", "toe_off"): (1.0, 0.013, 0.014),
    # annotations off the markers by tens of ms (its plates lead its markers, above): strikes
    # 10-27 ms late, toe-offs 7-27 ms early
    ("sub_labels.c3d", "heel_strike"): (0.66, 0.017, 0.028),
    ("sub_labels.c3d", "toe_off"): (0.75, 0.015, 0.028),
}


NO_REFERENCE: set[tuple[str, str]] = {
    # both plate strikes land off the plates (heel 165 and 35 mm behind them): no strike to
    # score (tests/systems/mocap/test_force_plates.py)
    ("walking2.c3d", "heel_strike"),
}


@pytest.mark.parametrize("name", list(RECORDINGS))
@pytest.mark.parametrize("kind", ["heel_strike", "toe_off"])
def test_recording_events_at_the_target_cross_validated(
    cross_validation, name: str, kind: str
) -> None:
    # the issue's item 2 with the fitted parameters chosen WITHOUT this recording: >= 95 % of
    # events within the window (20 ms; 1.5 frames below 75 Hz) where there are heel markers,
    # >= 90 % with toe (and ankle) markers only, bias within +-10 ms, no missed or extra event
    # after lock-on. Measured: 7 of the 8 (recording, kind) cases of the annotated recordings
    # with heel markers meet it, 4 of the 10 of the toe-only ones (KNOWN_MISSES: the rest, and
    # why), and the 5 of the force-plate recordings with references (2-4 events each).
    v = cross_validation[1][name]
    a = v.held_out_accuracy[kind]
    if (name, kind) in NO_REFERENCE:
        assert not v.referenced()[kind] and a.extra == 0, (name, kind, a)
        return
    assert a.count >= 1, (name, kind, a)
    if (name, kind) not in KNOWN_MISSES:
        assert v.meets_target()[kind], (name, kind, a, v.held_out)
        return
    share, bias, worst = KNOWN_MISSES[(name, kind)]
    assert (a.missed, a.extra) == (0, 0), (name, kind, a)
    assert a.within[1] >= share - 1e-9 and abs(a.bias_s) <= bias + 1e-6, (name, kind, a)
    assert a.worst_s <= worst + 1e-6, (name, kind, a)


def test_against_the_force_plates(cross_validation, real_data: Path) -> None:
    # the held-out fits scored on each file's force-plate events (benchmarks/events.py
    # --cross-validate, second table): every file has plates; where its marks are the plates'
    # own crossings the detector holds against the plates too (gait-pig, Walking_Hybrid: every
    # event within the window, bias within 10 ms), and where a file's marks were set after
    # its plates (PlugInC3D, 5-22 ms) the detector, fitted to marks, is late against the
    # plates by about as much (measured +20.6 and +20.1 ms)
    checks = {c.walk.spec.file: c for c in plate_checks(real_data, cross_validation[1].values())}
    assert len(checks) == 12
    # the three force-plate recordings have no annotations to set against their plates
    assert [n for n, c in checks.items() if not c.annotated] == [
        "Walking_Hybrid_1_1.c3d", "walking2.c3d", "walking5.c3d"]
    for name in ("gait-pig.c3d", "Walking_Hybrid_1_1.c3d"):
        for kind, a in checks[name].accuracy.items():
            assert a.count >= 2 and a.within[1] == 1.0 and abs(a.bias_s) <= 0.010, (name, kind, a)
    for kind, a in checks["PlugInC3D.c3d"].accuracy.items():
        assert 0.015 <= a.bias_s <= 0.025, (kind, a)
    marks = [(leg, kind, plate, near) for leg, kind, plate, near in
             checks["PlugInC3D.c3d"].agreement if near is not None]
    assert len(marks) == 4 and all(0.004 <= near - plate <= 0.023 for *_, plate, near in marks)


def test_the_fit_of_a_fold_never_sees_its_recording(real_data: Path) -> None:
    # leave-one-out: the held-out fit of a recording is the fit on the other recordings alone,
    # so it does not change when that recording's own events are replaced by nonsense (every
    # annotation moved by 70 ms), while the all-in fit may
    specs = [RECORDINGS[f] for f in ("Qualisys.c3d", "test_small.c3d", "walk.c3d")]
    walks = [load_walk(s, real_data) for s in specs]
    shifted = [
        walks[0],
        walks[1],
        replace(walks[2], references={
            k: (t + 0.07, skip) for k, (t, skip) in walks[2].references.items()
        }),
    ]
    keep = [True, True, False]
    assert event_fit(walks).best(keep) == event_fit(shifted).best(keep)
    assert event_fit(shifted).best([True] * 3) != event_fit(shifted).best(keep)


def test_foot_moving_forward_at_a_marked_strike_shows_it_wrong(real_data: Path) -> None:
    # At a heel strike the foot has nearly stopped in the lab: it moves back relative to the
    # pelvis (measured at the other marked strikes of the nine files: 0.07-1.4 v back; the
    # slowest, sub_labels R 1.883 s at 0.07 v, is kept). The one rule applied to every marked
    # strike finds exactly the two left out as wrong:
    # sub_labels L 1.041 s (toe at +0.7 v: still swinging; the mark sits on force plate 2's
    # loading, and this file's plates lead its markers) and Vicon_analysis R 5.600 s (toe at
    # +2.6 v, mid-swing; the right leg's markers end 40 ms later).
    flagged = {}
    for spec in ANNOTATED_RECORDINGS:
        raw = read_c3d(spec.path(real_data))
        for leg in LEGS:
            for time_s, speed in strike_foot_speeds(raw, leg):
                if speed > 0.0:
                    flagged[(spec.file, leg, round(time_s, 3))] = speed
                else:
                    assert -1.5 < speed < -0.05, (spec.file, leg, time_s, speed)
    assert set(flagged) == {("sub_labels.c3d", "left", 1.041), ("Vicon_analysis.c3d", "right", 5.6)}
    assert flagged[("sub_labels.c3d", "left", 1.041)] > 0.5
    assert flagged[("Vicon_analysis.c3d", "right", 5.6)] > 2.0
    listed = {(s.file, key.split("/")[0], round(t, 3)) for s in ANNOTATED_RECORDINGS
              for key, times in s.wrong.items() if key.endswith("heel_strike") for t in times}
    assert listed == set(flagged)


def strike_foot_speeds(raw, leg: str) -> list[tuple[float, float]]:
    """Per marked heel strike of ``leg`` in ``raw`` (a MarkerRecording at its own rate): the
    fastest forward velocity of the leg's PP2 and HEEL relative to the pelvis there, as a
    fraction of the walking speed (centred difference at the recording's rate; the walking
    speed is the mean backward speed of the stance toe, as the detector learns it)."""
    prefix = "L" if leg == "left" else "R"
    m, dt = raw.markers, 1.0 / raw.rate_hz
    pelvis = 0.5 * (m[:, marker_slice("LASI").start] + m[:, marker_slice("RASI").start])
    vel = {n: np.gradient(m[:, marker_slice(prefix + n).start] - pelvis, dt)
           for n in ("PP2", "HEEL")}
    back = -vel["PP2"][np.isfinite(vel["PP2"])]
    v = np.mean(back[back > 0.5 * np.median(back[back > 0])])
    out = []
    for time_s in raw.events[leg].heel_strike:
        speeds = [np.interp(time_s, raw.t, vel[n]) for n in vel if np.isfinite(vel[n]).any()]
        if np.isfinite(speeds).any():
            out.append((time_s, float(np.nanmax(speeds)) / v))
    return out


def test_the_ankle_marker_times_no_strike_the_toe_does_not(real_data: Path) -> None:
    # Why the heel-strike rule does not read the lateral-malleolus marker where the heel is
    # missing (docs/blocks/gait_phase.md, "What the ankle markers tell"):
    # (a) at the marked strikes of the nine recordings (and 10 and 20 ms before each), the
    # ankle moves relative to the pelvis as PP2 does: the two forward velocities differ by
    # 0.04 v (median), 0.11 v (90 %), at most 0.26 v (PlugInC3D, 60 Hz), about one grid step
    # of the fitted fractions (0.1 v, 4 ms): a threshold on the ankle fires when PP2's does
    # (tried: the ankle in PP2's place, fitted the same way, meets the target in the same 2 of
    # the 5 toe-only strike cases)
    diffs = []
    for spec in ANNOTATED_RECORDINGS:
        raw = read_c3d(spec.path(real_data))
        m, dt = raw.markers, 1.0 / raw.rate_hz
        pelvis = 0.5 * (m[:, marker_slice("LASI").start] + m[:, marker_slice("RASI").start])
        for leg in LEGS:
            p = "L" if leg == "left" else "R"
            vel = {n: np.gradient(m[:, marker_slice(p + n).start] - pelvis, dt)
                   for n in ("PP2", "ANK")}
            back = -vel["PP2"][np.isfinite(vel["PP2"])]
            v = np.mean(back[back > 0.5 * np.median(back[back > 0])])
            wrong = spec.wrong.get(f"{leg}/heel_strike", ())
            for time_s in raw.events[leg].heel_strike:
                if time_s < LOCK_ON_S or any(abs(time_s - w) < 1e-3 for w in wrong):
                    continue
                for before in (0.0, 0.01, 0.02):
                    a, b = (np.interp(time_s - before, raw.t, vel[n]) for n in ("ANK", "PP2"))
                    if np.isfinite(a) and np.isfinite(b):
                        diffs.append(abs(a - b) / v)
    assert len(diffs) >= 100
    assert np.median(diffs) < 0.06 and np.percentile(diffs, 90) < 0.15 and max(diffs) < 0.3
    # (b) nor does the foot's rotation about the ankle time the contact: a child lands on its
    # forefoot (2198928, left strike 1.083 s, plate-checked): the ankle-to-PP2 line is pitched
    # 15 deg toe down (25-40 deg in the 50 ms before) and still turns toe up at over 200 deg/s
    # when the plate loads (the other strikes of the file land toe up, 3-11 deg), so a
    # rule waiting for the toe-down turn of a heel contact (tried, fitted as above: the fit
    # turns it off, held out it shows this walk's strikes up to 117 ms late) cannot place it
    rec = read_c3d(RECORDINGS["2198928.c3d"].path(real_data)).resampled(DT)
    k = int(round(1.083 / DT))
    d = rec.markers[:, marker_slice("LPP2")] - rec.markers[:, marker_slice("LANK")]
    pitch = np.degrees(np.arctan2(d[:, 2], d[:, 0]))
    assert -20.0 < pitch[k] < -10.0 and pitch[k - 5] < -25.0, pitch[k - 5 : k + 1]
    rate = np.diff(pitch[k - 2 : k + 3]) / DT
    assert (rate > 200.0).all(), rate


def test_wrong_annotation_is_shown_from_the_kinematics(real_data: Path) -> None:
    # PlugInC3D R foot off 1.917 s, left out of the figures above. At the marked time the toe
    # marker is already 38 mm above its lowest point of the stance before (the toe has risen),
    # against 13-27 mm at the file's three other marked foot offs; force plate 1 unloads at
    # 1.896 s, 21 ms before the mark (its analog FZ1 below 20 N; read with ezc3d). The detector
    # shows this toe-off within the 60 Hz window of the plate's foot off.
    rec = read_c3d(RECORDINGS["PlugInC3D.c3d"].path(real_data)).resampled(DT)
    rise = {}
    for leg in LEGS:
        z = rec.markers[:, marker_slice(("L" if leg == "left" else "R") + "PP2").start + 2]
        for time_s in rec.events[leg].toe_off:
            k = int(round(time_s / DT))
            rise[(leg, round(time_s, 3))] = z[k] - np.nanmin(z[k - 30 : k])
    wrong = rise.pop(("right", 1.917))
    assert wrong > 0.035 and wrong > max(rise.values()) + 0.010, (wrong, rise)
    det = detected_times(rec.markers, "right", GaitPhaseParams())["toe_off"]
    nearest = det[np.argmin(np.abs(det - 1.917))]
    assert abs(nearest - 1.896) <= 0.025  # within the 60 Hz window of the plate's foot off


def test_adaptive_beats_the_paper_method_on_toe_off(real_data: Path) -> None:
    # the paper's fixed +0.15 m/s threshold shows toe-off 30-40 ms late on the gaitalytics walk
    # (measured +32 ms mean); the adaptive default within 10 ms
    rec = read_c3d(RECORDINGS["test_small.c3d"].path(real_data)).resampled(DT)
    errors = {}
    for method in ("pp2_velocity", "adaptive_velocity"):
        ms = []
        for leg in LEGS:
            det = detected_times(rec.markers, leg, GaitPhaseParams(method=method))
            m = match_times(det["toe_off"], np.array(rec.events[leg].toe_off))
            ms.append(evaluated(m, lock_on_s=1.0))
        errors[method] = accuracy(ms).bias_s
    assert errors["pp2_velocity"] > 0.025
    assert abs(errors["adaptive_velocity"]) <= 0.010


def test_events_hold_at_any_capture_rate(real_data: Path) -> None:
    # The replay resamples every recording to the 10 ms control period; the events must not
    # depend on the rate it was captured at. The same walks kept at every 2nd / 4th frame (120 ->
    # 60 Hz, 200 -> 100 -> 50 Hz, 100 -> 50 Hz) give the same events: measured, each within 10 ms
    # of the full-rate detection (one 100 Hz sample either way) and 0-5.7 ms later on average
    # (Qualisys at 50 Hz the most: a quarter of the source frames left).
    for file, steps in (("Qualisys.c3d", (2, 4)), ("Vicon_analysis.c3d", (2,)),
                        ("test_small.c3d", (2,))):
        raw = read_c3d(RECORDINGS[file].path(real_data))
        full = {leg: detected_times(raw.resampled(DT).markers, leg, GaitPhaseParams())
                for leg in LEGS}
        for step in steps:
            low = replace(raw, t=raw.t[::step], markers=raw.markers[::step],
                          rate_hz=raw.rate_hz / step).resampled(DT)
            shifts = []
            for leg in LEGS:
                det = detected_times(low.markers, leg, GaitPhaseParams())
                for kind, _ in KINDS:
                    assert len(det[kind]) == len(full[leg][kind]), (file, step, leg, kind)
                    shifts += list(det[kind] - full[leg][kind])
            assert np.max(np.abs(shifts)) <= 0.010 + 1e-9, (file, step, shifts)
            assert abs(np.mean(shifts)) <= 0.006, (file, step, shifts)


def test_walking_direction_does_not_matter() -> None:
    # the same walk along -X (sign -1) and along lab Y (axis 1) gives the same rows as along +X
    frames = events_kernel_frames(7, 1500)
    base = GaitPhaseEstimator("right").detect(frames)
    mirrored = frames.reshape(-1, NUM_MARKERS, 3) * [-1.0, -1.0, 1.0]  # a half turn about Z
    got = GaitPhaseEstimator("right", GaitPhaseParams(sign=-1)).detect(
        mirrored.reshape(-1, MARKER_PORT_SIZE)
    )
    np.testing.assert_array_equal(got, base)
    turned = frames.reshape(-1, NUM_MARKERS, 3)[:, :, [1, 0, 2]]  # walking along +Y
    got = GaitPhaseEstimator("right", GaitPhaseParams(axis=1)).detect(
        turned.reshape(-1, MARKER_PORT_SIZE)
    )
    np.testing.assert_array_equal(got, base)


# -- gaps and causality ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def gaitalytics(real_data: Path) -> np.ndarray:
    return read_c3d(RECORDINGS["test_small.c3d"].path(real_data)).resampled(DT).markers


def test_no_event_inside_a_marker_gap_and_the_phase_is_held(gaitalytics: np.ndarray) -> None:
    base = GaitPhaseEstimator("right").detect(gaitalytics)
    for col in (2, 3):  # a gap over each detected toe-off, then over each heel strike
        for k in np.flatnonzero(base[:, col] > 0)[1:]:
            frames = gaitalytics.copy()
            gap = slice(k - 8, k + 8)  # 160 ms of missing right PP2, the event in the middle
            frames[gap, marker_slice("RPP2")] = np.nan
            rows = GaitPhaseEstimator("right").detect(frames)
            # nothing is emitted during the gap and the phase holds its value from before it
            assert not rows[gap, 2:5].any(), (col, k)
            assert (rows[gap, 0] == rows[gap.start - 1, 0]).all(), (col, k)
            # before the gap nothing changed
            np.testing.assert_array_equal(rows[: gap.start], base[: gap.start])
            # the missed event is caught up at most once, right after the gap (the velocity
            # spans the gap), and nothing else is invented: same number of events of each kind
            for c in (2, 3):
                assert rows[:, c].sum() == base[:, c].sum(), (col, k, c)


def test_appending_future_frames_never_changes_an_emitted_event(gaitalytics: np.ndarray) -> None:
    full = GaitPhaseEstimator("left").detect(gaitalytics)
    rng = np.random.default_rng(3)
    for n in sorted(rng.integers(20, len(gaitalytics), 12)):
        prefix = GaitPhaseEstimator("left").detect(gaitalytics[:n])
        # the outputs up to n depend on frames up to n only (no look-ahead)
        np.testing.assert_array_equal(prefix, full[:n], str(n))
        # and on other futures: the frames after n replaced by noise or NaN
        other = gaitalytics.copy()
        other[n:] = rng.normal(0.0, 1.0, other[n:].shape)
        np.testing.assert_array_equal(GaitPhaseEstimator("left").detect(other)[:n], full[:n])


# -- the simulated walker -------------------------------------------------------------------------


def walker_run(speed: float, slope: float, seconds: float, seed: int = 1):
    """(markers (N, MARKER_PORT_SIZE), true_events (N, 6)) of P01 unstimulated, one row per
    period."""
    from systems.plant import Treadmill, load_participant, record_unstimulated_walk

    return record_unstimulated_walk(
        load_participant("P01"), Treadmill(speed, slope), seconds, seed=seed
    )


def replayed_stance_run(speed: float, slope: float, seconds: float, seed: int = 1):
    """:func:`walker_run` of the walker before issue 23: P01 with its stance replayed from the
    reference (``stance.belt_contact`` 0) and the per-stride perturbation SDs of then."""
    import dataclasses

    from systems.plant import Treadmill, load_participant, record_unstimulated_walk
    from systems.plant.participant import StanceParams

    p01 = load_participant("P01")
    old = p01.replace(stance=StanceParams(belt_contact=0.0), variability=dataclasses.replace(
        p01.variability, hip_sd_deg=1.2, ankle_sd_deg=0.8))
    return record_unstimulated_walk(old, Treadmill(speed, slope), seconds, seed=seed)


def walker_dragged(markers: np.ndarray, events: np.ndarray, leg: str) -> tuple[float, ...]:
    """True toe-offs [s] the walker declared after PP2 had moved forward relative to the pelvis
    on each of the 3 samples before (test_walker_true_toe_off_can_lag_the_shoe's evidence)."""
    j = LEGS.index(leg)
    prefix = "L" if leg == "left" else "R"
    pelvis = 0.5 * (markers[:, marker_slice("LASI").start] + markers[:, marker_slice("RASI").start])
    toe = markers[:, marker_slice(prefix + "PP2").start] - pelvis
    t = np.arange(len(markers)) * DT
    return moving_forward_before(toe, t[events[:, 3 * j + 1] > 0.5], DT, 3)


def walker_matches(markers, events, params=GaitPhaseParams(), start_s: float = 0.0):  # noqa: B008
    """Per kind, each leg's matched events against the walker's true events, from each leg's
    first detected heel strike (lock-on, as for the recordings) or ``start_s``, dragged
    toe-offs left out."""
    t = np.arange(len(markers)) * DT
    out = {}
    for kind, _ in KINDS:
        ms = []
        for j, leg in enumerate(LEGS):
            all_det = detected_times(markers, leg, params)
            lock_on = max(LOCK_ON_S, start_s, all_det["heel_strike"][0] - EVENT_MATCH_S)
            true = t[events[:, 3 * j + (0 if kind == "heel_strike" else 1)] > 0.5]
            skip = walker_dragged(markers, events, leg) if kind == "toe_off" else ()
            m = match_times(all_det[kind], true)
            ms.append(evaluated(m, lock_on_s=lock_on, excluded_s=skip))
        out[kind] = ms
    return out


def walker_accuracy(markers, events, params=GaitPhaseParams(), start_s: float = 0.0):  # noqa: B008
    """Accuracy per kind against the walker's true events (:func:`walker_matches`)."""
    return {kind: accuracy(ms) for kind, ms in
            walker_matches(markers, events, params, start_s).items()}


@pytest.fixture(scope="module")
def walker_runs() -> dict[tuple[float, float], tuple[np.ndarray, np.ndarray]]:
    return {(v, s): walker_run(v, s, 8.0) for v in (0.7, 1.2) for s in (-5.0, 0.0, 5.0)}


def _tested_stack() -> bool:
    from importlib.metadata import version

    return version("drake") == "1.51.1"


# The walker's toe-off figures sit near the issue's bound (40 s per condition: 95-98 % within
# 20 ms, benchmarks/events.py), and a walk is chaotic in its last bits: on Drake 1.58 / numpy 2.5
# (Python 3.12, supported but not the tested stack) the same 8 s walks give 53 of 57 toe-offs
# within 20 ms (93 %) and a +10.9 ms toe-off bias at 1.2 m/s +5 deg. There the bounds are 90 %
# and +-12 ms; on the tested stack (Drake 1.51.1, what the README's commands install on
# Python 3.11) they are the issue's.
POOLED_SHARE = 0.95 if _tested_stack() else 0.90
BIAS_BOUND_S = 0.010 if _tested_stack() else 0.012


@pytest.mark.parametrize("speed", [0.7, 1.2])
@pytest.mark.parametrize("slope", [-5.0, 0.0, 5.0])
def test_walker_events_against_its_true_events(walker_runs, speed: float, slope: float) -> None:
    a = walker_accuracy(*walker_runs[(speed, slope)])
    # every true event after lock-on found once, none invented (the toe-off's heel-off gate is
    # what keeps the walker's mid-stance slow-down at 0.7 m/s from passing for a toe-off)
    for kind, _ in KINDS:
        x = a[kind]
        assert x.count >= 6 and (x.missed, x.extra) == (0, 0), (speed, slope, kind, x)
        # An 8 s run has 7-8 events of a kind per condition, so one event is 12-14 %: per
        # condition at most one event is off by more than 20 ms, none by more than 30 ms, and
        # the bias is within +-10 ms. The issue's ">= 95 % within 20 ms" is asserted over the
        # six conditions together (next test), and over 40 s per condition by
        # benchmarks/events.py. Measured on Drake 1.51.1 / numpy 2.4: 11 of the 12 (condition,
        # kind) cases have every event within 20 ms; the one that does not is the toe-off at
        # 0.7 m/s +5 deg (7 of 8: in a few strides the belt turns the foot up by up to 11 deg in
        # the tick before the walker's lift-off, walker_kernel._contact, a step in the shoe's
        # pose that the threshold crossing and the lift-off straddle differently). On Drake
        # 1.58 / numpy 2.5 the last-bit differences of that stack move which case it is (the
        # toe-off at 0.7 m/s -5 deg, 7 of 8).
        assert x.share_within_20ms >= 0.85, (speed, slope, kind, x)
        assert x.worst_s <= 0.030 + 1e-6, (speed, slope, kind, x)
        # Issue 23 holds the walker's stance foot to the belt: its true toe-off is the toe's
        # lift (or its being pulled forward), and the detector's toe-off, tuned on the
        # walker whose stance foot drifted, comes 10-12 ms after it at 1.2 m/s (+11.7 ms at
        # +5 deg): per condition +-12 ms; the issue's +-10 ms over the conditions together
        # (next test) holds.
        assert abs(x.bias_s) <= 0.012 + 1e-6, (speed, slope, kind, x)


def test_walker_events_meet_the_issue_figures_over_all_conditions(walker_runs) -> None:
    # the issue's item 2 on the walker, each kind over the six conditions' events together
    # (about 50 per kind): >= 95 % within 20 ms and the bias within +-10 ms; measured on the
    # tested stack: one toe-off 30 ms early, every heel strike within 20 ms (see the test above)
    pooled = {kind: [] for kind, _ in KINDS}
    for run in walker_runs.values():
        for kind, ms in walker_matches(*run).items():
            pooled[kind] += ms
    for kind, ms in pooled.items():
        x = accuracy(ms)
        assert x.count >= 40 and (x.missed, x.extra) == (0, 0), (kind, x)
        assert x.share_within_20ms >= POOLED_SHARE, (kind, x)
        assert abs(x.bias_s) <= BIAS_BOUND_S + 1e-6, (kind, x)


def heel_retraction_ms(markers: np.ndarray, times_s, dt: float, leg: str) -> list[float]:
    """For each heel strike at ``times_s``: how long before it [ms] the HEEL marker stopped
    moving forward relative to the mid-ASIS, along the walking direction (last zero crossing
    of its velocity, linearly interpolated; None where it moves back for over 200 ms)."""
    pelvis = 0.5 * (markers[:, marker_slice("LASI")] + markers[:, marker_slice("RASI")])
    moving = np.gradient(pelvis, dt, axis=0)
    axis = int(np.nanargmax(np.nanmean(np.abs(moving[:, :2]), axis=0)))
    direction = np.sign(np.nanmedian(moving[:, axis]))
    if not abs(np.nanmedian(moving[:, axis])) > 0.2:
        direction = 1.0  # treadmill: the walker faces +X, its pelvis held still
    heel = markers[:, marker_slice(("L" if leg == "left" else "R") + "HEEL")][:, axis]
    v = np.gradient((heel - pelvis[:, axis]) * direction, dt)
    out = []
    for t in times_s:
        k = j = int(round(t / dt))
        while j > 0 and v[j] < 0.0:
            j -= 1
        if k - j <= round(0.2 / dt) and not np.isnan(v[j]):
            out.append(1000.0 * (t - (j + v[j] / (v[j] - v[j + 1])) * dt))
    return out


def test_walker_heel_stops_forward_when_real_heels_do(real_data: Path, walker_runs) -> None:
    # Terminal swing: a person's heel stops moving forward relative to the pelvis a few tens of
    # ms before heel strike, then moves back with the belt. The swing fit holds the walker to
    # this (swing_calibration.HEEL_RETRACTION_S); unheld, the Schwartz 2008 slow-speed curves
    # stopped it 55-76 ms before heel strike at 0.7 m/s and the detector's heel strikes came
    # 17-37 ms early there.
    real = []
    for name in ("Qualisys.c3d", "test_small.c3d", "walk.c3d", "PlugInC3D.c3d"):  # with HEEL
        raw = read_c3d(RECORDINGS[name].path(real_data))
        for leg in LEGS:
            hs = raw.events[leg].heel_strike
            real += heel_retraction_ms(raw.markers, hs, 1.0 / raw.rate_hz, leg)
    # 18 strikes, measured median 36 ms, IQR 31-42 ms
    assert len(real) == 18 and 30.0 < np.median(real) < 42.0, real
    for (speed, slope), (markers, events) in walker_runs.items():
        ours = []
        for j, leg in enumerate(LEGS):
            hs = np.flatnonzero(events[:, 3 * j] > 0.5)[2:] * DT  # after the first stride
            ours += heel_retraction_ms(markers, hs, DT, leg)
        # within 11 ms of the people's median in every condition (measured 27-42 ms; 25-46 ms
        # with issue 23's stance on the belt and its cadence, 1-5.5 % slower)
        assert abs(np.median(ours) - np.median(real)) <= 11.0, (speed, slope, np.median(ours))


def test_walker_true_toe_off_never_lags_the_shoe(walker_runs) -> None:
    # The walker's true toe-off is the first tick its rigid toe clears the belt plane, or
    # (issue 23) the first tick its toe is pulled forward while the belt carries it back;
    # until then the toe part counts as on the belt, bent about the MTP hinge. Before issue 23,
    # in a few strides the shoe swung forward while the toe part was still "on the belt": PP2
    # moved forward relative to the pelvis (held at X = 0) 17-55 mm before the true toe-off
    # (5 of 72 in these runs), and walker_accuracy leaves such toe-offs out. Now none does.
    dragged = 0
    for (speed, _slope), (markers, events) in walker_runs.items():
        pelvis = 0.5 * (markers[:, marker_slice("LASI").start]
                        + markers[:, marker_slice("RASI").start])
        for leg in LEGS:
            toe = markers[:, marker_slice(("L" if leg == "left" else "R") + "PP2").start] - pelvis
            for time_s in walker_dragged(markers, events, leg):
                k = int(round(time_s / DT))
                ahead = toe[k - 1] - toe[k - 4]  # forward over the 3 samples before
                # measured 17-55 mm forward of the pelvis, so 40-90 mm along the belt the toe
                # part is said to stand on: far beyond the 0.5 mm marker noise
                assert ahead > 0.010, (speed, leg, time_s, ahead)
                dragged += 1
    total = sum(int(e[:, [1, 4]].sum()) for _, e in walker_runs.values())
    assert total >= 60 and dragged == 0, (dragged, total)


def walker_hinge_velocity(speed: float, slope: float, seconds: float):
    """(per leg the MTP hinge's velocity relative to the hip [m/s], per leg the true toe-off
    ticks) of P01 unstimulated, stepped by the walker's core: the hinge (the toe part's joint
    with the rear of the shoe, on the belt until the true toe-off) from the state's joint
    angles, as the tick places it (walker_kernel._toe_slides)."""
    from systems.plant import Treadmill, load_participant, make_walker_core
    from systems.plant import walker_kernel as kernel

    core = make_walker_core(load_participant("P01"), Treadmill(speed, slope), seed=1)
    fp = core.kernel_args[0]
    x = core.initial_state()
    stim = np.zeros(8)
    stim[4:] = 25.0
    states = []
    for _ in range(round(seconds / DT)):  # row k: the state at t = k * DT (row 0 the initial)
        states.append(np.array(x))
        core.step(x, stim)
    s = np.array(states)
    velocity, toe_offs = [], []
    for leg in (0, 1):
        ko = kernel.I_KIN + 15 * leg
        thigh, knee = s[:, ko], s[:, ko + 1]
        pitch = thigh - knee + s[:, ko + 2] + s[:, kernel.I_E + 2 * leg]
        mx, mz = fp[kernel.F_MTP + 2 * leg], fp[kernel.F_MTP + 2 * leg + 1]
        hinge = (fp[kernel.F_LT] * np.sin(thigh) + fp[kernel.F_LS] * np.sin(thigh - knee)
                 + mx * np.cos(pitch) - mz * np.sin(pitch))
        velocity.append(np.r_[np.nan, np.diff(hinge)] / DT)  # backward, as the detector's
        toe_offs.append(np.flatnonzero(s[:, kernel.O_EVENTS + 3 * leg + 1] > 0.5))
    return velocity, toe_offs


@pytest.mark.parametrize("speed", [0.7, 1.2])
def test_walker_toe_slides_back_over_the_belt_before_it_leaves(speed: float) -> None:
    # Why the detector's toe-off comes about 10 ms after the walker's true one at 1.2 m/s
    # (test_walker_events_against_its_true_events: +-12 ms per condition): the toe-off
    # threshold never goes below -v (toe_off_min_fraction: a toe moving back relative to the
    # pelvis faster than the floor is still on it, rolling over the toes), and the walker's toe
    # does move back faster than its belt while on it. After the stance hold ends (the
    # opposite heel strike) the reference's joint angles drive the trailing foot, and its MTP
    # hinge, on the belt until the true toe-off, slides back over the belt: relative to the
    # hip (the pelvis is held at X = 0) at up to 1.7-2.3 v, for 100-130 ms of the last 150 ms
    # before the lift-off (40 s per condition, benchmarks/events.py's walks), until 20-30 ms
    # before it (median). The detector's two confirmation samples and the step until the port
    # shows the event then put it at the lift or 10-20 ms after it. A toe on a belt cannot
    # move back faster than the belt: this is the walker's pre-swing, reported to its owners
    # (docs/plant.md), not the detector's threshold, which is not fitted on it.
    velocity, toe_offs = walker_hinge_velocity(speed, 0.0, 8.0)
    sliding, last_below = [], []
    for v, ticks in zip(velocity, toe_offs, strict=True):
        for k in ticks[1:]:
            before = v[k - 15 : k] / speed  # the 150 ms before the lift, in units of v
            sliding.append(int((before < -1.05).sum()))
            last_below.append(int(np.flatnonzero(before < -1.0)[-1]) - 15)
    assert len(sliding) >= 8
    # faster back than the belt on 10-13 of those 15 samples, in every stride (measured)
    assert min(sliding) >= 10, sliding
    # its last sample below -v 10-60 ms before the lift, median 25-30 ms (8 s runs): the
    # first sample above it, the confirming one and the step until the port shows it put the
    # earliest possible toe-off of a detector floored at -v at about the lift or after it
    assert np.median(last_below) >= -3, last_below


def test_walker_true_heel_strike_is_above_the_belt(walker_runs) -> None:
    # The walker's true heel strike is its gait clock's phase 0, not a contact: the pelvis
    # height is set by the stance foot needing the highest hip, so the new stance heel may still
    # be in the air. At each true heel strike the HEEL marker is above the lowest height it
    # reaches in the next 150 ms by (measured, 8 s runs) 0-23 mm, median 8 mm.
    pooled = []
    for (speed, slope), (markers, events) in walker_runs.items():
        above = []
        for j, leg in enumerate(LEGS):
            z = markers[:, marker_slice(("L" if leg == "left" else "R") + "HEEL").start + 2]
            for k in np.flatnonzero(events[:, 3 * j] > 0.5):
                if 50 <= k < len(z) - 15:
                    above.append(z[k] - np.nanmin(z[k : k + 15]))
        # per condition (measured median 3 mm downhill, 7-10 mm level and uphill; with issue
        # 23's stance on the belt 1.3 mm downhill, 2.5-7.3 mm level and uphill)
        assert np.median(above) > 0.001, (speed, slope, above)
        pooled += above
    # pooled: measured median 8 mm, up to 23 mm (with issue 23: 3.9 mm, up to 17 mm)
    assert np.median(pooled) > 0.003 and max(pooled) > 0.012, pooled


def test_toe_off_lead_declares_swing_earlier_by_about_the_lead(walker_runs) -> None:
    markers, events = walker_runs[(1.2, 0.0)]
    # from 3 s on: the first strides after lock-on teach the stance duration the lead uses
    base = walker_accuracy(markers, events, start_s=3.0)
    shifts = {}
    for lead in (0.05, 0.1):
        led = walker_accuracy(markers, events, GaitPhaseParams(toe_off_lead_s=lead), start_s=3.0)
        # one toe-off per cycle still, heel strikes untouched
        assert (led["toe_off"].missed, led["toe_off"].extra) == (0, 0), lead
        assert led["heel_strike"] == base["heel_strike"], lead
        shifts[lead] = base["toe_off"].bias_s - led["toe_off"].bias_s
    # each toe-off comes about the lead earlier, within the 2 frames the stance durations vary
    # by (measured 40 and 90 ms: the learnt stance ends at the detected toe-off, +7 ms here)
    for lead, shift in shifts.items():
        assert abs(shift - lead) <= 2 * DT + 1e-9, shifts
    # with the lead the output phase is swing from the declared toe-off on
    rows = GaitPhaseEstimator("right", GaitPhaseParams(toe_off_lead_s=0.05)).detect(markers)
    for k in np.flatnonzero(rows[:, 2] > 0):
        assert rows[k, 0] == Phase.SWING
    # the lead is capped by heel-off: with the longest lead (0.3 s, more than the walker's
    # whole late stance) swing is never declared before the heel has risen heel_rise_m (10 mm)
    # above its lowest height since the stance's heel strike
    rows = GaitPhaseEstimator("right", GaitPhaseParams(toe_off_lead_s=0.3)).detect(markers)
    z = markers[:, marker_slice("RHEEL").start + 2]
    strikes = np.flatnonzero(rows[:, 3] > 0)
    declared = [k for k in np.flatnonzero(rows[:, 2] > 0) if k > strikes[0]]
    assert len(declared) >= 5
    for k in declared:
        hs = strikes[strikes < k][-1]  # the row of the stance's heel strike (decided at hs)
        assert z[k] - np.nanmin(z[hs : k + 1]) >= 0.010 - 1e-12, k


def test_speed_change_mid_walk_is_followed(walker_runs) -> None:
    # The walker's belt speed is fixed per construction, so the walk is two runs spliced at a
    # right heel strike: 0.7 m/s up to its 3rd true right heel strike, then the 1.2 m/s run from
    # its 3rd, each marker shifted by a constant so its position is continuous at the splice.
    slow_m, slow_e = walker_runs[(0.7, 0.0)]
    fast_m, fast_e = walker_runs[(1.2, 0.0)]
    ka = int(np.flatnonzero(slow_e[:, 3] > 0.5)[2])
    kb = int(np.flatnonzero(fast_e[:, 3] > 0.5)[2])
    shift = slow_m[ka] - fast_m[kb]
    markers = np.vstack([slow_m[:ka], fast_m[kb:] + np.where(np.isnan(shift), 0.0, shift)])
    events = np.vstack([slow_e[:ka], fast_e[kb:]])
    a = walker_accuracy(markers, events)
    # no missed or extra event across the change
    for kind, _ in KINDS:
        assert (a[kind].missed, a[kind].extra) == (0, 0), kind
    # after the change the detector is as accurate as on a walk at 1.2 m/s throughout (its
    # thresholds follow the learnt speed within a stride or two)
    after_change = walker_accuracy(markers, events, start_s=(ka + 150) * DT)
    steady = walker_accuracy(fast_m, fast_e)
    for kind, _ in KINDS:
        assert abs(after_change[kind].bias_s - steady[kind].bias_s) <= DT, kind
    # and the learnt walking speed went from ~0.7 to ~1.2 m/s
    est = GaitPhaseEstimator("right")
    x = np.array(est.CreateDefaultContext().get_discrete_state(0).value())
    speeds = []
    for k in range(len(markers)):
        est._gait_step(x, np.ascontiguousarray(markers[k]), est._config, est._layout)
        speeds.append(x[V_WALK])
    assert abs(speeds[ka - 1] - 0.7) < 0.1 and abs(speeds[-1] - 1.2) < 0.15


# -- the toe-off's lift test -----------------------------------------------------------------------


def test_a_toe_that_lifts_first_is_found_by_its_lift(real_data: Path) -> None:
    # Vicon_analysis' toe markers rise at 0.4-0.7 v at the plates' foot offs while they still
    # move back relative to the pelvis at about -0.2 v: by the velocity alone the toe-offs come
    # 14-25 ms late (measured bias +18.8 ms); with the lift test within 5 ms (+0.8 ms)
    walk = load_walk(RECORDINGS["Vicon_analysis.c3d"], real_data)
    off = walk_accuracy(walk, GaitPhaseParams(toe_off_lift_fraction=0.0))["toe_off"]
    on = walk_accuracy(walk, GaitPhaseParams())["toe_off"]
    assert off.bias_s > 0.015 and on.count == off.count == 5
    assert abs(on.bias_s) <= 0.002 and on.worst_s <= 0.005 + 1e-6, on


def test_a_toe_rolling_back_with_the_foot_is_not_lifting(walker_runs) -> None:
    # The walker's PP2 is rigid with the rear of its shoe: in push-off it rises with the heel
    # (by more than the 0.25 v of the lift test on many samples before the true toe-off) while
    # it moves back faster than the belt. The lift test waits until it no longer does, so on the
    # walker it moves no toe-off by more than one sample and invents none.
    rises = 0
    for (speed, _slope), (markers, events) in walker_runs.items():
        z = markers[:, marker_slice("RPP2").start + 2]
        vz = np.diff(z) / DT
        for k in np.flatnonzero(events[:, 4] > 0.5):  # the right leg's true toe-offs
            rises += int(np.any(vz[max(k - 8, 0) : k - 2] > 0.25 * speed))
        for leg in LEGS:
            a = detected_times(markers, leg, GaitPhaseParams(toe_off_lift_fraction=0.0))
            b = detected_times(markers, leg, GaitPhaseParams())
            assert len(a["toe_off"]) == len(b["toe_off"]), (speed, leg)
            assert np.max(np.abs(a["toe_off"] - b["toe_off"])) <= DT + 1e-9, (speed, leg)
    assert rises >= 10  # the test is not vacuous: PP2 does rise that fast before toe-off


def test_without_a_heel_marker_the_ankle_tells_heel_off() -> None:
    # The walker at 0.7 m/s, +5 deg, its heel markers removed (a toe-and-ankle marker set): in
    # the right stance from 24.18 s its PP2 slows to 0.3-0.5 v relative to the pelvis at 25.0 s,
    # 250 ms before the true toe-off (25.26 s), while its foot is still flat on the belt: the
    # heel, and the lateral malleolus above it, still move back with the belt at 0.6-0.8 v.
    # Without a heel marker the heel-off gate reads the ankle marker, so that slow-down is not
    # a toe-off; with neither marker the gate is open and it is taken for one.
    markers, events = walker_run(0.7, 5.0, 25.6)
    true = np.flatnonzero(events[:, 4] > 0.5) * DT  # right true toe-offs
    assert true[-1] == pytest.approx(25.26)
    no_heel = markers.copy()
    for label in ("LHEEL", "RHEEL"):
        no_heel[:, marker_slice(label)] = np.nan
    neither = no_heel.copy()
    for label in ("LANK", "RANK"):
        neither[:, marker_slice(label)] = np.nan
    stance = (24.3, 25.2)  # the right stance before that toe-off, after its loading
    for frames, early_expected in ((markers, False), (no_heel, False), (neither, True)):
        got = detected_times(frames, "right", GaitPhaseParams())["toe_off"]
        early = got[(got >= stance[0]) & (got <= stance[1])]
        assert bool(len(early)) == early_expected, early
        if early_expected:
            assert early[0] == pytest.approx(25.03)  # 230 ms before the foot leaves the belt
        else:  # the true toe-off is found instead, within 20 ms
            m = match_times(got, true[-1:])
            assert len(m.errors_s) == 1 and abs(m.errors_s[0]) <= 0.020 + 1e-9, m


def test_offline_detection_is_the_blocks() -> None:
    # detect_adaptive (the fit's sweeps) and the block's detect run the same kernel; the block's
    # detect is the per-step kernel looped in compiled code: the same rows as stepping it
    frames = events_kernel_frames(5, 2000)
    params = GaitPhaseParams(toe_off_lead_s=0.05)
    est = GaitPhaseEstimator("right", params)
    rows = est.detect(frames)
    np.testing.assert_array_equal(detect_adaptive(params, "right", frames), rows)
    x = np.array(est.CreateDefaultContext().get_discrete_state(0).value())
    stepped = np.empty_like(rows)
    for k in range(len(frames)):
        events_step(x, np.ascontiguousarray(frames[k]), est._config, est._layout)
        stepped[k] = x[:NUM_OUTPUTS]
    np.testing.assert_array_equal(stepped, rows)
    assert rows[:, 2].sum() >= 10 and rows[:, 3].sum() >= 10  # events were found


# -- parameters -----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "kwargs, words",
    [
        ({"method": "zeni"}, ["method", "zeni", "adaptive_velocity", "pp2_velocity"]),
        ({"velocity_reference": "lab"}, ["velocity_reference", "lab", "pp2_velocity"]),
        ({"toe_off_fraction": 1.5}, ["toe_off_fraction", "1.5", "(-1, 1)"]),
        ({"toe_off_lead_s": 0.5}, ["toe_off_lead_s", "0.5", "[0, 0.3]"]),
        ({"stride_weight": 0.0}, ["stride_weight", "0.0", "(0, 1]"]),
        ({"toe_off_min_stance_fraction": 1.0}, ["toe_off_min_stance_fraction", "1.0", "[0, 0.9]"]),
        ({"toe_off_lift_fraction": -0.1}, ["toe_off_lift_fraction", "-0.1", "[0, 2]"]),
        ({"heel_strike_fraction_pp2": 1.0}, ["heel_strike_fraction_pp2", "1.0", "(-1, 1)"]),
    ],
)
def test_bad_params_name_parameter_value_and_range(kwargs: dict, words: list[str]) -> None:
    with pytest.raises(ValueError) as err:
        GaitPhaseParams(**kwargs)
    for w in words:
        assert w in str(err.value)


# -- the compiled step equals its source run as plain Python ------------------------------------

KERNEL_PARAMS = (
    GaitPhaseParams(),
    GaitPhaseParams(confirm_frames=1, toe_off_lead_s=0.05, max_gap_s=0.05, bootstrap_tau_s=0.0),
)
KERNEL_STEPS = 3000


def events_kernel_frames(seed: int, count: int) -> np.ndarray:
    """The pp2_velocity test's noisy, gappy synthetic walk (treadmill then overground, a speed
    change, dropped frames, marker jumps), with a heel marker 0.18 m behind PP2 that lands 50 ms
    before it and is missing in bursts of its own, an ankle marker 0.12 m behind PP2 that moves
    with it 3 frames later and rises with its forward motion, missing in other bursts (so the
    heel-off tests read it where the heel is gone), and a PP2 that rises while it moves forward
    relative to the pelvis (so the toe-off's lift test is exercised)."""
    frames = kernel_frames(seed, count)
    rng = np.random.default_rng(seed + 100)
    pp2, heel = marker_slice("RPP2"), marker_slice("RHEEL")
    pelvis = 0.5 * (frames[:, marker_slice("LASI").start] + frames[:, marker_slice("RASI").start])
    forward = np.clip(np.gradient(frames[:, pp2.start] - pelvis) / DT, 0.0, None)
    frames[:, pp2.start + 2] += 0.02 * np.nan_to_num(forward)  # up to 4-5 cm in mid-swing
    frames[:, heel.start] = np.roll(frames[:, pp2.start], -5) - 0.18  # PP2 5 frames later
    frames[:, heel.start + 1] = -0.1
    frames[:, heel.start + 2] = 0.02
    ankle = marker_slice("RANK")
    frames[:, ankle.start] = np.roll(frames[:, pp2.start], -3) - 0.12
    frames[:, ankle.start + 1] = -0.14
    frames[:, ankle.start + 2] = 0.08 + 0.03 * np.nan_to_num(np.roll(forward, -3))
    for start in rng.integers(0, count - 30, 10):
        frames[start : start + rng.integers(1, 20), heel] = np.nan
    for start in rng.integers(0, count - 30, 6):
        frames[start : start + rng.integers(1, 20), ankle] = np.nan
    return frames


def events_kernel_results() -> dict[str, np.ndarray]:
    """State after every step and the change masks of the adaptive kernel, per parameter set."""
    results = {}
    for j, params in enumerate(KERNEL_PARAMS):
        est = GaitPhaseEstimator("right", params)
        x = np.array(est.CreateDefaultContext().get_discrete_state(0).value())
        states = np.empty((KERNEL_STEPS, STATE_SIZE))
        masks = np.empty(KERNEL_STEPS, dtype=np.int64)
        for k, m in enumerate(events_kernel_frames(30 + j, KERNEL_STEPS)):
            masks[k] = events_step(x, m, est._config, est._layout)
            states[k] = x
        results[f"states{j}"] = states
        results[f"masks{j}"] = masks
    return results


def _bits(a: np.ndarray) -> np.ndarray:
    return np.where(np.isnan(a), np.nan, a).view(np.uint64)


def test_compiled_events_step_equals_interpreted(tmp_path: Path) -> None:
    interpreted = interpreted_results(f"{__name__}:events_kernel_results", tmp_path)
    compiled = events_kernel_results()
    assert events_step.signatures  # this process ran the compiled kernel
    for j in range(len(KERNEL_PARAMS)):
        states, masks = compiled[f"states{j}"], compiled[f"masks{j}"]
        # every output changed at some step, and most steps changed none
        for bit in range(NUM_OUTPUTS):
            assert np.count_nonzero(masks >> bit & 1) > 10, (j, bit)
        assert np.count_nonzero(masks == 0) > KERNEL_STEPS // 2, j
        np.testing.assert_array_equal(_bits(states), _bits(interpreted[f"states{j}"]), str(j))
        np.testing.assert_array_equal(masks, interpreted[f"masks{j}"], str(j))


# -- invariants on arbitrary marker streams --------------------------------------------------------

from hypothesis import given  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


@st.composite
def marker_streams(draw) -> tuple[np.ndarray, np.ndarray]:
    """A noisy synthetic walk (any speed 0.3-1.8 m/s, treadmill or overground, random start
    phase) with random NaN bursts on PP2, HEEL and the ASIS, and random marker jumps; returns
    (frames, missing) where ``missing`` marks the frames whose PP2 or ASIS is NaN."""
    seed = draw(st.integers(0, 2**31 - 1))
    rng = np.random.default_rng(seed)
    n = 400
    speed = draw(st.floats(0.3, 1.8))
    cycle = 1.1 * (1.2 / speed) ** 0.3
    start = draw(st.floats(0.0, cycle))
    overground = draw(st.booleans())
    t = start + np.arange(n) * DT
    phase = (t % cycle) / cycle
    # PP2 relative to the pelvis: back at -speed in stance (60 %), a forward bump in swing
    stance = 0.6 * cycle
    swing = cycle - stance
    rel = np.where(
        phase < 0.6,
        speed * stance / 2 - speed * (t % cycle),
        speed * stance / 2 - speed * (t % cycle)
        + speed * cycle / 2 * (1 - np.cos(np.pi * ((t % cycle) - stance) / swing)),
    )
    pelvis = speed * t if overground else np.zeros(n)
    frames = np.zeros((n, MARKER_PORT_SIZE))
    frames[:, marker_slice("RPP2").start] = rel + pelvis
    frames[:, marker_slice("RHEEL").start] = np.roll(rel, -4) - 0.18 + pelvis
    for name in ("LASI", "RASI"):
        frames[:, marker_slice(name).start] = pelvis
    frames += rng.normal(0.0, draw(st.sampled_from([0.0, 0.0005, 0.002])), frames.shape)
    for _ in range(draw(st.integers(0, 8))):
        a = int(rng.integers(0, n - 1))
        length = int(rng.integers(1, 40))
        name = draw(st.sampled_from(["RPP2", "RHEEL", "LASI", "RASI"]))
        frames[a : a + length, marker_slice(name)] = np.nan
    jumps = rng.random(n) < 0.01
    frames[jumps, marker_slice("RPP2").start] += 0.05
    cols = [marker_slice(m).start for m in ("RPP2", "LASI", "RASI")]
    return frames, np.isnan(frames[:, cols]).any(axis=1)


@given(marker_streams(), st.sampled_from([0.0, 0.05]))
def test_event_invariants_on_any_marker_stream(stream, lead: float) -> None:
    frames, missing = stream
    # (not vacuous: about two thirds of these streams give two or more heel strikes and
    # toe-offs in their 4 s; the rest are slow, noisy or gappy enough to give fewer)
    rows = GaitPhaseEstimator("right", GaitPhaseParams(toe_off_lead_s=lead)).detect(frames)
    phase, cycle, to, hs, ms = rows.T
    # safety: no toe-off or mid-stance (no stimulation window) before the first heel strike
    first = np.flatnonzero(hs > 0)
    head = slice(0, first[0] if len(first) else len(rows))
    assert not to[head].any() and not ms[head].any()
    assert (phase[head] == Phase.EARLY_STANCE).all()
    # never an event, nor a phase change, in a frame whose PP2 or ASIS is missing
    assert not rows[missing, 2:5].any()
    changed = np.r_[False, phase[1:] != phase[:-1]]
    assert not (changed & missing).any()
    # at most one event per step; the phase only moves forward through the cycle
    assert (to + hs + ms <= 1).all()
    moves = {(int(a), int(b)) for a, b in zip(phase[:-1], phase[1:], strict=True) if a != b}
    assert moves <= {(0, 1), (1, 2), (2, 0), (0, 2)}
    # cycle_index counts the heel strikes, and each toe-off / heel strike enters its phase
    assert np.array_equal(np.diff(cycle), hs[1:])
    assert (phase[to > 0] == Phase.SWING).all() and (phase[hs > 0] == Phase.EARLY_STANCE).all()


def test_no_toe_off_early_in_a_stance() -> None:
    # The walker before issue 23 (its stance replayed from the reference: the walk of the
    # ablation, bit for bit) at 0.7 m/s, -5 deg: in the left stance from 13.4 s its stance foot
    # slows to 0.4-0.6 v relative to the pelvis at 55-60 % of the stance (13.88 s), and
    # without the stance-duration gate the detector takes that for a toe-off 350 ms before the
    # true one (14.23 s). (Issue 23 holds the walker's stance foot to the belt, so today's
    # walker does not slow down like that; this stance is the gate's test case.)
    markers, events = replayed_stance_run(0.7, -5.0, 15.0)
    true = np.flatnonzero(events[:, 1] > 0.5) * DT  # left true toe-offs
    window = (13.6, 14.1)
    default = GaitPhaseParams().toe_off_min_stance_fraction
    for fraction, expect_extra in ((0.0, True), (default, False)):
        got = detected_times(markers, "left", GaitPhaseParams(toe_off_min_stance_fraction=fraction))
        early = [t for t in got["toe_off"] if window[0] <= t <= window[1]]
        assert not any(window[0] <= t <= window[1] for t in true)  # no true toe-off in there
        assert bool(early) == expect_extra, (fraction, early)
        if not expect_extra:
            # the toe-off after it is then found once, where the shoe leaves: the walker of then
            # (no stance hold, so no toe sliding off the belt) declares its true toe-off here
            # only after the shoe has swung forward, a dragged toe-off (left out of every
            # figure, `walker_dragged`: its PP2 moves forward relative to the pelvis on the 3
            # samples before it), and the detection comes 50 ms before it. (Before the toe-hold
            # rounding fix of issue 25 the belt turned this toe up at 14.23 s, the true toe-off
            # came there, and the detection was within 20 ms of it.)
            m = match_times(got["toe_off"], true[(true > 14.0) & (true < 14.5)])
            assert len(m.errors_s) == 1, m
            assert m.matched_s[0] in walker_dragged(markers, events, "left"), m
            assert -0.070 <= m.errors_s[0] <= -0.030, m
