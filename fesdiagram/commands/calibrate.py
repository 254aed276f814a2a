"""``fesdiagram calibrate ground|shoe``: the method's per-participant calibrations on the lab.

``fesdiagram calibrate ground --markers SPEC [--markers SPEC] --session FILE``: two static poses
of the unloaded shoes on the belt (0 deg, then ``--tilted-deg``), each from a marker source; the
belt plane at each pose, the tilt axis, the plane at every ``--slopes`` slope, written into the
session file's ``ground`` section. A refused pose writes nothing (exit 2).

``fesdiagram calibrate shoe SCAN --session FILE``: the marker balls found in a scan of the shoe
(or their centres from ``--centres CSV``), labelled by position, written as the scan's sidecar
and into the session file's ``shoe`` section; checked against a static pose (``--markers``).
"""

from __future__ import annotations

import argparse
from pathlib import Path


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "calibrate",
        help="per-participant calibration on the lab set-up: ground (belt planes), shoe (3D scan)",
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
    sh = sub.add_parser(
        "shoe",
        help="the shoe model from a 3D scan with its markers on",
        description=(
            "Find the marker balls (--marker-diameter-mm, default 14) in a 3D scan of the shoe "
            "with its markers on (STL, PLY or OBJ; trimesh), or take their centres from "
            "--centres CSV (rows: label,x,y,z in --units); label them MTP1, MTP5, PP2, HEEL by "
            "position (confirm, or name them with --labels); write the scan's marker sidecar "
            "(SCAN.markers.yaml) and the shoe into the session file. With --markers SPEC the "
            "scan is checked against a static pose of the live markers: the rigid-fit residual "
            "is printed and a residual above 5 mm (the clearance estimator's threshold) is "
            "refused, nothing written."
        ),
    )
    sh.add_argument("scan", help="the shoe scan (mesh file)")
    sh.add_argument("--session", required=True, metavar="FILE", help="the session YAML")
    sh.add_argument("--side", choices=("left", "right"), default="right",
                    help="which shoe was scanned (default right; the other is its mirror)")
    sh.add_argument("--units", choices=("mm", "cm", "m"), default="mm",
                    help="units of the scan and of --centres (default mm)")
    sh.add_argument("--marker-diameter-mm", type=float, default=14.0,
                    help="diameter of the marker balls [mm] (default 14)")
    sh.add_argument("--centres", metavar="CSV",
                    help="marker centres instead of the sphere search: label,x,y,z per row")
    sh.add_argument("--labels", metavar="L1,L2,...",
                    help="labels of the found balls in the printed order (#1, #2, ...), "
                         "instead of the labels by position")
    sh.add_argument("--markers", metavar="SPEC",
                    help="check against a static pose: lsl:NAME, vicon:HOST or c3d:FILE")
    sh.add_argument("--pose-s", type=float, default=2.0, help="live pose length [s] (2)")
    sh.add_argument("--yes", action="store_true", help="accept the labels without asking")
    sh.set_defaults(func=run_shoe)
    p.set_defaults(func=_no_what, parser=p)


def _no_what(args: argparse.Namespace) -> int:
    args.parser.print_help()
    return 2


def run_ground(args: argparse.Namespace) -> int:
    from fesdiagram.lab.ground_calibration import (
        PROTOCOL_SLOPES_DEG,
        GroundRequest,
        record_ground,
    )
    from fesdiagram.lab.operator import Console, ask_stdin

    request = GroundRequest(
        markers=tuple(args.markers),
        session=Path(args.session),
        participant=args.participant,
        tilted_deg=args.tilted_deg,
        slopes_deg=PROTOCOL_SLOPES_DEG if args.slopes is None else tuple(args.slopes),
        pose_s=args.pose_s,
    )
    outcome = record_ground(request, Console(ask=ask_stdin))
    print(f"session: {outcome.session} (ground written)")
    return 0


def run_shoe(args: argparse.Namespace) -> int:
    from fesdiagram.lab.operator import Console, ask_stdin
    from fesdiagram.lab.shoe_calibration import ShoeRequest, calibrate_shoe

    request = ShoeRequest(
        scan=Path(args.scan),
        session=Path(args.session),
        side=args.side,
        units=args.units,
        marker_diameter_mm=args.marker_diameter_mm,
        centres=Path(args.centres) if args.centres else None,
        labels=tuple(args.labels.split(",")) if args.labels else None,
        markers=args.markers,
        pose_s=args.pose_s,
    )
    outcome = calibrate_shoe(request, Console(ask=None if args.yes else ask_stdin))
    shoe = outcome.shoe
    print(f"shoe: {shoe.length_m * 1e3:.0f} mm long, {len(shoe.anterior_sole_points)} anterior "
          f"sole points; sidecar {outcome.sidecar}")
    print(f"session: {outcome.session} (shoe written)")
    return 0
