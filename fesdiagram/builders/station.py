"""The station factory (Drake's HardwareStation pattern): one set of ports, three worlds.

:func:`make_station` builds the station config of the run (the scenario's ``station``, or the
one a :class:`~fesdiagram.scenario.run_setup.RunSetup` names: a replay's ``!C3dReplay``, a
hardware run's ``!LiveMarkers``), dispatching on its YAML tag, and returns a Diagram exporting
the ports of ``docs/ports.md`` ("Station"), whatever is inside:

- ``!SimulatedWalker``: ``fesdiagram/builders/stations/simulated.py``;
- ``!C3dReplay``: ``fesdiagram/builders/stations/replay.py`` (markers from a recorded C3D file);
- ``!LiveMarkers``: ``fesdiagram/builders/stations/hardware.py`` (live motion capture + a
  stimulator).
"""

from __future__ import annotations

import importlib
from typing import Any

from fesdiagram.errors import UserInputError
from fesdiagram.scenario.run_setup import RunSetup
from fesdiagram.scenario.schema import C3dReplay, LiveMarkers, Scenario, SimulatedWalker

STATION_OUTPUTS: tuple[str, ...] = (
    "markers",
    "marker_age",
    "charge_mc",
    "device_fault",
)
"""Outputs every station exports (``docs/ports.md``); input: ``stimulation``."""

_VARIANTS: dict[type, str] = {
    SimulatedWalker: "simulated",
    C3dReplay: "replay",
    LiveMarkers: "hardware",
}
"""Each station config's module in ``fesdiagram/builders/stations/`` (its factory is
``make_<module>_station``)."""


def make_station(
    scenario: Scenario,
    *,
    setup: RunSetup | None = None,
    name: str = "station",
    devices: Any = None,
    geometry: Any = None,
) -> Any:
    """The station Diagram of the run's station config (``setup``; None: ``scenario.station``).

    devices: the runner's :class:`fesdiagram.builders.stations.hardware.HardwareDevices`
    (marker client and stimulator backend) for a ``!LiveMarkers`` station; None = made from
    its config. Other stations take none (an error names the mismatch). geometry: a session's
    shoes and floor (``fesdiagram/builders/geometry.py``): a replay's synthetic IMU sits on
    its shoes (fitted to the recording's markers)."""
    setup = setup if setup is not None else RunSetup()
    kind = type(setup.station_of(scenario))
    if devices is not None and kind is not LiveMarkers:
        raise UserInputError(
            f"field 'station': got !{kind.__name__}, hardware devices need !LiveMarkers"
        )
    try:
        module = _VARIANTS[kind]
    except KeyError:
        raise UserInputError(
            f"field 'station': got {kind.__name__}, allowed tags: "
            + ", ".join(f"!{k.__name__}" for k in _VARIANTS)
        ) from None
    factory = getattr(
        importlib.import_module(f"fesdiagram.builders.stations.{module}"), f"make_{module}_station"
    )
    if devices is not None:
        return factory(scenario, setup, name=name, devices=devices)
    if geometry is not None and kind is C3dReplay:
        return factory(scenario, setup, name=name, geometry=geometry)
    return factory(scenario, setup, name=name)
