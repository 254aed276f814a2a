"""The simulated station: the treadmill walker of ``systems/plant`` and a recording stimulator.

Inside: ``walker`` (``make_simulated_walker``: participant, treadmill speed and slope, seed,
marker noise and occlusions), ``stimulator_sink`` (StimulatorSink with a RecordingBackend: counts
charge, never fails) and ``marker_age`` (ConstantVectorSource 0: simulated markers are never
late). The exported ``stimulation`` input feeds both the walker (its muscles) and the sink.

Exported ports are those of ``docs/ports.md`` ("Station"): in ``stimulation`` (8, us then mA);
out ``markers`` (3M, m), ``marker_age`` (1, s), ``charge_mc`` (4, mC), ``device_fault`` (1),
``true_clearance_m`` (2, m), ``joint_angles_deg`` (6, deg), ``true_events`` (6, 0/1),
``toe_contact`` (2, 0/1),
``muscle_activation`` (4, 0..1), ``fatigue`` (4, 0..1); with an ``imu`` section also ``imu``
(2 x 1 x 6: the feet's IMUs, ``foot_kinematics`` into ``imu``, ``fesdiagram/builders/imu.py``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from fesdiagram.scenario.run_setup import RunSetup
from fesdiagram.scenario.schema import Scenario, SimulatedWalker, resolved_participant
from systems.batch import shared

SIMULATION_OUTPUTS: tuple[str, ...] = (
    "true_clearance_m",
    "joint_angles_deg",
    "true_events",
    "toe_contact",
    "muscle_activation",
    "fatigue",
)
"""Ground-truth outputs only the simulated station has."""


def make_simulated_station(
    scenario: Scenario, setup: RunSetup | None = None, *, name: str = "station"
) -> Any:
    """The station Diagram of a run whose station is ``!SimulatedWalker`` (``setup``'s, else
    the scenario's)."""
    config = (setup or RunSetup()).station_of(scenario)
    return _build([(scenario, config)], name)


def make_batch_simulated_station(scenarios: Sequence[Scenario], *, name: str = "station") -> Any:
    """The station Diagram of ``len(scenarios)`` simulated recordings in one batch (each its own
    walker: participant, speed, slope, seed, measurement model; one sink of N instances); every
    port N times its one-recording size, instance-major (``docs/ports.md``, "Batches")."""
    return _build([(s, s.station) for s in scenarios], name)


def _build(instances: list[tuple[Scenario, Any]], name: str) -> Any:
    """The station Diagram of ``(scenario, station config)`` per instance."""
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource

    from systems.plant import Treadmill, WalkerOptions, make_simulated_walker
    from systems.stimulator_sink import RecordingBackend, StimulatorSink, StimulatorSinkParams

    for _, config in instances:
        if not isinstance(config, SimulatedWalker):
            raise TypeError(f"station: got {type(config).__name__}, expected SimulatedWalker")
    scenarios = [scenario for scenario, _ in instances]
    n = len(instances)
    options = [
        WalkerOptions(
            marker_noise_m=config.marker_noise_m,
            occlusion_rate_hz=config.occlusion_rate_hz,
            occlusion_burst_s=config.occlusion_burst_s,
            stimulation_frequency_hz=scenario.stimulation.frequency_hz,
        )
        for scenario, config in instances
    ]
    builder = DiagramBuilder()
    walker = make_simulated_walker(
        [resolved_participant(s) for s in scenarios],
        [Treadmill(speed_m_s=s.speed_m_s, slope_deg=s.slope_deg) for s in scenarios],
        seed=[int(s.seeds.walker) for s in scenarios], options=options, batch=n,
    )
    walker.set_name("walker")
    builder.AddSystem(walker)
    sink = builder.AddNamedSystem(
        "stimulator_sink",
        StimulatorSink(
            RecordingBackend(batch=n),
            [StimulatorSinkParams(frequency_hz=s.stimulation.frequency_hz) for s in scenarios],
            batch=n,
            name="stimulator_sink",
        ),
    )
    age = builder.AddNamedSystem("marker_age", ConstantVectorSource([0.0] * n))

    builder.ExportInput(walker.GetInputPort("stimulation"), "stimulation")
    builder.ConnectInput("stimulation", sink.GetInputPort("stimulation"))
    builder.ExportOutput(walker.GetOutputPort("markers"), "markers")
    builder.ExportOutput(age.get_output_port(), "marker_age")
    builder.ExportOutput(sink.GetOutputPort("charge_mc"), "charge_mc")
    builder.ExportOutput(sink.GetOutputPort("device_fault"), "device_fault")
    for port in SIMULATION_OUTPUTS:
        builder.ExportOutput(walker.GetOutputPort(port), port)
    if shared("imu section", [s.imu is not None for s in scenarios]):
        # the feet's IMUs on the walker's shoes in motion (fesdiagram/builders/imu.py)
        from fesdiagram.builders.imu import add_walker_imu, station_shoes

        imu = add_walker_imu(builder, walker, scenarios, [station_shoes(s) for s in scenarios])
        builder.ExportOutput(imu, "imu")
    diagram = builder.Build()
    diagram.set_name(name)
    return diagram
