"""``fesdiagram validate [--out DIR]``: how close is the simulated walker to real walking?"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

DEFAULT_OUT = Path("fesdiagram-out") / "validation"


def register(subparsers: argparse._SubParsersAction) -> None:
    from fesdiagram.studies.validation import DEFAULT_DURATION_SCALE

    parser = subparsers.add_parser(
        "validate",
        help="check the simulated walker against real recordings and the literature",
        description=(
            "Simulate FES OFF and induced foot drop for the cohort at 0.7 and 1.2 m/s on -5, 0 "
            "and +5 deg (resumable, like protocol), replay the real recordings (FES OFF), run "
            "the response-to-assistance experiments and the protocol's FD+OL+CL walks, measure "
            "the foot-worn IMU's clearance (analytic walks, the walker, the recordings), and "
            "write <out>/validation.md and <out>/index.html: one table of metric, band, source, "
            "walker value, each recording's value and pass/fail, with figures, and the four "
            "conditions side by side. Exit code 1 when a band fails."
        ),
    )
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT,
                        help=f"output folder (default: {DEFAULT_OUT})")
    parser.add_argument("--participants", nargs="+", metavar="NAME",
                        help="participants (default: every file in scenarios/participants/)")
    parser.add_argument("--jobs", type=int, default=None,
                        help="parallel processes (default: all cores)")
    parser.add_argument("--duration-scale", type=float, default=DEFAULT_DURATION_SCALE,
                        help="fraction of the protocol's 180 s per walk "
                             f"(default {DEFAULT_DURATION_SCALE:.3f}: 60 s)")
    parser.add_argument("--recordings", type=Path, default=None,
                        help="folder of C3D recordings to compare with (searched recursively; "
                             "default: the project's tests/data)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from fesdiagram.studies.validation import run_validation

    result = run_validation(
        args.out,
        participants=args.participants,
        jobs=args.jobs,
        duration_scale=args.duration_scale,
        recordings=args.recordings,
        progress=not args.quiet,
    )
    failed = [r for r in result.rows if not r.passed]
    print(f"validate: {len(result.rows) - len(failed)} of {len(result.rows)} checks pass "
          f"({len(result.walks)} simulated walks, {len(result.recordings)} recordings); "
          f"report: {args.out / 'validation.md'}")
    for row in failed:
        print(f"FAIL {row.metric} [{row.group}]: {row.walker:.2f} {row.unit}, band {row.band}",
              file=sys.stderr)
    for line in result.failed_runs:
        print(f"FAILED RUN {line}", file=sys.stderr)
    return 0 if result.passed else 1
