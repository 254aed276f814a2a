"""What the design's Python systems cost per tick when they compute nothing (issue 15).

For each condition of the protocol (FES OFF, FD, OL + CL; level, 1.2 m/s, participant P01) this
builds the real diagram and a *skeleton* of the same shape, and times both on one core:

- the real diagram: ``make_diagram`` of ``scenarios/protocol/<condition>_1.2ms_level.yaml``,
  ``AdvanceTo`` of ``--seconds`` after a 1 s start (so start-up is not counted);
- the skeleton: one Python LeafSystem per Python LeafSystem of the real diagram (same count,
  same number of input ports, each read with one ``Eval`` per tick), each with one periodic
  discrete update at the control period that writes its one state, one state output port, and
  the same logger (a C++ Multiplexer into one VectorLogSink of the real log's width). Nothing is
  computed, and no output is a Python calculation (the real diagram has a few), so the skeleton
  is a lower bound on what pydrake charges for the diagram's shape.

The difference is the blocks' own Python work per tick (their state reads and writes, numpy,
the compiled kernels' calls). Then the whole default protocol (6 participants x 6 recordings of
each condition: 60 s FES OFF, 180 s FD and OL + CL) is priced at each figure on two cores with
no overhead at all: the skeleton's figure is the least any diagram of this design's shape can
take on this machine.

Then the floor of a shape this design does not have: one Python controller per leg
(:data:`PER_LEG_SHAPE`: the walker, the stimulator sink, the supervisor and two leg blocks, each
leg block standing for that leg's clearance estimator, gait phase, generators and gate), the
same skeleton with 5 systems in every condition. It prices what merging the blocks of a leg
would save at most, and is the figure behind issue 15's question to the project.

Then pydrake's price per call, from chains of 13 such systems that do less and less: no
update at all, an empty periodic callback, one that also reads its input, one that also writes
its state (each row's increase over the previous one, per system and tick).

Usage: ``python benchmarks/python_system_floor.py [--seconds 20] [--repeat 3]``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CONDITIONS = {"off": 60.0, "fd": 180.0, "ol_cl": 180.0}  # recording length [s] (docs/method.md)
RECORDINGS_PER_CONDITION = 6 * 6  # 6 participants x (2 speeds x 3 slopes)
PERIOD_S = 0.01
PER_LEG_SHAPE = [1, 1, 3, 1, 1]
"""Input ports of the per-leg shape's Python systems: walker (stimulation), sink (stimulation),
supervisor (stimulation, health, reset), left and right leg blocks (markers)."""


def _is_python_leaf(system: object) -> bool:
    from pydrake.systems.framework import Diagram

    return not isinstance(system, Diagram) and not type(system).__module__.startswith("pydrake")


def _python_leaves(diagram: object) -> list[object]:
    from pydrake.systems.framework import Diagram

    leaves: list[object] = []
    for system in diagram.GetSystems():  # type: ignore[attr-defined]
        if isinstance(system, Diagram):
            leaves.extend(_python_leaves(system))
        elif _is_python_leaf(system):
            leaves.append(system)
    return leaves


def _skeleton(input_counts: list[int], log_width: int, work: str = "write") -> object:
    """A diagram of ``len(input_counts)`` do-nothing Python systems (see the module docstring).

    ``work``: what each one's periodic update does: ``"write"`` (read every input, write the
    state), ``"read"`` (read every input), ``"empty"`` (an empty callback), ``"none"`` (no
    update event)."""
    from pydrake.systems.framework import DiagramBuilder, LeafSystem
    from pydrake.systems.primitives import ConstantVectorSource, Multiplexer, VectorLogSink

    class Idle(LeafSystem):
        def __init__(self, inputs: int) -> None:
            super().__init__()
            self._inputs = [self.DeclareVectorInputPort(f"u{i}", 1) for i in range(inputs)]
            group = self.DeclareDiscreteState(1)
            self._group = int(group)
            self.DeclareStateOutputPort("y", group)
            callback = {"write": self._update, "read": self._read, "empty": self._empty}
            if work in callback:
                self.DeclarePeriodicDiscreteUpdateEvent(PERIOD_S, 0.0, callback[work])

        def _empty(self, context: object, discrete_state: object) -> None:
            pass

        def _read(self, context: object, discrete_state: object) -> None:
            for port in self._inputs:
                port.Eval(context)

        def _update(self, context: object, discrete_state: object) -> None:
            total = 0.0
            for port in self._inputs:
                total += port.Eval(context)[0]
            discrete_state.get_mutable_value(self._group)[0] = total  # type: ignore[attr-defined]

    builder = DiagramBuilder()
    source = builder.AddSystem(ConstantVectorSource(np.zeros(1)))
    outputs = [source.get_output_port()]
    for inputs in input_counts:
        idle = builder.AddSystem(Idle(inputs))
        for i in range(inputs):
            builder.Connect(outputs[-1 - (i % len(outputs))], idle.get_input_port(i))
        outputs.append(idle.get_output_port(0))
    sizes = [1] * len(outputs)
    sizes[-1] += max(0, log_width - len(outputs))  # pad the last signal to the log's width
    if sizes[-1] > 1:
        pad = builder.AddSystem(Multiplexer([1, sizes[-1] - 1]))
        builder.Connect(outputs[-1], pad.get_input_port(0))
        zeros = builder.AddSystem(ConstantVectorSource(np.zeros(sizes[-1] - 1)))
        builder.Connect(zeros.get_output_port(), pad.get_input_port(1))
        outputs[-1] = pad.get_output_port()
    mux = builder.AddSystem(Multiplexer(sizes))
    for i, port in enumerate(outputs):
        builder.Connect(port, mux.get_input_port(i))
    logger = builder.AddSystem(VectorLogSink(sum(sizes), PERIOD_S))
    builder.Connect(mux.get_output_port(), logger.get_input_port())
    return builder.Build()


def _us_per_tick(diagram: object, seconds: float) -> float:
    from pydrake.systems.analysis import Simulator

    simulator = Simulator(diagram)  # type: ignore[arg-type]
    simulator.Initialize()
    simulator.AdvanceTo(1.0)
    start = time.perf_counter()
    simulator.AdvanceTo(1.0 + seconds)
    return 1e6 * (time.perf_counter() - start) / (seconds / PERIOD_S)


def measure(
    condition: str, seconds: float, repeat: int
) -> tuple[int, int, float, float, int]:
    """(Python systems, input ports read, real us per tick, skeleton us per tick, log width),
    the times as medians."""
    from fesdiagram.builders.diagram import make_diagram
    from fesdiagram.scenario.loading import load_scenario

    file = ROOT / "scenarios" / "protocol" / f"{condition}_1.2ms_level.yaml"
    scenario = load_scenario(file, participant="P01")
    scenario.duration_s = seconds + 1.0
    real, floor = [], []
    leaves: list[object] = []
    for _ in range(max(1, repeat)):
        built = make_diagram(scenario)
        leaves = _python_leaves(built.diagram)
        log_width = built.diagram.GetSubsystemByName("logger").get_input_port().size()
        counts = [leaf.num_input_ports() for leaf in leaves]  # type: ignore[attr-defined]
        real.append(_us_per_tick(built.diagram, seconds))
        floor.append(_us_per_tick(_skeleton(counts, log_width), seconds))
    inputs = sum(leaf.num_input_ports() for leaf in leaves)  # type: ignore[attr-defined]
    return len(leaves), inputs, statistics.median(real), statistics.median(floor), log_width


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=20.0, help="simulated seconds per run")
    parser.add_argument("--repeat", type=int, default=3, help="runs per figure (median)")
    args = parser.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})  # one core, as the protocol's
    print(f"{'condition':<9} {'Python systems':>14} {'inputs':>7} {'real us/tick':>13} "
          f"{'skeleton us/tick':>17} {'blocks own':>11}")
    real_core_s = floor_core_s = 0.0
    log_widths: dict[str, int] = {}
    for condition, length_s in CONDITIONS.items():
        systems, inputs, real, floor, log_widths[condition] = measure(
            condition, args.seconds, args.repeat
        )
        print(f"{condition:<9} {systems:>14} {inputs:>7} {real:>13.1f} {floor:>17.1f} "
              f"{real - floor:>11.1f}")
        ticks = RECORDINGS_PER_CONDITION * length_s / PERIOD_S
        real_core_s += ticks * real * 1e-6
        floor_core_s += ticks * floor * 1e-6
    print(
        f"default protocol (15 120 s simulated), simulation only, on 2 cores with no overhead: "
        f"{real_core_s / 2:.0f} s at the real diagrams' cost, {floor_core_s / 2:.0f} s at the "
        "skeletons' (the least this design's shape costs here)"
    )
    per_leg_core_s = 0.0
    for condition, length_s in CONDITIONS.items():
        cost = statistics.median(
            _us_per_tick(_skeleton(PER_LEG_SHAPE, log_widths[condition]), args.seconds)
            for _ in range(max(1, args.repeat))
        )
        print(f"  per-leg shape, {condition:<6} (5 Python systems): skeleton {cost:5.1f} us/tick")
        per_leg_core_s += RECORDINGS_PER_CONDITION * length_s / PERIOD_S * cost * 1e-6
    print(f"  the protocol's simulation at the per-leg skeletons' cost: {per_leg_core_s / 2:.0f} s "
          "on 2 cores (its blocks' own arithmetic comes on top)")
    print("pydrake's price per Python system and tick (13 systems of 1 input, logger included):")
    previous = None
    for work, what in (("none", "no update event"), ("empty", "an empty periodic callback"),
                       ("read", "+ one input Eval"), ("write", "+ get_mutable_value and a write")):
        cost = statistics.median(
            _us_per_tick(_skeleton([1] * 13, 27, work), args.seconds) / 13
            for _ in range(max(1, args.repeat))
        )
        extra = "" if previous is None else f" (+{cost - previous:.2f})"
        print(f"  {what:<34} {cost:5.2f} us{extra}")
        previous = cost


if __name__ == "__main__":
    main()
