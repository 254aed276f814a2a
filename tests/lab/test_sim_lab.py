"""`fesdiagram sim-lab`'s console (shoes, stand, walk, dyno, stats) and the ground calibration
rehearsed against it over LSL, prompted in turn, as an operator would run it."""

from __future__ import annotations

import math
import os
import subprocess
import sys
import time
import uuid
from pathlib import Path

import numpy as np
import pytest

from fesdiagram.cli import main
from fesdiagram.lab.session_file import read_session
from systems.ground_plane import GroundPlane

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture()
def sim_lab():
    name = "fesdiagram-sim-lab-test-" + uuid.uuid4().hex[:8]
    proc = subprocess.Popen(
        [sys.executable, "-m", "fesdiagram.cli", "sim-lab", "--lsl", name, "--seed", "7"],
        cwd=REPO, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        text=True, env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    try:
        first, second = proc.stdout.readline(), proc.stdout.readline()
        yield proc, first.strip(), second.strip(), name
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait(10)


def _say(proc, line: str) -> str:
    proc.stdin.write(line + "\n")
    proc.stdin.flush()
    return proc.stdout.readline().strip()


def test_prints_port_and_lsl_and_answers_the_console(sim_lab) -> None:
    proc, first, second, name = sim_lab
    assert first.startswith("port: /dev/") and second == f"lsl: {name}"
    assert _say(proc, "slope 10") == "ok slope 10"
    assert _say(proc, "speed 1.2") == "ok speed 1.2"
    assert _say(proc, "slope 40").startswith("error: slope: got '40', must be one number in")
    assert _say(proc, "stand") == "ok stand"
    assert _say(proc, "dyno ta_middle").startswith("error: dyno: got 'ta_middle', must be one "
                                                  "channel of ta_left, ta_right")
    assert _say(proc, "dyno gs_right") == "ok dyno gs_right"
    assert _say(proc, "walk fast").startswith("error: walk: got 'fast'")
    # the walker walks at 0.4-1.6 m/s only (systems/plant Treadmill)
    assert _say(proc, "speed 0") == "ok speed 0"
    assert _say(proc, "walk").startswith("error: walk: the walker needs speed in [0.4, 1.6]")
    assert _say(proc, "speed 1.2") == "ok speed 1.2"
    assert _say(proc, "walk").startswith("ok walk 1.2 m/s +10 deg (walker seed ")
    # the belt tilted under the walker: a new walker at the new slope
    assert _say(proc, "slope 5").startswith("ok slope 5; walk 1.2 m/s +5 deg (walker seed ")
    assert _say(proc, "stats").startswith("ok stats frames ")
    # what goes wrong in a lab, typed in (fesdiagram/lab/sim_lab_faults.py)
    assert _say(proc, "fault swap left") == "ok fault swap LPP2<->LHEEL"
    assert _say(proc, "fault ack-late 300") == "ok fault ack-late 300 ms"
    assert _say(proc, "fault") == "ok faults: LPP2<->LHEEL, answers 300 ms late"
    assert _say(proc, "fault clear") == "ok fault clear"
    assert _say(proc, "jump").startswith("error: unknown command 'jump'")
    assert _say(proc, "quit") == "ok quit"
    assert proc.wait(10) == 0


def test_ground_calibration_rehearsed_against_sim_lab(sim_lab, tmp_path: Path, monkeypatch,
                                                      capsys) -> None:
    proc, _, _, name = sim_lab
    prompts: list[str] = []

    def operator(text: str) -> str:
        """Set the treadmill as the prompt asks (the sim-lab's console), then press Enter."""
        prompts.append(text)
        deg = text.split("Set the treadmill to ")[1].split(" deg")[0]
        assert _say(proc, f"slope {deg}") == f"ok slope {deg}"
        time.sleep(0.3)  # the frames at the new slope reach the client
        return ""

    monkeypatch.setattr("builtins.input", operator)
    session = tmp_path / "P01.yaml"
    assert main(["calibrate", "ground", "--markers", f"lsl:{name}", "--session", str(session),
                 "--participant", "P01", "--pose-s", "1"]) == 0
    assert len(prompts) == 2 and "10 deg" in prompts[1]
    assert "angle between poses" in capsys.readouterr().out
    ground = read_session(session)["ground"]
    # a live 1 s pose at 100 Hz: about 100 frames each
    assert ground["poses"]["level"]["frames"] >= 60
    assert abs(ground["angle_between_poses_deg"] - 10.0) < 0.1
    # the simulated belt is GroundPlane.from_slope: recovered within 0.2 deg and 1 mm over the
    # treadmill area at every protocol slope (the check)
    grid = np.array([[x, y] for x in np.linspace(-0.5, 0.5, 5) for y in (-0.3, 0.0, 0.3)])
    for entry in ground["planes"]:
        slope = entry["slope_deg"]
        got = GroundPlane(entry["point_m"], entry["normal"])
        truth = GroundPlane.from_slope(slope)
        err = math.degrees(math.acos(min(1.0, float(got.normal @ truth.normal))))
        assert err < 0.2, slope
        h = lambda p: (p.offset_m - grid @ p.normal[:2]) / p.normal[2]  # noqa: E731
        assert np.max(np.abs(h(got) - h(truth))) < 1e-3, slope
    assert _say(proc, "quit") == "ok quit"
