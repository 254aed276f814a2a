"""``fesdiagram run SCENARIO --hardware --port DEV [--markers SPEC] [--out DIR]``: a live session.

Refuses to start without ``--hardware`` (exit 2): a real stimulator must never start by
accident. Prints a banner with the port, the marker stream, every channel's controller and
limits, and asks for confirmation (``--yes`` skips it, for scripts and tests).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

from fesdiagram.commands.hardware_confirm import require_hardware_port
from fesdiagram.errors import UserInputError

DEFAULT_OUT = Path("fesdiagram-out")


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "run",
        help="run a scenario in real time with live markers and a stimulator (hardware)",
        description=(
            "Run the scenario's condition diagram paced at real time: markers from a live "
            "stream (--markers lsl:NAME | vicon:HOST[/SUBJECT] | c3d:FILE played in real time), "
            "stimulation to a RehaMove3 on --port. Shows a live status line, writes the log "
            "incrementally (a chunk each second) to <out>/<scenario>_<date-time>.npz, and on "
            "the end, a latched fault, Ctrl-C or SIGTERM switches every channel off and stops "
            "the device. See docs/hardware.md, 'Running a session'."
        ),
    )
    parser.add_argument("scenario", nargs="?", help="scenario YAML file (default: built-in)")
    parser.add_argument(
        "--hardware", action="store_true", help="required: confirms that a real stimulator is meant"
    )
    parser.add_argument(
        "--port",
        help="the stimulator's serial port, e.g. /dev/ttyUSB0 "
        "(or the path printed by 'fesdiagram fake-stimulator')",
    )
    parser.add_argument(
        "--markers",
        help="marker stream: lsl:NAME, vicon:HOST[/SUBJECT] or "
        "c3d:FILE (default: the scenario's !LiveMarkers host)",
    )
    parser.add_argument(
        "--c3d-loop",
        action="store_true",
        help="with --markers c3d:FILE, start the recording again at its end",
    )
    parser.add_argument(
        "--out", type=Path, default=DEFAULT_OUT, help=f"output folder (default: ./{DEFAULT_OUT}/)"
    )
    parser.add_argument("--participant", help="participant name or YAML file")
    parser.add_argument(
        "--duration-s",
        type=float,
        default=None,
        help="run length [s] (default: the scenario's duration_s)",
    )
    parser.add_argument(
        "--on-fault",
        choices=("stop", "continue"),
        default="stop",
        help="at a latched supervisor fault: 'stop' the run (default) or "
        "'continue' logging at zero stimulation until Ctrl-C",
    )
    parser.add_argument(
        "--pacing",
        choices=("frames", "wall"),
        default="frames",
        help="'frames' (default): each control step starts when a marker frame arrives, so a "
        "frame reaches the stimulator within about a millisecond; 'wall': steps at fixed "
        "wall-clock times (Drake's real-time rate 1.0), a frame waits up to one period",
    )
    parser.add_argument(
        "--normal-priority",
        action="store_true",
        help="do not ask for real-time scheduling (by default the control thread asks for "
        "SCHED_FIFO; where the system refuses, the run goes on and says so)",
    )
    parser.add_argument(
        "--session",
        metavar="FILE",
        help="the participant's session file ('fesdiagram calibrate ground'): its belt plane "
        "for the scenario's slope is the clearance's ground (live markers)",
    )
    parser.add_argument(
        "--force-start",
        action="store_true",
        help="start even when a pre-flight check FAILs (the list is logged with the run)",
    )
    parser.add_argument(
        "--preflight-s",
        type=float,
        default=2.0,
        help="length of the pre-flight marker window [s] (default 2)",
    )
    parser.add_argument("--yes", action="store_true", help="start without asking for confirmation")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    code, _ = run_recording(args)
    return code


def run_recording(args: argparse.Namespace) -> tuple[int, Any]:
    """The command's work: ``(exit code, RealtimeResult)`` (``fesdiagram session`` runs each
    recording through it, with the same flags)."""
    require_hardware_port(
        args,
        "refusing to start: 'fesdiagram run' drives a real stimulator; pass --hardware "
        "--port DEV to confirm (use 'fesdiagram simulate' or 'fesdiagram replay' otherwise)",
    )
    from fesdiagram.builders.marker_sources import make_marker_client
    from fesdiagram.builders.stations.hardware import make_backend
    from fesdiagram.runs.realtime import banner, c3d_session, hardware_scenario, run_realtime
    from fesdiagram.scenario.schema import C3dStream

    # the flags build a hardware config beside the scenario (the file is not edited)
    scenario = hardware_scenario(
        args.scenario,
        port=args.port,
        markers=args.markers,
        participant=args.participant,
        c3d_loop=args.c3d_loop,
    )
    if args.session:  # the session's identified muscles ('identify --hardware'), if any
        from fesdiagram.lab.session_file import read_session, session_muscles
        from fesdiagram.scenario.schema import resolved_participant

        found = session_muscles(read_session(args.session), resolved_participant(scenario),
                                where=str(args.session))
        if found is not None:
            scenario.participant_overrides = found[0]
            print(f"muscles: u_thr/u_max from {args.session} (identified {found[1]})",
                  file=sys.stderr)
    duration = float(args.duration_s if args.duration_s is not None else scenario.duration_s)
    source = scenario.station.markers
    client = make_marker_client(source)
    geometry, static = (None, {})
    if isinstance(source, C3dStream):
        geometry, static = c3d_session(client)
    geometry, checks_text, ground_text = _preflight(args, scenario, geometry)
    static["run/preflight"] = checks_text
    static["run/ground_plane"] = ground_text
    print(banner(scenario, duration_s=duration, on_fault=args.on_fault), file=sys.stderr)
    if not args.yes:
        try:
            answer = input("Type 'start' to begin (anything else aborts): ")
        except EOFError:
            answer = ""
        if answer.strip().lower() != "start":
            raise UserInputError("not started (no confirmation; --yes skips the question)")
    stamp = time.strftime("%Y%m%d-%H%M%S")
    out = Path(args.out) / f"{scenario.name}_{stamp}.npz"
    result = run_realtime(
        scenario,
        out,
        client=client,
        backend=make_backend(scenario),
        geometry=geometry,
        on_fault=args.on_fault,
        duration_s=duration,
        static=static,
        pacing=args.pacing,
        realtime_priority=not args.normal_priority,
    )
    print(f"log:  {result.log_path}")
    print(f"scheduling: {result.scheduling}")
    print(f"end:  {result.end_reason}; device {result.device_status} {result.device_error}")
    timing = result.timing
    import numpy as np

    for key, what in (
        ("timing/frame_to_write_s", "frame-to-bytes"),
        ("timing/step_to_write_s", "step-to-bytes"),
    ):
        lat = timing[key]
        lat = lat[np.isfinite(lat)]
        if len(lat):
            p50, p99 = np.percentile(lat, [50, 99]) * 1e3
            print(f"{what} latency p50 {p50:.2f} ms, p99 {p99:.2f} ms")
    print(f"missed 10 ms deadlines: {result.missed_deadlines}")
    ok = result.end_reason in ("completed",) or result.end_reason.startswith("stopped")
    return (0 if ok else 1), result


def _preflight(
    args: argparse.Namespace, scenario: Any, geometry: Any
) -> tuple[Any, str, str]:
    """Run the pre-flight checks (``fesdiagram/lab/preflight.py``) and print the list;
    ``UserInputError`` on a FAIL without ``--force-start``. Returns the run's clearance
    geometry (the session's belt plane for live markers, when calibrated), the list, and which
    ground plane the clearance uses (both logged as static keys)."""
    from fesdiagram.builders.controller import participant_shoe
    from fesdiagram.builders.marker_sources import make_marker_client
    from fesdiagram.builders.stations.hardware import make_backend
    from fesdiagram.lab.preflight import PreflightLimits, report, run_preflight
    from fesdiagram.lab.session_file import ground_plane, read_session, session_shoes
    from fesdiagram.scenario.schema import C3dStream, resolved_participant
    from systems.ground_plane import GroundPlane
    from systems.markers import LEGS

    source = scenario.station.markers
    c3d = isinstance(source, C3dStream)
    session = read_session(args.session) if args.session else None
    calibrated = session_shoes(session, where=str(args.session)) if session else None
    if geometry is not None:
        shoes = {leg: geometry[leg][0] for leg in LEGS}
        shoe_text = "the recording's session calibration (c3d:)"
    elif calibrated is not None:
        shoes = calibrated
        shoe_text = f"{args.session}: {session['shoe']['mesh']}"
    else:
        person = resolved_participant(scenario)
        shoes = {leg: participant_shoe(person, leg) for leg in LEGS}
        shoe_text = shoes["right"].source
    try:
        limits = PreflightLimits(window_s=args.preflight_s)
    except ValueError as exc:
        raise UserInputError(f"--preflight-s: {exc}") from None
    client = make_marker_client(source)
    not_recorded: tuple[str, ...] = ()
    if c3d:  # markers the file never carries: named, not failed (no labelling can fix a file)
        import numpy as np

        from systems.markers import MARKER_LABELS

        seen = np.isfinite(client.recording.markers.reshape(-1, len(MARKER_LABELS), 3))
        not_recorded = tuple(
            m for m, s in zip(MARKER_LABELS, seen.all(axis=2).any(axis=0), strict=True) if not s
        )
    checks = run_preflight(
        client,
        make_backend(scenario),
        shoes=shoes,
        slope_deg=scenario.slope_deg,
        session=session,
        session_name=str(args.session),
        c3d=c3d,
        port=str(getattr(scenario.station.stimulator, "port", "")),
        limits=limits,
        not_recorded=not_recorded,
    )
    text = report(checks)
    print(text, file=sys.stderr)
    failed = [c.name for c in checks if not c.passed]
    if failed:
        if not args.force_start:
            raise UserInputError(
                f"pre-flight FAILED ({', '.join(failed)}): not started; fix them, or pass "
                "--force-start to start anyway"
            )
        print(f"starting despite FAILED checks ({', '.join(failed)}): --force-start",
              file=sys.stderr)
    if c3d:
        ground = "the recording's session calibration (c3d:)"
    elif session is not None and all(c.passed for c in checks if c.name == "ground plane"):
        plane = ground_plane(session, scenario.slope_deg, where=str(args.session))
        geometry = {leg: (shoes[leg], plane) for leg in LEGS}
        ground = (f"{args.session} at {scenario.slope_deg:+g} deg: point {plane.point.tolist()} "
                  f"m, normal {plane.normal.tolist()}")
    else:
        ground = f"uncalibrated: the ideal {scenario.slope_deg:+g} deg plane through the origin"
        if calibrated is not None:  # a calibrated shoe over the ideal plane (--force-start)
            geometry = {leg: (shoes[leg], GroundPlane.from_slope(scenario.slope_deg))
                        for leg in LEGS}
    return geometry, text, f"{ground}; shoe: {shoe_text}"
