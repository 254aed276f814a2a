"""What the IMU clearance path costs per 10 ms tick in a simulated closed loop.

Run: ``.venv/bin/python benchmarks/imu_loop_cost.py [--seconds 30] [--repeats 3]``. Simulates
the protocol's OL + CL scenario at 1.2 m/s level (``scenarios/protocol_imu/``: the CL on the
IMU's clearance) and the same scenario with ``clearance_source: markers`` and no ``imu``
section, alternating, ``--repeats`` times each (build and simulation, one process, the numba
code already compiled by a warm-up run of each); prints the median wall time per tick of
each, their difference (the IMU path: foot kinematics, two sensors, two estimators, their log
columns) and its share of the 10 ms tick.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fesdiagram.runs.simulate import simulate_arrays  # noqa: E402
from fesdiagram.scenario.loading import load_scenario  # noqa: E402
from systems.channels import CONTROL_PERIOD_S  # noqa: E402

SCENARIO = ROOT / "scenarios" / "protocol_imu" / "ol_cl_1.2ms_level.yaml"


def scenario_texts() -> dict[str, str]:
    """The IMU scenario's text and the same without its IMU (markers in control)."""
    text = SCENARIO.read_text()
    kept = [line for line in text.splitlines()
            if not line.startswith(("clearance_source:", "imu:"))]
    return {"imu": text, "markers": "\n".join(kept) + "\n"}


def per_tick_s(text: str, seconds: float) -> float:
    """Wall time [s] per tick of one build and simulation of ``seconds``."""
    full = load_scenario(SCENARIO, text=text).duration_s
    scenario = load_scenario(SCENARIO, text=text, duration_scale=seconds / full)
    start = time.perf_counter()
    simulate_arrays(scenario)
    return (time.perf_counter() - start) / (scenario.duration_s / CONTROL_PERIOD_S)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=30.0, help="simulated seconds (30)")
    parser.add_argument("--repeats", type=int, default=3, help="runs of each (3)")
    args = parser.parse_args()
    texts = scenario_texts()
    for text in texts.values():
        per_tick_s(text, 2.0)  # warm-up: compile and load once
    times: dict[str, list[float]] = {name: [] for name in texts}
    for _ in range(args.repeats):
        for name, text in texts.items():
            times[name].append(per_tick_s(text, args.seconds))
    medians = {name: statistics.median(v) for name, v in times.items()}
    for name, value in medians.items():
        print(f"  clearance from {name:<8} {value * 1e6:7.0f} us per tick (median of "
              f"{args.repeats}: {', '.join(f'{v * 1e6:.0f}' for v in times[name])})")
    extra = medians["imu"] - medians["markers"]
    print(f"  the IMU path: {extra * 1e6:+.0f} us per tick, {extra / CONTROL_PERIOD_S:.1%} of "
          f"the {CONTROL_PERIOD_S * 1e3:.0f} ms tick")


if __name__ == "__main__":
    main()
