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
import sys
import time
from pathlib import Path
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


def _shoes(participant: str | None, session: str | None = None) -> tuple[dict[str, Any], str]:
    """The shoe models (the session's calibrated shoe, else the participant's scan, else the
    default shoe) and how to name them."""
    from fesdiagram.errors import UserInputError
    from fesdiagram.lab.session_file import read_session, session_shoes
    from systems.shoe import ShoeModel

    if session and Path(session).exists():
        doc = read_session(session)
        shoes = session_shoes(doc, where=session)
        if shoes is not None:
            return shoes, f"session shoe {doc['shoe']['mesh']}"

    if participant:
        from fesdiagram.scenario.participants import load_participant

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
    from fesdiagram.builders.marker_sources import describe, parse_marker_spec
    from fesdiagram.errors import UserInputError
    from fesdiagram.lab.ground_calibration import (
        PROTOCOL_SLOPES_DEG,
        StaticPose,
        calibrate_ground,
        report_lines,
    )
    from fesdiagram.lab.session_file import ground_section, write_section
    from fesdiagram.lab.static_pose import record_pose
    from fesdiagram.scenario.schema import C3dStream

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
    shoes, shoe_name = _shoes(args.participant, args.session)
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


def _read_centres(path: str, scale: float) -> dict[str, Any]:
    """``{label: centre [m]}`` from a CSV of ``label,x,y,z`` rows (a header row is allowed)."""
    import csv

    import numpy as np

    from fesdiagram.errors import UserInputError
    from systems.markers import FOOT_MARKERS

    p = Path(path)
    if not p.is_file():
        raise UserInputError(f"--centres: {p}: no such file")
    out: dict[str, Any] = {}
    with p.open(newline="") as fh:
        for row_no, row in enumerate(csv.reader(fh), start=1):
            if not row or row[0].strip().lower() == "label":
                continue
            label = row[0].strip().upper()
            if label not in FOOT_MARKERS or len(row) != 4:
                raise UserInputError(
                    f"{p}: row {row_no}: got {row!r}, must be label,x,y,z with a label in "
                    f"{FOOT_MARKERS}"
                )
            try:
                out[label] = np.array([float(x) for x in row[1:]]) * scale
            except ValueError:
                raise UserInputError(
                    f"{p}: row {row_no}: got {row!r}, x,y,z must be numbers"
                ) from None
    if len(out) < 3:
        raise UserInputError(f"{p}: got {len(out)} marker centres, need >= 3 of {FOOT_MARKERS}")
    return out


def run_shoe(args: argparse.Namespace) -> int:
    import numpy as np
    import trimesh
    import yaml

    from fesdiagram.builders.marker_sources import describe, parse_marker_spec
    from fesdiagram.errors import UserInputError
    from fesdiagram.lab.session_file import write_section
    from fesdiagram.lab.static_pose import record_pose
    from systems.markers import FOOT_MARKERS, foot_marker_indices
    from systems.shoe import ShoeModel
    from systems.shoe_scan import SphereSearch, find_marker_spheres, label_markers

    scale = {"mm": 1e-3, "cm": 1e-2, "m": 1.0}[args.units]
    scan_path = Path(args.scan)
    if not scan_path.is_file():
        raise UserInputError(f"{scan_path}: no such scan file")
    try:
        mesh = trimesh.load(scan_path, force="mesh")
    except Exception as exc:  # trimesh raises many types for unreadable files
        raise UserInputError(f"{scan_path}: not a mesh trimesh can read: {exc}") from None
    vertices = np.asarray(mesh.vertices, dtype=float) * scale
    if args.centres:
        centres = _read_centres(args.centres, scale)
        how = f"csv {args.centres}"
    else:
        try:
            search = SphereSearch(radius_m=args.marker_diameter_mm * 1e-3 / 2.0)
        except ValueError as exc:
            raise UserInputError(f"--marker-diameter-mm: {exc}") from None
        found = find_marker_spheres(vertices, np.asarray(mesh.vertex_normals), search)
        for k, (c, votes) in enumerate(found, start=1):
            print(f"ball #{k}: centre ({c[0] * 1e3:.1f}, {c[1] * 1e3:.1f}, {c[2] * 1e3:.1f}) mm, "
                  f"{votes} vertices")
        if args.labels:
            names = [x.strip().upper() for x in args.labels.split(",")]
            if len(names) != len(found) or not set(names) <= set(FOOT_MARKERS) or len(
                set(names)) != len(names):
                raise UserInputError(
                    f"--labels: got {args.labels!r} for {len(found)} balls; give one distinct "
                    f"label of {FOOT_MARKERS} per ball, in the printed order"
                )
            centres = {n: c for n, (c, _) in zip(names, found, strict=True)}
        elif len(found) == 4:
            centres = label_markers(np.array([c for c, _ in found]), vertices.mean(axis=0),
                                    args.side)
        else:
            raise UserInputError(
                f"{scan_path}: found {len(found)} marker balls of {args.marker_diameter_mm:g} mm, "
                "need 4 to label them by position (name them with --labels, or give --centres)"
            )
        how = f"spheres ({args.marker_diameter_mm:g} mm)"
    for label in FOOT_MARKERS:
        if label in centres:
            c = centres[label] * 1e3
            print(f"{label:<5} ({c[0]:.1f}, {c[1]:.1f}, {c[2]:.1f}) mm")
    if not (args.yes or args.labels or args.centres):
        try:
            answer = input("Are these labels right? [y/N] ")
        except EOFError:
            answer = ""
        if answer.strip().lower() not in ("y", "yes"):
            raise UserInputError("shoe calibration aborted: labels not confirmed (name them "
                                 "with --labels)")
    sidecar = {
        "units": "mm",
        "mesh_units": args.units,
        "frame": "scan",
        "side": args.side,
        "markers": {k: [round(float(x) * 1e3, 4) for x in v] for k, v in centres.items()},
    }
    out = scan_path.with_name(scan_path.name + ".markers.yaml")
    tmp = out.with_name(out.name + ".tmp")
    tmp.write_text("# marker centres found by 'fesdiagram calibrate shoe'\n"
                   + yaml.safe_dump(sidecar, sort_keys=False))
    try:
        try:
            shoe = ShoeModel.load(scan_path, tmp)
        except ValueError as exc:
            text = str(exc).replace(str(tmp), str(out))
            raise UserInputError(f"{scan_path}: shoe model: {text}") from None
        check = None
        if args.markers:
            source = parse_marker_spec(args.markers)
            frames = record_pose(source, args.pose_s)
            idx = list(foot_marker_indices(args.side))
            with np.errstate(all="ignore"):
                mean = np.nanmean(frames.reshape(len(frames), 10, 3)[:, idx, :], axis=0)
            try:
                residual = shoe.register(mean).residual_m
            except ValueError as exc:
                raise UserInputError(f"{describe(source)}: {args.side} shoe: {exc}") from None
            print(f"check against {describe(source)}: rigid-fit residual "
                  f"{residual * 1e3:.2f} mm (allowed <= 5 mm)")
            if residual > 0.005:
                raise UserInputError(
                    f"{describe(source)}: the scan's markers do not fit the live {args.side} "
                    f"shoe markers: rigid-fit residual {residual * 1e3:.1f} mm (allowed <= 5.0 "
                    "mm); check the labels, the side and the markers on the shoe; nothing written"
                )
            check = {"source": describe(source), "residual_mm": round(residual * 1e3, 4)}
        tmp.replace(out)
    finally:
        tmp.unlink(missing_ok=True)
    print(f"shoe: {shoe.length_m * 1e3:.0f} mm long, {len(shoe.anterior_sole_points)} anterior "
          f"sole points; sidecar {out}")
    path = write_section(args.session, "shoe", {
        "calibrated_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "mesh": str(scan_path.resolve()),
        "markers": str(out.resolve()),
        "side": args.side,
        "centres_from": how,
        "pose_check": check,
    })
    print(f"session: {path} (shoe written)")
    return 0
