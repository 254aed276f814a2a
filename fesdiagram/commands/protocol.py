"""``fesdiagram protocol``: participants x the 18 protocol recordings, in parallel, resumable."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "protocol",
        help="simulate the whole protocol (participants x 18 recordings) in parallel",
        description=(
            "Run every scenario of scenarios/protocol/ for each participant into "
            "<out>/<participant>/<scenario>.npz. Runs whose log is complete are skipped, so an "
            "interrupted protocol resumes where it stopped; failed runs are listed at the end "
            "(exit code 1)."
        ),
    )
    parser.add_argument("--participants", nargs="+", metavar="NAME|FILE|DIR",
                        help="participants: names in scenarios/participants/, participant files, "
                             "or folders of them, e.g. one 'fesdiagram cohort' wrote (default: "
                             "every file in scenarios/participants/)")
    parser.add_argument("--jobs", type=int, default=None,
                        help="parallel processes (default: all cores; with --ray local: its CPUs)")
    add_batch_option(parser, "recordings")
    parser.add_argument("--ray", metavar="ADDRESS", default=None,
                        help="run on Ray: 'auto' (the running cluster), HOST:PORT of its head, "
                             "or 'local' (a private instance here); the workers write the logs, "
                             "so --out must be a folder every node sees")
    parser.add_argument("--duration-scale", type=float, default=1.0,
                        help="multiply every run's duration (e.g. 0.05 for a quick look)")
    parser.add_argument("--out", type=Path, required=True, help="output folder")
    parser.add_argument("--scenarios", type=Path, default=None, metavar="DIR",
                        help="the protocol's scenario folder (default: scenarios/protocol/; "
                             "e.g. scenarios/protocol_imu/, the OL + CL recordings with the "
                             "closed loop on a foot-worn IMU, docs/imu.md)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(func=run)


def add_batch_option(parser: argparse.ArgumentParser, what: str) -> None:
    """``--batch N``: ``what`` simulated together in one batched diagram (protocol, sweep)."""
    from fesdiagram.runs.batch_size import DEFAULT_BATCH  # plain values: --help stays fast

    parser.add_argument("--batch", type=int, default=None, metavar="N",
                        help=f"{what} simulated together in one diagram (default "
                             f"{DEFAULT_BATCH}; 1: each alone); the logs are the same either "
                             "way (docs/performance.md, 'Batches')")


def run(args: argparse.Namespace) -> int:
    from fesdiagram.errors import UserInputError
    from fesdiagram.scenario.schema import protocol_files
    from fesdiagram.studies.protocol import run_protocol

    scenarios = None
    if args.scenarios is not None:
        if not args.scenarios.is_dir():
            raise UserInputError(f"--scenarios: got {str(args.scenarios)!r}, not a folder")
        scenarios = protocol_files(args.scenarios)
    try:
        result = run_protocol(
            args.out,
            args.participants,
            jobs=args.jobs,
            duration_scale=args.duration_scale,
            progress=not args.quiet,
            batch=args.batch,
            ray_address=args.ray,
            scenarios=scenarios,
        )
    except KeyboardInterrupt:
        print(f"protocol: interrupted; complete logs in {args.out} are kept, run the same "
              "command again to resume", file=sys.stderr)
        return 130
    print(
        f"protocol: {result.count('done')} run, {result.count('skipped')} skipped (complete), "
        f"{result.count('failed')} failed, in {result.wall_s:.1f} s; logs in {args.out}"
    )
    for outcome in result.failed:
        print(f"FAILED {outcome.spec.label}: {outcome.error}", file=sys.stderr)
    return 1 if result.failed else 0
