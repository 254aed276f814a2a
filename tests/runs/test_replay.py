"""`fesdiagram replay` end to end on real recordings (tests/data), and the runner's pieces."""

from __future__ import annotations

import contextlib
import io
import os
from pathlib import Path

import numpy as np
import pytest

from fesdiagram.analysis.events import EVENT_MATCH_S, match_events, minimum_swing_clearance
from fesdiagram.cli import main
from fesdiagram.errors import UserInputError
from fesdiagram.logs import is_complete, load
from fesdiagram.runs.replay import EXAMPLE_C3D, load_replay
from fesdiagram.scenario.loading import load_scenario_text
from fesdiagram.scenario.schema import C3dReplay, SimulatedWalker
from systems.channels import CONTROL_PERIOD_S
from systems.mocap import read_c3d
from systems.shoe_calibration import foot_flat_frames

# Event times from the PROVENANCE.md files (capture clock, s) and the first frame's time.
QUALISYS_T0 = 3.52  # first_frame 704 at 200 Hz
QUALISYS_EVENTS = {
    ("left", "heel_strike"): (3.590, 4.535),
    ("left", "toe_off"): (4.160,),
    ("right", "heel_strike"): (4.050, 5.030),
    ("right", "toe_off"): (3.685, 4.650),
}
PIG_T0 = 2.48  # first_frame 248 at 100 Hz
PIG_EVENTS = {
    ("left", "heel_strike"): (3.420, 4.480, 5.530),
    ("left", "toe_off"): (3.030, 4.090, 5.140),
    ("right", "heel_strike"): (2.890, 3.980, 5.010),
    ("right", "toe_off"): (2.500, 3.540, 4.600, 5.670),
}


def _replay(folder: Path, c3d: Path | str) -> tuple[int, str]:
    """Run ``fesdiagram replay C3D`` (``c3d="--example"``: the packaged recording) in ``folder``
    (default --out); (exit code, stdout)."""
    cwd = os.getcwd()
    os.chdir(folder)
    buffer = io.StringIO()
    try:
        with contextlib.redirect_stdout(buffer):
            code = main(["replay", str(c3d)])
    finally:
        os.chdir(cwd)
    return code, buffer.getvalue()


@pytest.fixture(scope="module")
def qualisys_run(real_data: Path, tmp_path_factory: pytest.TempPathFactory):
    folder = tmp_path_factory.mktemp("replay_qualisys")
    code, out = _replay(folder, real_data / "c3d-qualisys-fm1fm5" / "Qualisys.c3d")
    return code, out, folder / "fesdiagram-out" / "default_Qualisys.npz"


@pytest.fixture(scope="module")
def pig_run(real_data: Path, tmp_path_factory: pytest.TempPathFactory):
    """``fesdiagram replay --example``: the packaged example is the gaitalytics PiG walk of
    tests/data, byte for byte, so the PiG checks below (events, clearance) hold for it."""
    assert EXAMPLE_C3D.read_bytes() == (
        real_data / "c3d-gaitalytics-pig" / "test_small.c3d"
    ).read_bytes()
    folder = tmp_path_factory.mktemp("replay_pig")
    code, out = _replay(folder, "--example")
    return code, out, folder / "fesdiagram-out" / "default_test_small.npz"


def test_replay_example_prints_the_packaged_recording(pig_run) -> None:
    _, out, _ = pig_run
    # the report names the shipped file: 100 Hz, 337 frames (its PROVENANCE.md), i.e. 3.36 s
    # from the first frame to the last
    assert "recording: test_small.c3d, 100 Hz, 3.36 s" in out


@pytest.mark.parametrize(
    "argv",
    [["replay"], ["replay", "--example", "walk.c3d"], ["replay", "--example", "a.c3d", "s.yaml"]],
)
def test_replay_example_and_a_file_is_bad_input(argv: list[str], capsys) -> None:
    # neither a C3D nor --example, or both: exit code 2 with a message naming --example
    assert main(argv) == 2
    assert "--example" in capsys.readouterr().err


def _event_times(log, leg: str, kind: str, prefix: str = "recording/") -> np.ndarray:
    return log.t[log[f"{prefix}{leg}/{kind}"] > 0]


@pytest.mark.parametrize("run", ["qualisys_run", "pig_run"])
def test_replay_writes_a_complete_log_with_the_simulation_keys(run: str, request) -> None:
    code, out, path = request.getfixturevalue(run)
    # exit 0, the log in ./fesdiagram-out/ and its path printed first
    assert code == 0
    assert out.splitlines()[0] == f"log:  {Path('fesdiagram-out') / path.name}"
    assert is_complete(path)
    log = load(path)
    # the keys of a simulation: per leg and channel series load, truths are NaN (no plant)
    for leg in ("left", "right"):
        series = log.leg(leg)
        assert np.isnan(series.clearance_true_m).all()
        assert np.isnan(series.ankle_deg).all()
    assert log.channel("ta_right").pulse_width_us.shape == log.t.shape
    # one sample per control period from 0, as the recording source plays it
    np.testing.assert_allclose(np.diff(log.t), CONTROL_PERIOD_S, atol=1e-9)
    assert log.t[0] == 0.0
    # the scenario in the log is the replay (station C3dReplay) and loads back
    scenario = load_scenario_text(log.scenario_yaml)
    assert isinstance(scenario.station, C3dReplay)
    assert "runner" not in log.scenario_yaml  # the station's tag says how it ran
    # the label map is stored as text for the log reader
    assert "markers:" in str(log["recording/label_map"])


@pytest.mark.parametrize(
    ("run", "events", "t0"),
    [("qualisys_run", QUALISYS_EVENTS, QUALISYS_T0), ("pig_run", PIG_EVENTS, PIG_T0)],
)
def test_recording_events_match_provenance(run: str, events, t0: float, request) -> None:
    _, _, path = request.getfixturevalue(run)
    log = load(path)
    for (leg, kind), times in events.items():
        got = _event_times(log, leg, kind)
        expected = np.array(times) - t0
        # every PROVENANCE event is kept, on the sample nearest to it (within one period)
        assert len(got) == len(expected), (leg, kind)
        np.testing.assert_allclose(got, expected, atol=CONTROL_PERIOD_S + 1e-9)


@pytest.mark.parametrize("run", ["qualisys_run", "pig_run"])
def test_detected_heel_strikes_are_near_the_recorded_ones(run: str, request) -> None:
    _, out, path = request.getfixturevalue(run)
    log = load(path)
    errors = []
    for leg in ("left", "right"):
        match = match_events(log[f"{leg}/heel_strike"], log[f"recording/{leg}/heel_strike"], log.t)
        # each recorded heel strike has a detected one within 0.15 s (measured: Qualisys
        # +110 ms for the left one 70 ms into the file, else 0-30 ms; PiG -30..+10 ms)
        assert match.unmatched_s == (), (leg, match)
        errors += match.errors_s
    # typically within three control periods (the estimator confirms over 2 frames)
    assert np.median(np.abs(errors)) <= 0.03 + 1e-9
    assert "heel strike" in out and "mean |error|" in out


def test_qualisys_clearance_is_valid_and_plausible(qualisys_run, real_data: Path) -> None:
    _, out, path = qualisys_run
    log = load(path)
    recording = read_c3d(real_data / "c3d-qualisys-fm1fm5" / "Qualisys.c3d").resampled()
    for leg in ("left", "right"):
        series = log.leg(leg)
        valid = series.clearance_valid > 0
        # the session shoe fits >= 90 % of samples within 5 mm (measured 95 % and 97 %)
        assert valid.mean() >= 0.9, leg
        c = np.where(valid, series.clearance_m, np.nan)
        # foot-flat stance reads ~0: the sole is put on the floor over all foot-flat frames
        # (median -0.4 mm left, -0.2 mm right); one stance differs from another by the foot's
        # deformation and placement (measured: the right foot's second stance -6.5 mm)
        flat = foot_flat_frames(recording, leg)[: len(c)]
        assert flat.sum() >= 10, leg
        assert abs(np.nanmedian(c[flat])) < 0.002, leg
        assert np.nanmax(np.abs(c[flat])) < 0.010, leg
        # the mid-swing minimum (MTC) is above the floor and below 4 cm (measured 7.1 mm left,
        # 2.2 and 1.6 mm right; literature 10-20 mm)
        mtc = minimum_swing_clearance(
            c, log[f"recording/{leg}/toe_off"], log[f"recording/{leg}/heel_strike"]
        )
        assert len(mtc) >= 1, leg
        assert all(0.0 < m < 0.04 for m in mtc), (leg, mtc)
    assert "session calibration" in out and "APPROXIMATION" in out
    assert "recording/calibration" in log


def test_pig_clearance_is_invalid_and_the_closed_loop_never_stimulates(pig_run) -> None:
    code, out, path = pig_run
    log = load(path)
    # TOE + HEE only: no rigid fit, the clearance is invalid on both legs throughout
    for leg in ("left", "right"):
        assert (log.leg(leg).clearance_valid == 0).all()
        assert np.isnan(log.leg(leg).clearance_m).all()
    # the supervisor holds the closed-loop TA channel (and every channel) at zero
    assert (log.channel("ta_right").pulse_width_us == 0).all()
    assert (log.channel("ta_right").charge_mc == 0).all()
    # the phase still runs: heel strikes are detected on both legs
    assert log.leg("left").heel_strike.sum() >= 2 and log.leg("right").heel_strike.sum() >= 2
    # and the CLI says so plainly instead of failing
    assert code == 0
    assert out.count("INVALID throughout") == 2
    assert "needs 3" in out and "keeps ta_right and gs_right at zero" in out
    # the substitution (TOE for PP2) is printed with the label map
    assert "RPP2   <- RTOE" in out


def test_replay_states_an_empty_labelled_heel_as_missing(real_data: Path, tmp_path: Path) -> None:
    # sub_labels.c3d labels every marker "Matt:..." and carries Matt:LHEE/RHEE trajectories that
    # are NaN in every frame: the label map strips the prefix and says the heel is missing (the
    # detector then decides heel strikes from PP2), and replay prints it and logs it
    code, out = _replay(tmp_path, real_data / "c3d-c3dorg-gait-more" / "sub_labels.c3d")
    assert code == 0
    assert "LPP2   <- Matt:LTOE  [substitute]" in out
    assert "LHEEL  <- Matt:LHEE  [missing] recorded label 'Matt:LHEE' has no valid sample" in out
    assert "RHEEL  <- Matt:RHEE  [missing]" in out
    log = load(tmp_path / "fesdiagram-out" / "default_sub_labels.npz")
    assert "kind: missing" in str(log["recording/label_map"])
    # and its "Foot Strike" / "Foot Off" events (Left / Right contexts) are read for both legs
    assert log["recording/left/heel_strike"].sum() == 2
    assert log["recording/right/toe_off"].sum() == 2


def test_missing_c3d_is_a_user_error(tmp_path: Path, capsys) -> None:
    # a file that does not exist: exit code 2 and a message naming it, no traceback
    assert main(["replay", str(tmp_path / "nope.c3d"), "--out", str(tmp_path)]) == 2
    assert "nope.c3d" in capsys.readouterr().err


def test_a_replay_runs_the_loaded_scenario_against_the_recordings_station(
    real_data: Path,
) -> None:
    c3d = real_data / "c3d-gaitalytics-pig" / "test_small.c3d"
    scenario, setup = load_replay(c3d)
    # the default scenario's condition, with the recording as the run's station
    assert scenario.condition == "ol_cl"
    station = setup.station_of(scenario)
    assert isinstance(station, C3dReplay)
    assert Path(station.path) == c3d.resolve()
    # 337 frames at 100 Hz: 3.36 s, the recording's length at the control period
    assert setup.duration_of(scenario) == pytest.approx(3.36)
    assert setup.name_of(scenario) == "default_test_small"
    # the loaded scenario itself is what its file says: loaded once, never edited
    assert isinstance(scenario.station, SimulatedWalker)
    assert (scenario.name, scenario.duration_s) == ("default", 60.0)


def test_non_c3d_file_is_a_user_error(tmp_path: Path) -> None:
    bad = tmp_path / "walk.c3d"
    bad.write_text("not a c3d")
    with pytest.raises(UserInputError, match="walk.c3d"):
        load_replay(bad)


def test_match_events_pairs_nearest_within_the_window() -> None:
    t = np.arange(100) * 0.01
    recorded = np.zeros(100)
    detected = np.zeros(100)
    recorded[[10, 50, 90]] = 1
    detected[[12, 48]] = 1  # +20 ms, -20 ms; nothing near 0.90 s
    m = match_events(detected, recorded, t)
    np.testing.assert_allclose(m.errors_s, [0.02, -0.02], atol=1e-12)
    assert m.unmatched_s == pytest.approx((0.90,))
    assert (m.recorded, m.detected) == (3, 2)
    # a detection further away than the window is not a match
    far = np.zeros(100)
    far[10 + int(round(EVENT_MATCH_S / 0.01)) + 2] = 1
    assert match_events(far, recorded, t).errors_s == ()


def test_minimum_swing_clearance_skips_toe_off_dip() -> None:
    # toe-off at 0: dips below zero (toes leave the floor), rises to the toe-lift peak, falls to
    # the mid-swing minimum 0.008 m, rises to heel strike at sample 8
    c = np.array([-0.02, 0.005, 0.012, 0.010, 0.008, 0.015, 0.03, 0.05, 0.06, 0.0])
    toe_off = np.zeros(10)
    heel_strike = np.zeros(10)
    toe_off[0] = 1
    heel_strike[8] = 1
    assert minimum_swing_clearance(c, toe_off, heel_strike) == pytest.approx((0.008,))
    # a toe-off with no later heel strike is not a complete swing
    toe_off[9] = 1
    assert minimum_swing_clearance(c, toe_off, heel_strike) == pytest.approx((0.008,))


def test_replay_refuses_a_real_stimulator(real_data: Path, tmp_path: Path, capsys) -> None:
    c3d = real_data / "c3d-gaitalytics-pig" / "test_small.c3d"
    scenario = tmp_path / "hw.yaml"
    scenario.write_text(
        f"runner: replay\nstation: !C3dReplay {{path: {c3d}, stimulator: !RehaMove3 {{}}}}\n"
    )
    # a replay only records its commands: a scenario that names a RehaMove3 is refused (exit 2)
    assert main(["replay", str(c3d), str(scenario), "--out", str(tmp_path)]) == 2
    assert "RecordingStimulator" in capsys.readouterr().err
    assert not list(tmp_path.glob("*.npz"))


def test_participant_shoe_does_not_fit_the_qualisys_markers(
    real_data: Path, tmp_path: Path
) -> None:
    from fesdiagram.runs.replay import run_replay

    scenario, setup = load_replay(real_data / "c3d-qualisys-fm1fm5" / "Qualisys.c3d")
    result = run_replay(scenario, tmp_path / "participant", setup=setup, shoe="participant")
    for leg in ("left", "right"):
        # the packaged default shoe leaves ~15 mm residual on these barefoot markers (limit 5 mm):
        # the clearance is invalid in (nearly) every sample, which is why the replay calibrates
        assert result.legs[leg].valid_fraction < 0.1, leg
    assert result.calibration is None


def test_replay_station_exports_the_station_ports(real_data: Path) -> None:
    from fesdiagram.builders.station import STATION_OUTPUTS, make_station

    scenario, setup = load_replay(real_data / "c3d-gaitalytics-pig" / "test_small.c3d")
    station = make_station(scenario, setup=setup)
    # the ports every station has (docs/ports.md), and no simulation-only truth ports
    outputs = {station.get_output_port(i).get_name() for i in range(station.num_output_ports())}
    assert outputs == set(STATION_OUTPUTS)
    assert station.GetInputPort("stimulation").size() == 8


def test_replay_station_with_a_missing_file_names_the_field() -> None:
    from fesdiagram.builders.station import make_station
    from fesdiagram.scenario.loading import load_scenario

    scenario = load_scenario(text="runner: replay\nstation: !C3dReplay {path: missing.c3d}\n")
    # the scenario loads (files are checked when the station is built), then names the field
    with pytest.raises(UserInputError, match="station.path"):
        make_station(scenario)


def test_replay_logs_per_event_errors_and_writes_the_events_csv(
    real_data: Path, tmp_path: Path
) -> None:
    import csv

    c3d = real_data / "c3d-gaitalytics-pig" / "test_small.c3d"
    csv_path = tmp_path / "events.csv"
    buffer = io.StringIO()
    with contextlib.redirect_stdout(buffer):
        code = main(["replay", str(c3d), "--out", str(tmp_path), "--events-csv", str(csv_path)])
    assert code == 0 and f"events: {csv_path}" in buffer.getvalue()
    log = load(tmp_path / "default_test_small.npz")
    rows = list(csv.DictReader(csv_path.open()))
    for leg in ("left", "right"):
        for kind in ("heel_strike", "toe_off"):
            error = log[f"events/{leg}/{kind}/error_s"]
            recorded = log[f"recording/{leg}/{kind}"] > 0
            # an error at each matched recorded event's sample, NaN elsewhere; each recorded
            # event is matched or missed (the right toe-off 20 ms into the file: before lock-on)
            assert np.isnan(error[~recorded]).all()
            missed = log[f"events/{leg}/{kind}/missed"] > 0
            assert np.array_equal(np.isfinite(error) | missed, recorded), (leg, kind)
            # the CSV has one row per recorded event (+ extra detections), same errors in ms
            mine = [r for r in rows if r["leg"] == leg and r["event"] == kind]
            matched = [float(r["error_ms"]) for r in mine if r["status"] == "matched"]
            np.testing.assert_allclose(matched, error[np.isfinite(error)] * 1e3, atol=0.051)
            assert sum(r["status"] != "extra" for r in mine) == recorded.sum()
    # measured: every error within 20 ms (the adaptive detector; docs/blocks/gait_phase.md)
    errors = np.concatenate([log[f"events/{leg}/{k}/error_s"] for leg in ("left", "right")
                             for k in ("heel_strike", "toe_off")])
    assert np.nanmax(np.abs(errors)) <= 0.020 + 1e-6


@pytest.mark.parametrize(
    "c3d",
    [
        "c3d-qualisys-fm1fm5/Qualisys.c3d",
        "c3d-gaitalytics-pig/test_small.c3d",
        "c3d-ktk-cgm21-walk/walk.c3d",
        "c3d-c3dorg-gait/PlugInC3D.c3d",
        "c3d-c3dorg-gait/gait-pig.c3d",
    ],
)
def test_replay_detections_are_the_estimators_offline_detections(
    c3d: str, real_data: Path, tmp_path: Path
) -> None:
    from fesdiagram.runs.replay import run_replay
    from systems.gait_phase import GaitPhaseEstimator

    # every shipped recording with annotated events, replayed through the default scenario
    scenario, setup = load_replay(real_data / c3d)
    result = run_replay(scenario, tmp_path / "replay", setup=setup)
    log = load(result.log_path)
    markers = read_c3d(real_data / c3d).resampled().markers
    for leg in ("left", "right"):
        rows = GaitPhaseEstimator(leg).detect(markers)
        # the diagram's estimator shows row k of the offline run at sample k + 1, so the
        # accuracy figures of tests/systems/test_gait_events.py and benchmarks/events.py
        # (computed offline) are the replay's
        n = min(len(log.t), len(rows)) - 1
        for col, kind in ((2, "toe_off"), (3, "heel_strike"), (4, "mid_stance"), (0, "phase")):
            np.testing.assert_array_equal(log[f"{leg}/{kind}"][1 : n + 1], rows[:n, col], kind)


def test_replay_takes_its_reference_events_from_the_force_plates(
    real_data: Path, tmp_path: Path
) -> None:
    # Walking_Hybrid (c3d.org sample 26) has no annotated events: with --events-from
    # force-plates its two plates give one strike and one foot off per leg, the report says
    # where they came from and why each plate's events were used, and the log keeps them as the
    # recording's events and the scenario's station as the replay ran it
    c3d = real_data / "c3d-c3dorg-gait" / "Walking_Hybrid_1_1.c3d"
    buffer = io.StringIO()
    with contextlib.redirect_stdout(buffer):
        code = main(["replay", str(c3d), "--out", str(tmp_path), "--events-from",
                     "force-plates"])
    out = buffer.getvalue()
    assert code == 0, out
    assert "reference events: events from 2 force plate(s): 2 of 2 contact(s) give events" in out
    assert "force plate 1: 0.652-1.270 s" in out and "strike: right" in out, out
    log = load(tmp_path / "default_Walking_Hybrid_1_1.npz")
    t = log["t"]
    for leg, strike, off in (("right", 0.652, 1.270), ("left", 1.169, 1.788)):
        # one flag per plate event, on the sample nearest it (10 ms samples)
        assert np.allclose(t[log[f"recording/{leg}/heel_strike"] > 0], [strike], atol=0.006)
        assert np.allclose(t[log[f"recording/{leg}/toe_off"] > 0], [off], atol=0.006)
    station = load_scenario_text(str(log["scenario_yaml"])).station
    assert isinstance(station, C3dReplay) and station.events == "force_plates"
    # detections at strides no plate saw are not "extra": only near a plate event they would be
    # (the right leg's second strike, 1.68 s, is off the plates)
    assert "extra" not in out.split("gait events")[1].split("max pulse")[0], out
    # every event within 10 ms of its plate (measured: +0/-10/+10/+0 ms)
    errors = np.concatenate([log[f"events/{leg}/{k}/error_s"] for leg in ("left", "right")
                             for k in ("heel_strike", "toe_off")])
    assert np.isfinite(errors).sum() == 4 and np.nanmax(np.abs(errors)) <= 0.010 + 1e-6


def test_replay_from_force_plates_of_a_file_without_plates_names_it(
    real_data: Path, tmp_path: Path, capsys
) -> None:
    from tests.systems.mocap.c3d_helpers import raw_points, write_c3d

    labels, points, rate = raw_points(real_data / "c3d-gaitalytics-pig" / "test_small.c3d")
    path = write_c3d(tmp_path / "no_plates.c3d", labels, points, rate)
    code = main(["replay", str(path), "--out", str(tmp_path), "--events-from", "force-plates"])
    err = capsys.readouterr().err
    assert code != 0 and "no_plates.c3d" in err and "no force plate" in err, err
