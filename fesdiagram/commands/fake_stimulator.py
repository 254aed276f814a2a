"""``fesdiagram fake-stimulator``: serve a fake RehaMove3 on a pseudo-terminal until Ctrl-C.

Prints the device path (the only line on stdout, so scripts can read it), serves the ScienceMode
mid-level protocol with the 2 s watchdog and the requested faults, and on exit (Ctrl-C, SIGTERM
or ``--duration-s``) writes the command record as JSON.
"""

from __future__ import annotations

import argparse
import signal
import sys
import time
from pathlib import Path
from types import FrameType

from fesdiagram.errors import UserInputError

DEFAULT_RECORD = "fake_stimulator_record.json"


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``fake-stimulator`` subcommand."""
    parser = subparsers.add_parser(
        "fake-stimulator",
        help="serve a fake RehaMove3 stimulator on a pseudo-terminal (for tests without hardware)",
        description=(
            "Open a pseudo-terminal that behaves like a Hasomed RehaMove3 (ScienceMode mid "
            "level): it answers acks, pauses stimulation after 2 s without a keep-alive, "
            "records every command with its time and can inject faults. Point the hardware "
            "runner's stimulator port at the printed path. Stop with Ctrl-C; the command record "
            "is then written as JSON."
        ),
    )
    parser.add_argument(
        "--faults",
        nargs="+",
        action="extend",
        default=[],
        metavar="SPEC",
        help=(
            "faults to inject, each KIND[:key=value,...]; KIND is no_ack, error_ack, corrupt, "
            "slow_ack or disconnect; keys: after=N (from the N+1-th command), at=S (seconds "
            "after start), result=R (error_ack result code, default 2), delay=S (slow_ack "
            "delay, default 0.3), command=C (only answers to command number C). "
            "Example: --faults no_ack:after=50 disconnect:at=30"
        ),
    )
    parser.add_argument(
        "--record",
        type=Path,
        default=Path(DEFAULT_RECORD),
        help=f"where to write the command record on exit (default {DEFAULT_RECORD})",
    )
    parser.add_argument(
        "--watchdog-s",
        type=float,
        default=2.0,
        help="mid-level watchdog [s] (the RehaMove3's is 2.0)",
    )
    parser.add_argument(
        "--init-delay-s",
        type=float,
        default=0.08,
        help="delay of the Ml_init answer [s] (the device needs about 0.08)",
    )
    parser.add_argument(
        "--duration-s",
        type=float,
        default=None,
        help="stop by itself after this many seconds (default: serve until Ctrl-C)",
    )
    parser.set_defaults(func=run)


def _interrupt(signum: int, frame: FrameType | None) -> None:
    raise KeyboardInterrupt


def run(args: argparse.Namespace) -> int:
    """Serve until Ctrl-C / SIGTERM / --duration-s, then write the record."""
    from systems.hardware.fake_rehamove3 import FakeRehaMove3, FakeRehaMove3Params, parse_fault

    try:
        faults = tuple(parse_fault(spec) for spec in args.faults)
        params = FakeRehaMove3Params(
            watchdog_s=args.watchdog_s, init_ack_delay_s=args.init_delay_s, faults=faults
        )
    except ValueError as exc:
        raise UserInputError(str(exc)) from None
    if args.duration_s is not None and not args.duration_s > 0:
        raise UserInputError(f"--duration-s: got {args.duration_s}, must be > 0")
    record_dir = args.record.resolve().parent
    if not record_dir.is_dir():
        raise UserInputError(f"--record: folder {record_dir} does not exist")

    # Ctrl-C and SIGTERM both end the serving, also when the shell that started it in the
    # background left SIGINT ignored (a non-interactive shell's '&' does: Python then installs
    # no handler of its own, and the fake would serve on through every Ctrl-C)
    previous = {sig: signal.signal(sig, _interrupt) for sig in (signal.SIGINT, signal.SIGTERM)}
    fake = FakeRehaMove3(params)
    try:
        fake.start()
        print(fake.device_path, flush=True)
        kinds = ", ".join(args.faults) if args.faults else "none"
        print(
            f"fake RehaMove3 on {fake.device_path} (faults: {kinds}); Ctrl-C to stop",
            file=sys.stderr,
            flush=True,
        )
        deadline = None if args.duration_s is None else time.monotonic() + args.duration_s
        try:
            while deadline is None or time.monotonic() < deadline:
                time.sleep(0.05 if deadline is None else min(0.05, deadline - time.monotonic()))
                if fake.error is not None:
                    print(f"fake device thread failed: {fake.error!r}", file=sys.stderr)
                    break
        except KeyboardInterrupt:
            pass
    finally:
        fake.stop()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        if fake._core is not None:
            path = fake.write_record(args.record)
            n = len(fake.commands)
            print(f"wrote {n} commands to {path}", file=sys.stderr, flush=True)
    return 0 if fake.error is None else 1
