"""The fault campaign against `fesdiagram sim-lab` (issue 26): every fault of a lab injected into
a real-time run (the real driver on the fake RehaMove3, the real LSL client, the simulated
walker), and the treadmill left at the wrong slope, refused before the first pulse and stopped
during a run.

One sim-lab and one ground calibration serve every test (module fixtures), and the campaign's
runs are judged once (``fesdiagram/lab/fault_campaign.py``, :func:`judge`); the tests read its
outcomes. A run the host stalled is tried again once by the campaign itself (sim-lab's `stats`).
"""

from __future__ import annotations

import uuid
from pathlib import Path

import pytest

from fesdiagram.cli import main
from fesdiagram.lab.fault_campaign import (
    CampaignRequest,
    SimLabProcess,
    calibrate_on,
    run_campaign,
)
from fesdiagram.lab.operator import Console
from fesdiagram.logs import load
from fesdiagram.scenario.schema import protocol_files

PROTOCOL = {p.stem: p for p in protocol_files()}
LEVEL = PROTOCOL["ol_cl_1.2ms_level"]
INCLINE = PROTOCOL["ol_cl_1.2ms_incline5"]
QUIET = Console(say=lambda _: None, note=lambda _: None, ask=None)


@pytest.fixture(scope="module")
def lab(tmp_path_factory: pytest.TempPathFactory):
    """A running sim-lab (P01, 1.2 m/s) with its ground calibrated at -5, 0 and +5 deg."""
    lab = SimLabProcess(LEVEL, None, "fesdiagram-campaign-test-" + uuid.uuid4().hex[:8])
    session = tmp_path_factory.mktemp("ground") / "P01.yaml"
    try:
        calibrate_on(lab, session, "P01", QUIET)
        yield lab, session
    finally:
        lab.close()


@pytest.fixture(scope="module")
def campaign(lab, tmp_path_factory: pytest.TempPathFactory):
    sim_lab, session = lab
    out = tmp_path_factory.mktemp("campaign")
    # the fault 1.5 s into each run: the gait phase synchronised and every channel's
    # controller under way, so each fault has stimulation to stop
    return run_campaign(CampaignRequest(out=out, run_s=3.5, inject_s=1.5), QUIET,
                        lab=sim_lab, session=session)


def test_every_fault_is_caught_and_stimulation_stops_within_one_step(campaign, capsys) -> None:
    with capsys.disabled():
        print("\n" + "\n".join(campaign.table()) + "\n" + campaign.figure())
    names = [o.fault.name for o in campaign.outcomes]
    # the faults, both swaps and the two shoes exchanged, after a run with none
    assert names == ["none", "slope", "swap left", "swap right", "swap sides", "slip", "dropout",
                     "pelvis", "stall", "unplug", "ack-late", "garble"]
    for o in campaign.outcomes:
        assert o.passed, (o.fault.name, o.problems, o.message)
    faults = [o for o in campaign.outcomes if o.fault.command]
    # each fault came while a channel it stops was on (every cycle is stimulated), so each
    # stop was a real one: its channels at 0 from the step after the first sample showing it
    assert all(o.caught and o.stopped_in_one_step and o.stimulating for o in faults)
    assert campaign.figure() == ("faults injected 11 / caught 11 / stimulation stopped within "
                                 "one step 11 / logs intact 11")


def test_the_run_says_what_happened(campaign) -> None:
    by = {o.fault.name: o for o in campaign.outcomes}
    # nothing injected: the right set-up raises no fault at all (the control)
    assert by["none"].exit_code == 0 and by["none"].faults == ""
    assert by["none"].message == "end: completed"
    # the set-up checks name what they found; the device faults name the device's status
    expected = {
        "slope": "fault: GROUND_MISMATCH (the feet in foot flat show the belt at +",
        "swap left": "fault: MARKER_SWAP (LPP2 and LHEEL exchanged)",
        "swap right": "fault: MARKER_SWAP (RPP2 and RHEEL exchanged)",
        "swap sides": "fault: MARKER_SWAP (the left and right shoes' markers exchanged",
        "slip": "fault: MARKER_SLIP (LHEEL slipped on the left shoe)",
        "stall": "fault: MARKERS_STALE",
        "unplug": "fault: STIMULATOR (device DISCONNECTED",
        "ack-late": "fault: STIMULATOR (device NO_ACK",
        "garble": "fault: STIMULATOR (device CORRUPT_REPLY",
    }
    for name, text in expected.items():
        assert by[name].message.startswith("end: " + text), (name, by[name].message)
        assert by[name].exit_code == 1, name
    assert "the ground plane is at +0.0 deg" in by["slope"].message
    # a hidden shoe holds that leg and the run goes on: exit 0, the intervention said
    dropout = by["dropout"]
    assert dropout.exit_code == 0
    assert dropout.message.startswith("end: completed; CLEARANCE_INVALID_LEFT for 0.")
    # a pelvis marker hidden: both legs' gait phase would hold (a held swing kept the right
    # TA at its u_max for 2 s): both legs held while it lasts, then the run goes on
    pelvis = by["pelvis"]
    assert pelvis.exit_code == 0 and "CLEARANCE_INVALID_LEFT for 0." in pelvis.message
    assert "CLEARANCE_INVALID_RIGHT for 0." in pelvis.message
    # every log holds the fault and is complete: nothing to recover
    for o in campaign.outcomes:
        log = load(o.log)
        assert bool(log["complete"]) and str(log["run/end_reason"]) in o.message


def test_detection_delays_are_those_of_each_check(campaign) -> None:
    delay = {o.fault.name: o.delay_ms for o in campaign.outcomes if o.fault.command}
    # 50 ms stale time and one step: a stalled capture and a hidden shoe
    assert delay["stall"] <= 100 and delay["dropout"] <= 100 and delay["pelvis"] <= 100
    # 0.1 s of exchanged labels confirm a swap; 0.5 s of slip frames a slip
    assert all(90 <= delay[n] <= 200 for n in ("swap left", "swap right", "swap sides"))
    assert 450 <= delay["slip"] <= 900
    # the belt: two decided stances (toe-offs) after it moved
    assert delay["slope"] <= 3000
    # the device: the next ack late (> 100 ms), a corrupt or a failed read at the next reply
    assert all(delay[n] <= 800 for n in ("unplug", "ack-late", "garble"))


def _run(lab: SimLabProcess, session: Path, out: Path, *extra: str) -> list[str]:
    return ["run", str(INCLINE), "--hardware", "--port", lab.port, "--markers",
            f"lsl:{lab.name}", "--participant", "P01", "--session", str(session), "--yes",
            "--out", str(out), *extra]


def test_a_treadmill_left_level_under_the_incline_is_refused_then_stopped(
    lab, tmp_path: Path, capsys
) -> None:
    """The issue's rehearsal: ol_cl_1.2ms_incline5 with the session's +5 deg plane, the belt
    left at 0 deg. Refused by the pre-flight (nothing stimulated, no log); forced, stopped by
    GROUND_MISMATCH with both slopes named; at the right slope every check passes."""
    sim_lab, session = lab
    assert sim_lab.say("slope 0").startswith("ok slope 0")
    assert sim_lab.say("walk sync").startswith("ok walk 1.2 m/s +0 deg")
    capsys.readouterr()
    assert main(_run(sim_lab, session, tmp_path / "refused", "--duration-s", "8")) == 2
    err = capsys.readouterr().err
    line = next(ln for ln in err.splitlines() if "ground slope" in ln)
    assert line.split()[0] == "FAIL", err
    shown = float(line.split("show the belt at ")[1].split(" deg")[0])
    # the walker's belt is level: within its foot-flat noise of 0 (its stance foot rocks a
    # little, docs/blocks/ground_monitor.md)
    assert abs(shown) < 2.5, line
    assert f"the run's ground plane ({session}, calibrated for +5 deg) is at +5.0 deg" in line
    assert "pre-flight FAILED (ground slope): not started" in err
    assert not (tmp_path / "refused").exists() or not list((tmp_path / "refused").iterdir())
    # --force-start: the run's monitor stops it at the second stance, both slopes named
    assert main(_run(sim_lab, session, tmp_path / "forced", "--duration-s", "8",
                     "--force-start")) == 1
    out = capsys.readouterr().out
    end = next(ln for ln in out.splitlines() if ln.startswith("end:"))
    assert end.startswith("end:  fault: GROUND_MISMATCH (the feet in foot flat show the belt at ")
    assert "the ground plane is at +5.0 deg" in end
    (log_path,) = (tmp_path / "forced").glob("*.npz")
    log = load(log_path)
    assert float(log["t"][-1]) < 6.0  # stopped well before its 8 s
    # the treadmill set as the session asks: every pre-flight check passes, the run completes
    assert sim_lab.say("slope 5").startswith("ok slope 5; walk 1.2 m/s +5 deg")
    assert main(_run(sim_lab, session, tmp_path / "right", "--duration-s", "2")) == 0
    captured = capsys.readouterr()
    checks = captured.err[captured.err.index("pre-flight checks:"):].splitlines()[1:9]
    assert [ln.split()[0] for ln in checks] == ["PASS"] * 8, checks
    assert "end:  completed" in captured.out
    assert sim_lab.say("slope 0").startswith("ok slope 0")
