"""Scenario YAML with located errors: a structural pass over the raw text, then Drake's typed load.

Loading is Drake's idiom (``pydrake.common.yaml.yaml_load_typed``) with one addition, so that a
person who knows gait but not Python can fix a bad file: before Drake parses the file, a
structural pass walks the raw YAML (every scalar a string, tags kept:
:func:`fesdiagram.yaml_reading.read_raw`) against the schema and reports unknown fields, wrong
types and unknown tags with their full field path, all at once. Drake then reads the very text
the person wrote (no re-dump).

Every error is a :class:`fesdiagram.errors.UserInputError` naming the file, the field, the value
and what is allowed.
"""

from __future__ import annotations

import dataclasses
import re
import types
import typing
from typing import Any

from fesdiagram.errors import UserInputError
from fesdiagram.yaml_reading import Tagged

NULLS = ("null", "~", "Null", "NULL", "")
_BOOLS = ("true", "false", "True", "False", "TRUE", "FALSE", "yes", "no", "on", "off")


def _type_name(tp: Any) -> str:
    if tp is float:
        return "a number"
    if tp is int:
        return "an integer"
    if tp is str:
        return "text"
    if tp is bool:
        return "true or false"
    if dataclasses.is_dataclass(tp):
        return f"a mapping ({tp.__name__})"
    return str(tp)


def check_raw(value: Any, tp: Any, path: str, errors: list[str]) -> None:
    """Append a message to ``errors`` for each place where ``value`` does not fit ``tp``."""
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        nullable = len(args) < len(typing.get_args(tp))
        if nullable and (value is None or (isinstance(value, str) and value in NULLS)):
            return
        classes = [a for a in args if dataclasses.is_dataclass(a)]
        if classes and len(classes) == len(args) and len(args) > 1:
            if isinstance(value, Tagged):
                match = [c for c in classes if c.__name__ == value.tag]
                if not match:
                    names = ", ".join(f"!{c.__name__}" for c in classes)
                    errors.append(f"field '{path}': got tag !{value.tag}, allowed tags: {names}")
                    return
                check_raw(value.value, match[0], path, errors)
            else:
                check_raw(value, classes[0], path, errors)
            return
        if len(args) == 1:
            check_raw(value.value if isinstance(value, Tagged) else value, args[0], path, errors)
            return
        return  # other unions: leave to Drake
    if isinstance(value, Tagged):
        if dataclasses.is_dataclass(tp) and value.tag == tp.__name__:
            value = value.value
        else:
            errors.append(f"field '{path}': got tag !{value.tag}, this field takes no tag")
            return
    if dataclasses.is_dataclass(tp):
        if value is None or (isinstance(value, str) and value == ""):
            return
        if not isinstance(value, dict):
            errors.append(f"field '{path}': got {value!r}, must be {_type_name(tp)}")
            return
        hints = typing.get_type_hints(tp)
        names = [f.name for f in dataclasses.fields(tp)]
        for key, sub in value.items():
            sub_path = f"{path}.{key}" if path else str(key)
            if key not in hints:
                allowed = ", ".join(names)
                errors.append(f"field '{sub_path}': unknown field; allowed fields: {allowed}")
                continue
            check_raw(sub, hints[key], sub_path, errors)
        return
    if tp in (float, int, bool, str):
        if not isinstance(value, str):
            errors.append(f"field '{path}': got {value!r}, must be {_type_name(tp)}")
            return
        ok = True
        if tp is float:
            try:
                float(value)
            except ValueError:
                ok = False
        elif tp is int:
            try:
                int(value)
            except ValueError:
                ok = False
        elif tp is bool:
            ok = value in _BOOLS
        if not ok:
            errors.append(f"field '{path}': got {value!r}, must be {_type_name(tp)}")
        return
    if origin in (list, tuple) and not isinstance(value, list):
        errors.append(f"field '{path}': got {value!r}, must be a list")
        return
    if origin in (dict, typing.Mapping) and not isinstance(value, dict):
        errors.append(f"field '{path}': got {value!r}, must be a mapping")
        return


def raise_all(source: str, errors: list[str]) -> None:
    if errors:
        if len(errors) == 1:
            raise UserInputError(f"{source}: {errors[0]}")
        lines = "\n  ".join(errors)
        raise UserInputError(f"{source}: {len(errors)} problems:\n  {lines}")


_LEGACY_OFF = re.compile(r"^(condition:[ \t]*)(off|Off|OFF)([ \t]*(#.*)?)$", re.MULTILINE)
"""A top-level ``condition: off`` as files before ``fes_off`` wrote it (unquoted, YAML 1.1 reads
a boolean there). It is read as ``fes_off``; nothing else in the text is touched."""


def typed_load(schema: type, text: str, source: str, defaults: Any = None) -> Any:
    """``yaml_load_typed`` of ``text`` into ``schema`` (over ``defaults`` when given); Drake's
    message wrapped in a :class:`UserInputError` naming ``source``."""
    from pydrake.common.yaml import yaml_load_typed

    text = _LEGACY_OFF.sub(r"\1fes_off\3", text)
    try:
        if defaults is None:
            return yaml_load_typed(schema=schema, data=text)
        return yaml_load_typed(schema=schema, data=text, defaults=defaults)
    except (RuntimeError, ValueError, TypeError) as exc:
        raise UserInputError(f"{source}: {exc}") from None

