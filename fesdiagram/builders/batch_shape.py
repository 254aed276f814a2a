"""Which recordings can share one batched diagram: the shape of a scenario's diagram.

A batched diagram (``make_batch_diagram``, ``fesdiagram/builders/diagram.py``) steps N
recordings in one set of blocks, each block with N instances. The instances may differ in every
number (participant, speed, slope, duration, seeds, calibration, controller gains, marker noise),
not in what builds the diagram's structure: which systems exist, how they are wired, their port
sizes and update times, what is logged and how the Simulator is set up. :func:`batch_shape`
names exactly those; recordings with equal shapes go in one batch (``fesdiagram/runs/batch.py``),
the protocol's OFF, FD and OL + CL recordings in three groups, a sweep's controller variants in
one group each.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Hashable

from fesdiagram.scenario.schema import Scenario, SimulatedWalker, condition_controllers
from systems.markers import LEGS


def batch_shape(scenario: Scenario) -> tuple[Hashable, ...] | None:
    """The structure of ``scenario``'s diagram as a hashable value (equal values: the two
    recordings can run in one batch), or None when it cannot be batched (only simulated
    stations are: a replay or a hardware run is one recording by nature). One named entry per
    structural choice of the builders: a new structural option is one more entry here."""
    if not isinstance(scenario.station, SimulatedWalker):
        return None
    kinds = condition_controllers(scenario)
    channels = tuple((leg, muscle, kinds[leg][muscle]) for leg in LEGS
                     for muscle in sorted(kinds[leg]))
    uses_ilc = any(kind == "ilc" for _, _, kind in channels)
    return (
        ("controllers", channels),
        ("gait_phase.method", scenario.gait_phase.method),
        ("ilc.num_bins", scenario.ilc.num_bins if uses_ilc else None),
        ("stage_spacing_s", float(scenario.stage_spacing_s)),
        ("log", tuple(dataclasses.astuple(scenario.log))),
        ("simulator", tuple(dataclasses.astuple(scenario.simulator))),
        ("imu", None if scenario.imu is None else
         (scenario.imu.rate_hz, scenario.clearance_source or "markers",
          scenario.gait_phase_source or "markers")),
    )
