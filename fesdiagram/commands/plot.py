"""``fesdiagram plot LOG [--out FILE.png]``: the per-leg figure of one log."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "plot",
        help="plot a log: clearance, phase, pulse widths, charge per leg",
        description="Draw the stacked per-leg time series of a log (swing shaded).",
    )
    parser.add_argument("log", type=Path, help="a .npz log")
    parser.add_argument("--out", type=Path, help="PNG file (default: the log's name with .png)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from fesdiagram.logs.plot import plot_log

    print(plot_log(args.log, args.out))
    return 0
