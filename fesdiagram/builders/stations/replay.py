"""The C3D replay station: markers from a recorded C3D file, stimulation into a recording sink.

Inside: ``marker_source`` (:class:`systems.mocap.RecordingMarkerSource`: the recording resampled
once to the 10 ms control period, one frame per step, NaN and a growing ``marker_age`` after the
last frame) and ``stimulator_sink`` (StimulatorSink with a RecordingBackend: keeps the commands
and counts charge, delivers nothing). Nothing reads the ``stimulation`` input back into the
markers: a recording cannot respond to stimulation, so a replay answers "what would the
controller have commanded on this walk", not "what would the walk have become".

Exported ports are those of ``docs/ports.md`` ("Station") without the simulation-only ones:
in ``stimulation`` (8, us then mA); out ``markers`` (3M, m), ``marker_age`` (1, s),
``charge_mc`` (4, mC), ``device_fault`` (1, DeviceStatus); with an ``imu`` section also
``imu`` (2 x K x 6: the feet's IMU synthesised from the recording's shoe markers,
``fesdiagram/builders/imu.py``).

The scenario's ``station`` is ``!C3dReplay {path: FILE}``; a relative ``path`` is taken from the
current folder. Only ``stimulator: !RecordingStimulator`` is accepted: sending a recording's
commands to a real stimulator is what ``fesdiagram run`` is for, with its own safety checks.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path
from typing import Any

from fesdiagram.builders.stations.marker_station import build_marker_station
from fesdiagram.errors import UserInputError
from fesdiagram.scenario.run_setup import RunSetup
from fesdiagram.scenario.schema import C3dReplay, RecordingStimulator, Scenario

__all__ = ["load_recording", "make_replay_station", "recording_path"]


def recording_path(config: Any) -> Path:
    """The C3D file of a ``!C3dReplay`` station config (``UserInputError`` if it is not one or
    the file does not exist)."""
    if not isinstance(config, C3dReplay):
        raise UserInputError(
            f"field 'station': got !{type(config).__name__}, the replay station needs !C3dReplay"
        )
    if not config.path:
        raise UserInputError("field 'station.path': empty; name the C3D file to replay")
    path = Path(config.path).expanduser()
    if not path.is_file():
        raise UserInputError(f"field 'station.path': got {config.path!r}, no such file")
    return path


def load_recording(path: str | Path, events: str = "annotations") -> Any:
    """The :class:`systems.mocap.MarkerRecording` of a C3D file at its own rate, its reference
    events from ``events`` (``annotations`` or ``force_plates``, :class:`C3dReplay`).

    Read once per file version (cached by resolved path, size and modification time), so the
    station and the runner that reports on it share one read. A file the reader cannot map
    safely raises :class:`UserInputError` with the reader's message.
    """
    p = Path(path).expanduser().resolve()
    try:
        stat = p.stat()
    except OSError as exc:
        raise UserInputError(f"{path}: cannot read the recording: {exc}") from None
    return _load(str(p), stat.st_size, stat.st_mtime_ns, events)


@lru_cache(maxsize=4)
def _load(path: str, size: int, mtime_ns: int, events: str) -> Any:
    from systems.mocap import C3dReadOptions, read_c3d

    try:
        return read_c3d(path, C3dReadOptions(events=events))
    except ValueError as exc:
        raise UserInputError(f"{path}: {exc}") from None
    except (OSError, RuntimeError) as exc:  # ezc3d raises RuntimeError for non-C3D files
        raise UserInputError(f"{path}: not a readable C3D file: {exc}") from None


def make_replay_station(
    scenario: Scenario, setup: RunSetup | None = None, *, name: str = "station",
    geometry: Any = None,
) -> Any:
    """The station Diagram of a run whose station is ``!C3dReplay`` (``setup``'s, else the
    scenario's); ``geometry``: the session's shoes, which a synthetic IMU sits on."""
    from systems.mocap import RecordingMarkerSource
    from systems.stimulator_sink import RecordingBackend

    config = (setup or RunSetup()).station_of(scenario)
    path = recording_path(config)
    assert isinstance(config, C3dReplay)
    if not isinstance(config.stimulator, RecordingStimulator):
        raise UserInputError(
            f"field 'station.stimulator': got !{type(config.stimulator).__name__}; a replay "
            "only records its commands (!RecordingStimulator). To stimulate from a recording "
            "in real time use 'fesdiagram run --markers c3d:FILE'"
        )
    recording = load_recording(path, config.events)
    source = RecordingMarkerSource(recording, name="marker_source")
    imu = None
    if scenario.imu is not None:  # the feet's IMU, synthesised from the shoe markers
        from fesdiagram.builders.imu import replay_imu, sensor_shoes
        from systems.imu.recording_source import RecordingImuSource

        synth = replay_imu(scenario, source.recording, sensor_shoes(scenario, geometry))
        imu = RecordingImuSource(synth.samples, name="imu")
    return build_marker_station(
        scenario,
        # At offset 0 (the delivery instant) in every stage timing: it preloads the next
        # step's sample, so each step's phase stage sees that step's sample.
        source,
        RecordingBackend(),
        name=name,
        imu_source=imu,
    )
