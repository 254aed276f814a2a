"""``fesdiagram validate`` end to end, and the refusal of a participant whose swing targets
cannot be met (issue 11, items 4 and 6)."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from fesdiagram.cli import main
from fesdiagram.errors import UserInputError
from fesdiagram.scenario.loading import load_scenario
from fesdiagram.scenario.schema import PARTICIPANTS_DIR, PROTOCOL_DIR
from fesdiagram.studies.protocol import plan_runs


def test_validate_writes_a_passing_report_with_the_recordings(tmp_path: Path, real_data,
                                                              capsys) -> None:
    recordings = tmp_path / "recordings"
    recordings.mkdir()
    # One real recording with three shoe markers (Qualisys: FM1, FM5, FCC) keeps this short.
    shutil.copy(real_data / "c3d-qualisys-fm1fm5" / "Qualisys.c3d", recordings)
    out = tmp_path / "val"
    code = main([
        "validate", "--participants", "P01", "--duration-scale", "0.2", "--jobs", "2",
        "--recordings", str(recordings), "--out", str(out), "--quiet",
    ])
    # 36 s walks of P01 in all 18 conditions, and the response-to-assistance experiments:
    # every band holds (exit 0).
    assert code == 0
    md = (out / "validation.md").read_text()
    assert md.startswith("# How close is the simulated walker to real walking?")
    assert "**PASS**" in md and "**FAIL**" not in md
    # The table has the recording's column and its toe-marker row.
    assert "| Qualisys |" in md and "Qualisys" in md.split("## Checks")[1].splitlines()[2]
    for name in ("index.html", "clearance_profile.png", "joint_angles.png", "event_timing.png",
                 "assist_adaptation.png", "random_perturbations.png"):
        assert (out / name).stat().st_size > 1000, name
    # The response to assistance (issue 23): its checks, each with its source, and the four
    # conditions side by side.
    section = md.split("## Response to assistance")[1]
    assert "Noel, Fortin & Bouyer 2009" in section and "Langzam et al. 2007" in section
    assert "### The protocol's four conditions" in section
    assert all(f"| {c} |" in section for c in ("OFF", "FD", "OL", "CL"))
    # The IMU clearance (issue 28): the analytic walks, P01's 18 walker logs and the
    # recording, each preset's bands as checks in the table and the section's own tables.
    imu = md.split("## IMU clearance")[1]
    assert "| IMU MTC bias, absolute | analytic, Xsens MTw Awinda 1x" in md.split("## Checks")[1]
    for source in ("analytic", "walker", "recordings"):
        assert f"| IMU MTC 95 % limits, the larger absolute | {source}, Xsens MTw Awinda 1x" in imu
    assert "| recordings/Qualisys.c3d | Bosch BMI270 | 2x |" in imu  # every preset reported
    # 18 logs (6 FES OFF, 6 FD, 6 FD + OL + CL) and one replay; a rerun resumes from them.
    assert len(list((out / "logs" / "P01").glob("*.npz"))) == 18
    assert (out / "replays" / "Qualisys.npz").is_file()
    # fesdiagram conditions on the same protocol logs: per speed and slope the four
    # conditions, then their means over the scenarios
    capsys.readouterr()
    assert main(["conditions", str(out / "logs")]) == 0
    rows = [[c.strip() for c in line.split("|")[1:-1]]
            for line in capsys.readouterr().out.splitlines()[2:]]
    assert len(rows) == 6 * 4 + 4
    means = {r[2]: r for r in rows if r[0] == "all"}
    assert set(means) == {"OFF", "FD", "OL", "CL"}
    # TA charge only where a TA is driven (OL, CL); the GS foot drop lowers the toe (FD < OFF)
    assert float(means["OFF"][9]) == 0.0 and float(means["FD"][9]) == 0.0
    assert float(means["OL"][9]) > 0.0 and float(means["CL"][9]) > 0.0
    assert float(means["FD"][4]) < float(means["OFF"][4])
    assert main(["conditions", str(tmp_path / "nothing")]) == 2  # no such folder


def unreachable_participant(tmp_path: Path) -> Path:
    """P03 asking for a 30 mm MTC with a 35 mm MX1: on a -5 deg belt (x 1.55: 46.5 mm) her
    body and the default shoe cannot reach it within +-2 SD of the normative angles."""
    text = (PARTICIPANTS_DIR / "P03.yaml").read_text()
    assert "target_mtc_m: 0.014" in text
    text = text.replace("target_mtc_m: 0.014", "target_mtc_m: 0.03")
    path = tmp_path / "P03_high.yaml"
    path.write_text(text)
    return path


def test_unreachable_swing_targets_are_refused_when_loaded(tmp_path: Path) -> None:
    path = unreachable_participant(tmp_path)
    with pytest.raises(UserInputError) as err:
        load_scenario(PROTOCOL_DIR / "off_0.7ms_decline5.yaml", participant=str(path))
    message = str(err.value)
    # The file, the field, its value and the allowed range.
    for part in (str(path), "target_mtc_m", "got 0.03 m", "allowed: a target within 2 mm"):
        assert part in message, message
    # The protocol refuses it before anything runs: no log is written.
    out = tmp_path / "protocol"
    with pytest.raises(UserInputError):
        plan_runs(out, [str(path)], scenarios=sorted(PROTOCOL_DIR.glob("*.yaml")))
    assert not out.exists()


def test_unreachable_targets_exit_code_2_from_the_cli(tmp_path: Path, capsys) -> None:
    path = unreachable_participant(tmp_path)
    code = main(["simulate", str(PROTOCOL_DIR / "off_0.7ms_decline5.yaml"), "--participant",
                 str(path), "--out", str(tmp_path)])
    assert code == 2
    assert "target_mtc_m" in capsys.readouterr().err
    assert not list(tmp_path.glob("*.npz"))
