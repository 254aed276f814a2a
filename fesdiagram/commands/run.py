"""``fesdiagram run SCENARIO --hardware --port DEV [--markers SPEC] [--out DIR]``: a live session.

Refuses to start without ``--hardware`` (exit 2): a real stimulator must never start by
accident. Prints a banner with the port, the marker stream, every channel's controller and
limits, and asks for confirmation (``--yes`` skips it, for scripts and tests).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from fesdiagram.commands.hardware_confirm import require_hardware_port

if TYPE_CHECKING:
    from fesdiagram.lab.recording import RecordingRequest
    from fesdiagram.runs.realtime import RealtimeResult

DEFAULT_OUT = Path("fesdiagram-out")


def register(subparsers: argparse._SubParsersAction) -> None:
    """Long: one ``add_argument`` per flag of the command, in the order ``--help`` lists them."""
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
        "--imu",
        metavar="lsl:NAME",
        help="a foot-worn IMU on each shoe, live over LSL (12 channels, docs/imu.md): the "
        "controller takes its clearance from it, the markers' logged beside as the reference; "
        "without a marker stream (no --markers, no !LiveMarkers station) the run goes on the "
        "IMUs alone, gait phase and clearance (docs/blocks/imu_gait_events.md); the run starts "
        "with a 2 s static pose (stand still)",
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


def request_of(args: argparse.Namespace) -> RecordingRequest:
    """The recording the flags ask for (``fesdiagram/lab/recording.py``)."""
    from fesdiagram.lab.recording import RecordingRequest

    return RecordingRequest(
        scenario=Path(args.scenario) if args.scenario else None,
        port=args.port,
        markers=args.markers,
        imu=args.imu,
        c3d_loop=args.c3d_loop,
        out=Path(args.out),
        participant=args.participant,
        duration_s=args.duration_s,
        on_fault=args.on_fault,
        pacing=args.pacing,
        session=Path(args.session) if args.session else None,
        force_start=args.force_start,
        preflight_s=args.preflight_s,
        realtime_priority=not args.normal_priority,
    )


def run(args: argparse.Namespace) -> int:
    from fesdiagram.lab.operator import Console, ask_stdin
    from fesdiagram.lab.recording import record

    require_hardware_port(
        args,
        "refusing to start: 'fesdiagram run' drives a real stimulator; pass --hardware "
        "--port DEV to confirm (use 'fesdiagram simulate' or 'fesdiagram replay' otherwise)",
    )
    result = record(request_of(args), Console(ask=None if args.yes else ask_stdin))
    print_result(result.run)
    return result.exit_code


def print_result(result: RealtimeResult) -> None:
    """The run's outcome on stdout: log, scheduling, end (with what a set-up check found), the
    supervisor's interventions that did not end it, latency percentiles, deadlines."""
    import numpy as np

    print(f"log:  {result.log_path}")
    print(f"scheduling: {result.scheduling}")
    print(f"end:  {result.end_reason}; device {result.device_status} {result.device_error}")
    for text in result.interventions:
        print(f"supervisor: {text}")
    for key, what in (
        ("timing/frame_to_write_s", "frame-to-bytes"),
        ("timing/step_to_write_s", "step-to-bytes"),
    ):
        lat = result.timing[key]
        lat = lat[np.isfinite(lat)]
        if len(lat):
            p50, p99 = np.percentile(lat, [50, 99]) * 1e3
            print(f"{what} latency p50 {p50:.2f} ms, p99 {p99:.2f} ms")
    print(f"missed 10 ms deadlines: {result.missed_deadlines}")
