"""The hardware station: live motion capture in, a real (or fake) stimulator out.

Inside: ``live_marker_source`` (:class:`systems.mocap.LiveMarkerSource`: the newest frame of a
live client each 10 ms step, its age and arrival time) and ``stimulator_sink``
(:class:`systems.stimulator_sink.StimulatorSink` whose backend is a :class:`RehaMove3Backend`,
or a :class:`RecordingBackend` for ``stimulator: !RecordingStimulator`` dry runs); with a live
foot-worn IMU (``imu.source: !LslImu``, ``fesdiagram run --imu lsl:NAME``) also
``live_imu_source`` (:class:`systems.imu.live_source.LiveImuSource`: the tick's samples of both
feet and their age, exported as ``imu`` and ``imu_age``). Both
devices are wrapped by :class:`TimedMarkerClient` / :class:`TimedBackend`, which stamp every
call with ``time.monotonic()`` so the real-time runner (``fesdiagram/runs/realtime/``) can log the
frame-to-bytes latency and the deadline of each control step without any extra port.

Exported ports (``docs/ports.md``, "Station"): in ``stimulation`` (8, us then mA); out
``markers`` (3M, m), ``marker_age`` (1, s), ``charge_mc`` (4, mC), ``device_fault`` (1,
DeviceStatus).

The run's station is ``!LiveMarkers {markers: !Vicon {...} | !Lsl {...} | !C3dStream {...},
stimulator: !RehaMove3 {port: DEV}}``: the scenario's own, or (``fesdiagram run``) the one its
flags name, given as the run's setup (``fesdiagram/scenario/run_setup.py``;
``fesdiagram/builders/marker_sources.py`` makes the client of the marker source).

Who owns the devices: the runner. It makes the client and the backend once per recording
(:func:`fesdiagram.builders.marker_sources.make_marker_client`, :func:`make_backend`), wraps
them in :class:`HardwareDevices` and passes them as an argument: ``make_station(scenario,
setup=setup, devices=devices)`` (``fesdiagram/builders/station.py``), then opens, stops and
closes them itself. Built without devices, the station makes its own from the station config
(:func:`make_devices`: unstarted, unopened).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from fesdiagram.builders.stations.marker_station import build_marker_station
from fesdiagram.errors import UserInputError
from fesdiagram.scenario.run_setup import RunSetup
from fesdiagram.scenario.schema import LiveMarkers, RecordingStimulator, RehaMove3, Scenario

__all__ = [
    "HardwareDevices",
    "TimedBackend",
    "TimedMarkerClient",
    "make_backend",
    "make_devices",
    "make_hardware_station",
]

_NAN = math.nan


class Rows:
    """A preallocated float table that doubles when full (a row costs ~1 us to store)."""

    def __init__(self, width: int, capacity: int = 4096) -> None:
        self.data = np.full((capacity, width), np.nan)
        self.count = 0

    def add(self, row: tuple[float, ...]) -> None:
        if self.count == self.data.shape[0]:
            self.data = np.concatenate([self.data, np.full_like(self.data, np.nan)])
        self.data[self.count] = row
        self.count += 1

    def view(self) -> np.ndarray:
        return self.data[: self.count]


class TimedBackend:
    """Wraps a StimulatorBackend; records every ``apply`` call (for latency and deadlines).

    Row per call, in call order (one call per control step): simulation time ``t`` [s],
    ``entry_s`` and ``exit_s`` (``time.monotonic()`` when ``apply`` was entered and returned),
    ``wrote_at_s`` (the backend's write time, NaN when nothing was written) and ``status``.
    """

    COLUMNS: tuple[str, ...] = ("t", "entry_s", "exit_s", "wrote_at_s", "status")

    def __init__(self, backend: Any) -> None:
        self.inner = backend
        self.channels: tuple[str, ...] = tuple(backend.channels)
        self.records = Rows(len(self.COLUMNS))
        self._clock = time.monotonic

    def open(self) -> None:
        self.inner.open()

    def apply(self, t: float, pulse_width_us: Sequence[float], current_ma: Sequence[float]) -> Any:
        entry = self._clock()
        result = self.inner.apply(t, pulse_width_us, current_ma)
        self.records.add((t, entry, self._clock(), result.wrote_at_s, float(result.status)))
        return result

    def stop(self) -> None:
        self.inner.stop()

    def close(self) -> None:
        self.inner.close()

    @property
    def status(self) -> int:
        return int(getattr(self.inner, "status", 0))

    @property
    def last_error(self) -> str:
        return str(getattr(self.inner, "last_error", ""))


class TimedMarkerClient:
    """Wraps a marker client; records every ``latest()`` call: (call time, arrival returned).

    The live source calls ``latest()`` once per control step, at the step's first stage (and
    the runner once before the first step, to prime it: call 0). The hardware diagram is
    staged (``systems/control_stages.py``), so call ``k`` is the frame every output of step
    ``k`` was computed from (see ``docs/hardware.md``, "Latency and deadlines").
    """

    COLUMNS: tuple[str, ...] = ("called_s", "arrival_s")

    def __init__(self, client: Any) -> None:
        self.inner = client
        self.records = Rows(len(self.COLUMNS))
        self._clock = time.monotonic

    def latest(self) -> tuple[np.ndarray, float] | None:
        newest = self.inner.latest()
        self.records.add((self._clock(), _NAN if newest is None else newest[1]))
        return newest

    def __getattr__(self, name: str) -> Any:  # start, stop, wait_for_frame, recording, ...
        return getattr(self.inner, name)


@dataclass(frozen=True)
class HardwareDevices:
    """The devices a hardware station uses, owned by the runner (it starts, opens, stops and
    closes them): a marker client and a stimulator backend, each wrapped for timing."""

    client: TimedMarkerClient
    backend: TimedBackend
    imu: Any = None

    @staticmethod
    def wrap(client: Any, backend: Any, imu: Any = None) -> HardwareDevices:
        """Devices from a bare client and backend (wrapped for timing here) and, with a
        foot-worn IMU, its client (``systems/mocap/lsl_imu.py``)."""
        return HardwareDevices(TimedMarkerClient(client), TimedBackend(backend), imu)


def _live_markers(config: Any) -> LiveMarkers:
    if not isinstance(config, LiveMarkers):
        raise UserInputError(
            f"field 'station': got !{type(config).__name__}, the hardware station needs "
            "!LiveMarkers (fesdiagram run --hardware sets it)"
        )
    return config


def make_backend(scenario: Scenario, station: LiveMarkers) -> Any:
    """The stimulator backend of a ``!LiveMarkers`` station, unopened (RehaMove3Backend or
    RecordingBackend), pulsing at the scenario's stimulation frequency."""
    stimulator = _live_markers(station).stimulator
    if isinstance(stimulator, RecordingStimulator):
        from systems.stimulator_sink import RecordingBackend

        return RecordingBackend()
    assert isinstance(stimulator, RehaMove3)
    from systems.hardware.rehamove3_backend import RehaMove3Backend, RehaMove3Params

    period_ms = 1000.0 / scenario.stimulation.frequency_hz
    try:
        params = RehaMove3Params(period_ms=round(2.0 * period_ms) / 2.0)
    except ValueError as exc:
        raise UserInputError(f"field 'stimulation.frequency_hz': {exc}") from None
    return RehaMove3Backend(stimulator.port, params)


def make_devices(scenario: Scenario, station: LiveMarkers) -> HardwareDevices:
    """Devices from a ``!LiveMarkers`` station config: unstarted client, unopened backend."""
    from fesdiagram.builders.marker_sources import make_marker_client

    client = make_marker_client(_live_markers(station).markers)
    return HardwareDevices.wrap(client, make_backend(scenario, station),
                                make_imu_client(scenario))


def make_imu_client(scenario: Scenario) -> Any:
    """The unstarted client of the scenario's live IMU stream (``imu.source: !LslImu``), or
    None without one."""
    from systems.imu.config import LslImu

    imu = scenario.imu
    if imu is None or not isinstance(imu.source, LslImu):
        return None
    from systems.mocap.lsl_imu import LslImuClient

    return LslImuClient(imu.source.name, rate_hz=imu.rate_hz)


def make_hardware_station(
    scenario: Scenario,
    setup: RunSetup | None = None,
    *,
    name: str = "station",
    devices: HardwareDevices | None = None,
) -> Any:
    """The station Diagram of a hardware run (``setup``'s ``!LiveMarkers`` station, else the
    scenario's): ``devices`` (the runner's), or those of the station config
    (:func:`make_devices`) when None."""
    from fesdiagram.scenario.plan import control_stages
    from systems.mocap import LiveMarkerSource
    from systems.mocap.live_marker_source import LiveMarkerSourceParams

    setup = setup if setup is not None else RunSetup()
    if devices is None:
        devices = make_devices(scenario, _live_markers(setup.station_of(scenario)))
    client, backend = devices.client, devices.backend
    offset_s = control_stages(scenario, setup).offset_s("markers")
    imu = None
    if devices.imu is not None:
        from systems.imu.live_source import LiveImuSource

        assert scenario.imu is not None
        imu = LiveImuSource(devices.imu, scenario.imu.spec().samples_per_tick(),
                            offset_s=offset_s, name="live_imu_source")
    return build_marker_station(
        scenario,
        LiveMarkerSource(client, LiveMarkerSourceParams(offset_s=offset_s),
                         name="live_marker_source"),
        backend,
        name=name,
        imu_source=imu,
    )
