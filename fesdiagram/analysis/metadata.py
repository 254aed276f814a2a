"""What the analysis needs to know about a run, read from the log's scenario and participant YAML.

This is the ONE place that knows the YAML paths; adapt it here when the scenario schema changes.
Read (first match wins; every lookup is defensive, missing values give a clear error or NaN):

scenario_yaml
  - condition: ``condition`` (or ``condition.name``): ``off`` | ``fd`` | ``ol_cl``
    (case-insensitive; ``FES OFF``, ``FES FD``, ``FES OL+CL``, ``ol+cl``, ``olcl`` accepted)
  - speed [m/s]: ``speed_m_s``, else ``treadmill.speed_m_s``, else ``station.treadmill.speed_m_s``
  - slope [deg]: ``slope_deg``, else ``treadmill.slope_deg``, else ``station.treadmill.slope_deg``
  - participant: ``participant`` (a name, or an inline mapping with ``name``); a resolved
    scenario's ``participant_overrides`` mapping is the fallback for the participant fields below
  - stimulation frequency [Hz]: ``stimulation.frequency_hz``, else ``frequency_hz``,
    else ``sink.frequency_hz`` (default 25 Hz, the paper's)

participant_yaml (falling back to the scenario's inline ``participant`` mapping, then to its
``participant_overrides``)
  - name: ``name``
  - u_max [µs] of a channel such as ``ta_right``: ``muscles.<channel>.u_max_us``, else
    ``<channel>.u_max_us``, else ``channels.<channel>.u_max_us``, else an entry of a
    ``muscles`` list whose ``channel`` (or ``name``) is the channel.

YAML tags (``!SimulatedWalker`` and the like, written by Drake's yaml tools) are accepted and
ignored: the tagged value is read as a plain mapping, list or scalar.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from fesdiagram.errors import UserInputError
from fesdiagram.yaml_reading import parse_yaml

RUN_CONDITIONS: tuple[str, str, str] = ("off", "fd", "ol_cl")
"""Values of the scenario's ``condition`` field."""
CHANNELS: tuple[str, ...] = ("ta_left", "ta_right", "gs_left", "gs_right")
DEFAULT_FREQUENCY_HZ = 25.0

_CONDITION_ALIASES = {
    "off": "off",
    "fes_off": "off",
    "fesoff": "off",
    "fd": "fd",
    "fes_fd": "fd",
    "fesfd": "fd",
    "ol_cl": "ol_cl",
    "olcl": "ol_cl",
    "ol+cl": "ol_cl",
    "fes_ol+cl": "ol_cl",
    "fes_ol_cl": "ol_cl",
    "fes_olcl": "ol_cl",
}


def _dig(tree: Any, *path: str) -> Any:
    node = tree
    for key in path:
        if not isinstance(node, dict) or key not in node:
            return None
        node = node[key]
    return node


def _first(tree: Any, *paths: tuple[str, ...]) -> Any:
    for path in paths:
        value = _dig(tree, *path)
        if value is not None:
            return value
    return None


def normalise_condition(value: Any, *, source: str = "scenario") -> str:
    """``off`` | ``fd`` | ``ol_cl`` from the many ways a person may write it.

    YAML 1.1 (PyYAML) reads an unquoted ``off`` as the boolean False; that is taken as ``off``.
    """
    if value is False:
        return "off"
    key = str(value).strip().lower().replace(" ", "_").replace("-", "_")
    if key in _CONDITION_ALIASES:
        return _CONDITION_ALIASES[key]
    raise UserInputError(
        f"{source}: condition: got {value!r}, allowed values are {RUN_CONDITIONS}"
    )


def _float(value: Any, *, name: str, source: str) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        raise UserInputError(f"{source}: {name}: got {value!r}, must be a number") from None


def _u_max(tree: Any, channel: str) -> float | None:
    value = _first(
        tree,
        ("muscles", channel, "u_max_us"),
        (channel, "u_max_us"),
        ("channels", channel, "u_max_us"),
    )
    if value is None:
        muscles = _dig(tree, "muscles")
        if isinstance(muscles, list):
            for entry in muscles:
                if isinstance(entry, dict) and channel in (entry.get("channel"), entry.get("name")):
                    value = entry.get("u_max_us")
                    break
    return None if value is None else float(value)


@dataclass(frozen=True)
class RunMetadata:
    """The walking scenario and participant of one run, as the analysis groups it."""

    condition: str
    """``off``, ``fd`` or ``ol_cl`` (the run's condition, not the per-leg one)."""
    speed_m_s: float
    """Treadmill speed [m/s]."""
    slope_deg: float
    """Treadmill incline [deg], positive uphill."""
    participant: str
    """Participant name."""
    u_max_us: dict[str, float] = field(default_factory=dict)
    """Per-channel u_max [µs] (the discomfort / saturation pulse width), where known."""
    frequency_hz: float = DEFAULT_FREQUENCY_HZ
    """Stimulation pulse frequency [Hz]."""

    @property
    def scenario_key(self) -> tuple[float, float]:
        """``(speed_m_s, slope_deg)`` rounded, the walking scenario of a figure panel."""
        return (round(self.speed_m_s, 3), round(self.slope_deg, 3))

    def u_max(self, channel: str) -> float:
        """u_max [µs] of a channel, NaN when the participant file does not give it."""
        return self.u_max_us.get(channel, math.nan)


def extract_metadata(
    scenario_yaml: str, participant_yaml: str, *, source: str = "log"
) -> RunMetadata:
    """Read condition, speed, slope, participant and u_max from a log's two YAML texts.

    ``source`` (usually the log's path) is named in error messages.
    """
    scenario = parse_yaml(scenario_yaml, what=f"{source}: scenario_yaml")
    if not isinstance(scenario, dict):
        raise UserInputError(f"{source}: scenario_yaml: must be a mapping, got {scenario!r}")
    participant = parse_yaml(participant_yaml, what=f"{source}: participant_yaml")
    if not isinstance(participant, dict):
        participant = {}
    inline = scenario.get("participant")
    overrides = scenario.get("participant_overrides")
    if isinstance(inline, dict):
        inline_tree = inline
    elif isinstance(overrides, dict):
        inline_tree = overrides
    else:
        inline_tree = {}

    condition_value = _first(scenario, ("condition", "name"), ("condition",))
    if condition_value is None:
        raise UserInputError(f"{source}: scenario_yaml has no 'condition'")
    condition = normalise_condition(condition_value, source=f"{source}: scenario_yaml")

    speed = _first(
        scenario, ("speed_m_s",), ("treadmill", "speed_m_s"), ("station", "treadmill", "speed_m_s")
    )
    slope = _first(
        scenario, ("slope_deg",), ("treadmill", "slope_deg"), ("station", "treadmill", "slope_deg")
    )
    if speed is None:
        raise UserInputError(f"{source}: scenario_yaml has no 'speed_m_s'")
    if slope is None:
        raise UserInputError(f"{source}: scenario_yaml has no 'slope_deg'")

    name = participant.get("name") or inline_tree.get("name")
    if name is None and isinstance(inline, str):
        name = inline
    if name is None:
        name = "unknown"

    u_max: dict[str, float] = {}
    for channel in CHANNELS:
        value = _u_max(participant, channel)
        if value is None:
            value = _u_max(inline_tree, channel)
        if value is not None:
            u_max[channel] = value

    frequency = _first(
        scenario, ("stimulation", "frequency_hz"), ("frequency_hz",), ("sink", "frequency_hz")
    )
    return RunMetadata(
        condition=condition,
        speed_m_s=_float(speed, name="speed_m_s", source=source),
        slope_deg=_float(slope, name="slope_deg", source=source),
        participant=str(name),
        u_max_us=u_max,
        frequency_hz=(
            DEFAULT_FREQUENCY_HZ
            if frequency is None
            else _float(frequency, name="frequency_hz", source=source)
        ),
    )
