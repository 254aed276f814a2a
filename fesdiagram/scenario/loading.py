"""Load, validate and dump scenarios: the one way a scenario file becomes a :class:`Scenario`.

:func:`load_scenario` runs the structural pass and Drake's typed load
(``fesdiagram/scenario/typed_yaml.py``), reads the participant
(``fesdiagram/scenario/participants.py``), then one validation pass: the scenario's own fields
against
:data:`fesdiagram.scenario.schema.RANGES`, each block section by its own config's ``validate()``
(``systems/``), the cross-field rules, and finally the plan of blocks
(``fesdiagram/scenario/plan.py``) once, so that a value a block rejects with this participant's
calibration is reported too. Every problem is a
:class:`fesdiagram.errors.UserInputError` naming the file, the field, the value and the allowed
range; nothing runs before the scenario is valid.

It returns a *resolved* scenario: participant file read and overrides folded in
(``participant_overrides`` then holds the full participant), per-leg seeds derived, name set,
legacy spellings (``condition: off``) replaced. :func:`dump_scenario` writes it back; loading
that text again gives the same scenario, which is what makes a log's ``scenario_yaml``
re-runnable.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

from fesdiagram.errors import UserInputError
from fesdiagram.scenario.marker_specs import parse_marker_spec
from fesdiagram.scenario.participants import (
    SessionMuscles,
    load_participant,
    participant_names,
    participant_path,
    validate_participant,
)
from fesdiagram.scenario.plan import make_plan
from fesdiagram.scenario.run_setup import RunSetup
from fesdiagram.scenario.schema import (
    BLOCK_SECTIONS,
    DEFAULT_SCENARIO,
    LEGACY_CONDITIONS,
    NAME_PATTERN,
    RANGES,
    STATION_RANGES,
    C3dReplay,
    LiveMarkers,
    Range,
    Scenario,
    SimulatedWalker,
)
from fesdiagram.scenario.seeds import resolve_seeds
from fesdiagram.scenario.typed_yaml import NULLS, check_raw, raise_all, typed_load
from fesdiagram.yaml_reading import read_raw
from systems.imu.config import ImuConfig, LslImu
from systems.mocap.c3d_recording import EVENT_SOURCES
from systems.plant.participant import Participant


def load_scenario(
    path: str | Path | None = None,
    *,
    text: str | None = None,
    participant: str | None = None,
    duration_scale: float = 1.0,
    muscles: SessionMuscles | None = None,
    imu: LslImu | None = None,
) -> Scenario:
    """Load, validate and resolve a scenario.

    path: the scenario file (``None`` with ``text=None``: the built-in ``scenarios/default.yaml``).
    text: YAML text instead of a file (``path`` then only names the source in messages).
    participant: replaces the file's ``participant`` (``--participant``).
    duration_scale: multiplies ``duration_s`` (``--duration-scale``, for quick looks).
    muscles: a session's identified muscle calibration (``fesdiagram identify --hardware``),
    applied over the participant (its file and the scenario's overrides) before validation.
    imu: a live IMU stream (``--imu lsl:NAME``): the scenario's ``imu`` section (or its
    defaults) with this source, and ``clearance_source: imu``.

    Raises :class:`UserInputError` (file, field, value, allowed range) on any problem.
    """
    if text is None:
        file = Path(path) if path is not None else DEFAULT_SCENARIO
        if not file.is_file():
            raise UserInputError(f"{file}: scenario file not found")
        text = file.read_text()
        source = str(file)
        base_dir: Path | None = file.resolve().parent
        stem = file.stem
    else:
        source = str(path) if path is not None else "<scenario text>"
        base_dir = Path(path).resolve().parent if path is not None else None
        stem = Path(path).stem if path is not None else "scenario"

    raw = read_raw(text, source)
    text = _without_runner(raw, text, source)
    errors: list[str] = []
    check_raw(raw, Scenario, "", errors)
    raise_all(source, errors)

    participant_name, base_participant = _base_participant(participant, raw, source, base_dir)
    scenario: Scenario = typed_load(
        Scenario, text, source, defaults=Scenario(participant_overrides=base_participant)
    )
    scenario.participant = participant_name
    scenario.condition = LEGACY_CONDITIONS.get(scenario.condition, scenario.condition)
    if imu is not None:
        scenario.imu = scenario.imu if scenario.imu is not None else ImuConfig()
        scenario.imu.source = imu
        scenario.clearance_source = "imu"
    _resolve_imu(scenario)
    station = scenario.station
    if isinstance(station, LiveMarkers) and station.host is not None:
        # the old spelling: a marker spec text, read into the tagged source config
        station.markers = parse_marker_spec(
            station.host, where=f"{source}: field 'station.host'", bare_host=True
        )
        station.host = None
    if not scenario.name:
        scenario.name = stem
    if not (math.isfinite(duration_scale) and duration_scale > 0):
        raise UserInputError(f"--duration-scale: got {duration_scale!r}, must be a number > 0")
    scenario.duration_s = scenario.duration_s * duration_scale

    if muscles is not None and scenario.participant_overrides is not None:
        scenario.participant_overrides = muscles.apply(scenario.participant_overrides)
    if scenario.participant_overrides is not None:
        validate_participant(scenario.participant_overrides, f"{source}: participant_overrides")
    validate(scenario, source)
    _validate_walker(scenario, participant_path(participant_name, relative_to=base_dir))
    return scenario


def _base_participant(participant: str | None, raw: dict[str, Any], source: str,
                      base_dir: Path | None) -> tuple[str, Participant]:
    """The participant's name and file (the flag's, else the scenario's field), loaded; a
    missing name or file is blamed on whoever gave it (``--participant`` or the field)."""
    name = participant if participant is not None else raw.get("participant", "P01")
    # who named the participant: the flag (--participant) replaces the file's field
    where = "--participant" if participant is not None else f"{source}: field 'participant'"
    if not isinstance(name, str) or name in NULLS:
        raise UserInputError(
            f"{where}: got {name!r}, must be a participant "
            f"name ({', '.join(participant_names())}) or a path to a YAML file"
        )
    file_missing = not participant_path(name, relative_to=base_dir).is_file()
    if file_missing and participant is None and raw.get("participant_overrides"):
        # A resolved scenario (a log's scenario_yaml) carries the whole participant in
        # participant_overrides, so it runs even where the participant file does not exist.
        return name, Participant()
    try:
        return name, load_participant(
            name, relative_to=base_dir,
            field="--participant" if participant is not None else "field 'participant'",
        )
    except UserInputError as exc:
        # a missing file is the flag's (or the field's); an error inside the file is that
        # file's own message, which names it
        raise UserInputError(str(exc) if participant is not None else f"{source}: {exc}"
                             ) from None


def _resolve_imu(scenario: Scenario) -> None:
    """``clearance_source: markers`` is the default (null), so a scenario that does not use the
    IMU dumps, and logs, exactly as before; ``imu`` without an ``imu`` section gets its
    defaults."""
    if scenario.clearance_source == "markers":
        scenario.clearance_source = None
    if scenario.gait_phase_source == "markers":
        scenario.gait_phase_source = None
    if scenario.clearance_source == "imu" and scenario.imu is None:
        scenario.imu = ImuConfig()


def _imu_errors(scenario: Scenario) -> list[str]:
    """The ``imu`` section's own checks (what it must agree with in the station the run
    uses is checked with the plan: ``fesdiagram/scenario/plan.py``, :func:`imu_plan`)."""
    if scenario.imu is None:
        if scenario.gait_phase_source == "imu":
            return ["field 'gait_phase_source': got 'imu', which needs an imu section (the "
                    "sensors the gait events are read from; 'imu: {}' for its defaults)"]
        return []
    try:
        scenario.imu.validate()
    except ValueError as exc:
        return [_block_error("imu", exc)]
    return []


def _validate_walker(scenario: Scenario, participant_file: Path) -> None:
    """A simulated participant whose swing targets cannot be met at the scenario's speed and
    slope is refused now, naming the participant file and field, not mid-run."""
    if not isinstance(scenario.station, SimulatedWalker):
        return
    from systems.plant import check_swing_targets

    assert scenario.participant_overrides is not None
    try:
        check_swing_targets(scenario.participant_overrides, scenario.speed_m_s, scenario.slope_deg)
    except ValueError as exc:
        raise UserInputError(f"{participant_file}: participant field {exc}") from None


LEGACY_RUNNERS: tuple[str, ...] = ("simulate", "replay", "hardware")
"""The values of the old top-level ``runner`` field. It restated the station's tag (``simulate``
= ``!SimulatedWalker``, ``replay`` = ``!C3dReplay``, ``hardware`` = ``!LiveMarkers``); files and
logs that still carry it load, the station's tag deciding."""
_RUNNER_LINE = re.compile(r"^runner:[^\n]*(\n|$)", re.MULTILINE)


def _without_runner(raw: dict[str, Any], text: str, source: str) -> str:
    """``text`` without an old file's top-level ``runner`` line (``raw`` without its key); an
    error naming the field for a value that was never allowed."""
    if "runner" not in raw:
        return text
    value = raw.pop("runner")
    if value not in LEGACY_RUNNERS:
        raise UserInputError(
            f"{source}: field 'runner': got {value!r}; the field is no longer used (the "
            f"station's tag decides how a scenario runs), old files may say "
            f"{', '.join(LEGACY_RUNNERS)}"
        )
    stripped, count = _RUNNER_LINE.subn("", text)
    if count != 1:
        raise UserInputError(f"{source}: field 'runner': no longer used; remove it")
    return stripped


def load_scenario_text(text: str, *, source: str = "<scenario_yaml>") -> Scenario:
    """Load a scenario from YAML text (e.g. a log's ``scenario_yaml``)."""
    return load_scenario(source, text=text)


def _get(obj: Any, dotted: str) -> Any:
    for part in dotted.split("."):
        obj = getattr(obj, part)
    return obj


def _block_error(section: str, exc: ValueError) -> str:
    """``field '<section>.<name>': got ...`` from a block's ``"<name>: got ..."`` message."""
    name, _, rest = str(exc).partition(": ")
    return f"field '{section}.{name}': {rest}" if rest else f"field '{section}': {exc}"


def validate(scenario: Scenario, source: str = "<scenario>") -> None:
    """Check every field (ranges, block configs, cross-field rules), resolve the seeds, then
    make the plan of blocks once; raise every problem found at once."""
    errors: list[str] = []
    for dotted, allowed in RANGES.items():
        value = _get(scenario, dotted)
        if value is None and isinstance(allowed, Range):
            continue  # optional numeric fields: null = default rule
        if not allowed.contains(value):
            errors.append(f"field '{dotted}': got {value!r}, allowed {allowed}")
    for name, allowed_range in STATION_RANGES.get(type(scenario.station), {}).items():
        value = getattr(scenario.station, name)
        if not allowed_range.contains(value):
            errors.append(f"field 'station.{name}': got {value!r}, allowed {allowed_range}")
    for section in BLOCK_SECTIONS:
        try:
            getattr(scenario, section).validate()
        except ValueError as exc:
            errors.append(_block_error(section, exc))
    if not NAME_PATTERN.fullmatch(scenario.name or "x"):
        errors.append(
            f"field 'name': got {scenario.name!r}, allowed letters, digits and . _ - "
            "(it names the log file)"
        )
    if isinstance(scenario.station, C3dReplay) and not scenario.station.path:
        errors.append("field 'station.path': missing, !C3dReplay needs the C3D file to replay")
    if isinstance(scenario.station, C3dReplay) and scenario.station.events not in EVENT_SOURCES:
        errors.append(f"field 'station.events': got {scenario.station.events!r}, allowed "
                      f"{EVENT_SOURCES}")
    errors += _imu_errors(scenario)
    if scenario.stimulation.current_ma > scenario.supervisor.max_current_ma:
        errors.append(
            f"field 'stimulation.current_ma': got {scenario.stimulation.current_ma!r}, must be "
            f"<= supervisor.max_current_ma ({scenario.supervisor.max_current_ma!r})"
        )
    raise_all(source, errors)
    resolve_seeds(scenario)
    try:
        make_plan(scenario)
    except ValueError as exc:
        raise UserInputError(f"{source}: {exc}") from None


def dump_scenario(scenario: Scenario, setup: RunSetup | None = None) -> str:
    """The resolved scenario as YAML (``yaml_dump_typed``), as the run of ``setup`` runs it
    (``fesdiagram/scenario/run_setup.py``; None: as loaded); :func:`load_scenario` reads it
    back."""
    from pydrake.common.yaml import yaml_dump_typed

    return yaml_dump_typed(scenario if setup is None else setup.as_run(scenario))
