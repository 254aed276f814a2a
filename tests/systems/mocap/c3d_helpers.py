"""Helpers for the mocap tests: write small C3D files derived from the tests/data recordings."""

from __future__ import annotations

from pathlib import Path

import ezc3d
import numpy as np

from systems.markers import MARKER_PORT_SIZE
from systems.mocap.c3d_recording import LegEvents, MarkerRecording
from systems.mocap.progression import Progression


def synthetic_recording(n: int = 5, rate: float = 100.0) -> MarkerRecording:
    """``n`` frames at ``rate``; every value distinct (frame k, value j: (M k + j) / 100 m, M
    the layout's ``MARKER_PORT_SIZE``)."""
    markers = np.arange(n * MARKER_PORT_SIZE, dtype=float).reshape(n, MARKER_PORT_SIZE) / 100.0
    return MarkerRecording(
        t=np.arange(n) / rate,
        markers=markers,
        rate_hz=rate,
        label_map={},
        events={"left": LegEvents(), "right": LegEvents()},
        source="synthetic",
        progression=Progression("+X", "given"),
    )


def raw_points(path: Path) -> tuple[list[str], np.ndarray, float]:
    """(labels, points (3, P, N) as stored, rate) of a C3D file, read with ezc3d directly."""
    c = ezc3d.c3d(str(path))
    labels = [s.strip() for s in c["parameters"]["POINT"]["LABELS"]["value"]]
    return (
        labels,
        np.asarray(c["data"]["points"][:3], dtype=float),
        float(c["parameters"]["POINT"]["RATE"]["value"][0]),
    )


def write_c3d(
    path: Path,
    labels: list[str],
    points: np.ndarray,
    rate: float,
    units: str = "mm",
    events: list[tuple[float, str, str]] = (),
) -> Path:
    """Write ``points`` (3, P, N) with ``labels`` at ``rate``; events (time s, context, label)."""
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [rate]
    c["parameters"]["POINT"]["LABELS"]["value"] = tuple(labels)
    data = np.ones((4,) + points.shape[1:])
    data[:3] = points
    c["data"]["points"] = data
    c.add_parameter("POINT", "UNITS", [units])
    for time, context, label in events:
        c.add_event(time=[0, time], context=context, label=label)
    c.write(str(path))
    return path
