"""Make a live marker client from a short text spec (``--markers c3d:FILE`` and friends).

- ``c3d:PATH``: :class:`C3dStreamClient` playing the file in real time (CI, demos);
- ``lsl:NAME``: :class:`LslMarkerClient` for the LSL stream called NAME;
- ``vicon:HOST`` or ``vicon:HOST/SUBJECT``: :class:`ViconMarkerClient` (optional extra).

The client is returned unstarted; use it as a context manager.
"""

from __future__ import annotations

from systems.mocap.c3d_recording import C3dReadOptions
from systems.mocap.c3d_stream_client import C3dStreamClient
from systems.mocap.lsl_client import LslMarkerClient
from systems.mocap.marker_client import BackgroundMarkerClient
from systems.mocap.progression import check_direction
from systems.mocap.vicon_client import ViconMarkerClient

SPEC_FORMS: tuple[str, ...] = ("c3d:PATH", "lsl:NAME", "vicon:HOST[/SUBJECT]")


def open_marker_client(
    spec: str, *, progression: str | None = None, speed: float = 1.0
) -> BackgroundMarkerClient:
    """Client for ``spec``; ``progression`` None = detect (C3D) or ``"+X"`` (live streams).

    ``speed`` applies to ``c3d:`` only. ``ValueError`` naming the allowed forms for a bad spec.
    """
    kind, sep, arg = spec.partition(":")
    if progression is not None:
        check_direction(progression)
    if not sep or not arg:
        raise ValueError(f"markers: got {spec!r}, allowed forms are {SPEC_FORMS}")
    kind = kind.strip().lower()
    if kind == "c3d":
        return C3dStreamClient(arg, speed=speed, options=C3dReadOptions(progression=progression))
    if kind == "lsl":
        return LslMarkerClient(arg, progression=progression or "+X")
    if kind == "vicon":
        host, _, subject = arg.partition("/")
        return ViconMarkerClient(host, subject=subject or None, progression=progression or "+X")
    raise ValueError(f"markers: got {spec!r}, allowed forms are {SPEC_FORMS}")
