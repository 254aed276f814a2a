"""Reading YAML with errors a person can act on: the one place text or a file becomes a tree.

- :func:`parse_yaml`: text (a log's ``scenario_yaml``, a scenario file read for a quick look)
  with Drake-style ``!Tags`` accepted and ignored: the tagged value is read as the plain
  mapping, list or scalar it tags;
- :func:`read_yaml_file`: a file of fesdiagram's own (a sweep, a session file, a lab session's
  ``session.yaml``), plain ``yaml.safe_load``.

Both raise :class:`fesdiagram.errors.UserInputError` naming what was read. Kept apart from the
analysis package so that the protocol and the lab commands can read YAML without importing it.
Scenario files themselves are loaded by ``fesdiagram/scenario/typed_yaml.py`` (located field
errors).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from fesdiagram.errors import UserInputError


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
