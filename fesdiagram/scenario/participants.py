"""Participant files: find them by name, path or folder, load them with located errors, dump
them.

A participant (``systems/plant/participant.py``) is a file in ``scenarios/participants/`` or any
YAML file; a scenario names it in ``participant`` and may override fields of it. A cohort (the
protocol's ``--participants``, a sweep's ``participants``) is a list of names, files and folders
of participant files (``fesdiagram cohort`` writes one): :func:`resolve_participants`.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from fesdiagram.errors import UserInputError
from fesdiagram.scenario.schema import PARTICIPANTS_DIR
from fesdiagram.scenario.typed_yaml import check_raw, raise_all, typed_load
from fesdiagram.yaml_reading import read_raw
from systems.content_key import cleared_with_memos
from systems.plant.participant import Participant


def participant_names() -> list[str]:
    """The participants packaged in ``scenarios/participants/`` (file stems, sorted)."""
    return sorted(p.stem for p in PARTICIPANTS_DIR.glob("*.yaml"))


def participant_path(name_or_path: str, *, relative_to: Path | None = None) -> Path:
    """The file of a participant given by name (``P01``) or by a path to a YAML file."""
    if name_or_path.endswith((".yaml", ".yml")) or "/" in name_or_path:
        path = Path(name_or_path).expanduser()
        if not path.is_absolute() and relative_to is not None and (relative_to / path).exists():
            path = relative_to / path
        return path
    return PARTICIPANTS_DIR / f"{name_or_path}.yaml"


COHORT_SUMMARY = "cohort.yaml"
"""The summary ``fesdiagram cohort`` writes beside its participant files: in a folder of
participants, the one YAML file that is not a participant."""


def resolve_participants(
    values: Sequence[str] | None, *, relative_to: Path | None = None, what: str = "--participants"
) -> list[str]:
    """The participants ``values`` name, in order, each as :func:`load_participant` takes it: a
    packaged name (``P01``) as is, a participant file as its path, a folder as the paths of its
    participant files (every ``*.yaml`` but :data:`COHORT_SUMMARY`, sorted by name). None or an
    empty list: the packaged participants. A relative path is looked up next to
    ``relative_to`` first (a sweep file's folder), then from the working directory.

    Raises :class:`UserInputError` naming ``what`` (the flag or the field) for a value that is no
    participant, file or folder, a folder without participant files, and two participants of
    the same name (each participant's recordings go to a folder of its name)."""
    packaged = participant_names()
    if not values:
        if not packaged:
            raise UserInputError(f"{what}: no participants given and none installed")
        return packaged
    people: list[str] = []
    for value in values:
        if value in packaged:
            people.append(value)
            continue
        path = Path(value).expanduser()
        if not path.is_absolute() and relative_to is not None and (relative_to / path).exists():
            path = relative_to / path
        if path.is_dir():
            files = sorted(p for p in path.iterdir() if p.is_file()
                           and p.suffix in (".yaml", ".yml") and p.name != COHORT_SUMMARY)
            if not files:
                raise UserInputError(
                    f"{what}: folder {str(path)!r} holds no participant files (*.yaml); make "
                    "one with 'fesdiagram cohort N --seed S --out FOLDER'"
                )
            people.extend(str(p) for p in files)
        elif path.is_file():
            people.append(str(path))
        else:
            raise UserInputError(
                f"{what}: got {value!r}: no such participant, file or folder; allowed: a name "
                f"in scenarios/participants/ ({', '.join(packaged) or 'none installed'}), a "
                "participant YAML file, or a folder of them"
            )
    seen: dict[str, str] = {}
    for person in people:
        stem = Path(person).stem
        if stem in seen:
            raise UserInputError(
                f"{what}: two participants named {stem!r} ({seen[stem]} and {person}); each "
                "participant's recordings go to a folder of its name: rename one of the files"
            )
        seen[stem] = person
    return people


def load_participant(name_or_path: str, *, relative_to: Path | None = None,
                     field: str = "field 'participant'") -> Participant:
    """Load a participant file with ``yaml_load_typed`` (errors as :class:`UserInputError`).
    ``field``: what gave the name, for the message (a scenario's field, or a flag such as
    ``--participant``)."""
    path = participant_path(name_or_path, relative_to=relative_to)
    if not path.is_file():
        known = ", ".join(participant_names()) or "none installed"
        raise UserInputError(
            f"{field}: got {name_or_path!r}, no such participant file ({path}); "
            f"allowed: a name in scenarios/participants/ ({known}) or a path to a YAML file"
        )
    # A copy of the file's parse: a protocol worker loads each participant for every one of
    # its recordings, and a scenario may override fields of the copy it gets.
    return copy.deepcopy(_parse_participant(str(path), path.read_text()))


@cleared_with_memos
@functools.lru_cache(maxsize=16)
def _parse_participant(source: str, text: str) -> Participant:
    """A participant file's text, checked and loaded (once per source and text per process)."""
    errors: list[str] = []
    check_raw(read_raw(text, source), Participant, "", errors)
    raise_all(source, errors)
    person: Participant = typed_load(Participant, text, source)
    validate_participant(person, source)
    return person


def validate_participant(person: Participant, source: str) -> None:
    try:
        person.validate()
    except ValueError as exc:
        raise UserInputError(f"{source}: participant field {exc}") from None



@dataclass(frozen=True)
class SessionMuscles:
    """A session's identified muscle calibration: ``{channel: (u_thr_us, u_max_us)}`` [us] for
    the channels identified with a response, the date they were identified, and the file they
    came from (``fesdiagram identify --hardware`` writes them into the session file)."""

    values: Mapping[str, tuple[float, float]]
    identified_utc: str
    source: str

    def apply(self, person: Participant) -> Participant:
        """``person`` with these channels' ``u_thr_us`` and ``u_max_us``; ``UserInputError``
        (the source, the channel) when they do not make a valid muscle."""
        changes = {}
        for channel, (u_thr, u_max) in self.values.items():
            try:
                changes[channel] = dataclasses.replace(
                    person.muscle(channel), u_thr_us=float(u_thr), u_max_us=float(u_max))
            except (TypeError, ValueError) as exc:
                raise UserInputError(f"{self.source}: muscles: {channel}: {exc}") from None
        result = dataclasses.replace(person, **changes)
        try:
            result.validate()
        except ValueError as exc:
            raise UserInputError(f"{self.source}: muscles: {exc}") from None
        return result


def dump_participant(person: Participant) -> str:
    """A participant as YAML (``yaml_dump_typed``)."""
    from pydrake.common.yaml import yaml_dump_typed

    return yaml_dump_typed(person)
