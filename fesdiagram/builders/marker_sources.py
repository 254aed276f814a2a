"""Live marker sources: the one client factory, from a scenario's marker source config.

:func:`make_marker_client` makes the (unstarted) client of a ``!Vicon``, ``!Lsl`` or
``!C3dStream`` config (``fesdiagram/scenario/schema.py``; a ``--markers`` spec becomes one with
:func:`fesdiagram.scenario.marker_specs.parse_marker_spec`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from fesdiagram.errors import UserInputError
from fesdiagram.scenario.schema import C3dStream, Lsl, MarkerSource, NoMarkers


def make_marker_client(source: MarkerSource, imu_client: Any = None) -> Any:
    """An unstarted client for ``source`` (a ``BackgroundMarkerClient``); ``UserInputError`` for
    a missing, unreadable or cut-short C3D file or an empty stream name. ``!NoMarkers`` needs
    the run's IMU client (``imu_client``), whose samples' arrivals it follows."""
    from systems.mocap import C3dStreamClient, LslMarkerClient, ViconMarkerClient

    if isinstance(source, NoMarkers):
        from systems.mocap.no_markers import NoMarkersClient

        if imu_client is None:
            raise UserInputError("markers: !NoMarkers runs on the foot IMUs alone and needs "
                                 "one (--imu lsl:NAME)")
        return NoMarkersClient(imu_client)
    if isinstance(source, C3dStream):
        path = Path(source.path).expanduser()
        if not path.is_file():
            raise UserInputError(f"markers: got !C3dStream {{path: {source.path}}}, no such file")
        try:
            return C3dStreamClient(path, loop=source.loop)
        except (OSError, RuntimeError, ValueError) as exc:  # not a C3D, cut short, unmappable
            raise UserInputError(f"markers: c3d:{source.path}: {exc}") from None
    if isinstance(source, Lsl):
        if not source.name:
            raise UserInputError("markers: !Lsl needs the stream's name")
        return LslMarkerClient(source.name, progression="+X")
    return ViconMarkerClient(source.host, subject=source.subject or None, progression="+X")
