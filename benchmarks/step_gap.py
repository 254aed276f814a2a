"""Benchmark: one staged control step's cost back to back, and after the idle time a real-time run
has between frames.

Prints numbers, asserts nothing. Run: ``.venv/bin/python benchmarks/step_gap.py [--steps 1000]
[--gaps-ms 0 1 8] [--cpu N]``.

A real-time run (``fesdiagram run``) computes one control step per marker frame and then waits
about 9 ms for the next one. The step's code is the same whether it runs back to back or after
such a wait, but the processor it finds is not: after a wait its caches, branch predictors and
clock may have been taken by other work (on a virtual machine, by other tenants of the host).
This script measures exactly that, without the marker client, the serial line or any thread:
the default scenario's diagram with the hardware runner's staged steps
(``realtime_stage_spacing``, ``systems/control_stages.py``), stepped as the runner steps it
(``AdvanceTo`` to the next step's latch), with before each step

- ``gap 0``: nothing (back to back: the step's own cost on a warm processor);
- ``gap G ms, sleeping``: ``time.sleep`` (what the runner does while it waits for a frame);
- ``gap G ms, busy``: a compiled loop that touches no memory (the processor never idles);
- ``gap G ms, yielding``: ``os.sched_yield()`` in a loop until the gap is over (a busy wait
  that lets other threads, such as a marker client's, take the interpreter and the processor).

Read it against ``benchmarks/realtime.py``: if the steps after a sleeping gap are much slower
than back to back, the machine, not the diagram, sets the real-time tail; a dedicated lab PC
(no other tenants, performance CPU governor) should then be measured before concluding.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))


def _busy_loop() -> tuple[object, float]:
    """A compiled loop that touches no memory, and its seconds per iteration."""
    from numba import njit

    @njit(cache=False)
    def spin(n: int) -> float:
        s = 0.0
        for i in range(n):
            s = s * 0.999999 + i
        return s

    spin(10)
    start = time.perf_counter()
    spin(20_000_000)
    return spin, (time.perf_counter() - start) / 20_000_000


def _staged_simulator() -> tuple[object, float]:
    """The default scenario's Simulator with the hardware runner's staged steps, and the
    offset from a step's delivery to the next step's latch [s]."""
    from pydrake.systems.analysis import Simulator

    from fesdiagram.builders.diagram import make_diagram
    from fesdiagram.runs.realtime.runner import realtime_stage_spacing
    from fesdiagram.scenario.loading import load_scenario
    from fesdiagram.scenario.plan import control_stages
    from fesdiagram.scenario.run_setup import RunSetup

    scenario = load_scenario(None)
    # the runner's own staging, on the simulated station (no devices)
    setup = RunSetup(stage_spacing_s=realtime_stage_spacing(scenario))
    stages = control_stages(scenario, setup)
    simulator = Simulator(make_diagram(scenario, setup=setup).diagram)
    simulator.Initialize()
    return simulator, stages.period_s - stages.latch_lead_s


def _ms(values: list[float]) -> str:
    v = np.asarray(values) * 1e3
    p50, p90, p99 = np.percentile(v, [50, 90, 99])
    return f"p50 {p50:6.3f} ms  p90 {p90:6.3f} ms  p99 {p99:6.3f} ms  max {v.max():6.3f} ms"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=1000, help="control steps per case")
    parser.add_argument("--gaps-ms", type=float, nargs="+", default=[0.0, 1.0, 8.0])
    parser.add_argument("--cpu", type=int, default=None, help="pin to this CPU (default: none)")
    args = parser.parse_args(argv)
    if args.cpu is not None:
        os.sched_setaffinity(0, {args.cpu})

    from systems.channels import CONTROL_PERIOD_S

    spin, per_iteration = _busy_loop()
    simulator, next_latch = _staged_simulator()
    step = 200
    simulator.AdvanceTo(step * CONTROL_PERIOD_S + next_latch)  # past the start-up
    load = os.getloadavg()
    print(f"staged control step (default scenario, hardware spacing), {args.steps} steps per case;"
          f" load average {load[0]:.2f}")
    cases = [(0.0, "back to back")]
    for gap in args.gaps_ms:
        if gap > 0:
            cases += [(gap, "sleeping"), (gap, "busy"), (gap, "yielding")]
    for gap, kind in cases:
        times = []
        for _ in range(args.steps):
            step += 1
            if kind == "sleeping":
                time.sleep(gap * 1e-3)
            elif kind == "busy":
                spin(int(gap * 1e-3 / per_iteration))
            elif kind == "yielding":
                until = time.perf_counter() + gap * 1e-3
                while time.perf_counter() < until:
                    os.sched_yield()
            start = time.perf_counter()
            simulator.AdvanceTo(step * CONTROL_PERIOD_S + next_latch)
            times.append(time.perf_counter() - start)
        label = kind if gap == 0 else f"gap {gap:g} ms, {kind}"
        print(f"  {label:24s} {_ms(times)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
