"""Cost of a batched diagram against its batch size N: per tick, per recording-tick, build, memory.

For each condition (``--conditions``, default OFF, FD and OL + CL) and each batch size N
(``--sizes``), in this one process pinned to one CPU: a batch of N recordings of that condition
(the default cohort's participants in turn, the protocol's two speeds and three slopes in turn,
so the instances differ), built (``make_batch_diagram``), then simulated for ``--seconds``
after a 0.5 s warm-up (``AdvanceTo``, the logger drained as the protocol's runner drains it).
Prints per N: microseconds per 10 ms tick, per recording and tick (the figure the protocol's
wall time follows), the build per recording, and the process's resident memory added per
instance (the diagram with its tables and a 180 s log's rows, ``--log-s``). Each (condition,
N) is measured ``--repeat`` times; the median is printed.

Usage: ``python benchmarks/batch.py [--sizes 1 2 4 8 12 18 24 36 54 72 108] [--seconds 5]
[--repeat 3] [--conditions off fd ol_cl]``.
"""

from __future__ import annotations

import argparse
import gc
import os
import statistics
import time

import numpy as np

FILES = {"off": "off", "fd": "fd", "ol_cl": "ol_cl"}
SPEEDS_SLOPES = ("1.2ms_level", "0.7ms_incline5", "1.2ms_decline5", "0.7ms_level",
                 "1.2ms_incline5", "0.7ms_decline5")


def _rss_mb() -> float:
    """This process's resident memory [MB] (``/proc/self/statm``)."""
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 1e6


def _scenarios(condition: str, n: int, seconds: float) -> list:
    from fesdiagram.scenario.loading import load_scenario
    from fesdiagram.scenario.participants import participant_names
    from fesdiagram.scenario.schema import PROTOCOL_DIR

    people = participant_names()
    scenarios = []
    for i in range(n):
        file = PROTOCOL_DIR / f"{FILES[condition]}_{SPEEDS_SLOPES[i % len(SPEEDS_SLOPES)]}.yaml"
        s = load_scenario(file, participant=people[(i // len(SPEEDS_SLOPES)) % len(people)])
        s.duration_s = seconds
        scenarios.append(s)
    return scenarios


def measure(condition: str, n: int, seconds: float, log_s: float) -> dict[str, float]:
    """One batch of ``n``: build per recording [s], us per tick, memory per instance [MB]."""
    from pydrake.systems.analysis import Simulator

    from fesdiagram.builders.diagram import make_batch_diagram

    scenarios = _scenarios(condition, n, seconds)
    gc.collect()
    before = _rss_mb()
    start = time.perf_counter()
    built = make_batch_diagram(scenarios)
    simulator = Simulator(built.diagram)
    context = simulator.get_mutable_context()
    simulator.Initialize()
    build = time.perf_counter() - start
    log = built.logger.FindMutableLog(context)
    rows = np.empty((log.get_input_size(), int(log_s / 0.01) + 2))  # the runner's log buffer
    rows.fill(0.0)
    simulator.AdvanceTo(0.5)
    log.Clear()
    start = time.perf_counter()
    t = 0.5
    while t < seconds - 1e-9:
        t = min(seconds, t + 0.5)
        simulator.AdvanceTo(t)
        k = log.num_samples()
        rows[:, :k] = log.data()
        log.Clear()
    wall = time.perf_counter() - start
    memory = _rss_mb() - before
    ticks = (seconds - 0.5) / 0.01
    return {"build_per_recording_s": build / n, "us_per_tick": wall / ticks * 1e6,
            "us_per_recording_tick": wall / ticks / n * 1e6, "mb_per_instance": memory / n}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+",
                        default=[1, 2, 4, 8, 12, 18, 24, 36, 54, 72, 108])
    parser.add_argument("--seconds", type=float, default=5.0, help="simulated s per batch")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--log-s", type=float, default=180.0,
                        help="log rows held per instance (the protocol's longest recording)")
    parser.add_argument("--conditions", nargs="+", default=["off", "fd", "ol_cl"],
                        choices=sorted(FILES))
    parser.add_argument("--cpu", type=int, default=None, help="pin to this CPU (default: last)")
    args = parser.parse_args()
    cpu = args.cpu if args.cpu is not None else max(os.sched_getaffinity(0))
    os.sched_setaffinity(0, {cpu})
    print(f"one core (CPU {cpu}); load average {os.getloadavg()[0]:.2f} at start", flush=True)
    for condition in args.conditions:
        measure(condition, 2, 1.0, 1.0)  # warm: imports, kernels, swing fits of the cohort
        print(f"\n{condition}: N, us per tick, us per recording-tick, build ms per recording, "
              "MB per instance (medians of %d)" % args.repeat)
        for n in args.sizes:
            runs = [measure(condition, n, args.seconds, args.log_s) for _ in range(args.repeat)]
            med = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
            print(f"  N={n:4d}: {med['us_per_tick']:8.0f} us/tick  "
                  f"{med['us_per_recording_tick']:6.1f} us/recording-tick  "
                  f"build {1e3 * med['build_per_recording_s']:5.0f} ms  "
                  f"{med['mb_per_instance']:6.1f} MB/instance", flush=True)
    print(f"load average {os.getloadavg()[0]:.2f} at the end")


if __name__ == "__main__":
    main()
