"""The top builder: station + controller + loggers, every system and port named.

``make_diagram(scenario)`` returns a :class:`BuiltDiagram`: the Drake Diagram (``fesdiagram``)
holding ``station`` (``fesdiagram/builders/station.py``) and ``controller``
(``fesdiagram/builders/controller.py``), wired station ``markers``/``marker_age``/``device_fault``
-> controller and controller ``stimulation`` -> station, plus the logger: one C++ Multiplexer
(``log_mux``) gathering every signal of ``docs/logs.md`` into one C++ VectorLogSink (``logger``)
sampled at the control period.
:data:`BuiltDiagram.columns` says which logger rows hold which log key; the runner
(``fesdiagram/runs/core.py``) turns them into the log with :func:`log_arrays`.

One logger instead of one per signal: each VectorLogSink is a publish event per tick, so a single
wide one is the cheapest way to keep every signal.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from fesdiagram.builders.controller import make_controller
from fesdiagram.builders.station import make_station
from fesdiagram.builders.stations.simulated import SIMULATION_OUTPUTS
from fesdiagram.logs.keys import CHECK_SIGNALS, IMU_SIGNALS, LEG_JOINTS, LEG_SIGNALS
from fesdiagram.scenario.plan import make_plan
from fesdiagram.scenario.run_setup import RunSetup
from fesdiagram.scenario.schema import Scenario
from systems.batch import shared
from systems.channels import CHANNELS, CONTROL_PERIOD_S, NUM_CHANNELS, STIMULATION_PORT_SIZE
from systems.markers import LEGS, MARKER_PORT_SIZE

if TYPE_CHECKING:
    from fesdiagram.builders.geometry import SessionGeometry

TRUE_EVENTS: tuple[str, ...] = ("heel_strike", "toe_off", "swing")

@dataclass(frozen=True)
class Column:
    """Logger rows ``[start, start + size)`` hold log key ``key`` (``size`` > 1: a 2-D key); in
    a batch of N the key's block is ``N * size`` rows, instance ``i``'s at ``start + size * i``
    (:meth:`rows`)."""

    key: str
    start: int
    size: int
    dtype: Any = np.float64
    matrix: bool = False

    def rows(self, instance: int = 0) -> slice:
        """The logger rows of ``instance``'s values of this key."""
        first = self.start + self.size * instance
        return slice(first, first + self.size)


@dataclass
class BuiltDiagram:
    """The built diagram and what the runner needs to read it."""

    diagram: Any
    logger: Any
    columns: list[Column]
    scenario: Scenario
    simulation_outputs: tuple[str, ...] = field(default=())
    setup: RunSetup = field(default_factory=RunSetup)
    scenarios: tuple[Scenario, ...] = ()
    """Each instance's scenario (a batch; ``(scenario,)`` for one recording)."""

    def __post_init__(self) -> None:
        if not self.scenarios:
            self.scenarios = (self.scenario,)

    @property
    def batch(self) -> int:
        """Recordings this diagram simulates at once."""
        return len(self.scenarios)

    @property
    def station(self) -> Any:
        return self.diagram.GetSubsystemByName("station")

    @property
    def controller(self) -> Any:
        return self.diagram.GetSubsystemByName("controller")


def make_diagram(
    scenario: Scenario,
    *,
    name: str = "fesdiagram",
    setup: RunSetup | None = None,
    geometry: SessionGeometry | None = None,
    devices: Any = None,
    meshcat: Any = None,
) -> BuiltDiagram:
    """Station, controller and logger for a loaded scenario (``load_scenario``).

    setup: what the run sets beside the scenario (``fesdiagram/scenario/run_setup.py``: the
    station it runs against, its control stages); None = the scenario's own. geometry: a
    session's shoes and floor (``fesdiagram/builders/geometry.py``; None = the participant's
    shoes over the slope plane). devices: a hardware run's devices
    (``fesdiagram.builders.station.make_station``). meshcat: a ``pydrake.geometry.Meshcat`` to
    draw the walk into while it runs (``fesdiagram/view/live.py``, ``meshcat_view``)."""
    from pydrake.systems.framework import DiagramBuilder

    setup = setup if setup is not None else RunSetup()
    builder = DiagramBuilder()
    station = builder.AddSystem(
        make_station(scenario, setup=setup, name="station", devices=devices, geometry=geometry)
    )
    controller = builder.AddSystem(
        make_controller(scenario, name="controller", plan=make_plan(scenario, setup=setup),
                        geometry=geometry,
                        imu_prelude=_imu_prelude(scenario, setup, station, geometry))
    )
    if station.HasOutputPort("imu"):
        builder.Connect(station.GetOutputPort("imu"), controller.GetInputPort("imu"))

    builder.Connect(station.GetOutputPort("markers"), controller.GetInputPort("markers"))
    builder.Connect(station.GetOutputPort("marker_age"), controller.GetInputPort("marker_age"))
    builder.Connect(
        station.GetOutputPort("device_fault"), controller.GetInputPort("device_fault")
    )
    builder.Connect(controller.GetOutputPort("stimulation"), station.GetInputPort("stimulation"))
    if meshcat is not None:
        from fesdiagram.view.live import add_live_view

        add_live_view(builder, meshcat, scenario, station, controller)

    sources, sim_outputs = _log_sources(scenario, station, controller)
    logger, columns = _add_logger(builder, sources)

    diagram = builder.Build()
    diagram.set_name(name)
    return BuiltDiagram(diagram, logger, columns, scenario, sim_outputs, setup)


def make_batch_diagram(scenarios: Sequence[Scenario], *, name: str = "fesdiagram") -> BuiltDiagram:
    """Station, controller and logger of ``len(scenarios)`` simulated recordings of one shape
    (:func:`~fesdiagram.builders.batch_shape.batch_shape`) in one diagram: every block built with
    ``batch = N``, every port N times its one-recording size (instance-major), one logger row
    block per key holding the N instances (:meth:`Column.rows`). Each instance computes exactly
    what its recording computes alone (``make_diagram``); :func:`log_arrays` with ``instance``
    gives its log. Raises ``ValueError`` naming what differs when two recordings do not share
    a shape, and when a recording's station is not a simulated walker."""
    from pydrake.systems.framework import DiagramBuilder

    from fesdiagram.builders.batch_shape import batch_shape
    from fesdiagram.builders.controller import build_batch_controller
    from fesdiagram.builders.stations.simulated import make_batch_simulated_station

    scenarios = list(scenarios)
    if not scenarios:
        raise ValueError("scenarios: got none, a batch needs at least one recording")
    for i, s in enumerate(scenarios):
        if batch_shape(s) is None:
            raise ValueError(f"station: recording {i} ({s.name}) is not a simulated walker: "
                             "replays and hardware runs are not batched")
    shared("batch shape", scenarios, key=batch_shape)
    builder = DiagramBuilder()
    station = builder.AddSystem(make_batch_simulated_station(scenarios, name="station"))
    controller = builder.AddSystem(build_batch_controller(scenarios, name="controller"))
    for port in ("markers", "marker_age", "device_fault", "imu"):
        if station.HasOutputPort(port):
            builder.Connect(station.GetOutputPort(port), controller.GetInputPort(port))
    builder.Connect(controller.GetOutputPort("stimulation"), station.GetInputPort("stimulation"))
    sources, sim_outputs = _log_sources(scenarios[0], station, controller, batch=len(scenarios))
    logger, columns = _add_logger(builder, sources)
    diagram = builder.Build()
    diagram.set_name(name)
    return BuiltDiagram(diagram, logger, columns, scenarios[0], sim_outputs,
                        scenarios=tuple(scenarios))


def _imu_prelude(scenario: Scenario, setup: RunSetup, station: Any, geometry: Any) -> Any:
    """What the station's IMUs read before t = 0 (2, S, 6), the estimators' start
    (``fesdiagram/builders/imu.py``); None without an ``imu`` section, ``NO_PRELUDE`` live."""
    if scenario.imu is None:
        return None
    from fesdiagram.builders.imu import (
        NO_PRELUDE,
        estimator_prelude,
        sensor_shoes,
        station_shoes,
    )

    config = setup.station_of(scenario)
    recording, shoes = None, station_shoes(scenario)
    if station.HasSubsystemNamed("marker_source"):  # a replay: its resampled recording
        recording = station.GetSubsystemByName("marker_source").recording
        shoes = sensor_shoes(scenario, geometry)
    prelude = estimator_prelude(scenario, config, shoes, recording)
    return NO_PRELUDE if prelude is None else prelude


def _log_sources(
    scenario: Scenario, station: Any, controller: Any, batch: int = 1
) -> tuple[list[tuple[Any, str, int, Any, bool]], tuple[str, ...]]:
    """What to log, in logger order: ``(port, key, size, dtype, matrix)`` per signal of
    ``docs/logs.md`` (``size`` per instance: each port carries ``batch`` of them), and which
    simulation outputs are among them."""
    sources: list[tuple[Any, str, int, Any, bool]] = [
        (station.GetOutputPort("markers"), "markers", MARKER_PORT_SIZE, np.float64, True),
        (station.GetOutputPort("marker_age"), "marker_age_s", 1, np.float64, False),
    ]
    for leg in LEGS:
        for signal in LEG_SIGNALS:
            port = controller.GetOutputPort(f"{leg}.{signal.port}")
            sources.append((port, f"{leg}/{signal.key}", 1, signal.dtype, False))
    if controller.HasOutputPort("left.imu_clearance"):  # an imu section: its signals beside
        for leg in LEGS:
            for signal in IMU_SIGNALS:
                port = controller.GetOutputPort(f"{leg}.{signal.port}")
                sources.append((port, f"{leg}/{signal.key}", 1, signal.dtype, False))
        if station.HasOutputPort("imu_age"):
            sources.append((station.GetOutputPort("imu_age"), "imu_age_s", 1, np.float64,
                            False))
        if station.HasOutputPort("imu_timing"):  # the live grid's latency and counts
            sources.append((station.GetOutputPort("imu_timing"), "imu_timing",
                            len(IMU_TIMING_KEYS), np.float64, True))
        if station.HasOutputPort("imu"):  # what the estimators read: a run's IMU, re-runnable
            imu = station.GetOutputPort("imu")
            sources.append((imu, "imu_samples", imu.size() // batch, np.float64, True))
    for check in CHECK_SIGNALS:
        sources.append((controller.GetOutputPort(check.port), check.port, 2, check.dtype, True))
    sources.append((controller.GetOutputPort("stimulation"), "stimulation",
                    STIMULATION_PORT_SIZE, np.float64, True))
    sources.append((station.GetOutputPort("charge_mc"), "charge_mc", NUM_CHANNELS, np.float64,
                    True))
    sources.append((controller.GetOutputPort("fault"), "supervisor/fault", 1, np.int32, False))
    # the ground truths only a simulated station has: the true events logged with
    # ``log.true_events``, the muscles' activation and fatigue with ``log.plant``
    sim_outputs = tuple(
        port
        for port in SIMULATION_OUTPUTS
        if station.HasOutputPort(port)
        and (
            port in ("true_clearance_m", "joint_angles_deg", "toe_contact")
            or (port == "true_events" and scenario.log.true_events)
            or (port in ("muscle_activation", "fatigue") and scenario.log.plant)
        )
    )
    for port in sim_outputs:
        p = station.GetOutputPort(port)
        sources.append((p, port, p.size() // batch, np.float64, True))
    for p, key, size, _, _ in sources:
        if p.size() != size * batch:
            raise RuntimeError(f"{key}: port of size {p.size()}, expected {batch} x {size}")
    return sources, sim_outputs


def _add_logger(
    builder: Any, sources: list[tuple[Any, str, int, Any, bool]]
) -> tuple[Any, list[Column]]:
    """One C++ Multiplexer (``log_mux``) of every source into one VectorLogSink (``logger``)
    at the control period; returns the logger and which rows hold which key."""
    from pydrake.systems.primitives import Multiplexer, VectorLogSink

    sizes = [port.size() for port, _, _, _, _ in sources]  # each: batch x the key's size
    mux = builder.AddNamedSystem("log_mux", Multiplexer(sizes))
    columns: list[Column] = []
    start = 0
    for i, (port, key, size, dtype, matrix) in enumerate(sources):
        builder.Connect(port, mux.get_input_port(i))
        columns.append(Column(key, start, size, dtype, matrix))
        start += port.size()
    logger = builder.AddNamedSystem("logger", VectorLogSink(start, CONTROL_PERIOD_S))
    builder.Connect(mux.get_output_port(0), logger.get_input_port())
    return logger, columns


IMU_TIMING_KEYS: tuple[str, ...] = ("imu_latency_s", "imu_missing_points", "imu_late_samples",
                                    "imu_regrids", "imu_window_moves")
"""The log keys of a live IMU's ``imu_timing`` (``systems.imu.live_source.TIMING_FIELDS``)."""


def log_arrays(
    built: BuiltDiagram, times: np.ndarray, data: np.ndarray, instance: int = 0
) -> dict[str, np.ndarray]:
    """The docs/logs.md time-series keys from the logger's ``sample_times()`` and ``data()``
    (of ``instance``, in a batch).

    ``data`` has one row per logged scalar (Drake's layout) and one column per sample.
    """
    from systems.markers import MARKER_LABELS

    n = times.shape[0]
    out: dict[str, np.ndarray] = {"t": np.asarray(times, dtype=np.float64)}
    raw: dict[str, np.ndarray] = {}
    for col in built.columns:
        block = data[col.rows(instance), :]
        if col.matrix:
            raw[col.key] = np.ascontiguousarray(block.T)
        else:
            value = block[0]
            if col.dtype is not np.float64:
                value = np.nan_to_num(value, nan=0.0).round().astype(col.dtype)
            out[col.key] = value
    out["markers"] = raw["markers"]
    out["marker_labels"] = np.asarray(MARKER_LABELS)
    if "imu_samples" in raw:
        out["imu_samples"] = raw["imu_samples"]
    if "imu_timing" in raw:  # the live IMU's grid (systems/imu/live_source.py): one key each
        for i, key in enumerate(IMU_TIMING_KEYS):
            out[key] = raw["imu_timing"][:, i]
    for check in CHECK_SIGNALS:
        values = raw[check.port]
        for i, leg in enumerate(LEGS):
            column = values[:, i].copy()
            if check.dtype is not np.float64:
                column = np.nan_to_num(column, nan=0.0).round().astype(check.dtype)
            out[f"{leg}/{check.key}"] = column
    stimulation = raw["stimulation"]
    charge = raw["charge_mc"]
    for i, ch in enumerate(CHANNELS):
        out[f"{ch}/pulse_width_us"] = stimulation[:, i].copy()
        out[f"{ch}/current_ma"] = stimulation[:, len(CHANNELS) + i].copy()
        out[f"{ch}/charge_mc"] = charge[:, i].copy()
    nan = np.full(n, np.nan)
    true_clearance = raw.get("true_clearance_m")
    angles = raw.get("joint_angles_deg")
    for k, leg in enumerate(LEGS):
        out[f"{leg}/clearance_true_m"] = (
            true_clearance[:, k].copy() if true_clearance is not None else nan.copy()
        )
        for j, joint in enumerate(LEG_JOINTS):
            column = angles[:, 3 * k + j] if angles is not None else nan
            out[f"{leg}/{joint}"] = column.copy()
    contact = raw.get("toe_contact")
    if contact is not None:
        for k, leg in enumerate(LEGS):
            out[f"{leg}/toe_contact"] = (contact[:, k] > 0.5).astype(np.int8)
    events = raw.get("true_events")
    if events is not None:
        for k, leg in enumerate(LEGS):
            for j, event in enumerate(TRUE_EVENTS):
                out[f"true/{leg}/{event}"] = (events[:, 3 * k + j] > 0.5).astype(np.int8)
    for source, name in (("muscle_activation", "activation"), ("fatigue", "fatigue")):
        values = raw.get(source)
        if values is not None:
            for i, ch in enumerate(CHANNELS):
                out[f"plant/{ch}/{name}"] = values[:, i].copy()
    return out
