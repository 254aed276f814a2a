"""``fesdiagram calibrate ground``: the method's per-participant ground calibration on the lab.

``fesdiagram calibrate ground --markers SPEC [--markers SPEC] --session FILE``: two static poses
of the unloaded shoes on the belt (0 deg, then ``--tilted-deg``), each from a marker source; the
belt plane at each pose, the tilt axis, the plane at every ``--slopes`` slope, written into the
session file's ``ground`` section. A refused pose writes nothing (exit 2).
"""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "calibrate",
        help="per-participant calibration on the lab set-up (ground)",
        description="Calibrate a participant on the real set-up; see docs/hardware.md, "
        "'Running a session'.",
    )
    sub = p.add_subparsers(dest="what", metavar="WHAT")
    g = sub.add_parser(
        "ground",
        help="belt planes from static poses of the unloaded shoes at 0 and 10 deg",
        description=(
            "Record two static poses of the unloaded shoes standing still on the belt, the "
            "treadmill at 0 deg and at --tilted-deg (10 deg, the paper's), each from a marker "
            "source: --markers given twice (the 0 deg pose, then the tilted one), or once for a "
            "live stream (lsl:NAME, vicon:HOST), prompting to set each angle in turn. Fits the "
            "belt plane of each pose from the shoe markers and the shoe model, the treadmill's "
            "tilt axis from the two planes, and the belt plane at each --slopes slope; prints "
            "the plane fit residuals and the angle between the poses, and writes the ground "
            "into the session file. Refuses (exit 2, nothing written) a pose in which a shoe "
            "marker is missing, the shoes moved, the markers do not fit the shoe, or the angle "
            "between the poses is not --tilted-deg within 0.5 deg."
        ),
    )
    g.add_argument("--markers", action="append", required=True, metavar="SPEC",
                   help="marker source of a pose: lsl:NAME, vicon:HOST[/SUBJECT] or c3d:FILE "
                        "(twice: 0 deg pose, then tilted pose)")
    g.add_argument("--session", required=True, metavar="FILE",
                   help="the participant's session YAML (created if missing)")
    g.add_argument("--participant", help="participant name or YAML file: its shoe scan is the "
                   "shoe model (default: the packaged default shoe)")
    g.add_argument("--tilted-deg", type=float, default=10.0,
                   help="treadmill angle of the second pose [deg] (default 10)")
    g.add_argument("--slopes", type=float, nargs="+", default=None, metavar="DEG",
                   help="slopes to write a belt plane for [deg] (default -5 0 5, the protocol's)")
    g.add_argument("--pose-s", type=float, default=2.0,
                   help="length of a live pose [s] (default 2; a C3D pose is the whole file)")
    g.set_defaults(func=run_ground)
    p.set_defaults(func=_no_what, parser=p)


def _no_what(args: argparse.Namespace) -> int:
    args.parser.print_help()
    return 2


def _shoes(participant: str | None) -> tuple[dict[str, Any], str]:
    """The shoe models (participant's scan, else the default shoe) and how to name them."""
    from fesdiagram.errors import UserInputError
    from systems.shoe import ShoeModel

    if participant:
        from fesdiagram.participants import load_participant

        person = load_participant(participant)
        if person.shoe_mesh:
            try:
                right = ShoeModel.load(person.shoe_mesh, person.shoe_markers)
            except ValueError as exc:
                raise UserInputError(f"participant {participant}: shoe: {exc}") from None
            shoes = {"right": right, "left": right.mirrored()}
            return shoes, f"{person.shoe_mesh} + {person.shoe_markers}"
    return {leg: ShoeModel.default(leg) for leg in ("left", "right")}, "default"


def _prompt(text: str) -> None:
    from fesdiagram.errors import UserInputError

    try:
        input(text)
    except EOFError:
        raise UserInputError("ground calibration aborted (no answer on stdin)") from None


def run_ground(args: argparse.Namespace) -> int:
    from fesdiagram.errors import UserInputError
    from fesdiagram.ground_calibration import (
        PROTOCOL_SLOPES_DEG,
        StaticPose,
        calibrate_ground,
        report_lines,
    )
    from fesdiagram.marker_sources import describe, parse_marker_spec
    from fesdiagram.scenario import C3dStream
    from fesdiagram.session_file import ground_section, write_section
    from fesdiagram.static_pose import record_pose

    if len(args.markers) > 2:
        raise UserInputError(f"--markers: got {len(args.markers)}, give one or two (one per pose)")
    sources = [parse_marker_spec(s) for s in args.markers]
    if len(sources) == 1:
        if isinstance(sources[0], C3dStream):
            raise UserInputError(
                "--markers: a c3d: file holds one pose; give --markers twice (the 0 deg pose, "
                "then the tilted pose)"
            )
        sources = [sources[0], sources[0]]
    shoes, shoe_name = _shoes(args.participant)
    slopes = PROTOCOL_SLOPES_DEG if args.slopes is None else tuple(args.slopes)
    for s in slopes:
        if not (-10.0 <= s <= 10.0):
            raise UserInputError(f"--slopes: got {s}, must be in [-10, 10] deg (a scenario's)")
    poses = []
    for source, angle in zip(sources, (0.0, float(args.tilted_deg)), strict=True):
        if not isinstance(source, C3dStream):
            _prompt(
                f"Set the treadmill to {angle:g} deg, unloaded shoes standing still on the belt; "
                "press Enter to record the pose: "
            )
        frames = record_pose(source, args.pose_s)
        print(f"pose {angle:+g} deg: {len(frames)} frames from {describe(source)}",
              file=sys.stderr)
        poses.append(StaticPose(frames, angle, describe(source)))
    cal = calibrate_ground(shoes, poses[0], poses[1], slopes_deg=slopes)
    for line in report_lines(cal):
        print(line)
    stamp = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    path = write_section(
        args.session,
        "ground",
        ground_section(cal, shoe=shoe_name, calibrated_utc=stamp),
        participant=args.participant,
    )
    print(f"session: {path} (ground written)")
    return 0
