"""``resolve_participants``: a cohort given as names, participant files and folders of them (the
protocol's ``--participants``, a sweep's ``participants``)."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from fesdiagram.errors import UserInputError
from fesdiagram.scenario.participants import (
    COHORT_SUMMARY,
    participant_names,
    resolve_participants,
)
from fesdiagram.scenario.schema import PARTICIPANTS_DIR


def _folder(tmp_path: Path, *names: str) -> Path:
    folder = tmp_path / "cohort"
    folder.mkdir()
    for name in names:
        shutil.copy(PARTICIPANTS_DIR / "P01.yaml", folder / f"{name}.yaml")
    return folder


def test_names_files_and_folders_in_order(tmp_path: Path) -> None:
    folder = _folder(tmp_path, "V002", "V001", "V010")
    (folder / COHORT_SUMMARY).write_text("n: 3\n")  # the cohort's summary is no participant
    (folder / "notes.txt").write_text("not a participant")
    single = tmp_path / "mine.yml"
    shutil.copy(PARTICIPANTS_DIR / "P02.yaml", single)
    got = resolve_participants(["P03", str(folder), str(single)])
    # Packaged names stay names; a folder gives its files sorted by name, then the file.
    assert got == ["P03", str(folder / "V001.yaml"), str(folder / "V002.yaml"),
                   str(folder / "V010.yaml"), str(single)]


def test_nothing_given_is_the_packaged_cohort() -> None:
    assert resolve_participants(None) == participant_names() == resolve_participants([])
    assert participant_names() == ["P01", "P02", "P03", "P04", "P05", "P06"]


def test_relative_paths_next_to_the_sweep_file_first(tmp_path: Path, monkeypatch) -> None:
    _folder(tmp_path, "V001")
    monkeypatch.chdir(PARTICIPANTS_DIR)  # not where the folder is
    got = resolve_participants(["cohort"], relative_to=tmp_path)
    assert got == [str(tmp_path / "cohort" / "V001.yaml")]


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda tmp: str(tmp / "nowhere"), r"--participants: got '.*nowhere': no such "
                                            r"participant, file or folder; allowed: a name in "
                                            r"scenarios/participants/ \(P01, "),
        (lambda tmp: "P99", r"got 'P99': no such participant"),
        (lambda tmp: str(_folder(tmp)), r"--participants: folder '.*cohort' holds no "
                                        r"participant files \(\*.yaml\); make one with "
                                        r"'fesdiagram cohort"),
    ],
)
def test_bad_values_are_named(tmp_path: Path, make, match: str) -> None:
    with pytest.raises(UserInputError, match=match):
        resolve_participants([make(tmp_path)])


def test_two_participants_of_one_name_are_refused(tmp_path: Path) -> None:
    folder = _folder(tmp_path, "P01")
    # Their logs would share <out>/P01/: refused, naming both files.
    with pytest.raises(UserInputError, match=r"two participants named 'P01' \(P01 and .*cohort/"
                                             r"P01.yaml\)"):
        resolve_participants(["P01", str(folder)], what="--participants")
