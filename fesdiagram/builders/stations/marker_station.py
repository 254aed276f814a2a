"""The station shape shared by replay and hardware: a marker source plus a stimulator sink.

Both export the station ports of ``docs/ports.md``: input ``stimulation``; outputs ``markers``
and ``marker_age`` from the source, ``charge_mc`` and ``device_fault`` from the sink; with a
foot-worn IMU (the scenario's ``imu`` section) also ``imu`` (and, live, ``imu_age``).
"""

from __future__ import annotations

from typing import Any

from fesdiagram.scenario.schema import Scenario


def build_marker_station(
    scenario: Scenario,
    source: Any,
    backend: Any,
    *,
    name: str,
    imu_source: Any = None,
) -> Any:
    """A named station Diagram wiring ``source`` (a marker-source LeafSystem named after its
    role) and a StimulatorSink on ``backend`` at the scenario's stimulation frequency;
    ``imu_source`` (a LeafSystem with an ``imu`` output, and ``imu_age`` and ``imu_timing``
    when live): the feet's IMU, exported as ``imu`` (and ``imu_age``, ``imu_timing``)."""
    from pydrake.systems.framework import DiagramBuilder

    from systems.stimulator_sink import StimulatorSink, StimulatorSinkParams

    builder = DiagramBuilder()
    source = builder.AddNamedSystem(source.get_name(), source)
    sink = builder.AddNamedSystem(
        "stimulator_sink",
        StimulatorSink(
            backend,
            StimulatorSinkParams(frequency_hz=scenario.stimulation.frequency_hz),
            name="stimulator_sink",
        ),
    )
    builder.ExportInput(sink.GetInputPort("stimulation"), "stimulation")
    for port in ("markers", "marker_age"):
        builder.ExportOutput(source.GetOutputPort(port), port)
    builder.ExportOutput(sink.GetOutputPort("charge_mc"), "charge_mc")
    builder.ExportOutput(sink.GetOutputPort("device_fault"), "device_fault")
    if imu_source is not None:
        imu = builder.AddNamedSystem(imu_source.get_name(), imu_source)
        for port in ("imu", "imu_age", "imu_timing"):
            if imu.HasOutputPort(port):
                builder.ExportOutput(imu.GetOutputPort(port), port)
    diagram = builder.Build()
    diagram.set_name(name)
    return diagram
