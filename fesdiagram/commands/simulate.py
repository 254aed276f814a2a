"""``fesdiagram simulate [SCENARIO.yaml] [--out DIR]``: one run, one log, one plot."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

DEFAULT_OUT = Path("fesdiagram-out")


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "simulate",
        help="simulate one scenario and write its log and plot",
        description=(
            "Simulate one scenario (default: the built-in scenarios/default.yaml: FES OL left + "
            "CL right, level, 1.2 m/s, 60 s) and write <out>/<name>.npz and <out>/<name>.png."
        ),
    )
    parser.add_argument("scenario", nargs="?", help="scenario YAML file (default: built-in)")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT,
                        help=f"output folder (default: ./{DEFAULT_OUT}/)")
    parser.add_argument("--participant", help="participant name or YAML file (replaces the "
                        "scenario's participant)")
    parser.add_argument("--duration-scale", type=float, default=1.0,
                        help="multiply the scenario's duration (quick looks)")
    parser.add_argument("--no-plot", action="store_true", help="do not draw the PNG")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument("--meshcat", action="store_true",
                        help="show the walk in 3D while it runs (a Meshcat server on localhost; "
                        "its URL is printed; the run is paced to real time)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from fesdiagram.runs.compile_report import compile_note, compile_timer

    # Timed from before the blocks are imported: the control kernels compile at import.
    with compile_timer() as compiled:
        code = _run(args)
    note = compile_note(compiled[0])
    if note and code == 0:
        print(note)
    return code


def _run(args: argparse.Namespace) -> int:
    from fesdiagram.runs.simulate import run_simulation
    from fesdiagram.scenario.loading import load_scenario
    from fesdiagram.scenario.schema import C3dReplay, SimulatedWalker

    scenario = load_scenario(
        args.scenario, participant=args.participant, duration_scale=args.duration_scale
    )
    station = scenario.station
    if not isinstance(station, SimulatedWalker):
        from fesdiagram.errors import UserInputError

        other = "fesdiagram replay" if isinstance(station, C3dReplay) else "fesdiagram run"
        raise UserInputError(
            f"{args.scenario}: field 'station': got !{type(station).__name__}, this command "
            f"simulates !SimulatedWalker scenarios; use {other}"
        )
    name = scenario.name
    if args.participant:
        name = f"{Path(args.participant).stem}_{name}"
    log_path = Path(args.out) / f"{name}.npz"
    meshcat = _start_meshcat() if args.meshcat else None
    try:
        result = run_simulation(scenario, log_path, progress=not args.quiet, meshcat=meshcat)
    except KeyboardInterrupt:
        print("simulate: interrupted; no log written", file=sys.stderr)
        return 130
    print(f"log:  {result.log_path}")
    if not args.no_plot:
        from fesdiagram.logs.plot import plot_log

        png = plot_log(result.log_path, log_path.with_suffix(".png"))
        print(f"plot: {png}")
    print(
        f"simulated {result.simulated_s:g} s in {result.wall_s:.2f} s "
        f"({result.realtime_factor:.0f}x real time)"
    )
    return 0


def _start_meshcat() -> object:
    """A Meshcat server on localhost (the first free port from 7000), its URL printed."""
    import logging

    from pydrake.geometry import Meshcat, MeshcatParams

    logging.getLogger("drake").setLevel(logging.WARNING)  # the URL is printed below instead
    meshcat = Meshcat(MeshcatParams(host="localhost"))
    print(f"meshcat: {meshcat.web_url()} (open it in a browser; paced to real time)", flush=True)
    return meshcat
