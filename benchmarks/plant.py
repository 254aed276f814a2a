"""Real-time factor of the simulated walker alone (the Drake Diagram, fixed inputs).

Run: ``.venv/bin/python benchmarks/plant.py [--seconds 120]``. Prints the real-time factor
(simulated seconds per wall-clock second) and the cost per 10 ms tick for three fixed inputs:
no stimulation (FES OFF), constant GS stimulation on both legs, and every channel stimulated
at once. The issue's target is >= 200x on one core of the project machine.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from pydrake.systems.analysis import Simulator

from systems.plant import Treadmill, load_participant, make_simulated_walker


def measure(stimulation: np.ndarray, seconds: float, speed: float, participant: str) -> float:
    """Wall time per simulated second of the walker with a fixed ``stimulation`` input."""
    diagram = make_simulated_walker(load_participant(participant), Treadmill(speed, 0.0), seed=1)
    context = diagram.CreateDefaultContext()
    diagram.GetInputPort("stimulation").FixValue(context, stimulation)
    simulator = Simulator(diagram, context)
    simulator.Initialize()
    simulator.AdvanceTo(1.0)  # warm-up
    start = time.perf_counter()
    simulator.AdvanceTo(1.0 + seconds)
    return (time.perf_counter() - start) / seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=120.0, help="simulated seconds (120)")
    parser.add_argument("--speed", type=float, default=1.2, help="belt speed, m/s (1.2)")
    parser.add_argument("--participant", default="P01", help="participant (P01)")
    args = parser.parse_args()
    p = load_participant(args.participant)
    cases = {
        "FES OFF (no stimulation)": np.array([0, 0, 0, 0, 25, 25, 25, 25], dtype=float),
        "GS both legs at u_thr + 25 us": np.array(
            [0, 0, p.gs_left.u_thr_us + 25, p.gs_right.u_thr_us + 25, 25, 25, 25, 25], float
        ),
        "all four channels at u_max": np.array(
            [
                p.ta_left.u_max_us,
                p.ta_right.u_max_us,
                p.gs_left.u_max_us,
                p.gs_right.u_max_us,
                25,
                25,
                25,
                25,
            ],
            dtype=float,
        ),
    }
    print(
        f"walker alone, participant {args.participant}, {args.speed} m/s level, "
        f"{args.seconds:g} s simulated per case, 10 ms ticks"
    )
    for name, stim in cases.items():
        wall = measure(stim, args.seconds, args.speed, args.participant)
        print(
            f"  {name:<32} real-time factor {1.0 / wall:7.1f}x   "
            f"{wall * 0.01 * 1e6:6.1f} us per tick"
        )


if __name__ == "__main__":
    main()
