"""A sweep file: a grid or a seeded random sample over scenario and participant fields.

A sweep file (``docs/studies.md``, ``scenarios/sweeps/``) names a base scenario, a cohort and
the fields to vary::

    name: cl_gains
    scenario: ../protocol/ol_cl_1.2ms_level.yaml   # relative to this file, or to scenarios/
    participants: all                              # or a list: [P01, P02], or a folder
    leg: right                                     # the leg whose TA the results report
    set: {duration_s: 120}                         # fixed changes of every run
    grid:                                          # every combination of these values
      assist_as_needed.kp_us_per_mm: [15, 25, 35]
    random:                                        # and/or: a seeded random sample
      samples: 10
      seed: 1
      fields:
        assist_as_needed.c_thr_mm: {uniform: [18, 35]}

A field is a scenario field by its dotted path (``speed_m_s``, ``controllers.right.ta``,
``assist_as_needed.kd_us_s_per_mm``, ``ilc.learning_gain_us_per_mm``, ``seed``), or a
participant field as ``participant.<path>`` (``participant.ta_right.max_torque_nm``,
``participant.ankle.dorsiflexor_strength``). Each point (grid x random sample x participant)
is one simulated recording, planned here as the resolved scenario's YAML (pure data: it crosses
process and machine boundaries and reproduces the run alone). Every value is checked here, for
every participant, against the field's type and allowed range before anything runs: bad input
raises :class:`UserInputError` naming the file, the field, the value and what is allowed.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import itertools
import json
import math
import re
import types
import typing
from collections.abc import Hashable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fesdiagram.errors import UserInputError
from fesdiagram.runs.batch import batch_shape
from fesdiagram.scenario.loading import dump_scenario, load_scenario, validate
from fesdiagram.scenario.participants import (
    participant_names,
    resolve_participants,
    validate_participant,
)
from fesdiagram.scenario.schema import SCENARIOS_DIR, Scenario, condition_controllers
from fesdiagram.yaml_reading import read_raw, read_yaml_file
from systems.markers import LEGS

SWEEP_KEYS: tuple[str, ...] = (
    "name", "description", "scenario", "participants", "leg", "set", "grid", "random",
)
RANDOM_KEYS: tuple[str, ...] = ("samples", "seed", "fields")
DISTRIBUTIONS: tuple[str, ...] = ("uniform", "log_uniform", "integers", "choice")
"""How a random field is drawn: ``uniform: [lo, hi]``, ``log_uniform: [lo, hi]`` (lo > 0),
``integers: [lo, hi]`` (both included), ``choice: [a, b, ...]``."""
PARTICIPANT_PREFIX = "participant."
MAX_RUNS = 100_000


@dataclass(frozen=True)
class SweepPoint:
    """One run of a sweep: its id, its swept values, and the resolved scenario's YAML."""

    index: int
    run_id: str
    participant: str
    params: dict[str, Any]
    controller: str
    """The studied leg's TA controller kind (after the condition's defaults)."""
    scenario_yaml: str
    leg: str
    c_min_mm: float
    stimulated_only: bool
    shape: Hashable = None
    """The run's batch shape (``fesdiagram/builders/batch_shape.py``): points of equal shapes
    (one controller variant) are simulated together in one batched diagram."""

    @property
    def label(self) -> str:
        return self.run_id


@dataclass(frozen=True)
class SweepSpec:
    """A parsed sweep file."""

    path: Path
    name: str
    description: str
    scenario: Path
    participants: list[str]
    leg: str
    fixed: dict[str, Any]
    grid: dict[str, list[Any]]
    samples: list[dict[str, Any]]
    """The random sample's values, one dict per sample ([{}] when there is no random part)."""

    @property
    def swept_fields(self) -> list[str]:
        random_fields = list(self.samples[0]) if self.samples else []
        return [*self.grid, *[f for f in random_fields if f not in self.grid]]


def _fail(path: Path, field: str, message: str) -> UserInputError:
    return UserInputError(f"{path}: field '{field}': {message}")


def _is_number(x: Any) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)


def _draw(rng: np.random.Generator, path: Path, field: str, spec: Any) -> Any:
    where = f"random.fields.{field}"
    if not (isinstance(spec, dict) and len(spec) == 1 and next(iter(spec)) in DISTRIBUTIONS):
        raise _fail(path, where, f"got {spec!r}, must be one of "
                    + ", ".join(f"{{{d}: [...]}}" for d in DISTRIBUTIONS))
    kind, args = next(iter(spec.items()))
    if kind == "choice":
        if not (isinstance(args, list) and args):
            raise _fail(path, where, f"choice: got {args!r}, must be a non-empty list")
        return args[int(rng.integers(len(args)))]
    if not (isinstance(args, list) and len(args) == 2 and all(_is_number(a) for a in args)
            and args[0] <= args[1]):
        raise _fail(path, where, f"{kind}: got {args!r}, must be [lo, hi] numbers, lo <= hi")
    lo, hi = args
    if kind == "uniform":
        return float(rng.uniform(lo, hi))
    if kind == "log_uniform":
        if lo <= 0:
            raise _fail(path, where, f"log_uniform: got lo {lo!r}, must be > 0")
        return float(math.exp(rng.uniform(math.log(lo), math.log(hi))))
    if not (float(lo).is_integer() and float(hi).is_integer()):
        raise _fail(path, where, f"integers: got {args!r}, must be whole numbers")
    return int(rng.integers(int(lo), int(hi) + 1))


def _resolve_scenario(path: Path, value: Any) -> Path:
    if not isinstance(value, str) or not value:
        raise _fail(path, "scenario", f"got {value!r}, must be a scenario file path")
    for candidate in (path.parent / value, SCENARIOS_DIR / value):
        if candidate.is_file():
            return candidate.resolve()
    raise _fail(path, "scenario", f"got {value!r}: no such file next to the sweep file or in "
                f"{SCENARIOS_DIR}")


def load_sweep(path: str | Path) -> SweepSpec:
    """Parse a sweep file (structure only; values are checked by :func:`plan_sweep`)."""
    path = Path(path)
    if not path.is_file():
        raise UserInputError(f"{path}: sweep file not found")
    raw = read_yaml_file(path)
    if not isinstance(raw, dict):
        raise UserInputError(f"{path}: a sweep file is a mapping with keys {', '.join(SWEEP_KEYS)}")
    for key in raw:
        if key not in SWEEP_KEYS:
            raise _fail(path, str(key), f"unknown key, allowed keys are {', '.join(SWEEP_KEYS)}")
    name = raw.get("name") or path.stem
    scenario = _resolve_scenario(path, raw.get("scenario", "default.yaml"))
    people = raw.get("participants", "all")
    if people == "all":
        people = participant_names()
    elif isinstance(people, str):
        people = [people]  # one folder of participant files (or one participant)
    if not (isinstance(people, list) and people and all(isinstance(p, str) for p in people)):
        raise _fail(path, "participants", f"got {people!r}, must be 'all', a folder of "
                    "participant files (fesdiagram cohort), or a list of participant names "
                    f"({', '.join(participant_names())}), files or folders")
    resolved_people = resolve_participants(people, relative_to=path.parent,
                                           what=f"{path}: field 'participants'")
    leg = raw.get("leg", "right")
    if leg not in LEGS:
        raise _fail(path, "leg", f"got {leg!r}, allowed {', '.join(LEGS)}")
    fixed = raw.get("set") or {}
    if not isinstance(fixed, dict):
        raise _fail(path, "set", f"got {fixed!r}, must be a mapping field: value")
    grid = raw.get("grid") or {}
    if not isinstance(grid, dict):
        raise _fail(path, "grid", f"got {grid!r}, must be a mapping field: [values]")
    for field, values in grid.items():
        if not (isinstance(values, list) and values):
            raise _fail(path, f"grid.{field}", f"got {values!r}, must be a non-empty list")
    samples: list[dict[str, Any]] = [{}]
    rand = raw.get("random")
    if rand is not None:
        if not isinstance(rand, dict):
            raise _fail(path, "random", f"got {rand!r}, must be a mapping with keys "
                        f"{', '.join(RANDOM_KEYS)}")
        for key in rand:
            if key not in RANDOM_KEYS:
                raise _fail(path, f"random.{key}", f"unknown key, allowed {', '.join(RANDOM_KEYS)}")
        n = rand.get("samples")
        if not (isinstance(n, int) and not isinstance(n, bool) and 1 <= n <= MAX_RUNS):
            raise _fail(path, "random.samples", f"got {n!r}, must be an integer in [1, {MAX_RUNS}]")
        seed = rand.get("seed", 0)
        if not (isinstance(seed, int) and not isinstance(seed, bool) and 0 <= seed < 2**32):
            raise _fail(path, "random.seed", f"got {seed!r}, must be an integer in [0, 2^32 - 1]")
        fields = rand.get("fields")
        if not (isinstance(fields, dict) and fields):
            raise _fail(path, "random.fields", f"got {fields!r}, must be a mapping field: "
                        "{uniform: [lo, hi]} (or log_uniform, integers, choice)")
        rng = np.random.default_rng(seed)
        samples = [{f: _draw(rng, path, f, spec) for f, spec in fields.items()}
                   for _ in range(n)]
    if not grid and rand is None:
        raise UserInputError(f"{path}: nothing to sweep: give 'grid', 'random' or both")
    for field in [*fixed, *grid, *samples[0]]:
        if field in ("participant", "participant_overrides", "name"):
            raise _fail(path, field, "the cohort is the 'participants' key; participant fields "
                        "are 'participant.<field>' (e.g. participant.ta_right.max_torque_nm)")
    return SweepSpec(path, str(name), str(raw.get("description", "")), scenario,
                     resolved_people, leg, dict(fixed), {k: list(v) for k, v in grid.items()},
                     samples)


# --------------------------------------------------------------------------------------------
# Setting one dotted field of a resolved scenario, with its type checked
# --------------------------------------------------------------------------------------------


def _field_types(tp: Any) -> tuple[type, ...]:
    if isinstance(tp, types.UnionType) or typing.get_origin(tp) is typing.Union:
        return tuple(t for t in typing.get_args(tp))
    return (tp,)


def set_field(scenario: Scenario, dotted: str, value: Any) -> None:
    """Set ``dotted`` (a scenario path, or ``participant.<path>``) to ``value`` in place;
    ``ValueError`` naming the path and what is allowed for an unknown field or a wrong type."""
    if dotted.startswith(PARTICIPANT_PREFIX):
        obj: Any = scenario.participant_overrides
        parts = dotted[len(PARTICIPANT_PREFIX):].split(".")
    else:
        obj = scenario
        parts = dotted.split(".")
    for i, part in enumerate(parts):
        if not dataclasses.is_dataclass(obj):
            raise ValueError(f"unknown field: '{'.'.join(parts[:i])}' has no sub-fields")
        names = [f.name for f in dataclasses.fields(obj)]
        if part not in names:
            raise ValueError(f"unknown field '{part}', allowed here: {', '.join(names)}")
        if i < len(parts) - 1:
            obj = getattr(obj, part)
    name = parts[-1]
    hints = typing.get_type_hints(type(obj))
    allowed = _field_types(hints[name])
    current = getattr(obj, name)
    if dataclasses.is_dataclass(current):
        subs = ", ".join(f.name for f in dataclasses.fields(current))
        raise ValueError(f"is a section, not a value: name one of its fields ({subs})")
    if value is None:
        if type(None) not in allowed:
            raise ValueError("got null, must be a value")
    elif isinstance(value, bool):
        if bool not in allowed:
            raise ValueError(f"got {value!r}, must be {_type_text(allowed)}")
    elif isinstance(value, int | float):
        if float in allowed:
            value = float(value)
        elif int in allowed and float(value).is_integer():
            value = int(value)
        else:
            raise ValueError(f"got {value!r}, must be {_type_text(allowed)}")
    elif isinstance(value, str):
        if str not in allowed:
            raise ValueError(f"got {value!r}, must be {_type_text(allowed)}")
    else:
        raise ValueError(f"got {value!r}, must be {_type_text(allowed)}")
    setattr(obj, name, value)


def _type_text(allowed: tuple[type, ...]) -> str:
    words = {float: "a number", int: "an integer", str: "text", bool: "true or false",
             type(None): "null"}
    return " or ".join(words.get(t, getattr(t, "__name__", str(t))) for t in allowed)


# --------------------------------------------------------------------------------------------
# Planning
# --------------------------------------------------------------------------------------------


def _run_id(index: int, participant: str, params: dict[str, Any], scale: float) -> str:
    key = json.dumps([participant, params, scale], sort_keys=True, default=str)
    return f"r{index:04d}-{hashlib.sha1(key.encode()).hexdigest()[:8]}"


def _where(spec: SweepSpec, field: str, params: dict[str, Any]) -> str:
    if field in spec.fixed:
        return f"set.{field}"
    if field in spec.grid:
        return f"grid.{field}"
    return f"random.fields.{field}"


def plan_sweep(spec: SweepSpec, *, duration_scale: float = 1.0) -> list[SweepPoint]:
    """Every run of the sweep, in order (grid combinations, then random samples, then
    participants), each checked: raises :class:`UserInputError` on the first bad value."""
    if not (math.isfinite(duration_scale) and duration_scale > 0):
        raise UserInputError(f"--duration-scale: got {duration_scale!r}, must be a number > 0")
    raw_base = read_raw(spec.scenario.read_text(), str(spec.scenario))
    explicit_seeds = set((raw_base.get("seeds") or {}).keys())
    combos = [dict(zip(spec.grid, values, strict=True))
              for values in itertools.product(*spec.grid.values())] or [{}]
    total = len(combos) * len(spec.samples) * len(spec.participants)
    if total > MAX_RUNS:
        raise UserInputError(f"{spec.path}: {total} runs, at most {MAX_RUNS} allowed")
    bases = {}
    for person in spec.participants:
        try:
            bases[person] = load_scenario(spec.scenario, participant=person)
        except UserInputError as exc:
            raise UserInputError(f"{spec.path}: base scenario: {exc}") from None
    points: list[SweepPoint] = []
    for combo, sample in itertools.product(combos, spec.samples):
        params = {**combo, **sample}
        for person in spec.participants:
            scenario = copy.deepcopy(bases[person])
            for field, value in [*spec.fixed.items(), *params.items()]:
                try:
                    set_field(scenario, field, value)
                except ValueError as exc:
                    raise _fail(spec.path, _where(spec, field, params), f"{exc}") from None
            for stream in ("walker", "gate_left", "gate_right"):
                touched = {f"seeds.{stream}"} & ({*spec.fixed, *params})
                if stream not in explicit_seeds and not touched:
                    setattr(scenario.seeds, stream, None)  # re-derived from the run's seed
            scenario.duration_s = scenario.duration_s * duration_scale
            scenario.name = f"{re.sub(r'[^A-Za-z0-9._-]', '_', spec.name)}_{len(points):04d}"
            source = f"{spec.path} (run {len(points)}: {person}, {_describe(params)})"
            try:
                assert scenario.participant_overrides is not None
                validate_participant(scenario.participant_overrides, source)
                validate(scenario, source)
            except UserInputError as exc:
                raise UserInputError(f"{exc}") from None
            kinds = condition_controllers(scenario)
            run_id = _run_id(len(points), person, params, duration_scale)
            points.append(SweepPoint(
                index=len(points),
                run_id=run_id,
                participant=Path(person).stem,
                params=params,
                controller=kinds[spec.leg]["ta"],
                scenario_yaml=dump_scenario(scenario),
                leg=spec.leg,
                c_min_mm=float(scenario.assist_as_needed.c_min_mm),
                stimulated_only=kinds[spec.leg]["ta"] != "none",
                shape=batch_shape(scenario),
            ))
    return points


def _describe(params: dict[str, Any]) -> str:
    return ", ".join(f"{k}={v!r}" for k, v in params.items()) or "no swept field"
