"""Reading YAML with errors a person can act on: the one place text or a file becomes a tree.

Every reader of scenario text goes through here (Drake's typed load aside, which reads the very
text a person wrote, ``fesdiagram/scenario/typed_yaml.py``):

- :func:`read_raw`: a scenario's or participant's text as Drake's loader sees it (every scalar
  a string, ``!Tags`` kept as :class:`Tagged`): the structural pass before the typed load, and
  quick raw reads;
- :func:`parse_yaml`: text (a log's ``scenario_yaml`` or ``participant_yaml``, a scenario file
  read for a few values) with Drake-style ``!Tags`` accepted and read as the plain mapping,
  list or scalar they tag, scalars typed (numbers, booleans, null);
- :func:`read_yaml_file`: a file of fesdiagram's own (a sweep, a session file, a lab session's
  ``session.yaml``), plain ``yaml.safe_load``.

Each raises :class:`fesdiagram.errors.UserInputError` naming what was read. A base module (yaml
and ``errors`` only), so that the log reader, the analysis, the protocol and the lab commands
read YAML without importing the scenario layer.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from fesdiagram.errors import UserInputError


@dataclass
class Tagged:
    """A ``!Tag`` value as the raw pass keeps it: the tag's name and the plain value it tags."""

    tag: str
    value: Any


class _RawLoader(yaml.BaseLoader):
    """Every scalar a string (as Drake's yaml-cpp reads it), tags kept as :class:`Tagged`."""


def _construct_tagged(loader: yaml.BaseLoader, suffix: str, node: yaml.Node) -> Tagged:
    if isinstance(node, yaml.MappingNode):
        value: Any = loader.construct_mapping(node, deep=True)
    elif isinstance(node, yaml.SequenceNode):
        value = loader.construct_sequence(node, deep=True)
    else:
        value = loader.construct_scalar(node)
    return Tagged(suffix, value)


_RawLoader.add_multi_constructor("!", _construct_tagged)


def read_raw(text: str, source: str) -> Any:
    """A scenario's (or a participant's) YAML mapping as plain dicts and strings, tags kept as
    :class:`Tagged`: what Drake's typed load will see (every scalar a string, as yaml-cpp reads
    it), for the structural pass of ``fesdiagram/scenario/typed_yaml.py`` and for readers that
    need a few raw values (``fesdiagram/logs/plot.py``, ``fesdiagram/studies/sweep.py``).
    ``UserInputError`` naming ``source`` when the text is not YAML or not a mapping."""
    try:
        data = yaml.load(text, Loader=_RawLoader)  # noqa: S506 (BaseLoader: no objects built)
    except yaml.YAMLError as exc:
        raise UserInputError(f"{source}: not valid YAML: {exc}") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise UserInputError(f"{source}: must be a mapping of scenario fields, got {data!r}")
    return data


class _TagTolerantLoader(yaml.SafeLoader):
    """SafeLoader that reads any ``!Tag`` value as the plain value it tags."""


def _construct_tagged(loader: yaml.SafeLoader, suffix: str, node: yaml.Node) -> Any:
    if isinstance(node, yaml.MappingNode):
        return loader.construct_mapping(node, deep=True)
    if isinstance(node, yaml.SequenceNode):
        return loader.construct_sequence(node, deep=True)
    return loader.construct_scalar(node)  # type: ignore[arg-type]


_TagTolerantLoader.add_multi_constructor("!", _construct_tagged)


def parse_yaml(text: str, *, what: str = "YAML") -> Any:
    """``yaml.safe_load`` that tolerates Drake-style ``!Tags``; UserInputError on bad YAML."""
    try:
        return yaml.load(text or "", Loader=_TagTolerantLoader)  # noqa: S506 (safe loader)
    except yaml.YAMLError as exc:
        raise UserInputError(f"{what}: not valid YAML ({exc})") from exc


def read_yaml_file(path: Path) -> Any:
    """The YAML document of an existing file ``path`` (the caller says what a missing file
    means); ``UserInputError("<path>: not valid YAML: ...")`` when it does not parse."""
    try:
        return yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise UserInputError(f"{path}: not valid YAML: {exc}") from None
