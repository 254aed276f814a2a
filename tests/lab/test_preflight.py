"""Pre-flight checks of `fesdiagram run --hardware`: the PASS/FAIL list, each FAIL with its
message, and a FAIL refusing to start unless --force-start (against the fake RehaMove3 and a
real C3D recording played in real time, as tests/runs/test_hardware_run.py)."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

from fesdiagram.cli import main
from fesdiagram.lab.preflight import (
    PreflightLimits,
    collect_window,
    ground_check,
    ground_walk_check,
    marker_checks,
    marker_label_check,
    stimulator_check,
)
from fesdiagram.lab.session_file import FORMAT_KEY, write_section
from fesdiagram.logs import load
from fesdiagram.runs.replay import session_geometry
from systems.channels import CONTROL_PERIOD_S
from systems.hardware.fake_rehamove3 import FakeRehaMove3, FakeRehaMove3Params
from systems.hardware.sciencemode_codec import Command
from systems.markers import MARKER_LABELS, MARKER_PORT_SIZE, NUM_MARKERS, marker_slice
from systems.mocap import C3dStreamClient
from systems.mocap.c3d_recording import read_c3d
from tests.systems.mocap.c3d_helpers import write_c3d

RECORDING = ("c3d-opensim-walking", "walking2.c3d")  # 250 Hz overground walk, no MTP5


@pytest.fixture(scope="module")
def sim_c3d(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 4.2 s simulated treadmill walk (P01, default scenario) exported to a 100 Hz C3D: every
    layout marker in view all the time, on the default shoes, like a healthy lab stream."""
    folder = tmp_path_factory.mktemp("sim_c3d")
    assert main(["simulate", "--duration-scale", "0.07", "--quiet", "--no-plot",
                 "--out", str(folder)]) == 0
    out = folder / "sim.c3d"
    assert main(["export", str(folder / "default.npz"), "--c3d", str(out)]) == 0
    return out


def _window(path: Path) -> tuple[np.ndarray, float, dict]:
    """2 s of a recording as a live client delivers it (4x real time: 0.5 s of wall time),
    and the run's shoes for it (the recording's session calibration, as for --markers c3d:)."""
    recording = read_c3d(path)
    geometry, _ = session_geometry(recording.resampled(CONTROL_PERIOD_S))
    shoes = dict(geometry.shoes)
    client = C3dStreamClient(recording, speed=4.0, loop=True)
    with client:
        assert client.wait_for_frame(5.0)
        frames, span = collect_window(client, 0.5)
    return frames, span * 4.0, shoes  # span in recording time


@pytest.fixture(scope="module")
def window(sim_c3d: Path) -> tuple[np.ndarray, float, dict]:
    return _window(sim_c3d)


def _by_name(checks) -> dict:
    return {c.name: c for c in checks}


def test_a_healthy_window_passes_every_marker_check(window) -> None:
    frames, span, shoes = window
    checks = _by_name(marker_checks(frames, span, shoes, PreflightLimits()))
    # a 100 Hz stream, measured over the window: at the control rate (frame counting over a
    # window is exact to a frame or two, hence 90-110 Hz)
    rate = float(checks["marker rate"].detail.split()[0])
    assert checks["marker rate"].passed and 90.0 <= rate <= 110.0
    assert checks["layout markers"].passed
    assert checks["layout markers"].detail == f"all {NUM_MARKERS} mapped"
    # the walker's markers on the default shoes fit to about a millimetre (capture noise)
    for leg in ("left", "right"):
        assert checks[f"shoe fit {leg}"].passed, checks[f"shoe fit {leg}"].detail


def test_an_overground_recording_fails_the_shoe_fit(real_data: Path) -> None:
    """walking2.c3d is overground: the feet are in the capture volume for only 2 of its 5 s,
    and it has no MTP5 markers; its first 2 s cannot pass the shoe-fit check."""
    frames, span, shoes = _window(real_data.joinpath(*RECORDING))
    checks = _by_name(marker_checks(frames, span, shoes, PreflightLimits(),
                                    not_recorded=("LMTP5", "RMTP5")))
    # MTP5 is named as not in the file, not failed (no labelling in the lab can fix a file)
    assert checks["layout markers"].passed
    assert checks["layout markers"].detail == (
        "10 of 12 mapped; not in the recording: LMTP5, RMTP5")  # (its ankles are LLMAL, RLMAL)
    # ... while a live stream without them fails: every layout marker must be labelled
    live = _by_name(marker_checks(frames, span, shoes, PreflightLimits()))["layout markers"]
    assert not live.passed and live.detail == "never seen: LMTP5, RMTP5"
    left = checks["shoe fit left"]
    assert not left.passed and "(need >= 95%)" in left.detail


def test_a_stream_without_ankle_markers_passes(window) -> None:
    # the lateral-malleolus markers are optional (the paper's marker set has none): a live
    # stream without them passes the layout check, and says they are not seen
    frames, span, shoes = window
    f = frames.copy()
    for label in ("LANK", "RANK"):
        f[:, marker_slice(label)] = np.nan
    check = _by_name(marker_checks(f, span, shoes, PreflightLimits()))["layout markers"]
    assert check.passed and check.detail == "10 of 12 mapped; optional, not seen: LANK, RANK"


def test_each_marker_fail_names_what_and_by_how_much(window) -> None:
    frames, span, shoes = window
    f = frames.copy().reshape(len(frames), NUM_MARKERS, 3)
    f[:, MARKER_LABELS.index("LASI")] = np.nan  # the stream does not carry LASI
    i, j = MARKER_LABELS.index("RMTP1"), MARKER_LABELS.index("RMTP5")
    f[:, [i, j]] = f[:, [j, i]]  # RMTP1/RMTP5 labels swapped: the right shoe does not fit
    f = f.reshape(len(f), MARKER_PORT_SIZE)
    checks = _by_name(marker_checks(f, span, shoes, PreflightLimits()))
    assert not checks["layout markers"].passed
    assert checks["layout markers"].detail == "never seen: LASI"
    assert not checks["shoe fit right"].passed
    assert "(need < 5 mm)" in checks["shoe fit right"].detail
    assert checks["shoe fit left"].passed  # the left shoe is untouched
    # half the frames in the same span: a 100 Hz stream seen at ~50 Hz, below 90 Hz
    slow = _by_name(marker_checks(frames[::2], span, shoes, PreflightLimits()))["marker rate"]
    assert not slow.passed and "(need >= 90 Hz)" in slow.detail


def _exchanged(frames: np.ndarray, a: str, b: str) -> np.ndarray:
    f = frames.copy().reshape(len(frames), NUM_MARKERS, 3)
    i, j = MARKER_LABELS.index(a), MARKER_LABELS.index(b)
    f[:, [i, j]] = f[:, [j, i]]
    return f.reshape(len(f), MARKER_PORT_SIZE)


def test_marker_labels_name_a_swap_and_a_slip(window) -> None:
    from systems.marker_monitor import MarkerMonitorParams

    frames, span, shoes = window
    params = MarkerMonitorParams()
    ok = marker_label_check(frames, span, shoes, params)
    assert ok.passed and ok.detail.startswith("no slipped or exchanged marker"), ok.detail
    # the toe and heel markers of the left shoe exchanged, one marker across the shoes, the
    # two shoes' labels exchanged: each named, with the layout's labels
    for a, b, text in (("LPP2", "LHEEL", "LPP2 and LHEEL exchanged"),
                       ("RMTP1", "LMTP1", "LMTP1 and RMTP1 exchanged")):
        check = marker_label_check(_exchanged(frames, a, b), span, shoes, params)
        assert not check.passed and check.detail.startswith(text), check.detail
    sides = frames.copy()
    for m in ("MTP1", "MTP5", "PP2", "HEEL"):
        sides = _exchanged(sides, "L" + m, "R" + m)
    check = marker_label_check(sides, span, shoes, params)
    assert not check.passed and "left and right shoes' markers exchanged" in check.detail
    # LHEEL moved 12 mm back along the shoe: the residual is 5 mm (the shoe fit alone barely
    # notices), the three others still fit: named
    slipped = frames.copy().reshape(len(frames), NUM_MARKERS, 3)
    slipped[:, MARKER_LABELS.index("LHEEL"), 0] -= 0.012
    check = marker_label_check(slipped.reshape(len(frames), MARKER_PORT_SIZE), span, shoes, params)
    assert not check.passed and check.detail.startswith("LHEEL slipped on the left shoe")


def test_ground_slope_checks_the_plane_against_the_walk(window) -> None:
    from systems.gait_phase import GaitPhaseParams
    from systems.ground_monitor import GroundMonitorParams
    from systems.ground_plane import GroundPlane

    frames, span, shoes = window  # the simulated walk on a level belt, its session floor
    kwargs = {"gait": GaitPhaseParams(), "params": GroundMonitorParams()}
    level = ground_walk_check(frames, span, shoes, GroundPlane.from_slope(0.0), "s.yaml",
                              **kwargs)
    assert level.passed and "the feet in foot flat (" in level.detail, level.detail
    # the same walk against a +5 deg plane: the treadmill left level under a +5 deg scenario
    wrong = ground_walk_check(frames, span, shoes, GroundPlane.from_slope(5.0), "s.yaml",
                              **kwargs)
    assert not wrong.passed, wrong.detail
    measured = float(wrong.detail.split("show the belt at ")[1].split(" deg")[0])
    assert abs(measured) < 2.0  # the belt is level: within the walker's foot-flat noise
    assert "the run's ground plane (s.yaml) is at +5.0 deg" in wrong.detail
    # a participant standing still on a +5 deg belt against the level plane: the soles' tilt
    from fesdiagram.lab.sim_lab import standing_frame

    rng = np.random.default_rng(1)
    still = np.array([standing_frame(shoes, 1.75, 5.0, rng, 0.0003) for _ in range(200)])
    stand = ground_walk_check(still, 2.0, shoes, GroundPlane.from_slope(0.0), "s.yaml",
                              **kwargs)
    assert not stand.passed and "standing still show the belt at +5.0 deg" in stand.detail
    assert ground_walk_check(still, 2.0, shoes, GroundPlane.from_slope(5.0), "s.yaml",
                             **kwargs).passed
    # a window too short for a stance: said so, and left to the run's monitor
    short = ground_walk_check(frames[:20], 0.2, shoes, GroundPlane.from_slope(5.0), "s.yaml",
                              **kwargs)
    assert short.passed and short.detail.startswith("not measured")


def test_ground_check_needs_a_plane_for_the_scenario_slope() -> None:
    session = {FORMAT_KEY: 1, "ground": {"planes": [
        {"slope_deg": 0.0, "point_m": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0]}]}}
    assert ground_check(0.0, session, c3d=False, where="s.yaml").passed
    missing = ground_check(5.0, session, c3d=False, where="s.yaml")
    assert not missing.passed
    assert missing.detail == ("s.yaml: no ground plane for slope +5 deg (calibrated: +0 deg); "
                              "run 'fesdiagram calibrate ground --slopes ... 5'")
    none = ground_check(0.0, None, c3d=False, where="")
    assert not none.passed and "no session file (--session)" in none.detail
    # a c3d: stream has its own session calibration
    assert ground_check(5.0, None, c3d=True, where="").passed


def test_stimulator_check_fails_on_a_port_that_does_not_answer(tmp_path: Path) -> None:
    from systems.hardware.rehamove3_backend import RehaMove3Backend

    check = stimulator_check(RehaMove3Backend(str(tmp_path / "ttyNONE")), "ttyNONE")
    assert not check.passed and check.detail.startswith("no answer on ttyNONE: cannot open")


def _cli(port: str, c3d: Path, out: Path, *extra: str) -> list[str]:
    return ["run", "--hardware", "--port", port, "--markers", f"c3d:{c3d}", "--c3d-loop",
            "--yes", "--duration-s", "1", "--preflight-s", "0.5", "--out", str(out), *extra]


def test_run_prints_the_list_and_starts_when_all_pass(
    sim_c3d: Path, tmp_path: Path, capsys
) -> None:
    with FakeRehaMove3(FakeRehaMove3Params()) as fake:
        assert main(_cli(fake.device_path, sim_c3d, tmp_path)) == 0
        inits = [c for c in fake.commands if c.command == Command.ML_INIT]
    err = capsys.readouterr().err
    lines = err[err.index("pre-flight checks:"):].splitlines()[1:9]
    assert [ln.split()[0] for ln in lines] == ["PASS"] * 8, lines
    assert [ln.split("  ")[2].strip() for ln in lines][4:7] == [
        "marker labels", "ground plane", "ground slope"]
    # the stimulator answered the pre-flight Ml_init, then the run's own
    assert len(inits) == 2
    (log_path,) = tmp_path.glob("*.npz")
    assert "PASS  stimulator" in str(load(log_path)["run/preflight"])


def test_a_fail_refuses_to_start_unless_force_start(
    sim_c3d: Path, tmp_path: Path, capsys
) -> None:
    # the same walk at 50 Hz: a marker rate the 100 Hz loop cannot use fully
    rec = read_c3d(sim_c3d).resampled(0.02)
    pts = rec.markers.reshape(-1, NUM_MARKERS, 3).transpose(2, 1, 0) * 1e3
    slow = write_c3d(tmp_path / "slow.c3d", list(MARKER_LABELS), pts, 50.0)
    with FakeRehaMove3(FakeRehaMove3Params()) as fake:
        assert main(_cli(fake.device_path, slow, tmp_path / "refused")) == 2
        err = capsys.readouterr().err
        assert "FAIL  marker rate" in err and "(need >= 90 Hz)" in err
        assert "pre-flight FAILED (marker rate): not started" in err
        # nothing was started: no log, and no pulse at all (the pre-flight's own stop sends
        # only the all-channels-off update)
        assert not (tmp_path / "refused").exists() or not list((tmp_path / "refused").iterdir())
        updates = [c for c in fake.commands if c.command == Command.ML_UPDATE]
        assert updates and all(c.message.channels == () for c in updates)
        assert main(_cli(fake.device_path, slow, tmp_path / "forced", "--force-start")) in (0, 1)
    assert "starting despite FAILED checks (marker rate): --force-start" in capsys.readouterr().err
    (log_path,) = (tmp_path / "forced").glob("*.npz")
    assert "FAIL  marker rate" in str(load(log_path)["run/preflight"])


def _session(path: Path, slope_deg: float, height_m: float) -> Path:
    """A session file whose ground has one flat plane at ``slope_deg`` (labelled), ``height_m``
    above the lab origin."""
    write_section(path, "ground", {"planes": [
        {"slope_deg": slope_deg, "point_m": [0.0, 0.0, height_m], "normal": [0.0, 0.0, 1.0]}]})
    return path


def test_live_stream_uses_the_session_plane_and_needs_one_for_the_slope(
    sim_c3d: Path, tmp_path: Path, capsys
) -> None:
    """The LSL path end to end: a 100 Hz layout stream of the simulated walk."""
    import threading
    import uuid

    import pylsl

    name = "fesdiagram-test-" + uuid.uuid4().hex[:8]
    frames = read_c3d(sim_c3d).markers
    info = pylsl.StreamInfo(name, "Mocap", MARKER_PORT_SIZE, 100.0, pylsl.cf_float32, name)
    outlet = pylsl.StreamOutlet(info)
    stop = threading.Event()

    def push() -> None:
        k, start = 0, time.monotonic()
        while not stop.is_set():
            outlet.push_sample(frames[k % len(frames)].astype(np.float32).tolist())
            k += 1
            stop.wait(max(0.0, start + k * 0.01 - time.monotonic()))

    pusher = threading.Thread(target=push, daemon=True)
    pusher.start()
    try:
        with FakeRehaMove3(FakeRehaMove3Params()) as fake:
            base = ["run", "--hardware", "--port", fake.device_path, "--markers", f"lsl:{name}",
                    "--yes", "--duration-s", "2", "--preflight-s", "0.5"]
            # calibrated at +5 deg only: the default scenario walks level, so it is refused
            only5 = _session(tmp_path / "only5.yaml", 5.0, 0.0)
            assert main([*base, "--session", str(only5), "--out", str(tmp_path / "a")]) == 2
            err = capsys.readouterr().err
            assert (f"FAIL  ground plane    {only5}: no ground plane for slope +0 deg "
                    "(calibrated: +5 deg)") in err
            assert "pre-flight FAILED (ground plane): not started" in err
            # a level plane 30 mm above the walker's belt: every check passes, and the run's
            # clearance is measured from that plane (so it reads about 30 mm lower)
            raised = _session(tmp_path / "raised.yaml", 0.0, 0.03)
            # ... with the shoe calibrated from a scan of the (default) shoe with its balls on
            from tests.lab.test_calibrate_shoe import write_scan

            scan = write_scan(tmp_path / "shoe.ply")
            assert main(["calibrate", "shoe", str(scan), "--session", str(raised), "--yes"]) == 0
            assert main([*base, "--session", str(raised), "--out", str(tmp_path / "b")]) == 0
            err = capsys.readouterr().err
            assert err.count("  PASS  ") == 8, err
    finally:
        stop.set()
        pusher.join(2.0)
    (log_path,) = (tmp_path / "b").glob("*.npz")
    log = load(log_path)
    assert str(log["run/ground_plane"]).startswith(f"{raised} at +0 deg: point [0.0, 0.0, 0.03]")
    assert str(log["run/ground_plane"]).endswith(f"shoe: {raised}: {scan.resolve()}")
    # stance reads about -30 mm: the lowest clearance of each foot is below -20 mm, where the
    # walker's own floor would give about 0
    for leg in ("left", "right"):
        c = log[f"{leg}/clearance_m"]
        assert np.nanmin(c) < -0.02, leg
