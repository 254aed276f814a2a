"""``fesdiagram cohort``: participant files drawn from the population, each checked as P01-P06
are, byte for byte reproducible, redraws counted with their reasons, and the folder taken by
``protocol --participants DIR`` and by sweeps (``participants: DIR``)."""

from __future__ import annotations

import dataclasses
import re
import shutil
from pathlib import Path

import pytest
import yaml

from fesdiagram.cli import main
from fesdiagram.logs import is_complete, load
from fesdiagram.scenario.participants import load_participant
from fesdiagram.scenario.schema import PROTOCOL_DIR
from fesdiagram.studies.cohort import make_cohort, participant_stream
from fesdiagram.studies.population import POPULATION, LogNormal, Normal, draw_values
from fesdiagram.studies.sweep import load_sweep, plan_sweep
from systems.plant.identification import identify_participant

SEED = 2  # its first two participants pass on their first draw (measured), in about 15 s


@pytest.fixture(scope="module")
def cohort(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``fesdiagram cohort 2 --seed 2``: validated at every protocol speed and slope."""
    out = tmp_path_factory.mktemp("cohort") / "C"
    assert main(["cohort", "2", "--seed", str(SEED), "--out", str(out), "--jobs", "2",
                 "--quiet"]) == 0
    return out


def test_files_load_validate_and_say_where_they_came_from(cohort: Path) -> None:
    files = sorted(p.name for p in cohort.iterdir())
    assert files == ["V001.yaml", "V002.yaml", "cohort.yaml"]
    for name in ("V001", "V002"):
        text = (cohort / f"{name}.yaml").read_text()
        # The header records the seed, the generator's version and how to make it again.
        assert f"cohort of seed {SEED}" in text and "cohort generator 1" in text
        assert f"fesdiagram cohort N --seed {SEED}" in text
        person = load_participant(str(cohort / f"{name}.yaml"))  # loads and validates
        assert person.name == name
        # On the identification's ladder, as the simulated identification finds them.
        found = identify_participant(person)
        for channel, result in found.items():
            muscle = person.muscle(channel)
            assert (result.u_thr_us, result.u_max_us) == (muscle.u_thr_us, muscle.u_max_us)
    summary = yaml.safe_load((cohort / "cohort.yaml").read_text())
    assert summary["n"] == 2 and summary["seed"] == SEED
    assert summary["generator_version"] == 1 and summary["participants"] == ["V001", "V002"]
    # Every draw is accounted for: the participants plus the redraws.
    assert summary["draws"] == 2 + summary["redraws"]
    assert sum(summary["redraws_by_reason"].values()) == summary["redraws"]
    assert "validates for the 18 protocol recordings" in summary["checks"][2]
    # The cohort's statistics stand next to the population's (10 000 unvalidated draws).
    stats = summary["statistics"]
    assert stats["height_m"]["cohort"].keys() <= {"male", "female"}
    assert stats["height_m"]["population"]["male"]["mean"] == pytest.approx(1.756, abs=0.003)
    assert stats["height_m"]["distribution"].startswith("men normal 1.756 ± 0.069")
    assert stats["female_fraction"]["population"] == pytest.approx(0.5, abs=0.02)
    assert stats["target_mtc_m"]["population"]["mean"] == pytest.approx(0.012, abs=0.0005)
    assert stats["target_mtc_m"]["cohort"]["n"] == 2


def test_same_n_and_seed_same_files_byte_for_byte(cohort: Path, tmp_path: Path) -> None:
    again = tmp_path / "again"
    # One process instead of two: the same files (each participant has its own stream).
    assert main(["cohort", "2", "--seed", str(SEED), "--out", str(again), "--jobs", "1",
                 "--quiet"]) == 0
    for name in ("V001.yaml", "V002.yaml", "cohort.yaml"):
        assert (again / name).read_bytes() == (cohort / name).read_bytes(), name
    # A smaller cohort of the same seed is its first participants, byte for byte.
    one = tmp_path / "one"
    assert main(["cohort", "1", "--seed", str(SEED), "--out", str(one), "--quiet"]) == 0
    assert (one / "V001.yaml").read_bytes() == (cohort / "V001.yaml").read_bytes()
    # Another seed, or another participant of this seed: other people.
    first = draw_values(POPULATION, participant_stream(SEED, 0))
    assert first == draw_values(POPULATION, participant_stream(SEED, 0))
    assert first != draw_values(POPULATION, participant_stream(SEED + 1, 0))
    assert first != draw_values(POPULATION, participant_stream(SEED, 1))


def test_protocol_runs_every_recording_of_the_folder(cohort: Path, tmp_path: Path,
                                                     capsys) -> None:
    out = tmp_path / "protocol"
    # cohort.yaml beside the participants is not one of them.
    assert main(["protocol", "--participants", str(cohort), "--jobs", "2", "--duration-scale",
                 "0.005", "--out", str(out), "--quiet"]) == 0
    assert "36 run, 0 skipped" in capsys.readouterr().out
    logs = sorted(out.glob("*/*.npz"))
    # 2 participants x 18 recordings, in <out>/<participant>/<scenario>.npz.
    assert len(logs) == 36 and all(is_complete(p) for p in logs)
    assert {p.parent.name for p in logs} == {"V001", "V002"}
    log = load(out / "V002" / "fd_0.7ms_level.npz")
    # The log carries the cohort participant's own values (its leg proportions too).
    person = load_participant(str(cohort / "V002.yaml"))
    assert f"height_m: {person.height_m}" in log.participant_yaml
    assert f"thigh_fraction: {person.segments.thigh_fraction}" in log.participant_yaml


def test_sweep_takes_a_folder_next_to_the_sweep_file(cohort: Path, tmp_path: Path) -> None:
    shutil.copytree(cohort, tmp_path / "people")
    sweep = tmp_path / "sweep.yaml"
    sweep.write_text(f"""
scenario: {PROTOCOL_DIR / "ol_cl_1.2ms_level.yaml"}
participants: people
set: {{duration_s: 2.0}}
grid:
  assist_as_needed.kp_us_per_mm: [15.0, 25.0]
""")
    spec = load_sweep(sweep)
    assert [Path(p).name for p in spec.participants] == ["V001.yaml", "V002.yaml"]
    points = plan_sweep(spec)
    # 2 gains x the folder's 2 participants, named by their files, each point's scenario
    # carrying the whole participant of its file.
    assert [p.participant for p in points] == ["V001", "V002", "V001", "V002"]
    person = load_participant(str(cohort / "V002.yaml"))
    assert f"mass_kg: {person.mass_kg}" in points[3].scenario_yaml


@pytest.mark.parametrize("text, match", [
    ("participants: empty", "field 'participants': folder '.*empty' holds no participant files"),
    ("participants: [P01, nowhere]", "field 'participants': got 'nowhere': no such participant"),
])
def test_sweep_folder_errors(tmp_path: Path, text: str, match: str) -> None:
    (tmp_path / "empty").mkdir()
    sweep = tmp_path / "sweep.yaml"
    sweep.write_text(f"{text}\ngrid: {{seed: [1, 2]}}\n")
    with pytest.raises(Exception, match=match):
        load_sweep(sweep)


def test_a_draw_the_swing_cannot_reach_is_redrawn_and_counted(tmp_path: Path) -> None:
    # MTC targets around 20 mm: on the -5 deg belt at 0.7 m/s the target is 1.33 times that,
    # which the swing of many bodies cannot reach within 2 SD of the normative joints.
    population = dataclasses.replace(
        POPULATION, target_mtc_m=LogNormal(0.02, 0.25, 0.012, 0.03),
        mx1_above_mtc_m=Normal(0.01, 0.002, 0.005, 0.015))
    decline = PROTOCOL_DIR / "off_0.7ms_decline5.yaml"
    result = make_cohort(1, 7, tmp_path / "C", jobs=1, scenarios=[decline],
                         population=population, progress=False)
    reasons = result.redraws_by_reason()
    # Seed 7's first draw is refused by the swing fit (measured), with the field and the
    # condition, and its second passes.
    assert reasons == {"protocol: target_mtc_m at 0.7 m/s, -5 deg": 1}, reasons
    assert all("allowed" in r.message for r in result.redraws)
    summary = yaml.safe_load((tmp_path / "C" / "cohort.yaml").read_text())
    assert summary["redraws_by_reason"] == reasons
    assert summary["redrawn_participants"] == {"V001": len(result.redraws)}
    assert summary["draws"] == 1 + len(result.redraws)
    assert "off_0.7ms_decline5" in summary["checks"][2]
    # The accepted draw reaches its targets there.
    text = (tmp_path / "C" / "V001.yaml").read_text()
    assert f"accepted on draw {len(result.redraws) + 1} of its stream" in text
    from fesdiagram.studies.protocol import validate_files

    assert validate_files(str(tmp_path / "C" / "V001.yaml"), [decline], 1.0)[0] is None


def test_a_population_nobody_passes_stops_and_writes_nothing(tmp_path: Path, capsys) -> None:
    # u_max twice the recruitment constant above u_thr: the identification always finds it a
    # step or more lower, so no draw passes.
    population = dataclasses.replace(POPULATION, span_per_tau=Normal(2.0, 0.01, 1.95, 2.05))
    with pytest.raises(RuntimeError, match=r"V001: none of 2 draws passed; the last: \w+: drawn "
                                           r"u_thr_us/u_max_us .* the identification finds"):
        make_cohort(1, 1, tmp_path / "C", jobs=1, scenarios=[], population=population,
                    max_draws=2, progress=False)
    assert not (tmp_path / "C").exists()


@pytest.mark.parametrize("args, match", [
    (["0", "--seed", "1"], r"N: got 0, must be an integer in \[1, 10000\]"),
    (["10001", "--seed", "1"], r"N: got 10001, must be an integer in \[1, 10000\]"),
    (["5", "--seed", "-1"], r"--seed: got -1, must be an integer in \[0, 4294967295\]"),
    (["5", "--seed", "1", "--jobs", "0"], r"--jobs: got 0, must be an integer >= 1"),
    (["5", "--seed", "1", "--out-is-full"], r"--out: folder .* is not empty; must be a new or "
                                            r"empty folder"),
])
def test_bad_arguments_exit_2_naming_the_flag_and_range(tmp_path: Path, capsys, args: list[str],
                                                        match: str) -> None:
    out = tmp_path / "C"
    full = "--out-is-full" in args
    if full:
        args = args[:-1]
        out.mkdir()
        (out / "V001.yaml").write_text("name: V001\n")
    assert main(["cohort", *args, "--out", str(out), "--quiet"]) == 2
    assert re.search(match, capsys.readouterr().err)
    # Nothing was drawn or written (the full folder keeps only its own file).
    written = sorted(p.name for p in out.iterdir()) if out.exists() else []
    assert written == (["V001.yaml"] if full else [])
