"""``fesdiagram conditions DIR``: the protocol's four conditions side by side."""

from __future__ import annotations

import argparse


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "conditions",
        help="the protocol's four conditions side by side (MTC, swing SD, angles, charge)",
        description=(
            "Read every complete log under DIR (e.g. the output of fesdiagram protocol) and "
            "print, per walking speed and slope and per condition (FES OFF, FD, OL left leg, "
            "CL right leg; stimulated cycles), the mean minimum toe clearance, the within-swing "
            "SD of clearance, the mean swing hip, knee and ankle angles, the TA charge per "
            "cycle and the share of swings with a toe contact, from the walker's true "
            "clearance and events (docs/validation.md, 'Response to assistance')."
        ),
    )
    parser.add_argument("logs", metavar="DIR",
                        help="folder with the run logs (searched recursively)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from fesdiagram.analysis.condition_table import condition_rows, table_lines

    print("\n".join(table_lines(condition_rows(args.logs))))
    return 0
