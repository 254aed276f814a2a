"""Marker sources: recorded (C3D) and live (LSL, Vicon DataStream, C3D in real time) motion
capture feeding the ``markers`` layout of :mod:`systems.markers`. See ``docs/markers.md``."""

from systems.mocap.c3d_recording import (
    C3dReadOptions,
    LegEvents,
    MarkerRecording,
    read_c3d,
)
from systems.mocap.c3d_stream_client import C3dStreamClient
from systems.mocap.live_marker_source import (
    LiveMarkerSource,
    LiveMarkerSourceParams,
    MarkerClient,
)
from systems.mocap.lsl_client import LslMarkerClient
from systems.mocap.progression import Progression
from systems.mocap.recording_marker_source import (
    RecordingMarkerSource,
    RecordingMarkerSourceParams,
)
from systems.mocap.vicon_client import ViconMarkerClient

__all__ = [
    "C3dReadOptions",
    "C3dStreamClient",
    "LegEvents",
    "LiveMarkerSource",
    "LiveMarkerSourceParams",
    "LslMarkerClient",
    "MarkerClient",
    "MarkerRecording",
    "Progression",
    "RecordingMarkerSource",
    "RecordingMarkerSourceParams",
    "ViconMarkerClient",
    "read_c3d",
]
