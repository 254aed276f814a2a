"""``fesdiagram session``: one participant's protocol recordings on the hardware, one folder.

The flags of :func:`fesdiagram.lab.session.run_session` (the procedure: the protocol's
recordings in file or seeded random order, each recorded as ``fesdiagram run`` records it,
into one resumable folder with ``session.yaml``, analysed at the end).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from fesdiagram.commands.hardware_confirm import require_hardware_port

if TYPE_CHECKING:
    from fesdiagram.lab.session import SessionRequest


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "session",
        help="run one participant's protocol recordings on the hardware into one folder",
        description=(
            "Run the protocol's recordings for one participant on the hardware (as 'fesdiagram "
            "run' does each: pre-flight, real time, safe stop), in file order or a seeded "
            "random order, asking to set the treadmill's speed and slope before each (--yes: "
            "no questions). Logs go into --out with session.yaml (participant, calibrations, "
            "order, each recording's times, end, faults, notes). Run the same command again to "
            "resume after an abort. Ends with 'fesdiagram analyze' on the folder. See "
            "docs/hardware.md, 'Running a session'."
        ),
    )
    p.add_argument("--participant", required=True, help="participant name or YAML file")
    p.add_argument("--hardware", action="store_true",
                   help="required: confirms that a real stimulator is meant")
    p.add_argument("--port", help="the stimulator's serial port")
    p.add_argument("--markers", help="marker stream: lsl:NAME, vicon:HOST[/SUBJECT], c3d:FILE")
    p.add_argument("--c3d-loop", action="store_true", help="loop a c3d: stream")
    p.add_argument("--imu", metavar="lsl:NAME",
                   help="a foot-worn IMU on each shoe (as in 'fesdiagram run'); its mount on "
                        "each shoe is calibrated first (a static pose and a few steps) into "
                        "--session FILE unless the file has one (docs/imu.md)")
    p.add_argument("--recalibrate-imu", action="store_true",
                   help="with --imu: calibrate the IMU mount again")
    p.add_argument("--out", type=Path, required=True, help="the session folder")
    p.add_argument("--session", metavar="FILE",
                   help="the participant's calibration file (calibrate ground/shoe, identify "
                        "--hardware); its ground and shoe serve every recording")
    p.add_argument("--protocol", type=Path, default=None, metavar="DIR",
                   help="folder of the protocol's scenario files (default: the packaged 18)")
    p.add_argument("--only", action="append", metavar="NAME",
                   help="run only this recording (scenario name; repeatable)")
    p.add_argument("--order", choices=("file", "random"), default="file",
                   help="recording order: file (default) or random (seeded by --seed)")
    p.add_argument("--seed", type=int, default=0, help="seed of the random order (0)")
    p.add_argument("--duration-s", type=float, default=None,
                   help="length of each recording [s] (default: each scenario's)")
    p.add_argument("--on-fault", choices=("stop", "continue"), default="stop",
                   help="as in 'fesdiagram run'")
    p.add_argument("--force-start", action="store_true",
                   help="start each recording even when a pre-flight check FAILs")
    p.add_argument("--normal-priority", action="store_true",
                   help="as in 'fesdiagram run': do not ask for real-time scheduling")
    p.add_argument("--preflight-s", type=float, default=2.0,
                   help="pre-flight marker window [s] (2)")
    p.add_argument("--permutations", type=int, default=10_000,
                   help="permutations of the final analysis (10000, the paper's)")
    p.add_argument("--no-analyze", action="store_true", help="do not analyse at the end")
    p.add_argument("--yes", action="store_true",
                   help="no questions (scripts): start every recording at once")
    p.set_defaults(func=run)


def _ask(text: str) -> str | None:
    """The operator's answer; end of input or Ctrl-C at the question (a new line, then None)
    stops the session."""
    try:
        return input(text)
    except (EOFError, KeyboardInterrupt):
        print()
        return None


def request_of(args: argparse.Namespace) -> SessionRequest:
    """The session the flags ask for (``fesdiagram/lab/session.py``)."""
    from fesdiagram.lab.recording import RecordingRequest
    from fesdiagram.lab.session import SessionRequest

    recording = RecordingRequest(
        scenario=None, port=args.port, markers=args.markers, imu=args.imu,
        c3d_loop=args.c3d_loop,
        out=Path(args.out), participant=args.participant, duration_s=args.duration_s,
        on_fault=args.on_fault, pacing="frames",
        session=Path(args.session) if args.session else None, force_start=args.force_start,
        preflight_s=args.preflight_s, realtime_priority=not args.normal_priority,
    )
    return SessionRequest(
        participant=args.participant, recording=recording, out=Path(args.out),
        protocol=args.protocol, only=tuple(args.only or ()), order=args.order, seed=args.seed,
        analyze=not args.no_analyze, permutations=args.permutations,
        recalibrate_imu=args.recalibrate_imu,
    )


def run(args: argparse.Namespace) -> int:
    from fesdiagram.lab.operator import Console
    from fesdiagram.lab.session import run_session

    require_hardware_port(args, "refusing to start: 'fesdiagram session' drives a real "
                          "stimulator; pass --hardware --port DEV to confirm")
    return run_session(request_of(args), Console(ask=None if args.yes else _ask)).exit_code
