"""How the protocol spreads its work: validation per participant and speed, runs longest first,
and a bad input still stopping it before anything runs, with the first error in protocol order."""

from __future__ import annotations

from pathlib import Path

import pytest

from fesdiagram.errors import UserInputError
from fesdiagram.scenario.schema import PARTICIPANTS_DIR, PROTOCOL_DIR, protocol_files
from fesdiagram.studies.protocol import (
    expected_cost,
    run_protocol,
    validation_groups,
)


def test_validation_groups_are_the_walking_speeds(tmp_path: Path) -> None:
    files = protocol_files()
    groups = validation_groups(files)
    # the 18 recordings at two speeds: the 9 files of each speed validate together (their
    # swing fits: level ground, then -5 and +5 deg from it)
    assert [len(g) for g in groups] == [9, 9]
    for group in groups:
        speeds = {files[i].stem.split("_")[-2] for i in group}
        assert len(speeds) == 1, speeds
    assert sorted(i for g in groups for i in g) == list(range(18))
    # a file that does not say its speed, or cannot be read, is validated on its own
    no_speed = tmp_path / "no_speed.yaml"
    no_speed.write_text("name: x\ncondition: fes_off\nstation: !SimulatedWalker {}\n")
    broken = tmp_path / "broken.yaml"
    broken.write_text("name: [unclosed\n")
    assert validation_groups([files[0], no_speed, files[1], broken]) == [[0, 2], [1], [3]]


def test_runs_are_handed_out_longest_first() -> None:
    cost = {f.stem: expected_cost(f, 1.0) for f in protocol_files()}
    # 180 s of OL + CL costs most (207 us per tick), then 180 s of FD (170 us), then the
    # 60 s FES OFF recordings (113 us per tick, a third of the time)
    assert cost["ol_cl_1.2ms_level"] > cost["fd_1.2ms_level"] > cost["off_1.2ms_level"]
    assert cost["ol_cl_1.2ms_level"] == pytest.approx(180.0)
    assert cost["off_0.7ms_decline5"] == pytest.approx(60.0 * 0.55)
    # the duration scale scales it
    half = expected_cost(PROTOCOL_DIR / "fd_0.7ms_level.yaml", 0.5)
    assert half == pytest.approx(0.5 * 180 * 0.82)


def _unreachable(tmp_path: Path, name: str) -> Path:
    """P03 asking for a 30 mm MTC: unreachable on the -5 deg belt (see test_validate_command)."""
    text = (PARTICIPANTS_DIR / "P03.yaml").read_text().replace(
        "target_mtc_m: 0.014", "target_mtc_m: 0.03"
    )
    path = tmp_path / f"{name}.yaml"
    path.write_text(text)
    return path


def test_a_bad_participant_at_one_speed_stops_the_protocol_in_protocol_order(
    tmp_path: Path,
) -> None:
    first, second = _unreachable(tmp_path, "first_bad"), _unreachable(tmp_path, "second_bad")
    files = [PROTOCOL_DIR / "fd_1.2ms_level.yaml", PROTOCOL_DIR / "off_0.7ms_decline5.yaml"]
    out = tmp_path / "out"
    with pytest.raises(UserInputError) as err:
        run_protocol(out, ["P01", str(first), str(second)], jobs=2, duration_scale=0.01,
                     scenarios=files, progress=False)
    message = str(err.value)
    # the first failing participant in protocol order (both fail, on the 0.7 m/s file), named
    # with the field and its allowed range; nothing ran, so no log was written
    assert "first_bad" in message and "second_bad" not in message, message
    assert "target_mtc_m" in message and "allowed" in message, message
    assert not list(out.glob("**/*.npz"))
