"""``fesdiagram view LOG [--out walk.html] [--fps F] [--start S] [--end S]``: a 3D replay of a
log as one self-contained HTML page (Drake's Meshcat, its static recording)."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(subparsers: argparse._SubParsersAction) -> None:
    from fesdiagram.view.recording import DEFAULT_FPS

    parser = subparsers.add_parser(
        "view",
        help="3D replay of a log as one HTML page (legs, shoes, markers, belt, clearance, "
        "muscles by pulse width, time slider)",
        description=(
            "Replay any log (simulated, replayed or hardware) in Drake's Meshcat and save it as "
            "one self-contained HTML file that opens offline in a browser: both legs as "
            "segments, the shoes from their mesh, the markers, the belt plane at its slope, the "
            "lowest sole point and its clearance, each muscle coloured by its pulse width, and "
            "Meshcat's animation controls (Open Controls > Animations: play, time slider). "
            "The page is about 2.6 MB plus about 2.3 kB per frame: --fps and --start/--end set "
            "its size (docs/view.md)."
        ),
    )
    parser.add_argument("log", type=Path, help="a .npz log")
    parser.add_argument("--out", type=Path,
                        help="HTML file (default: the log's name with .html)")
    parser.add_argument("--fps", type=float, default=DEFAULT_FPS,
                        help=f"frames per second of the replay (default {DEFAULT_FPS:g}; the log "
                        "has 100 samples per second)")
    parser.add_argument("--start", type=float, help="first time drawn [s] (default: the log's "
                        "start)")
    parser.add_argument("--end", type=float, help="last time drawn [s] (default: the log's end)")
    parser.add_argument("--play", action="store_true",
                        help="start playing when the page opens (default: paused at the start)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from fesdiagram.view.recording import write_walk_html

    out = args.out if args.out is not None else Path(args.log).with_suffix(".html")
    result = write_walk_html(
        args.log, out, fps=args.fps, start_s=args.start, end_s=args.end, play=args.play
    )
    print(f"view: {result.path}")
    print(
        f"{result.frames} frames at {args.fps:g} fps, {result.start_s:g}-{result.end_s:g} s, "
        f"{result.size_bytes / 1e6:.1f} MB; open it in a browser (offline), Open Controls > "
        "Animations to play"
    )
    for leg, share in result.shoe_drawn.items():
        if share < 1.0:
            print(
                f"note: {leg} shoe drawn in {100 * share:.0f} % of the frames (the others have "
                "fewer than 3 shoe markers: no shoe, lowest point or clearance there)"
            )
    return 0
