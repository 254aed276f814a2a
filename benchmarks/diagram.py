"""Speed of the bilateral OL + CL diagram, and of one participant's protocol.

Prints:

1. the real-time factor of the default scenario's diagram (FES OL left + CL right, level,
   1.2 m/s) on one core: build time, then ``AdvanceTo`` of ``--seconds`` simulated seconds
   (logger included), as simulated seconds per wall second and microseconds per 10 ms tick;
2. with ``--reference``: the same measurement in a subprocess with ``NUMBA_DISABLE_JIT=1``
   (the compiled per-step kernels run as plain Python, same numbers), and the ratio of the two
   real-time factors, measured in this one run;
3. with ``--profile``: where the time goes, from cProfile, grouped by file (block) and by
   function (top 25 by exclusive time);
4. unless ``--no-protocol``: the wall time of one participant's 18 recordings (full durations:
   6 x 60 s + 12 x 180 s = 2520 s simulated) with ``--jobs`` processes (default 2), into a
   temporary folder.

Usage: ``python benchmarks/diagram.py [--seconds 60] [--repeat 3] [--profile] [--jobs 2]
[--no-protocol] [--reference]`` (``--repeat``: the real-time factor is the median of that
many runs).
The target (issue 4) is at least 50x real time for the diagram.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import tempfile
import time
from collections import defaultdict
from pathlib import Path


def realtime_factor(seconds: float, participant: str | None) -> tuple[float, float, float]:
    """(build s, wall s, real-time factor) of the default scenario's diagram."""
    from pydrake.systems.analysis import Simulator

    from fesdiagram.builders.diagram import make_diagram
    from fesdiagram.scenario.loading import load_scenario

    scenario = load_scenario(None, participant=participant)
    scenario.duration_s = seconds
    start = time.perf_counter()
    built = make_diagram(scenario)
    simulator = Simulator(built.diagram)
    simulator.Initialize()
    build = time.perf_counter() - start
    start = time.perf_counter()
    simulator.AdvanceTo(seconds)
    wall = time.perf_counter() - start
    return build, wall, seconds / wall


def profile(seconds: float, participant: str | None) -> None:
    """cProfile of one run, exclusive time grouped by source file and by function."""
    profiler = cProfile.Profile()
    profiler.enable()
    realtime_factor(seconds, participant)
    profiler.disable()
    stats = pstats.Stats(profiler)
    by_file: dict[str, float] = defaultdict(float)
    total = 0.0
    for (filename, _line, func), (_cc, _nc, tottime, _ct, _callers) in stats.stats.items():
        total += tottime
        if "/systems/" in filename:
            key = "systems/" + filename.split("/systems/")[-1]
        elif "/fesdiagram/" in filename:
            key = "fesdiagram/" + filename.split("/fesdiagram/")[-1]
        elif filename == "~":
            key = f"(built-in) {func}"
        else:
            key = "(other Python)"
        by_file[key] += tottime
    print(f"\nprofile of {seconds:g} s simulated ({total:.2f} s under cProfile), exclusive time:")
    for key, value in sorted(by_file.items(), key=lambda kv: -kv[1])[:20]:
        print(f"  {100 * value / total:5.1f} %  {value:7.3f} s  {key}")
    out = io.StringIO()
    pstats.Stats(profiler, stream=out).sort_stats("tottime").print_stats(25)
    print(out.getvalue())


class _BlockTimer:
    """Exclusive wall time per Python LeafSystem class: every method defined in a block's class
    is wrapped; time spent in a nested block (a port Eval that runs an upstream block) is
    charged to that block, not to the caller."""

    def __init__(self) -> None:
        self.exclusive: dict[str, float] = defaultdict(float)
        self.calls: dict[str, int] = defaultdict(int)
        self._stack: list[list[float]] = []  # [start, child time]
        self._patched: list[tuple[type, str, object]] = []

    def _wrap(self, owner: str, func):  # type: ignore[no-untyped-def]
        timer = self

        def wrapped(*args, **kwargs):  # type: ignore[no-untyped-def]
            frame = [time.perf_counter(), 0.0]
            timer._stack.append(frame)
            try:
                return func(*args, **kwargs)
            finally:
                timer._stack.pop()
                elapsed = time.perf_counter() - frame[0]
                timer.exclusive[owner] += elapsed - frame[1]
                timer.calls[owner] += 1
                if timer._stack:
                    timer._stack[-1][1] += elapsed

        return wrapped

    def install(self) -> None:
        import importlib

        from pydrake.systems.framework import LeafSystem

        for module in ("systems.clearance_estimator", "systems.gait_phase", "systems.trapezoid",
                       "systems.assist_as_needed", "systems.stimulation_gate",
                       "systems.safety_supervisor", "systems.stimulator_sink", "systems.plant"):
            importlib.import_module(module)
        todo = list(LeafSystem.__subclasses__())
        while todo:
            cls = todo.pop()
            todo.extend(cls.__subclasses__())
            if not cls.__module__.startswith("systems"):
                continue
            for name, value in list(vars(cls).items()):
                if callable(value) and not name.startswith("__") and not isinstance(value, type):
                    self._patched.append((cls, name, value))
                    setattr(cls, name, self._wrap(cls.__name__, value))

    def uninstall(self) -> None:
        for cls, name, value in reversed(self._patched):
            setattr(cls, name, value)
        self._patched.clear()


def block_times(seconds: float, participant: str | None) -> None:
    """Per-block exclusive wall time per tick, and what is left for Drake's C++ framework."""
    timer = _BlockTimer()
    timer.install()
    try:
        _build, wall, _rtf = realtime_factor(seconds, participant)
    finally:
        timer.uninstall()
    ticks = seconds / 0.01
    blocks = sum(timer.exclusive.values())
    print(f"\nper block, exclusive wall time ({seconds:g} s simulated, {1e6 * wall / ticks:.0f} us "
          "per tick with the timing wrappers on):")
    for name, value in sorted(timer.exclusive.items(), key=lambda kv: -kv[1]):
        print(f"  {1e6 * value / ticks:7.1f} us per tick  {100 * value / wall:5.1f} %  "
              f"{name} ({timer.calls[name] / ticks:.1f} calls per tick)")
    rest = wall - blocks
    print(f"  {1e6 * rest / ticks:7.1f} us per tick  {100 * rest / wall:5.1f} %  Drake framework, "
          "C++ primitives (multiplexers, logger) and callback dispatch")


def protocol_wall(jobs: int, participant: str | None) -> tuple[float, int]:
    """Wall time of one participant's 18 recordings with ``jobs`` processes."""
    from fesdiagram.scenario.participants import participant_names
    from fesdiagram.studies.protocol import run_protocol

    person = participant or participant_names()[0]
    with tempfile.TemporaryDirectory() as tmp:
        result = run_protocol(Path(tmp), [person], jobs=jobs, progress=True)
    for outcome in result.failed:
        print(f"FAILED {outcome.spec.label}: {outcome.error}")
    return result.wall_s, result.count("done")


def _interpreted_rtf(args: argparse.Namespace) -> float:
    """Median real-time factor of this benchmark rerun with NUMBA_DISABLE_JIT=1."""
    import os
    import subprocess
    import sys

    command = [sys.executable, __file__, "--no-protocol", "--quiet", "--seconds",
               str(args.seconds), "--repeat", str(args.repeat)]
    if args.participant:
        command += ["--participant", args.participant]
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    done = subprocess.run(command, env=env, check=True, capture_output=True, text=True)
    line = next(x for x in done.stdout.splitlines() if x.startswith("RTF "))
    return float(line.split()[1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="simulated seconds")
    parser.add_argument("--participant", default=None, help="participant (default: P01)")
    parser.add_argument("--profile", action="store_true", help="print where the time goes")
    parser.add_argument("--jobs", type=int, default=2, help="processes for the protocol run")
    parser.add_argument("--no-protocol", action="store_true", help="skip the protocol timing")
    parser.add_argument(
        "--reference",
        action="store_true",
        help="also measure with NUMBA_DISABLE_JIT=1 (kernels interpreted) and print the ratio",
    )
    parser.add_argument("--quiet", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument(
        "--repeat",
        type=int,
        default=3,
        help="real-time-factor runs; the median is reported (the machine is shared: default 3)",
    )
    args = parser.parse_args()

    import os

    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})  # one core for the RTF
    runs = [realtime_factor(args.seconds, args.participant) for _ in range(max(1, args.repeat))]
    build, wall, rtf = sorted(runs, key=lambda r: r[1])[len(runs) // 2]  # the median run
    ticks = args.seconds / 0.01
    print(
        f"bilateral OL + CL diagram: build {build:.2f} s; {args.seconds:g} s simulated in "
        f"{wall:.2f} s = {rtf:.1f}x real time ({1e6 * wall / ticks:.0f} us per 10 ms tick), "
        "one core"
    )
    if len(runs) > 1:
        each = ", ".join(f"{1e6 * w / ticks:.0f}" for _, w, _ in runs)
        print(f"  median of {len(runs)} runs; us per tick of each run: {each}")
    if args.quiet:
        print(f"RTF {rtf!r}")
        return
    if args.reference:
        rtf_ref = _interpreted_rtf(args)
        print(
            f"same diagram, kernels interpreted (NUMBA_DISABLE_JIT=1): {rtf_ref:.1f}x real time "
            f"({1e6 * args.seconds / rtf_ref / ticks:.0f} us per tick); compiled / interpreted "
            f"= {rtf / rtf_ref:.2f}"
        )
    if args.profile:
        block_times(min(args.seconds, 20.0), args.participant)
        profile(min(args.seconds, 20.0), args.participant)
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, set(range(os.cpu_count() or 1)))  # the protocol uses --jobs cores
    if not args.no_protocol:
        wall_p, done = protocol_wall(args.jobs, args.participant)
        print(
            f"one participant's protocol: {done} recordings (2520 s simulated) in {wall_p:.1f} s "
            f"wall with --jobs {args.jobs}"
        )


if __name__ == "__main__":
    main()
