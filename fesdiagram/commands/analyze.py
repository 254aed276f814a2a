"""``fesdiagram analyze DIR --out REPORT``: the paper's figures, tables and summary from logs."""

from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from fesdiagram.analysis.pipeline import AnalysisOptions


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "analyze",
        help="analyse a folder of run logs: figures, tables, summary.md, index.html",
        description=(
            "Read every .npz log under DIR (simulated, replayed or recorded), cut each leg into "
            "gait cycles, compute minimum toe clearance, swing variability, normalised TA "
            "profiles and delivered charge per controller, test every pair of conditions "
            "(OFF, FD, OL, CL) point by point with permutation tests, and write the paper's "
            "figures (PNG and SVG), tables (Markdown and CSV), summary.md and index.html into "
            "REPORT. Open REPORT/index.html in a browser (no server needed)."
        ),
    )
    p.add_argument("logs", metavar="DIR", help="folder with the run logs (searched recursively)")
    p.add_argument("--out", metavar="REPORT", required=True, help="report folder to write")
    p.add_argument("--permutations", type=int, default=10_000,
                   help="permutations per test (default 10000, the paper's)")
    p.add_argument("--seed", type=int, default=0, help="seed of the permutation tests (0)")
    p.add_argument("--test", choices=("unpaired", "paired"), default="unpaired",
                   help="test behind the figures' significance bars: unpaired over cycles "
                        "(default) or paired over participant means")
    p.add_argument("--statistic", choices=("welch_t", "mean_diff"), default="welch_t",
                   help="test statistic (default Welch t)")
    p.add_argument("--fwer", action="store_true",
                   help="bars show family-wise (max-statistic) significance, not pointwise")
    p.add_argument("--alpha", type=float, default=0.05, help="significance level (0.05)")
    p.add_argument("--events", choices=("detected", "true", "recording"), default="detected",
                   help="gait events that cut the cycles (default: the estimator's)")
    p.add_argument("--mtc-window", type=float, nargs=2, metavar=("START", "END"),
                   default=(0.2, 0.8),
                   help="mid-swing window for the MTC, fractions of swing (0.2 0.8)")
    p.add_argument("--include-incomplete", action="store_true",
                   help="also analyse logs of runs that did not finish (complete=False)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from fesdiagram.analysis.folder import analyze_folder

    report = analyze_folder(args.logs, args.out, options_of(args),
                            warn=lambda text: print(text, file=sys.stderr))
    for line in report.lines():
        print(line)
    return 0


def options_of(args: argparse.Namespace) -> AnalysisOptions:
    """The analysis options of the flags; ``UserInputError`` for a value out of range."""
    from fesdiagram.analysis.cycles import CycleOptions
    from fesdiagram.analysis.metrics import MetricOptions
    from fesdiagram.analysis.pipeline import AnalysisOptions
    from fesdiagram.errors import UserInputError

    try:
        return AnalysisOptions(
            cycles=CycleOptions(events=args.events),
            metrics=MetricOptions(mtc_window=tuple(args.mtc_window)),
            n_permutations=args.permutations,
            seed=args.seed,
            statistic=args.statistic,
            test=args.test,
            fwer=args.fwer,
            alpha=args.alpha,
            include_incomplete=args.include_incomplete,
        )
    except ValueError as exc:
        raise UserInputError(str(exc)) from exc
