"""Scenario files: the schema (dataclasses), loading with Drake's ``yaml_load_typed``, validation.

A scenario names everything one recording needs: the participant, the condition (``off``,
``fd``, ``ol_cl``), the controller of every channel, treadmill speed and slope, duration,
delivery probability, seeds, what to log, the station (``!SimulatedWalker``, ``!C3dReplay`` or
``!LiveMarkers``) and the runner. Defaults live in the dataclasses below; a file overrides only
what it names. ``docs/scenarios.md`` is the user-facing reference of every field.

Loading is Drake's idiom (``pydrake.common.yaml.yaml_load_typed``) with two additions, so that a
person who knows gait but not Python can fix a bad file:

1. before Drake parses the file, a structural pass walks the raw YAML against the schema and
   reports unknown fields, wrong types and unknown tags with their full field path;
2. after loading, one validation pass checks every value against :data:`RANGES` (and the
   controller/choice fields against their allowed names) and reports every violation at once.

Both raise :class:`fesdiagram.errors.UserInputError` naming the file, the field, the value and
the allowed range; nothing runs before the scenario is valid.

:func:`load_scenario` returns a *resolved* scenario: participant file read and overrides folded
in (``participant_overrides`` then holds the full participant), per-leg seeds derived, name set.
:func:`dump_scenario` writes it back; loading that text again gives the same scenario, which is
what makes a log's ``scenario_yaml`` re-runnable (issue 4, item 9).
"""

# No ``from __future__ import annotations`` here: Drake's yaml_load_typed reads the dataclass
# field types at run time and cannot resolve string annotations of nested dataclasses.

import dataclasses
import math
import re
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from fesdiagram.errors import UserInputError
from systems.plant.participant import Participant

SCENARIOS_DIR: Path = Path(__file__).resolve().parents[1] / "scenarios"
"""The packaged scenario folder (``scenarios/``: default, protocol/, participants/)."""
PARTICIPANTS_DIR: Path = SCENARIOS_DIR / "participants"
PROTOCOL_DIR: Path = SCENARIOS_DIR / "protocol"
DEFAULT_SCENARIO: Path = SCENARIOS_DIR / "default.yaml"

CONDITIONS: tuple[str, ...] = ("off", "fd", "ol_cl")
"""FES OFF, FES FD (GS both legs: induced foot drop), FES FD + OL left TA + CL right TA."""
CONTROLLER_KINDS: tuple[str, ...] = ("none", "trapezoid", "assist_as_needed")
RUNNERS: tuple[str, ...] = ("simulate", "replay", "hardware")


# --------------------------------------------------------------------------------------------
# Schema
# --------------------------------------------------------------------------------------------


@dataclass
class LegControllers:
    """Controller of each channel of one leg: ``none``, ``trapezoid`` or ``assist_as_needed``.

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
class TrapezoidConfig:
    """Trapezoid profiles (``systems/trapezoid.py``), shared by every trapezoid channel.

    The TA window is swing (toe-off -> heel strike); the GS window is mid-stance -> heel strike.
    ``ta_peak_us``: the TA plateau [us]; null = the paper's open-loop rule
    ``u_thr + (u_max - u_thr)/2``. ``gs_peak_above_thr_us``: the foot-drop GS plateau is
    ``u_thr + this`` [us] ("just above u_thr", clipped to u_max). The default 10 us follows the
    paper's calibration, "about 10-15 N of plantarflexion force" at the forefoot: the simulated
    participants give 10-15 N at u_thr itself and about 2.5 times that at u_thr + 25 us, because
    recruitment is steep just above threshold (``docs/plant.md``). Ramps [s], slew limit
    [us per 10 ms step], plausible window durations [s] (a window outside is not used to predict
    the next one).
    """

    ramp_up_s: float = 0.1
    ramp_down_s: float = 0.1
    slew_us_per_step: float = 50.0
    min_window_s: float = 0.15
    max_window_s: float = 2.0
    ta_peak_us: float | None = None
    gs_peak_above_thr_us: float = 10.0


@dataclass
class AssistAsNeededConfig:
    """The closed-loop TA controller (``systems/assist_as_needed.py``); the paper's values.

    Clearance thresholds [mm], gains kp [us/mm], kd [us*s/mm], ki [us/(mm*s)], slew limit
    [us per step]. ``integral_reset``: ``toe_off`` | ``leave_c_min`` | ``never``;
    ``derivative_tau_s``: low-pass on the derivative [s] (0 = raw backward difference);
    ``invalid_clearance``: ``hold`` | ``zero`` while the clearance is invalid.
    """

    c_min_mm: float = 10.0
    c_thr_mm: float = 25.0
    kp_us_per_mm: float = 25.0
    kd_us_s_per_mm: float = 0.7
    ki_us_per_mm_s: float = 1.0
    slew_us_per_step: float = 50.0
    integral_reset: str = "toe_off"
    derivative_tau_s: float = 0.0
    invalid_clearance: str = "hold"


@dataclass
class SupervisorConfig:
    """SafetySupervisor limits (``systems/safety_supervisor.py``), the same for every channel.

    ``max_pulse_width_us``: null (default) = each muscle's calibrated ``u_max_us`` plus
    ``pulse_width_margin_us``, so no command above a participant's u_max ever reaches them.
    Limits: current [mA], charge per pulse [uC], total charge per channel and run [mC]; data
    stale or invalid for longer than ``stale_time_s`` [s] stop that leg. ``latch_*``: which
    faults hold stimulation at zero until the operator resets (see the block's docs).
    """

    max_pulse_width_us: float | None = None
    pulse_width_margin_us: float = 0.0
    max_current_ma: float = 40.0
    max_charge_per_pulse_uc: float = 25.0
    max_total_charge_mc: float = 30.0
    stale_time_s: float = 0.05
    latch_limits: bool = True
    latch_stale_markers: bool = True
    latch_invalid_clearance: bool = False
    latch_stimulator: bool = True


@dataclass
class GaitPhaseConfig:
    """Gait-event detection of both legs (``systems/gait_phase.py``,
    ``docs/blocks/gait_phase.md``): the method and the toe-off lead [s]."""

    method: str = "adaptive_velocity"
    toe_off_lead_s: float = 0.0


@dataclass
class StimulationConfig:
    """Pulse parameters shared by every channel (the paper: 25 Hz, 25 mA)."""

    current_ma: float = 25.0
    frequency_hz: float = 25.0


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
    """Station: markers from a recorded C3D file (arrives with the replay issue)."""

    path: str = ""
    realtime: bool = False
    stimulator: RecordingStimulator | RehaMove3 = field(default_factory=RecordingStimulator)


@dataclass
class LiveMarkers:
    """Station: markers from a live motion-capture stream (arrives with the hardware issue)."""

    host: str = "localhost:801"
    stimulator: RehaMove3 | RecordingStimulator = field(default_factory=RehaMove3)


Station = SimulatedWalker | C3dReplay | LiveMarkers


@dataclass
class Seeds:
    """Seeds of every random process. null = derived from ``seed`` (see :func:`derive_seed`)."""

    walker: int | None = None
    gate_left: int | None = None
    gate_right: int | None = None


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
    delivery_probability: float = 0.25
    seed: int = 0
    seeds: Seeds = field(default_factory=Seeds)
    controllers: Controllers = field(default_factory=Controllers)
    trapezoid: TrapezoidConfig = field(default_factory=TrapezoidConfig)
    assist_as_needed: AssistAsNeededConfig = field(default_factory=AssistAsNeededConfig)
    supervisor: SupervisorConfig = field(default_factory=SupervisorConfig)
    gait_phase: GaitPhaseConfig = field(default_factory=GaitPhaseConfig)
    stimulation: StimulationConfig = field(default_factory=StimulationConfig)
    station: Station = field(default_factory=SimulatedWalker)
    log: LogOptions = field(default_factory=LogOptions)
    runner: str = "simulate"
    stage_spacing_s: float = 0.0


# --------------------------------------------------------------------------------------------
# Allowed ranges: one table, checked in one pass after loading.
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

    def contains(self, value: object) -> bool:
        return (value is None and self.nullable) or value in self.options

    def __str__(self) -> str:
        text = ", ".join(self.options)
        return f"one of {text}" + (" or null (the condition's default)" if self.nullable else "")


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
    "trapezoid.ramp_up_s": Range(0.0, 1.0, lo_open=True),
    "trapezoid.ramp_down_s": Range(0.0, 1.0, lo_open=True),
    "trapezoid.slew_us_per_step": Range(0.0, 500.0, lo_open=True),
    "trapezoid.min_window_s": Range(0.0, 1.0, lo_open=True),
    "trapezoid.max_window_s": Range(0.2, 5.0),
    "trapezoid.ta_peak_us": Range(0.0, 1000.0),
    "trapezoid.gs_peak_above_thr_us": Range(0.0, 500.0),
    "assist_as_needed.c_min_mm": Range(0.0, 100.0),
    "assist_as_needed.c_thr_mm": Range(0.0, 200.0),
    "assist_as_needed.kp_us_per_mm": Range(0.0, 1000.0),
    "assist_as_needed.kd_us_s_per_mm": Range(0.0, 100.0),
    "assist_as_needed.ki_us_per_mm_s": Range(0.0, 1000.0),
    "assist_as_needed.slew_us_per_step": Range(0.0, 500.0, lo_open=True),
    "assist_as_needed.integral_reset": Choice(("toe_off", "leave_c_min", "never")),
    "assist_as_needed.derivative_tau_s": Range(0.0, 1.0),
    "assist_as_needed.invalid_clearance": Choice(("hold", "zero")),
    "supervisor.max_pulse_width_us": Range(0.0, 4095.0, lo_open=True),
    "supervisor.pulse_width_margin_us": Range(0.0, 200.0),
    "supervisor.max_current_ma": Range(0.0, 130.0, lo_open=True),
    "supervisor.max_charge_per_pulse_uc": Range(0.0, 532.35, lo_open=True),
    "supervisor.max_total_charge_mc": Range(0.0, 1000.0, lo_open=True),
    "supervisor.stale_time_s": Range(0.0, 0.5),
    "gait_phase.method": Choice(("adaptive_velocity", "pp2_velocity")),
    "gait_phase.toe_off_lead_s": Range(0.0, 0.3),
    "stimulation.current_ma": Range(0.0, 130.0),
    "stimulation.frequency_hz": Range(1.0, 100.0),
    "runner": Choice(RUNNERS),
    "stage_spacing_s": Range(0.0, 0.001),
}
"""Allowed value of every checked field, by dotted path (``docs/scenarios.md`` lists them)."""

_STATION_RANGES: dict[type, dict[str, Range]] = {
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
    "off": {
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

    off: nothing stimulated. fd: GS of both legs by a trapezoid (foot-drop induction).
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
# Seeds
# --------------------------------------------------------------------------------------------

_SEED_STREAMS: dict[str, int] = {"walker": 0, "gate_left": 1, "gate_right": 2}


def derive_seed(scenario_seed: int, participant_seed: int, stream: str) -> int:
    """The seed of one random stream, derived from the scenario's and the participant's seed.

    ``numpy.random.SeedSequence([scenario_seed, participant_seed, k]).generate_state(1)[0]``
    with ``k`` = 0 for the walker, 1 for the left gate, 2 for the right gate: independent streams,
    different for every participant even when protocol files share one ``seed``.
    """
    import numpy as np

    k = _SEED_STREAMS[stream]
    state = np.random.SeedSequence([int(scenario_seed), int(participant_seed), k])
    return int(state.generate_state(1, dtype=np.uint32)[0])


# --------------------------------------------------------------------------------------------
# Structural pass over the raw YAML (names the field path of unknown keys and wrong types)
# --------------------------------------------------------------------------------------------


@dataclass
class _Tagged:
    tag: str
    value: Any


class _RawLoader(yaml.BaseLoader):
    """Every scalar a string (as Drake's yaml-cpp reads it), tags kept as :class:`_Tagged`."""


def _construct_tagged(loader: yaml.BaseLoader, suffix: str, node: yaml.Node) -> _Tagged:
    if isinstance(node, yaml.MappingNode):
        value: Any = loader.construct_mapping(node, deep=True)
    elif isinstance(node, yaml.SequenceNode):
        value = loader.construct_sequence(node, deep=True)
    else:
        value = loader.construct_scalar(node)
    return _Tagged(suffix, value)


_RawLoader.add_multi_constructor("!", _construct_tagged)

_NULLS = ("null", "~", "Null", "NULL", "")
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


def _check_raw(value: Any, tp: Any, path: str, errors: list[str]) -> None:
    """Append a message to ``errors`` for each place where ``value`` does not fit ``tp``."""
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        nullable = len(args) < len(typing.get_args(tp))
        if nullable and (value is None or (isinstance(value, str) and value in _NULLS)):
            return
        classes = [a for a in args if dataclasses.is_dataclass(a)]
        if classes and len(classes) == len(args) and len(args) > 1:
            if isinstance(value, _Tagged):
                match = [c for c in classes if c.__name__ == value.tag]
                if not match:
                    names = ", ".join(f"!{c.__name__}" for c in classes)
                    errors.append(f"field '{path}': got tag !{value.tag}, allowed tags: {names}")
                    return
                _check_raw(value.value, match[0], path, errors)
            else:
                _check_raw(value, classes[0], path, errors)
            return
        if len(args) == 1:
            _check_raw(value.value if isinstance(value, _Tagged) else value, args[0], path, errors)
            return
        return  # other unions: leave to Drake
    if isinstance(value, _Tagged):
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
            _check_raw(sub, hints[key], sub_path, errors)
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


def read_raw(text: str, source: str) -> Any:
    """The YAML mapping as plain dicts and strings (tags as :class:`_Tagged`), for error checks
    and for readers that only need a few values (``fesdiagram/plot.py``)."""
    try:
        data = yaml.load(text, Loader=_RawLoader)  # noqa: S506 (BaseLoader: no objects built)
    except yaml.YAMLError as exc:
        raise UserInputError(f"{source}: not valid YAML: {exc}") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise UserInputError(f"{source}: must be a mapping of scenario fields, got {data!r}")
    return data


def _raise_all(source: str, errors: list[str]) -> None:
    if errors:
        if len(errors) == 1:
            raise UserInputError(f"{source}: {errors[0]}")
        lines = "\n  ".join(errors)
        raise UserInputError(f"{source}: {len(errors)} problems:\n  {lines}")


# --------------------------------------------------------------------------------------------
# Participants
# --------------------------------------------------------------------------------------------


def participant_names() -> list[str]:
    """The participants packaged in ``scenarios/participants/`` (file stems, sorted)."""
    return sorted(p.stem for p in PARTICIPANTS_DIR.glob("*.yaml"))


def participant_path(name_or_path: str, *, relative_to: Path | None = None) -> Path:
    """The file of a participant given by name (``P01``) or by a path to a YAML file."""
    if name_or_path.endswith((".yaml", ".yml")) or "/" in name_or_path:
        path = Path(name_or_path).expanduser()
        if not path.is_absolute() and relative_to is not None and (relative_to / path).exists():
            path = relative_to / path
        return path
    return PARTICIPANTS_DIR / f"{name_or_path}.yaml"


def load_participant(name_or_path: str, *, relative_to: Path | None = None) -> Participant:
    """Load a participant file with ``yaml_load_typed`` (errors as :class:`UserInputError`)."""
    path = participant_path(name_or_path, relative_to=relative_to)
    if not path.is_file():
        known = ", ".join(participant_names()) or "none installed"
        raise UserInputError(
            f"field 'participant': got {name_or_path!r}, no such participant file ({path}); "
            f"allowed: a name in scenarios/participants/ ({known}) or a path to a YAML file"
        )
    text = path.read_text()
    errors: list[str] = []
    _check_raw(read_raw(text, str(path)), Participant, "", errors)
    _raise_all(str(path), errors)
    person: Participant = _typed_load(Participant, text, str(path))
    _validate_participant(person, str(path))
    return person


def _validate_participant(person: Participant, source: str) -> None:
    try:
        person.validate()
    except ValueError as exc:
        raise UserInputError(f"{source}: participant field {exc}") from None


def _normalize(value: Any, tp: Any) -> Any:
    """The raw (all-strings) YAML tree converted to the schema's scalar types, tags kept.

    Dumped again, text fields that YAML 1.1 would read as booleans or null (``condition: off``)
    come out quoted, so Drake's loader sees the string the person wrote.
    """
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if len(args) < len(typing.get_args(tp)) and (
            value is None or (isinstance(value, str) and value in _NULLS)
        ):
            return None
        if isinstance(value, _Tagged):
            match = [a for a in args if getattr(a, "__name__", None) == value.tag]
            return _Tagged(value.tag, _normalize(value.value, match[0] if match else Any))
        return _normalize(value, args[0]) if args else value
    if isinstance(value, _Tagged):
        return _Tagged(value.tag, _normalize(value.value, tp))
    if dataclasses.is_dataclass(tp) and isinstance(value, dict):
        hints = typing.get_type_hints(tp)
        return {k: _normalize(v, hints.get(k, Any)) for k, v in value.items()}
    if isinstance(value, str):
        if tp is float:
            return float(value)
        if tp is int:
            return int(value)
        if tp is bool:
            return value in ("true", "True", "TRUE", "yes", "on")
        return value
    if isinstance(value, list):
        args = typing.get_args(tp)
        return [_normalize(v, args[0] if args else Any) for v in value]
    if isinstance(value, dict):
        args = typing.get_args(tp)
        return {k: _normalize(v, args[1] if len(args) == 2 else Any) for k, v in value.items()}
    return value


class _TaggedDumper(yaml.SafeDumper):
    """Writes :class:`_Tagged` back as ``!Tag {...}``."""


def _represent_tagged(dumper: yaml.SafeDumper, data: _Tagged) -> yaml.Node:
    tag = f"!{data.tag}"
    if isinstance(data.value, dict):
        return dumper.represent_mapping(tag, data.value)
    if isinstance(data.value, list):
        return dumper.represent_sequence(tag, data.value)
    return dumper.represent_scalar(tag, "" if data.value is None else str(data.value))


_TaggedDumper.add_representer(_Tagged, _represent_tagged)


def _typed_load(schema: type, text: str, source: str, defaults: Any = None) -> Any:
    from pydrake.common.yaml import yaml_load_typed

    text = yaml.dump(_normalize(read_raw(text, source), schema), Dumper=_TaggedDumper)
    try:
        if defaults is None:
            return yaml_load_typed(schema=schema, data=text)
        return yaml_load_typed(schema=schema, data=text, defaults=defaults)
    except (RuntimeError, ValueError, TypeError) as exc:
        raise UserInputError(f"{source}: {exc}") from None


# --------------------------------------------------------------------------------------------
# Loading
# --------------------------------------------------------------------------------------------


def load_scenario(
    path: str | Path | None = None,
    *,
    text: str | None = None,
    participant: str | None = None,
    duration_scale: float = 1.0,
    validate_blocks: bool = True,
) -> Scenario:
    """Load, validate and resolve a scenario.

    path: the scenario file (``None`` with ``text=None``: the built-in ``scenarios/default.yaml``).
    text: YAML text instead of a file (``path`` then only names the source in messages).
    participant: replaces the file's ``participant`` (``--participant``).
    duration_scale: multiplies ``duration_s`` (``--duration-scale``, for quick looks).
    validate_blocks: also build each block's parameter dataclass once, so that a combination the
        blocks reject (e.g. ``c_thr_mm <= c_min_mm``) is reported before anything runs.

    Raises :class:`UserInputError` (file, field, value, allowed range) on any problem.
    """
    if text is None:
        file = Path(path) if path is not None else DEFAULT_SCENARIO
        if not file.is_file():
            raise UserInputError(f"{file}: scenario file not found")
        text = file.read_text()
        source = str(file)
        base_dir: Path | None = file.resolve().parent
        stem = file.stem
    else:
        source = str(path) if path is not None else "<scenario text>"
        base_dir = Path(path).resolve().parent if path is not None else None
        stem = Path(path).stem if path is not None else "scenario"

    raw = read_raw(text, source)
    errors: list[str] = []
    _check_raw(raw, Scenario, "", errors)
    _raise_all(source, errors)

    participant_name = participant if participant is not None else raw.get("participant", "P01")
    if not isinstance(participant_name, str) or participant_name in _NULLS:
        raise UserInputError(
            f"{source}: field 'participant': got {participant_name!r}, must be a participant "
            f"name ({', '.join(participant_names())}) or a path to a YAML file"
        )
    file_missing = not participant_path(participant_name, relative_to=base_dir).is_file()
    if file_missing and participant is None and raw.get("participant_overrides"):
        # A resolved scenario (a log's scenario_yaml) carries the whole participant in
        # participant_overrides, so it runs even where the participant file does not exist.
        base_participant = Participant()
    else:
        try:
            base_participant = load_participant(participant_name, relative_to=base_dir)
        except UserInputError as exc:
            raise UserInputError(f"{source}: {exc}") from None

    scenario: Scenario = _typed_load(
        Scenario, text, source, defaults=Scenario(participant_overrides=base_participant)
    )
    scenario.participant = participant_name
    if not scenario.name:
        scenario.name = stem
    if not (math.isfinite(duration_scale) and duration_scale > 0):
        raise UserInputError(f"--duration-scale: got {duration_scale!r}, must be a number > 0")
    scenario.duration_s = scenario.duration_s * duration_scale

    if scenario.participant_overrides is not None:
        _validate_participant(scenario.participant_overrides, f"{source}: participant_overrides")
    validate(scenario, source, validate_blocks=False)
    _resolve(scenario)
    if validate_blocks:
        _validate_blocks(scenario, source)
        _validate_walker(scenario, participant_path(participant_name, relative_to=base_dir))
    return scenario


def _validate_walker(scenario: Scenario, participant_file: Path) -> None:
    """A simulated participant whose swing targets cannot be met at the scenario's speed and
    slope is refused now, naming the participant file and field, not mid-run."""
    if not isinstance(scenario.station, SimulatedWalker):
        return
    from systems.plant import check_swing_targets

    try:
        check_swing_targets(
            resolved_participant(scenario), scenario.speed_m_s, scenario.slope_deg
        )
    except ValueError as exc:
        raise UserInputError(f"{participant_file}: participant field {exc}") from None


def load_scenario_text(text: str, *, source: str = "<scenario_yaml>") -> Scenario:
    """Load a scenario from YAML text (e.g. a log's ``scenario_yaml``)."""
    return load_scenario(source, text=text)


def _resolve(scenario: Scenario) -> Scenario:
    """Fill derived values (seeds) so the dumped scenario reproduces the run exactly."""
    person = scenario.participant_overrides
    assert person is not None
    for stream in _SEED_STREAMS:
        if getattr(scenario.seeds, stream) is None:
            value = derive_seed(scenario.seed, int(getattr(person, "seed", 0)), stream)
            setattr(scenario.seeds, stream, value)
    return scenario


def resolved_participant(scenario: Scenario) -> Participant:
    """The participant a loaded scenario runs with (file + overrides)."""
    if scenario.participant_overrides is None:
        raise UserInputError("scenario was not loaded with load_scenario (no participant)")
    return scenario.participant_overrides


_NAME = re.compile(r"[A-Za-z0-9_.\-]+")


def _get(obj: Any, dotted: str) -> Any:
    for part in dotted.split("."):
        obj = getattr(obj, part)
    return obj


def validate(
    scenario: Scenario, source: str = "<scenario>", *, validate_blocks: bool = True
) -> None:
    """Check every field against :data:`RANGES` and the cross-field rules; raise all at once."""
    errors: list[str] = []
    for dotted, allowed in RANGES.items():
        value = _get(scenario, dotted)
        if value is None and isinstance(allowed, Range):
            continue  # optional numeric fields: null = default rule
        if not allowed.contains(value):
            errors.append(f"field '{dotted}': got {value!r}, allowed {allowed}")
    station_ranges = _STATION_RANGES.get(type(scenario.station), {})
    for name, allowed in station_ranges.items():
        value = getattr(scenario.station, name)
        if not allowed.contains(value):
            errors.append(f"field 'station.{name}': got {value!r}, allowed {allowed}")

    aan = scenario.assist_as_needed
    if not aan.c_thr_mm > aan.c_min_mm:
        errors.append(
            f"field 'assist_as_needed.c_thr_mm': got {aan.c_thr_mm!r}, must be > "
            f"assist_as_needed.c_min_mm ({aan.c_min_mm!r})"
        )
    if not _NAME.fullmatch(scenario.name or "x"):
        errors.append(
            f"field 'name': got {scenario.name!r}, allowed letters, digits and . _ - "
            "(it names the log file)"
        )
    if isinstance(scenario.station, C3dReplay) and not scenario.station.path:
        errors.append("field 'station.path': missing, !C3dReplay needs the C3D file to replay")
    if scenario.stimulation.current_ma > scenario.supervisor.max_current_ma:
        errors.append(
            f"field 'stimulation.current_ma': got {scenario.stimulation.current_ma!r}, must be "
            f"<= supervisor.max_current_ma ({scenario.supervisor.max_current_ma!r})"
        )
    expected_station = {"simulate": SimulatedWalker, "replay": C3dReplay, "hardware": LiveMarkers}
    want = expected_station.get(scenario.runner)
    if want is not None and not isinstance(scenario.station, want):
        errors.append(
            f"field 'station': got !{type(scenario.station).__name__}, runner "
            f"'{scenario.runner}' needs a !{want.__name__} station"
        )
    _raise_all(source, errors)
    if validate_blocks:
        _validate_blocks(scenario, source)


def _validate_blocks(scenario: Scenario, source: str) -> None:
    """Build every block's parameters once so a value a block rejects is reported now."""
    from fesdiagram.controller import check_block_params

    if any(getattr(scenario.seeds, stream) is None for stream in _SEED_STREAMS):
        _resolve(scenario)
    try:
        check_block_params(scenario)
    except ValueError as exc:
        raise UserInputError(f"{source}: {exc}") from None


# --------------------------------------------------------------------------------------------
# Dumping
# --------------------------------------------------------------------------------------------


def dump_scenario(scenario: Scenario) -> str:
    """The resolved scenario as YAML (``yaml_dump_typed``); :func:`load_scenario` reads it back."""
    from pydrake.common.yaml import yaml_dump_typed

    return yaml_dump_typed(scenario)


def dump_participant(person: Participant) -> str:
    """A participant as YAML (``yaml_dump_typed``)."""
    from pydrake.common.yaml import yaml_dump_typed

    return yaml_dump_typed(person)


def with_changes(scenario: Scenario, **changes: Any) -> Scenario:
    """A deep copy of ``scenario`` with top-level fields replaced (for tests and the protocol)."""
    import copy

    result = copy.deepcopy(scenario)
    for key, value in changes.items():
        if not hasattr(result, key):
            raise AttributeError(key)
        setattr(result, key, value)
    return result
