"""Scenario schema: the packaged files load, defaults apply, bad files fail with a clear message."""

from __future__ import annotations

from pathlib import Path

import pytest

from fesdiagram.builders.station import make_station
from fesdiagram.errors import UserInputError
from fesdiagram.scenario.loading import dump_scenario, load_scenario, load_scenario_text
from fesdiagram.scenario.participants import load_participant, participant_names
from fesdiagram.scenario.schema import (
    DEFAULT_SCENARIO,
    PARTICIPANTS_DIR,
    PROTOCOL_DIR,
    C3dReplay,
    LiveMarkers,
    RehaMove3,
    Scenario,
    SimulatedWalker,
    condition_controllers,
)
from fesdiagram.scenario.seeds import derive_seed

CONDITIONS = {"off": 60.0, "fd": 180.0, "ol_cl": 180.0}
"""Protocol file prefix -> duration [s]; the ``off_*`` files hold ``condition: fes_off``."""
FILE_CONDITION = {"off": "fes_off", "fd": "fd", "ol_cl": "ol_cl"}
SPEEDS = {"0.7ms": 0.7, "1.2ms": 1.2}
SLOPES = {"decline5": -5.0, "level": 0.0, "incline5": 5.0}


def _write(tmp_path: Path, text: str, name: str = "s.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_six_participants_load() -> None:
    names = participant_names()
    # The protocol has six participants (issue 4, item 3), P01..P06.
    assert names == [f"P0{i}" for i in range(1, 7)]
    for name in names:
        person = load_participant(name)
        # The file's name field is the participant it describes.
        assert person.name == name


def test_each_load_of_a_participant_is_its_own_copy(tmp_path: Path) -> None:
    # A file is parsed once per process (a protocol worker loads it for every recording), and
    # a scenario's overrides change the copy it got, never a later load's.
    first = load_participant("P01")
    height = first.height_m
    first.height_m = height + 0.5
    assert load_participant("P01").height_m == height
    # An edited file is parsed again (the text is the key).
    edited = tmp_path / "P01.yaml"
    text = (PARTICIPANTS_DIR / "P01.yaml").read_text()
    assert f"height_m: {height}" in text
    edited.write_text(text.replace(f"height_m: {height}", "height_m: 1.5"))
    assert load_participant(str(edited)).height_m == 1.5


def test_eighteen_protocol_files_load_for_every_participant() -> None:
    files = sorted(PROTOCOL_DIR.glob("*.yaml"))
    expected = {f"{c}_{s}_{k}" for c in CONDITIONS for s in SPEEDS for k in SLOPES}
    # 3 conditions x 2 speeds x 3 slopes, named as the issue prescribes.
    assert {f.stem for f in files} == expected
    for file in files:
        condition, speed, slope = file.stem.rsplit("_", 2)
        for person in participant_names():
            s = load_scenario(file, participant=person)
            # The file name states what the file contains.
            assert (s.condition, s.speed_m_s, s.slope_deg) == (
                FILE_CONDITION[condition],
                SPEEDS[speed],
                SLOPES[slope],
            )
            # Paper: 1 min for FES OFF, 3 min for the others; p = 0.25 per cycle.
            assert s.duration_s == CONDITIONS[condition]
            assert s.delivery_probability == 0.25
            assert s.participant == person
            assert s.participant_overrides.name == person
            assert isinstance(s.station, SimulatedWalker)


def test_default_scenario_is_ol_cl_level_fast_60s() -> None:
    s = load_scenario(None)
    # The built-in default of `fesdiagram simulate` (issue 4, item 4).
    assert (s.name, s.condition, s.slope_deg, s.speed_m_s, s.duration_s) == (
        "default",
        "ol_cl",
        0.0,
        1.2,
        60.0,
    )
    assert s.participant == "P01"
    assert load_scenario(DEFAULT_SCENARIO) == s


def test_condition_defaults_and_explicit_override(tmp_path: Path) -> None:
    base = load_scenario(None)
    # ol_cl: TA left open loop, TA right closed loop, GS both legs trapezoid (paper protocol).
    assert condition_controllers(base) == {
        "left": {"ta": "trapezoid", "gs": "trapezoid"},
        "right": {"ta": "assist_as_needed", "gs": "trapezoid"},
    }
    fd = load_scenario(_write(tmp_path, "condition: fd\n"))
    assert condition_controllers(fd)["left"] == {"ta": "none", "gs": "trapezoid"}
    off = load_scenario(_write(tmp_path, "condition: fes_off\n"))
    assert off.condition == "fes_off"
    assert condition_controllers(off)["right"] == {"ta": "none", "gs": "none"}
    # Old files: an unquoted ``off`` (a YAML boolean) and a quoted 'off' (old logs'
    # scenario_yaml) both still load, as fes_off.
    for legacy in ("condition: off  # old spelling\n", "condition: 'off'\n"):
        assert load_scenario(_write(tmp_path, legacy)).condition == "fes_off"
    # One explicit entry changes one channel and leaves the others to the condition.
    mixed = load_scenario(
        _write(tmp_path, "condition: ol_cl\ncontrollers: {left: {ta: assist_as_needed}}\n")
    )
    assert condition_controllers(mixed) == {
        "left": {"ta": "assist_as_needed", "gs": "trapezoid"},
        "right": {"ta": "assist_as_needed", "gs": "trapezoid"},
    }


def test_seeds_are_derived_documented_and_written(tmp_path: Path) -> None:
    s = load_scenario(_write(tmp_path, "seed: 7\nparticipant: P02\n"))
    person_seed = s.participant_overrides.seed
    # Seeds follow derive_seed (SeedSequence of scenario seed, participant seed, stream).
    assert s.seeds.walker == derive_seed(7, person_seed, "walker")
    assert s.seeds.gate_left == derive_seed(7, person_seed, "gate_left")
    assert s.seeds.gate_right == derive_seed(7, person_seed, "gate_right")
    # The two legs draw independently.
    assert s.seeds.gate_left != s.seeds.gate_right
    # A different participant with the same file gets different streams.
    other = load_scenario(_write(tmp_path, "seed: 7\nparticipant: P03\n"))
    assert other.seeds.walker != s.seeds.walker
    # An explicit seed is kept.
    fixed = load_scenario(_write(tmp_path, "seeds: {gate_left: 42}\n"))
    assert fixed.seeds.gate_left == 42


def test_resolved_scenario_round_trips(tmp_path: Path) -> None:
    s = load_scenario(
        _write(tmp_path, "participant: P04\nparticipant_overrides: {ta_right: {u_max_us: 380}}\n"),
        duration_scale=0.5,
    )
    text = dump_scenario(s)
    again = load_scenario_text(text)
    # The dumped scenario reproduces every field, participant and seeds included.
    assert again == s
    assert again.participant_overrides.ta_right.u_max_us == 380.0
    # duration scaled once, and not again on reload.
    assert again.duration_s == 30.0


def test_participant_overrides_merge_into_the_file(tmp_path: Path) -> None:
    s = load_scenario(_write(tmp_path, "participant_overrides: {gs_left: {u_thr_us: 175}}\n"))
    person = load_participant("P01")
    # Only the named field changes; the rest is the P01 file.
    assert s.participant_overrides.gs_left.u_thr_us == 175.0
    assert s.participant_overrides.gs_left.u_max_us == person.gs_left.u_max_us
    assert s.participant_overrides.ta_left == person.ta_left


def test_tagged_stations_parse(tmp_path: Path) -> None:
    replay = load_scenario(
        _write(tmp_path, "runner: replay\nstation: !C3dReplay {path: walk.c3d}\n")
    )
    assert isinstance(replay.station, C3dReplay)
    assert replay.station.path == "walk.c3d"
    live = load_scenario(
        _write(
            tmp_path,
            "runner: hardware\nstation: !LiveMarkers\n"
            "  stimulator: !RehaMove3 {port: /dev/ttyS9}\n",
        )
    )
    assert isinstance(live.station, LiveMarkers)
    assert isinstance(live.station.stimulator, RehaMove3)
    assert live.station.stimulator.port == "/dev/ttyS9"


def test_an_old_files_runner_line_is_read_as_its_stations_tag(tmp_path: Path) -> None:
    # the runner field restated the station's tag; it is gone: a scenario dumps without it,
    # and an old file (or an old log's scenario_yaml) that still says it loads the same
    old = load_scenario(_write(tmp_path, "name: old\nrunner: simulate  # legacy\nseed: 3\n"))
    new = load_scenario(_write(tmp_path, "name: old\nseed: 3\n"))
    assert dump_scenario(old) == dump_scenario(new)
    assert "runner" not in dump_scenario(new)
    assert not hasattr(new, "runner")


def test_a_run_setup_is_logged_as_run_and_leaves_the_scenario_alone(tmp_path: Path) -> None:
    from fesdiagram.scenario.run_setup import RunSetup

    scenario = load_scenario(None)
    before = dump_scenario(scenario)
    setup = RunSetup(station=C3dReplay(path="/walk.c3d"), duration_s=3.36, name="default_walk",
                     stage_spacing_s=0.00025)
    logged = load_scenario_text(dump_scenario(scenario, setup))
    # the log's scenario is the scenario as the run ran it, and re-runs as such
    assert isinstance(logged.station, C3dReplay) and logged.station.path == "/walk.c3d"
    assert (logged.duration_s, logged.name, logged.stage_spacing_s) == (3.36, "default_walk",
                                                                        0.00025)
    # the loaded scenario is not edited
    assert dump_scenario(scenario) == before
    assert setup.station_of(scenario) is setup.station
    assert RunSetup().station_of(scenario) is scenario.station
    # a setup is checked like the fields it sets
    with pytest.raises(ValueError, match="name: got 'a walk'"):
        RunSetup(name="a walk")
    with pytest.raises(ValueError, match="duration_s: got 0"):
        RunSetup(duration_s=0.0)
    with pytest.raises(ValueError, match=r"stage_spacing_s: got 0.5, allowed \[0, 0.001\]"):
        RunSetup(stage_spacing_s=0.5)


def test_replay_station_names_a_missing_recording(tmp_path: Path) -> None:
    # The !C3dReplay tag dispatches to the replay station, which checks its file before building.
    s = load_scenario(_write(tmp_path, "runner: replay\nstation: !C3dReplay {path: nowhere.c3d}\n"))
    with pytest.raises(UserInputError, match="nowhere.c3d"):
        make_station(s)


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        # out of range: field, value and the allowed range
        ("speed_m_s: 2.5\n", ["'speed_m_s'", "2.5", "[0.4, 1.6]"]),
        ("slope_deg: -12\n", ["'slope_deg'", "-12", "[-10, 10]"]),
        ("duration_s: 0\n", ["'duration_s'", "0", "(0, 3600]"]),
        ("delivery_probability: 1.5\n", ["'delivery_probability'", "1.5", "[0, 1]"]),
        # unknown key: field and the allowed fields
        ("sped_m_s: 1.0\n", ["'sped_m_s'", "unknown field", "speed_m_s"]),
        ("assist_as_needed: {kp: 3}\n", ["'assist_as_needed.kp'", "unknown", "kp_us_per_mm"]),
        # wrong type
        ("speed_m_s: fast\n", ["'speed_m_s'", "'fast'", "a number"]),
        ("seed: 1.5\n", ["'seed'", "'1.5'", "integer"]),
        # bad choices and tags
        ("condition: ol\n", ["'condition'", "'ol'", "fes_off, fd, ol_cl"]),
        (
            "controllers: {right: {ta: pid}}\n",
            ["'controllers.right.ta'", "'pid'", "none, trapezoid, assist_as_needed"],
        ),
        ("station: !Treadmill {}\n", ["'station'", "!Treadmill", "!SimulatedWalker"]),
        # the old runner field: its old values load (the station's tag decides), others do not
        ("runner: sprint\n", ["'runner'", "'sprint'", "no longer used", "simulate, replay"]),
        # cross-field rules
        ("assist_as_needed: {c_min_mm: 30}\n", ["'assist_as_needed.c_thr_mm'", "25.0", "> "]),
        ("participant: P99\n", ["'participant'", "'P99'", "P01"]),
        ("trapezoid: {ta_peak_us: 900}\n", ["peak_us", "900", "[u_thr_us, u_max_us]"]),
        ("gait_phase: {method: zeni}\n", ["'gait_phase.method'", "'zeni'", "pp2_velocity"]),
        ("gait_phase: {toe_off_lead_s: 0.5}\n", ["'gait_phase.toe_off_lead_s'", "[0, 0.3]"]),
        (
            "station: !C3dReplay {path: w.c3d, events: plates}\n",
            ["'station.events'", "'plates'", "annotations", "force_plates"],
        ),
    ],
)
def test_bad_field_names_file_field_value_and_range(
    tmp_path: Path, text: str, expected: list[str]
) -> None:
    path = _write(tmp_path, text, "bad.yaml")
    with pytest.raises(UserInputError) as info:
        load_scenario(path)
    message = str(info.value)
    # The message starts with the file, then names the field, the value and what is allowed.
    assert message.startswith(str(path))
    for part in expected:
        assert part in message, message


def test_all_range_violations_are_reported_together(tmp_path: Path) -> None:
    path = _write(tmp_path, "speed_m_s: 3\nslope_deg: 20\n", "bad.yaml")
    with pytest.raises(UserInputError) as info:
        load_scenario(path)
    # One validation pass: both problems in one message.
    assert "2 problems" in str(info.value)
    assert "'speed_m_s'" in str(info.value) and "'slope_deg'" in str(info.value)


def test_defaults_come_from_the_dataclasses() -> None:
    s = Scenario()
    # The paper's values (docs/method.md, "Controllers").
    assert (s.assist_as_needed.c_min_mm, s.assist_as_needed.c_thr_mm) == (10.0, 25.0)
    assert (
        s.assist_as_needed.kp_us_per_mm,
        s.assist_as_needed.kd_us_s_per_mm,
        s.assist_as_needed.ki_us_per_mm_s,
    ) == (25.0, 0.7, 1.0)
    assert s.delivery_probability == 0.25
    assert (s.stimulation.current_ma, s.stimulation.frequency_hz) == (25.0, 25.0)


def test_gait_phase_section_reaches_both_estimators() -> None:
    from fesdiagram.builders.diagram import make_diagram

    scenario = load_scenario(
        text="duration_s: 1\ngait_phase: {method: pp2_velocity, toe_off_lead_s: 0.05}\n"
    )
    built = make_diagram(scenario)
    controller = built.diagram.GetSubsystemByName("controller")
    for leg in ("left", "right"):
        params = controller.GetSubsystemByName(f"gait_phase_{leg}").params
        # the scenario's method and lead, the stage offset still from the control plan
        assert (params.method, params.toe_off_lead_s) == ("pp2_velocity", 0.05)
    # default: the adaptive detector with no lead
    assert (Scenario().gait_phase.method, Scenario().gait_phase.toe_off_lead_s) == (
        "adaptive_velocity",
        0.0,
    )
