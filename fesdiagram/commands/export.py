"""``fesdiagram export LOG --c3d FILE``: a log as a C3D file (Mokka, Nexus, OpenSim)."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "export",
        help="export a log to C3D (markers, pulse widths, clearance, charge, gait events)",
        description=(
            "Write markers as C3D points (mm, labelled), pulse widths, clearance and charge as "
            "analog channels and gait events as Foot Strike / Foot Off (Left / Right)."
        ),
    )
    parser.add_argument("log", type=Path, help="a .npz log")
    parser.add_argument("--c3d", type=Path, required=True, help="C3D file to write")
    parser.add_argument("--events", choices=("detected", "true"), default="detected",
                        help="gait events: as detected by the controller (default) or the "
                        "simulator's true events")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from fesdiagram.logs.c3d_export import export_c3d

    print(export_c3d(args.log, args.c3d, events=args.events))
    return 0
