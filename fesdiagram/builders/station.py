"""The station factory (Drake's HardwareStation pattern): one set of ports, three worlds.

:func:`make_station` reads the scenario's ``station`` tag and returns a Diagram exporting the
ports of ``docs/ports.md`` ("Station"), whatever is inside:

- ``!SimulatedWalker``: ``fesdiagram/builders/stations/simulated.py`` (available now);
- ``!C3dReplay``: ``fesdiagram/builders/stations/replay.py`` (markers from a recorded C3D file);
- ``!LiveMarkers``: ``fesdiagram/builders/stations/hardware.py`` (live motion capture + a
stimulator).

A variant whose module is not installed yet raises :class:`UserInputError` naming the missing
capability, so a scenario that asks for hardware never silently runs a simulation.
"""

from __future__ import annotations

import importlib
import importlib.util
from typing import Any

from fesdiagram.errors import UserInputError
from fesdiagram.scenario.schema import C3dReplay, LiveMarkers, Scenario, SimulatedWalker

STATION_OUTPUTS: tuple[str, ...] = (
    "markers",
    "marker_age",
    "charge_mc",
    "device_fault",
)
"""Outputs every station exports (``docs/ports.md``); input: ``stimulation``."""

_VARIANTS: dict[type, tuple[str, str, str]] = {
    SimulatedWalker: (
        "fesdiagram.builders.stations.simulated", "make_simulated_station", "simulation"
    ),
    C3dReplay: ("fesdiagram.builders.stations.replay", "make_replay_station", "C3D replay"),
    LiveMarkers: ("fesdiagram.builders.stations.hardware", "make_hardware_station", "hardware"),
}


def make_station(scenario: Scenario, *, name: str = "station", devices: Any = None) -> Any:
    """The station Diagram for ``scenario.station`` (dispatch on the YAML tag).

    devices: the runner's :class:`fesdiagram.builders.stations.hardware.HardwareDevices`
    (marker client and stimulator backend) for a ``!LiveMarkers`` station; None = made from
    its config. Other stations take none (an error names the mismatch)."""
    kind = type(scenario.station)
    if devices is not None and kind is not LiveMarkers:
        raise UserInputError(
            f"field 'station': got !{kind.__name__}, hardware devices need !LiveMarkers"
        )
    try:
        module_name, factory_name, capability = _VARIANTS[kind]
    except KeyError:
        raise UserInputError(
            f"field 'station': got {kind.__name__}, allowed tags: "
            + ", ".join(f"!{k.__name__}" for k in _VARIANTS)
        ) from None
    if importlib.util.find_spec(module_name) is None:
        raise UserInputError(
            f"field 'station': !{kind.__name__} needs {capability}, which this version of "
            f"fesdiagram does not have yet ({module_name} is not installed); use "
            "!SimulatedWalker with runner: simulate"
        )
    factory = getattr(importlib.import_module(module_name), factory_name)
    if devices is not None:
        return factory(scenario, name=name, devices=devices)
    return factory(scenario, name=name)
