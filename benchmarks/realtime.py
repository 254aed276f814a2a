"""Benchmark: real-time replay against the fake RehaMove3 over a pty; latency and deadlines.

Prints numbers, asserts nothing. Run:
``.venv/bin/python benchmarks/realtime.py [--minutes 10] [--c3d FILE]``.

The fake device runs as ``fesdiagram fake-stimulator`` in a separate process (so its thread does
not compete for this process's GIL) on a pseudo-terminal, at ``SCHED_FIFO`` 40 where granted
(it stands in for a device with its own processor; ``--normal-priority``: neither the run nor
the fake ask for real-time scheduling); the markers are a real C3D recording
played in real time, looped (``C3dStreamClient``); the diagram is the default scenario
(FES OL left + CL right) with every cycle stimulated (delivery probability 1). Reported, per
``docs/hardware.md`` "Latency and deadlines":

- frame-to-bytes: from the arrival of the marker frame the written command was computed from
  (the frame the step latched; the diagram is staged, so every output of the step comes from
  it) to the stimulator bytes written (steps that wrote: command changes and keep-alives);
- trigger-to-bytes: from what triggered the step (frame pacing: that frame's arrival, or the
  end of the step's window when no frame came; wall pacing: its scheduled time) to the bytes;
- step-to-bytes: from the start of the step (the live source's latch) to the bytes;
- step lateness: from the trigger to the start of the step;
- missed deadlines: steps whose command was not done within 10 ms of their trigger.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

DEFAULT_C3D = REPO / "tests" / "data" / "c3d-opensim-walking" / "walking2.c3d"


def _ms(values: np.ndarray) -> str:
    v = values[np.isfinite(values)]
    if not len(v):
        return "no samples"
    p50, p99, p999 = np.percentile(v, [50, 99, 99.9]) * 1e3
    return (
        f"p50 {p50:6.3f} ms  p99 {p99:6.3f} ms  p99.9 {p999:6.3f} ms  max {v.max() * 1e3:6.3f} ms"
        f"  (n = {len(v)})"
    )


def _device_priority() -> None:
    """In the fake device's process before it starts: SCHED_FIFO 40 where granted. The fake
    stands in for a stimulator with its own processor; under a loaded machine an ordinary
    process would answer late and the run would stop on a (fake) missing acknowledgement."""
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(40))
    except (AttributeError, OSError):
        pass


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--minutes", type=float, default=10.0, help="run length (default 10)")
    parser.add_argument("--c3d", type=Path, default=DEFAULT_C3D, help="recording to play")
    parser.add_argument(
        "--pacing", choices=("frames", "wall"), default="frames", help="step pacing (run --pacing)"
    )
    parser.add_argument(
        "--normal-priority", action="store_true", help="no SCHED_FIFO (run --normal-priority)"
    )
    args = parser.parse_args()

    from fesdiagram.builders.marker_sources import make_marker_client
    from fesdiagram.builders.stations.hardware import make_backend
    from fesdiagram.runs.realtime import c3d_session, hardware_station, run_realtime
    from fesdiagram.scenario.loading import load_scenario

    fake = subprocess.Popen(
        [sys.executable, "-m", "fesdiagram.cli", "fake-stimulator", "--record", os.devnull],
        cwd=REPO,
        preexec_fn=None if args.normal_priority else _device_priority,
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    try:
        assert fake.stdout is not None
        port = fake.stdout.readline().strip()
        # every cycle stimulated: the commands are exercised
        scenario = dataclasses.replace(load_scenario(None), delivery_probability=1.0)
        station = hardware_station(scenario, port=port, markers=f"c3d:{args.c3d}", c3d_loop=True)
        client = make_marker_client(station.markers)
        geometry, static = c3d_session(client)
        duration = 60.0 * args.minutes
        with tempfile.TemporaryDirectory() as tmp:
            result = run_realtime(
                scenario,
                Path(tmp) / "realtime.npz",
                station=station,
                client=client,
                backend=make_backend(scenario, station),
                geometry=geometry,
                duration_s=duration,
                static=static,
                status=None,
                pacing=args.pacing,
                realtime_priority=not args.normal_priority,
            )
        timing = result.timing
        met = timing["timing/deadline_met"]
        steps = int(np.sum(met >= 0))
        writes = int(np.sum(np.isfinite(timing["timing/step_to_write_s"])))
        print(
            f"real-time replay of {args.c3d.name} ({client.recording.rate_hz:g} Hz, looped) "
            f"against the fake RehaMove3 on {port}; pacing: {args.pacing}"
        )
        print(
            f"  scheduling: {result.scheduling}; "
            f"load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}"
        )
        print(
            f"  {result.simulated_s:.1f} s simulated in {result.wall_s:.1f} s wall; end: "
            f"{result.end_reason}; {steps} control steps, {writes} wrote bytes"
        )
        print(f"  frame-to-bytes    {_ms(timing['timing/frame_to_write_s'])}")
        print(f"  trigger-to-bytes  {_ms(timing['timing/trigger_to_write_s'])}")
        print(f"  step-to-bytes     {_ms(timing['timing/step_to_write_s'])}")
        print(f"  step lateness     {_ms(timing['timing/step_lateness_s'])}")
        # per minute, to see drift over a long run (growing logs or records would show here)
        f2b = timing["timing/frame_to_write_s"]
        per_minute = []
        for start in range(0, len(f2b), 6000):
            v = f2b[start : start + 6000]
            v = v[np.isfinite(v)]
            if len(v):
                p50, p99 = np.percentile(v, [50, 99]) * 1e3
                per_minute.append(f"{p50:.2f}/{p99:.2f}")
        print(f"  frame-to-bytes p50/p99 per minute [ms]: {' '.join(per_minute)}")
        missed = np.flatnonzero(met == 0)
        where = ", ".join(f"{k * 0.01:.2f}" for k in missed[:10])
        print(
            f"  missed 10 ms deadlines: {len(missed)} of {steps}"
            + (f" (steps at t = {where} s)" if len(missed) else "")
        )
    finally:
        fake.send_signal(signal.SIGINT)
        try:
            fake.wait(timeout=10)
        except subprocess.TimeoutExpired:
            fake.kill()
    return 0


if __name__ == "__main__":
    sys.exit(main())
