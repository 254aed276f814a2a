"""A lab session rehearsed end to end against `fesdiagram sim-lab` (issue 13's checks): the
muscle identification on the stimulator with the dynamometer's force stream, the ground
calibration, and one 40 s OL + CL recording with `fesdiagram run --hardware` closing the loop
through the real driver, the real LSL client and the simulated walker, compared with the same
recording simulated offline.

The simulated lab shares the host with the system under test. On an overloaded host its
publisher can be descheduled for longer than the supervisor's 50 ms stale time; it reports
such stalls (console `stats`), and only then is a recording tried again (at most 3 times):
a failed recording with no stall of the simulated lab fails the test at once.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest
import yaml

from fesdiagram.analysis.run_summary import summarize_run
from fesdiagram.cli import main
from fesdiagram.lab.session import read_lab_session
from fesdiagram.lab.session_file import read_session
from fesdiagram.scenario.participants import load_participant
from systems.control_stages import HARDWARE_SPACING_S

REPO = Path(__file__).resolve().parents[2]
SCENARIO = REPO / "scenarios" / "protocol" / "ol_cl_1.2ms_level.yaml"
ENV = {**os.environ, "PYTHONUNBUFFERED": "1"}
RECORDING_S = 40.0
ATTEMPTS = 3
RETRY_PAUSE_S = 10.0


class Lab:
    """A running `fesdiagram sim-lab` and its console."""

    def __init__(self, proc: subprocess.Popen, port: str, name: str) -> None:
        self.proc, self.port, self.name = proc, port, name

    def say(self, line: str) -> str:
        self.proc.stdin.write(line + "\n")
        self.proc.stdin.flush()
        return self.proc.stdout.readline().strip()

    def stats(self) -> dict[str, float]:
        words = self.say("stats").split()
        assert words[:2] == ["ok", "stats"], words
        return {words[i]: float(words[i + 1]) for i in range(2, len(words), 2)}


@pytest.fixture(scope="module")
def lab():
    name = "fesdiagram-rehearsal-" + uuid.uuid4().hex[:8]
    proc = subprocess.Popen(
        [sys.executable, "-m", "fesdiagram.cli", "sim-lab", str(SCENARIO), "--lsl", name,
         "--seed", "3"],
        cwd=REPO, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
        text=True, env=ENV,
    )
    try:
        port = proc.stdout.readline().split()[1]
        assert proc.stdout.readline().strip() == f"lsl: {name}"
        yield Lab(proc, port, name)
        assert Lab(proc, port, name).say("quit") == "ok quit"
        assert proc.wait(10) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait(10)


def _identify(lab: Lab, session: Path) -> tuple[int, list[str], list[str]]:
    """``identify --hardware`` with the dynamometer's force stream, the operator moving the
    simulated leg to each channel's dynamometer at its prompt: (exit code, channels asked,
    output lines)."""
    cmd = [sys.executable, "-m", "fesdiagram.cli", "identify", "P01", "--hardware", "--port",
           lab.port, "--force", f"lsl:{lab.name}-force", "--burst-s", "0.3", "--rest-s", "0.2",
           "--session", str(session)]
    proc = subprocess.Popen(cmd, cwd=REPO, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            stderr=subprocess.DEVNULL, text=True, env=ENV)
    asked, lines = [], []
    for line in proc.stdout:
        lines.append(line)
        if line.startswith("channel ") and "press Enter" in line:
            channel = line.split()[1].rstrip(":")
            asked.append(channel)
            assert lab.say(f"dyno {channel}") == f"ok dyno {channel}"
            proc.stdin.write("\n")
            proc.stdin.flush()
    return proc.wait(60), asked, lines


def test_identification_rehearsed_on_the_dynamometer(lab: Lab, tmp_path: Path) -> None:
    session = tmp_path / "P01.yaml"
    for _ in range(ATTEMPTS):
        lab.stats()
        rc, asked, lines = _identify(lab, session)
        stats = lab.stats()
        if rc == 0:
            break
        # a device fault (an ack > 100 ms late) is only accepted from a stalled host
        assert stats["max_gap_ms"] > 50.0 or stats["late_gaps"] > 0, "".join(lines)
    assert rc == 0, "".join(lines)
    assert asked == ["ta_left", "ta_right", "gs_left", "gs_right"]
    muscles = read_session(session)["muscles"]
    assert muscles["identified_utc"].startswith("20")
    person = load_participant("P01")
    for channel in asked:
        truth = person.muscle(channel)
        # the simulated participant's u_thr/u_max are what the method's 50-us ladder finds
        # (scenarios/participants/P01.yaml); the rehearsal must find them within one step
        assert abs(muscles[channel]["u_thr_us"] - truth.u_thr_us) <= 50.0, channel
        assert abs(muscles[channel]["u_max_us"] - truth.u_max_us) <= 50.0, channel
    log = yaml.safe_load(Path(muscles["log"]).read_text())
    bursts = log["bursts"]
    # every burst is logged with its reading: ta_left's ladder is 50 ... 450 us (saturated
    # above 400 us), so at least 9 bursts on it
    assert sum(b["channel"] == "ta_left" for b in bursts) >= 9
    assert all(b["reading"] is not None and b["source"].startswith("lsl:") for b in bursts)
    assert "stimulation stopped" in log["events"][-1]
    assert Path(muscles["log"]).with_suffix(".png").is_file()


def _calibrate_ground(lab: Lab, session: Path, monkeypatch, slopes: tuple[str, ...] = ()) -> None:
    """The ground calibration as an operator runs it: set the console's slope at each prompt."""
    assert lab.say("shoes") == "ok shoes"

    def operator(text: str) -> str:
        deg = text.split("Set the treadmill to ")[1].split(" deg")[0]
        assert lab.say(f"slope {deg}") == f"ok slope {deg}"
        time.sleep(0.3)
        return ""

    monkeypatch.setattr("builtins.input", operator)
    assert main(["calibrate", "ground", "--markers", f"lsl:{lab.name}", "--session",
                 str(session), "--participant", "P01", "--pose-s", "1",
                 *(["--slopes", *slopes] if slopes else [])]) == 0
    assert lab.say("slope 0") == "ok slope 0"


def _record(lab: Lab, session: Path, out: Path) -> tuple[subprocess.CompletedProcess, dict]:
    lab.stats()  # reset the stall counters
    run = subprocess.run(
        [sys.executable, "-m", "fesdiagram.cli", "run", str(SCENARIO), "--hardware", "--port",
         lab.port, "--markers", f"lsl:{lab.name}", "--participant", "P01", "--session",
         str(session), "--duration-s", str(RECORDING_S), "--yes", "--out", str(out)],
        cwd=REPO, capture_output=True, text=True, env=ENV, timeout=180,
    )
    return run, lab.stats()


def test_recording_rehearsed_against_sim_lab_matches_offline(lab: Lab, tmp_path: Path,
                                                             monkeypatch, capsys) -> None:
    session = tmp_path / "P01.yaml"
    _calibrate_ground(lab, session, monkeypatch)
    assert lab.say("speed 1.2").startswith("ok speed 1.2")
    # walk sync: the walker restarts at the run's Ml_init, so the recording starts on the
    # offline simulation's first stride
    assert lab.say("walk sync").startswith("ok walk 1.2 m/s +0 deg")
    for attempt in range(1, ATTEMPTS + 1):
        out = tmp_path / f"attempt{attempt}"
        run, stats = _record(lab, session, out)
        logs = sorted(out.glob("*.npz"))
        summary = summarize_run(logs[0]) if logs else None
        ok = (run.returncode == 0 and summary is not None and summary.missed_deadlines == 0
              and "end:  completed" in run.stdout)
        if ok:
            break
        stalled = stats["max_gap_ms"] > 50.0 or stats["late_gaps"] > 0
        with capsys.disabled():
            print(f"\nrecording attempt {attempt}: rc {run.returncode}, "
                  f"{summary.missed_deadlines if summary else '-'} missed deadlines, "
                  f"sim-lab stats {stats}")
        assert stalled, f"the recording failed with no stall of the simulated lab:\n" \
                        f"{run.stdout}\n{run.stderr[-3000:]}"
        time.sleep(RETRY_PAUSE_S)  # a host busy with other jobs is often quieter a bit later
    assert ok, f"the host stalled the simulated lab in all {ATTEMPTS} attempts"
    # every pre-flight check passed with the rehearsed ground calibration (no --force-start)
    assert "FAIL" not in run.stderr.split("HARDWARE RUN")[0]
    assert summary.duration_s == pytest.approx(RECORDING_S, abs=0.02)
    # the checks: valid clearance in >= 95 % of samples on both legs, both TAs
    # stimulated, 0 missed deadlines
    assert min(summary.valid_share) >= 0.95, summary
    assert min(summary.ta_charge_mc) > 0.0, summary
    assert summary.missed_deadlines == 0

    # offline: the same scenario with the staged control step every real-time run uses
    # (fesdiagram/runs/realtime/runner.py, realtime_stage_spacing), so both compute the command
    # from the same frame
    staged = tmp_path / SCENARIO.name
    staged.write_text(SCENARIO.read_text() + f"stage_spacing_s: {HARDWARE_SPACING_S!r}\n")
    offline_dir = tmp_path / "offline"
    assert main(["simulate", str(staged), "--participant", "P01", "--duration-scale",
                 repr(RECORDING_S / 180.0), "--out", str(offline_dir), "--no-plot",
                 "--quiet"]) == 0
    offline = summarize_run(next(offline_dir.glob("*.npz")))
    with capsys.disabled():
        print(f"\nrehearsed vs offline, {RECORDING_S:g} s OL+CL (left, right):"
              f"\n  MTC [mm]      {[round(1e3 * v, 2) for v in summary.mtc_m]} vs "
              f"{[round(1e3 * v, 2) for v in offline.mtc_m]}"
              f"\n  TA charge [mC] {[round(v, 3) for v in summary.ta_charge_mc]} vs "
              f"{[round(v, 3) for v in offline.ta_charge_mc]}"
              f"\n  cycles        {summary.cycles} vs {offline.cycles}; valid "
              f"{summary.valid_share}; missed deadlines {summary.missed_deadlines}")
    # same participant, same seeds: the rehearsal and the simulation agree within 15 %
    # (the check); they differ by the link's latency and the walker's head start
    for leg in (0, 1):
        for what in ("mtc_m", "ta_charge_mc"):
            a, b = getattr(summary, what)[leg], getattr(offline, what)[leg]
            assert math.isfinite(a) and math.isfinite(b)
            assert abs(a - b) <= 0.15 * abs(b), (what, leg, a, b)


def _session(lab: Lab, args: list[str], out: Path) -> int:
    """``fesdiagram session`` as an operator runs it on an overloaded host: a recording that
    ended on a fault while the simulated lab stalled is resumed (the command's own resume),
    at most ATTEMPTS times; a fault without a stall fails the test."""
    for _ in range(ATTEMPTS):
        lab.stats()
        rc = main(args)
        stats = lab.stats()
        faulted = [r for r in read_lab_session(out).recordings
                   if r.status in ("fault", "error")
                   or (r.status == "refused" and "marker rate" in r.end_reason)]
        if not faulted:
            return rc
        assert stats["max_gap_ms"] > 50.0 or stats["late_gaps"] > 0, (faulted, stats)
    return rc


def test_session_refuses_resumes_and_analyzes(lab: Lab, tmp_path: Path, monkeypatch,
                                              capsys) -> None:
    session = tmp_path / "P01.yaml"
    _calibrate_ground(lab, session, monkeypatch, slopes=("0",))  # no plane for +5 deg
    assert lab.say("walk").startswith("ok walk")
    out = tmp_path / "P01"
    (out / "earlier_run.partial").mkdir(parents=True)  # chunks of a recording cut short
    capsys.readouterr()
    base = ["session", "--participant", "P01", "--hardware", "--port", lab.port, "--markers",
            f"lsl:{lab.name}", "--session", str(session), "--out", str(out),
            "--only", "off_1.2ms_level", "--only", "ol_cl_1.2ms_incline5", "--duration-s", "8",
            "--preflight-s", "1", "--yes", "--permutations", "20"]
    # file order: off_1.2ms_level runs; ol_cl_1.2ms_incline5's pre-flight FAILs (no ground
    # plane for +5 deg): refused, the session stops (exit 2) and says how to resume
    assert _session(lab, base, out) == 2
    captured = capsys.readouterr()
    assert "unrecovered chunk folder(s)" in captured.err and "earlier_run.partial" in \
        captured.err
    assert "ol_cl_1.2ms_incline5 refused: pre-flight FAILED (" in captured.err
    assert "no ground plane for slope +5 deg" in captured.err
    doc = read_lab_session(out)
    recs = {r.name: r for r in doc.recordings}
    assert [r.name for r in doc.recordings] == ["off_1.2ms_level", "ol_cl_1.2ms_incline5"]
    assert recs["off_1.2ms_level"].status == "done", recs
    assert recs["off_1.2ms_level"].end_reason == "completed"
    assert (out / recs["off_1.2ms_level"].log).is_file()
    assert recs["ol_cl_1.2ms_incline5"].status == "refused"
    assert doc.calibration["ground"]["planes"][0]["slope_deg"] == 0.0
    assert "name: P01" in doc.participant_yaml
    # resumed: only the refused recording runs again (knowingly without its plane), then the
    # folder is analysed; the operator sets the treadmill to the +5 deg the session asks for
    # (on a level belt the run's ground monitor would stop it: GROUND_MISMATCH, issue 26)
    lab.say("slope 5")
    assert _session(lab, [*base, "--force-start"], out) == 0
    out_text = capsys.readouterr().out
    assert "resuming, 1 of 2 recordings done" in out_text
    assert "recording 1/2 off_1.2ms_level" not in out_text  # done: not run again
    doc = read_lab_session(out)
    assert [r.status for r in doc.recordings] == ["done", "done"]
    assert (out / "report" / "summary.md").is_file()
