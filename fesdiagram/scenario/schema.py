"""The scenario schema: the dataclasses a scenario file is loaded into, and its allowed values.

A scenario names everything one recording needs: the participant, the condition (``fes_off``,
``fd``, ``ol_cl``), the controller of every channel, treadmill speed and slope, duration,
delivery probability, seeds, what to log and the station (``!SimulatedWalker``, ``!C3dReplay``
or ``!LiveMarkers``; its tag says how the scenario runs). Defaults live in the dataclasses; a
file overrides only what it names. ``docs/scenarios.md`` is the user-facing reference of every
field.

Each block's section (``trapezoid``, ``assist_as_needed``, ``supervisor``) is that block's own
configuration dataclass, defined and validated next to the block in ``systems/`` and embedded
here the way Drake's manipulation station embeds its driver configs; this module states no
block default. Its neighbours do the other jobs: ``fesdiagram/scenario/typed_yaml.py`` (the
structural pass and typed load with located errors), ``fesdiagram/scenario/participants.py``,
``fesdiagram/scenario/seeds.py``, ``fesdiagram/scenario/marker_specs.py``,
``fesdiagram/scenario/loading.py`` (load, validate, dump), ``fesdiagram/scenario/run_setup.py``
(what a run sets beside its scenario) and ``fesdiagram/scenario/plan.py`` (scenario +
participant -> the typed plan of blocks).
"""

# No ``from __future__ import annotations`` here: Drake's yaml_load_typed reads the dataclass
# field types at run time and cannot resolve string annotations of nested dataclasses.

import dataclasses
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

from pydrake.systems.analysis import GetIntegrationSchemes, SimulatorConfig

from fesdiagram.errors import UserInputError
from systems.assist_as_needed import AssistAsNeededConfig
from systems.channels import DEFAULT_CURRENT_MA, DEFAULT_FREQUENCY_HZ
from systems.gait_phase_config import GaitPhaseConfig
from systems.ground_monitor import GroundMonitorConfig
from systems.ilc import IterativeLearningConfig
from systems.imu.config import ImuConfig
from systems.marker_monitor import MarkerMonitorConfig
from systems.plant.participant import Participant
from systems.safety_supervisor import SafetySupervisorConfig
from systems.stimulation_gate import StimulationGateParams
from systems.trapezoid import TrapezoidConfig

SCENARIOS_DIR: Path = Path(__file__).resolve().parents[2] / "scenarios"
"""The packaged scenario folder (``scenarios/``: default, protocol/, participants/)."""
PARTICIPANTS_DIR: Path = SCENARIOS_DIR / "participants"
PROTOCOL_DIR: Path = SCENARIOS_DIR / "protocol"
DEFAULT_SCENARIO: Path = SCENARIOS_DIR / "default.yaml"


NAME_PATTERN = re.compile(r"[A-Za-z0-9_.\-]+")
"""A scenario's (or a run's) name: it names the log file."""


def protocol_files(folder: Path = PROTOCOL_DIR) -> list[Path]:
    """The protocol's scenario files, sorted (18 in ``scenarios/protocol/``)."""
    files = sorted(Path(folder).glob("*.yaml"))
    if not files:
        raise UserInputError(f"{folder}: no protocol scenario files (*.yaml)")
    return files

CONDITIONS: tuple[str, ...] = ("fes_off", "fd", "ol_cl")
"""FES OFF, FES FD (GS both legs: induced foot drop), FES FD + OL left TA + CL right TA.
``fes_off`` rather than ``off``: YAML reads an unquoted ``off`` as the boolean false."""
LEGACY_CONDITIONS: dict[str, str] = {"off": "fes_off"}
"""Old spellings still accepted on loading (files and logs written before ``fes_off``)."""
CLEARANCE_SOURCES: tuple[str, ...] = ("markers", "imu")
"""Where the controller's clearance comes from: the shoe markers (the method's) or the foot-worn
IMU of the ``imu`` section (``docs/imu.md``). The gait phase has its own choice,
:data:`GAIT_PHASE_SOURCES`."""
GAIT_PHASE_SOURCES: tuple[str, ...] = ("markers", "imu")
"""Where the gait phase (and so every stimulation window) comes from: the shoe and pelvis
markers (``systems/gait_phase.py``) or the foot-worn IMU's gyroscope
(``systems/imu/gait_events.py``; needs the ``imu`` section)."""
CONTROLLER_KINDS: tuple[str, ...] = ("none", "trapezoid", "assist_as_needed", "ilc")
"""The controller zoo: a channel is driven by nothing, the open-loop trapezoid, the paper's
assist-as-needed law or the stride-to-stride iterative learning controller (TA only)."""


# --------------------------------------------------------------------------------------------
# Schema
# --------------------------------------------------------------------------------------------


@dataclass
class LegControllers:
    """Controller of each channel of one leg: ``none``, ``trapezoid``, ``assist_as_needed`` or
    ``ilc`` (the iterative learning controller, TA only).

    ``null`` (the default) takes the condition's choice (see :func:`condition_controllers`).
    """

    ta: str | None = None
    gs: str | None = None


@dataclass
class Controllers:
    """Per-leg channel controllers; explicit entries override the condition's defaults."""

    left: LegControllers = field(default_factory=LegControllers)
    right: LegControllers = field(default_factory=LegControllers)


@dataclass
class StimulationConfig:
    """Pulse parameters shared by every channel (the paper: 25 Hz, 25 mA)."""

    current_ma: float = DEFAULT_CURRENT_MA
    frequency_hz: float = DEFAULT_FREQUENCY_HZ


@dataclass
class SimulatedWalker:
    """Station: the simulated treadmill walker (``systems/plant``) + a recording stimulator.

    ``marker_noise_m``: Gaussian noise per marker coordinate [m]. ``occlusion_rate_hz``: rate of
    marker dropouts per marker [1/s]; ``occlusion_burst_s``: mean dropout length [s].
    """

    marker_noise_m: float = 0.0005
    occlusion_rate_hz: float = 0.0
    occlusion_burst_s: float = 0.05


@dataclass
class RecordingStimulator:
    """Stimulator: keep the commands in the log, deliver nothing (replay, dry runs)."""


@dataclass
class RehaMove3:
    """Stimulator: a Hasomed RehaMove3 on a serial port (ScienceMode)."""

    port: str = "/dev/ttyUSB0"
    baud: int = 460800


@dataclass
class C3dReplay:
    """Station: markers from a recorded C3D file (``fesdiagram replay``, ``docs/markers.md``)."""

    path: str = ""
    realtime: bool = False
    stimulator: RecordingStimulator | RehaMove3 = field(default_factory=RecordingStimulator)
    events: str = "annotations"
    """Where the recording's reference gait events come from: ``annotations`` (its EVENT group)
    or ``force_plates`` (its plates' loading and unloading, ``systems/mocap/force_plates.py``)."""


@dataclass
class Vicon:
    """Marker source: a Vicon DataStream server (``host`` as ``NAME:PORT``) and optionally one
    subject's markers (empty = the first subject)."""

    host: str = "localhost:801"
    subject: str = ""


@dataclass
class Lsl:
    """Marker source: the Lab Streaming Layer stream called ``name`` (e.g. Qualisys, OptiTrack)."""

    name: str = ""


@dataclass
class C3dStream:
    """Marker source: a C3D file streamed in real time (CI, demos; no lab); ``loop`` plays it
    again from the start at its end."""

    path: str = ""
    loop: bool = False


@dataclass
class NoMarkers:
    """Marker source: none; the run goes on the foot-worn IMUs alone (``fesdiagram run --imu
    lsl:NAME`` without a marker stream: ``gait_phase_source`` and ``clearance_source`` are then
    ``imu``). Its client publishes an empty (NaN) frame at each IMU sample's arrival, so the
    steps follow the IMU stream and the supervisor's stream age is the IMU's."""


MarkerSource = Vicon | Lsl | C3dStream | NoMarkers
"""A live marker source config; ``fesdiagram/builders/marker_sources.py`` makes its client."""


@dataclass
class LiveMarkers:
    """Station: markers from a live motion-capture stream, a stimulator (``docs/hardware.md``).

    ``markers``: ``!Vicon {host, subject}``, ``!Lsl {name}``, ``!C3dStream {path, loop}`` or
    ``!NoMarkers {}`` (the IMUs alone).
    ``host``: the old spelling, a marker spec text (``vicon:HOST[/SUBJECT]``, ``lsl:NAME``,
    ``c3d:FILE``, a bare host = Vicon); read into ``markers`` on loading, then null.
    """

    markers: MarkerSource = field(default_factory=Vicon)
    stimulator: RehaMove3 | RecordingStimulator = field(default_factory=RehaMove3)
    host: str | None = None


Station = SimulatedWalker | C3dReplay | LiveMarkers


@dataclass
class Seeds:
    """Seeds of every random process. null = derived from ``seed`` (see :func:`derive_seed`)."""

    walker: int | None = None
    gate_left: int | None = None
    gate_right: int | None = None


_DRAKE_SIMULATOR = SimulatorConfig()
_DRAKE_HAS_PER_STEP_PUBLISH: bool = hasattr(_DRAKE_SIMULATOR, "publish_every_time_step")


@dataclass
class SimulatorSettings:
    """Drake ``Simulator`` settings: the fields of ``pydrake.systems.analysis.SimulatorConfig``
    (its defaults, read from Drake), applied with ``ApplySimulatorConfig`` by the run core
    (``fesdiagram/runs/core.py``). The diagram has no continuous state, so only
    ``target_realtime_rate`` (0 = as fast as possible; 1 = paced at wall-clock time) changes a
    run; the integrator fields are kept so the section is Drake's whole config. A dataclass
    rather than the bound C++ type itself so that scenarios compare and copy by value.
    ``start_time`` is not offered: every run starts at t = 0.

    ``publish_every_time_step`` is Drake 1.51's field (default false), which Drake 1.58 removed;
    it stays here so scenario files and logs are the same under both, and it must be false
    under a Drake without it (no diagram of this project declares a per-step publish).
    """

    integration_scheme: str = _DRAKE_SIMULATOR.integration_scheme
    max_step_size: float = _DRAKE_SIMULATOR.max_step_size
    accuracy: float = _DRAKE_SIMULATOR.accuracy
    use_error_control: bool = _DRAKE_SIMULATOR.use_error_control
    target_realtime_rate: float = _DRAKE_SIMULATOR.target_realtime_rate
    publish_every_time_step: bool = False

    def to_drake(self) -> SimulatorConfig:
        """The ``SimulatorConfig`` for ``ApplySimulatorConfig`` (same field names; raises
        ``UserInputError`` for ``publish_every_time_step: true`` under a Drake without it)."""
        fields = dataclasses.asdict(self)
        if not _DRAKE_HAS_PER_STEP_PUBLISH:
            if fields.pop("publish_every_time_step"):
                raise UserInputError(
                    "field 'simulator.publish_every_time_step': got true, this Drake has no "
                    "such setting (removed in Drake 1.58); allowed: false"
                )
        return SimulatorConfig(**fields)


@dataclass
class LogOptions:
    """Optional log groups (the keys docs/logs.md requires are always written)."""

    true_events: bool = True
    plant: bool = True


@dataclass
class Scenario:
    """One recording. See ``docs/scenarios.md`` for units, defaults and allowed ranges."""

    name: str = ""
    participant: str = "P01"
    participant_overrides: Participant | None = None
    condition: str = "ol_cl"
    speed_m_s: float = 1.2
    slope_deg: float = 0.0
    duration_s: float = 60.0
    delivery_probability: float = StimulationGateParams.probability
    seed: int = 0
    seeds: Seeds = field(default_factory=Seeds)
    controllers: Controllers = field(default_factory=Controllers)
    trapezoid: TrapezoidConfig = field(default_factory=TrapezoidConfig)
    assist_as_needed: AssistAsNeededConfig = field(default_factory=AssistAsNeededConfig)
    ilc: IterativeLearningConfig = field(default_factory=IterativeLearningConfig)
    supervisor: SafetySupervisorConfig = field(default_factory=SafetySupervisorConfig)
    ground_check: GroundMonitorConfig = field(default_factory=GroundMonitorConfig)
    marker_check: MarkerMonitorConfig = field(default_factory=MarkerMonitorConfig)
    gait_phase: GaitPhaseConfig = field(default_factory=GaitPhaseConfig)
    stimulation: StimulationConfig = field(default_factory=StimulationConfig)
    station: Station = field(default_factory=SimulatedWalker)
    log: LogOptions = field(default_factory=LogOptions)
    stage_spacing_s: float = 0.0
    simulator: SimulatorSettings = field(default_factory=SimulatorSettings)
    clearance_source: str | None = None
    imu: ImuConfig | None = None
    gait_phase_source: str | None = None



# --------------------------------------------------------------------------------------------
# Allowed values of the scenario's own fields (each block's section is checked by its config's
# ``validate``, in systems/), checked in one pass after loading.
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Range:
    """A numeric interval; ``lo_open``/``hi_open`` exclude the end point."""

    lo: float
    hi: float
    lo_open: bool = False
    hi_open: bool = False

    def contains(self, value: float) -> bool:
        if not isinstance(value, int | float) or isinstance(value, bool):
            return False
        if not math.isfinite(value):
            return False
        above = value > self.lo if self.lo_open else value >= self.lo
        below = value < self.hi if self.hi_open else value <= self.hi
        return above and below

    def __str__(self) -> str:
        left = "(" if self.lo_open else "["
        right = ")" if self.hi_open else "]"
        return f"{left}{_fmt(self.lo)}, {_fmt(self.hi)}{right}"


@dataclass(frozen=True)
class Choice:
    """One of a fixed set of names (``None`` allowed when ``nullable``)."""

    options: tuple[str, ...]
    nullable: bool = False
    null_means: str = "the condition's default"

    def contains(self, value: object) -> bool:
        return (value is None and self.nullable) or value in self.options

    def __str__(self) -> str:
        text = ", ".join(self.options)
        return f"one of {text}" + (f" or null ({self.null_means})" if self.nullable else "")


def _fmt(x: float) -> str:
    return f"{x:g}"


_CONTROLLER = Choice(CONTROLLER_KINDS, nullable=True)
_SEED = Range(0, 2**32 - 1)

RANGES: dict[str, Range | Choice] = {
    "condition": Choice(CONDITIONS),
    "speed_m_s": Range(0.4, 1.6),
    "slope_deg": Range(-10.0, 10.0),
    "duration_s": Range(0.0, 3600.0, lo_open=True),
    "delivery_probability": Range(0.0, 1.0),
    "seed": _SEED,
    "seeds.walker": _SEED,
    "seeds.gate_left": _SEED,
    "seeds.gate_right": _SEED,
    "controllers.left.ta": _CONTROLLER,
    "controllers.left.gs": _CONTROLLER,
    "controllers.right.ta": _CONTROLLER,
    "controllers.right.gs": _CONTROLLER,
    "stimulation.current_ma": Range(0.0, 130.0),
    "stimulation.frequency_hz": Range(1.0, 100.0),
    "stage_spacing_s": Range(0.0, 0.001),
    "simulator.integration_scheme": Choice(tuple(GetIntegrationSchemes())),
    "simulator.max_step_size": Range(0.0, 1.0, lo_open=True),
    "simulator.accuracy": Range(0.0, 1.0, lo_open=True),
    "simulator.target_realtime_rate": Range(0.0, 100.0),
    "clearance_source": Choice(CLEARANCE_SOURCES, nullable=True, null_means="markers"),
    "gait_phase_source": Choice(GAIT_PHASE_SOURCES, nullable=True, null_means="markers"),
}
"""Allowed value of every checked scenario field, by dotted path (``docs/scenarios.md``)."""

BLOCK_SECTIONS: tuple[str, ...] = (
    "trapezoid", "assist_as_needed", "ilc", "supervisor", "ground_check", "marker_check",
    "gait_phase",
)
"""Scenario sections that are a block's own config (checked by its ``validate()``)."""

STATION_RANGES: dict[type, dict[str, Range]] = {
    SimulatedWalker: {
        "marker_noise_m": Range(0.0, 0.01),
        "occlusion_rate_hz": Range(0.0, 10.0),
        "occlusion_burst_s": Range(0.0, 2.0),
    },
}



# --------------------------------------------------------------------------------------------
# Conditions
# --------------------------------------------------------------------------------------------

_CONDITION_DEFAULTS: dict[str, dict[str, dict[str, str]]] = {
    "fes_off": {
        "left": {"ta": "none", "gs": "none"},
        "right": {"ta": "none", "gs": "none"},
    },
    "fd": {
        "left": {"ta": "none", "gs": "trapezoid"},
        "right": {"ta": "none", "gs": "trapezoid"},
    },
    "ol_cl": {
        "left": {"ta": "trapezoid", "gs": "trapezoid"},
        "right": {"ta": "assist_as_needed", "gs": "trapezoid"},
    },
}


def condition_controllers(scenario: Scenario) -> dict[str, dict[str, str]]:
    """``{leg: {muscle: kind}}``: the condition's defaults with the explicit entries applied.

    fes_off: nothing stimulated. fd: GS of both legs by a trapezoid (foot-drop induction).
    ol_cl: fd plus TA left by a trapezoid (open loop) and TA right by the assist-as-needed
    controller (closed loop).
    """
    defaults = _CONDITION_DEFAULTS[scenario.condition]
    result = {leg: dict(muscles) for leg, muscles in defaults.items()}
    for leg in ("left", "right"):
        explicit: LegControllers = getattr(scenario.controllers, leg)
        for muscle in ("ta", "gs"):
            kind = getattr(explicit, muscle)
            if kind is not None:
                result[leg][muscle] = kind
    return result


# --------------------------------------------------------------------------------------------


def clearance_source(scenario: Scenario) -> str:
    """``"markers"`` or ``"imu"``: where the scenario's controller takes its clearance from
    (``clearance_source``; null, the default, is the markers)."""
    return scenario.clearance_source or "markers"


def gait_phase_source(scenario: Scenario) -> str:
    """``"markers"`` or ``"imu"``: where the scenario's gait phase comes from
    (``gait_phase_source``; null, the default, is the markers)."""
    return scenario.gait_phase_source or "markers"


def resolved_participant(scenario: Scenario) -> Participant:
    """The participant a loaded scenario runs with (file + overrides)."""
    if scenario.participant_overrides is None:
        raise UserInputError("scenario was not loaded with load_scenario (no participant)")
    return scenario.participant_overrides
