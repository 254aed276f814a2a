"""Benchmark of the 3D view: writing a log's page, and the live view's cost in a simulation.

1. ``fesdiagram view``: simulate the default scenario (60 s) once, then write its page
   ``--repeats`` times; prints the median wall time of each stage (poses from the markers,
   the Meshcat recording, ``StaticHtml`` and the file) and the page's size.
2. ``simulate --meshcat``: the default scenario cut to ``--live-s`` seconds, simulated as fast
   as possible with and without the live view (``MeshcatWalkView`` drawing every 40 ms),
   ``--repeats`` times each, alternating; prints the medians and their ratio. With
   ``--meshcat`` the command paces to real time, so this is the headroom: the view must cost
   far less than real time.

    .venv/bin/python benchmarks/view.py [--repeats 5] [--fps 20] [--live-s 10]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path


def _page(log_path: Path, out: Path, fps: float) -> dict[str, float]:
    from pydrake.geometry import Meshcat, MeshcatParams

    from fesdiagram import logs
    from fesdiagram.view.recording import prepare_replay, record_replay

    times: dict[str, float] = {}
    t0 = time.perf_counter()
    replay = prepare_replay(logs.load(log_path), fps)
    t1 = time.perf_counter()
    meshcat = Meshcat(MeshcatParams(host="localhost"))
    record_replay(meshcat, replay)
    t2 = time.perf_counter()
    out.write_text(meshcat.StaticHtml(), encoding="utf-8")
    t3 = time.perf_counter()
    times["load + poses"] = t1 - t0
    times["recording"] = t2 - t1
    times["StaticHtml + write"] = t3 - t2
    times["total"] = t3 - t0
    return times


def _simulate(scenario: object, meshcat: object | None) -> float:
    from fesdiagram.builders.diagram import make_diagram
    from fesdiagram.runs.core import make_simulator

    built = make_diagram(scenario, meshcat=meshcat)
    simulator = make_simulator(scenario, built.diagram)
    simulator.set_target_realtime_rate(0.0)  # as fast as possible: the cost, not the pacing
    start = time.perf_counter()
    simulator.Initialize()
    simulator.AdvanceTo(float(scenario.duration_s))
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--fps", type=float, default=20.0)
    parser.add_argument("--live-s", type=float, default=10.0, help="simulated seconds, live part")
    args = parser.parse_args()

    import logging

    from pydrake.geometry import Meshcat, MeshcatParams

    from fesdiagram.runs.simulate import run_simulation
    from fesdiagram.scenario.loading import load_scenario

    logging.getLogger("drake").setLevel(logging.WARNING)
    with tempfile.TemporaryDirectory() as tmp:
        log_path = run_simulation(load_scenario(None), Path(tmp) / "default.npz").log_path
        out = Path(tmp) / "walk.html"
        runs = [_page(log_path, out, args.fps) for _ in range(args.repeats)]
        size = out.stat().st_size
    print(f"page of the default 60 s log at {args.fps:g} fps, {args.repeats} runs (median):")
    for stage in runs[0]:
        print(f"  {stage:20s} {statistics.median(r[stage] for r in runs):6.2f} s")
    print(f"  page size            {size / 1e6:6.2f} MB ({size} bytes)")

    scenario = load_scenario(None, duration_scale=args.live_s / 60.0)
    meshcat = Meshcat(MeshcatParams(host="localhost"))
    plain, live = [], []
    for _ in range(args.repeats):
        plain.append(_simulate(scenario, None))
        live.append(_simulate(scenario, meshcat))
    p, v = statistics.median(plain), statistics.median(live)
    print(f"{args.live_s:g} s simulated as fast as possible, {args.repeats} runs (median):")
    print(f"  without the live view {p:6.2f} s ({args.live_s / p:5.1f}x real time)")
    print(f"  with the live view    {v:6.2f} s ({args.live_s / v:5.1f}x real time)")
    print(f"  ratio with / without  {v / p:6.2f}")


if __name__ == "__main__":
    main()
