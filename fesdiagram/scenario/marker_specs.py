"""Marker-source specs: the one parser of a ``--markers`` text and its description.

A live marker source is a tagged config of the scenario (``fesdiagram/scenario/schema.py``):
``!Vicon {host, subject}``, ``!Lsl {name}``, ``!C3dStream {path, loop}``. The command line
names it as a short spec, ``vicon:HOST[/SUBJECT]``, ``lsl:NAME`` or ``c3d:FILE``, which
:func:`parse_marker_spec` turns into the config (loading reads the old ``host`` spelling of
``!LiveMarkers`` with it); :func:`describe` writes it back. Nothing else in fesdiagram reads a
spec; the client of a config is made by ``fesdiagram/builders/marker_sources.py``.
"""

from __future__ import annotations

import re

from fesdiagram.errors import UserInputError
from fesdiagram.scenario.schema import C3dStream, Lsl, MarkerSource, NoMarkers, Vicon
from systems.imu.config import LslImu

SPEC_FORMS: tuple[str, ...] = ("vicon:HOST[/SUBJECT]", "lsl:NAME", "c3d:FILE")
"""The spec forms of ``--markers`` (a bare host name is a Vicon server)."""
MARKER_KINDS: tuple[str, ...] = ("vicon", "lsl", "c3d")
_BARE_HOST = re.compile(r"[A-Za-z0-9_.\-]+(:[0-9]+)?")
"""A host name or address with an optional port (``localhost:801``, ``10.0.0.2``)."""


def parse_marker_spec(
    spec: str, *, loop: bool = False, where: str = "--markers", bare_host: bool = False
) -> MarkerSource:
    """The marker source config of ``spec``; ``loop`` for a ``c3d:`` file; ``bare_host``: a
    host name without a prefix (``localhost:801``) is a Vicon server (the old ``host`` field of
    ``!LiveMarkers``; ``--markers`` needs the prefix). ``UserInputError`` naming ``where``, the
    value and the allowed forms for a bad spec."""
    text = spec.strip()
    kind, sep, arg = text.partition(":")
    kind = kind.strip().lower()
    if sep and kind in MARKER_KINDS:
        if not arg.strip():
            raise UserInputError(
                f"{where}: got {spec!r}, allowed forms {', '.join(SPEC_FORMS)}"
            )
        if kind == "c3d":
            return C3dStream(path=arg.strip(), loop=loop)
        if kind == "lsl":
            return Lsl(name=arg.strip())
        host, _, subject = arg.strip().partition("/")
        return Vicon(host=host, subject=subject)
    if bare_host and _BARE_HOST.fullmatch(text):
        return Vicon(host=text)  # a bare host (``localhost:801``): a Vicon DataStream server
    raise UserInputError(f"{where}: got {spec!r}, allowed forms {', '.join(SPEC_FORMS)}")


IMU_SPEC_FORM = "lsl:NAME"
"""The spec form of ``--imu`` (a live IMU stream, ``systems/mocap/lsl_imu.py``)."""


def parse_imu_spec(spec: str, *, where: str = "--imu") -> LslImu:
    """The live IMU source of ``spec`` (``lsl:NAME``); ``UserInputError`` naming ``where``."""
    kind, sep, arg = spec.strip().partition(":")
    if not (sep and kind.strip().lower() == "lsl" and arg.strip()):
        raise UserInputError(f"{where}: got {spec!r}, allowed form {IMU_SPEC_FORM}")
    return LslImu(name=arg.strip())


def describe(source: MarkerSource) -> str:
    """The source as spec text (the banner, messages)."""
    if isinstance(source, C3dStream):
        return f"c3d:{source.path}" + (" (looped)" if source.loop else "")
    if isinstance(source, Lsl):
        return f"lsl:{source.name}"
    if isinstance(source, NoMarkers):
        return "none (the foot IMUs alone)"
    return f"vicon:{source.host}" + (f"/{source.subject}" if source.subject else "")
