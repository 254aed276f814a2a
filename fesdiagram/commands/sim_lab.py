"""``fesdiagram sim-lab``: a simulated lab (so far: the treadmill with the shoes) to rehearse
the calibrations against, with no person and no device.

Prints ``port: <pty>`` (a fake RehaMove3) and ``lsl: <name>`` (the marker stream) as its first
two lines, flushed, then takes treadmill-console commands on stdin, one answer line each
(``ok ...`` or ``error: ...``), until ``quit``, end of input, SIGINT or SIGTERM.
"""

from __future__ import annotations

import argparse
import signal
import sys
from types import FrameType

DEFAULT_LSL = "fesdiagram-sim-lab"


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "sim-lab",
        help="a simulated lab to rehearse against (so far: shoes on the treadmill)",
        description=(
            "Serve a simulated lab: an LSL marker stream (--lsl, default "
            f"{DEFAULT_LSL}, 100 Hz) of the participant's unloaded shoes lying on the "
            "treadmill belt, and a fake RehaMove3 on a pseudo-terminal. Prints 'port: <pty>' "
            "and 'lsl: <name>' first, then reads console commands on stdin: 'slope DEG', "
            "'speed V', 'shoes', 'quit' ('walk', 'stand' and 'dyno CHANNEL' are not built "
            "yet). See docs/hardware.md, 'Rehearsing: fesdiagram sim-lab'."
        ),
    )
    p.add_argument("--participant", default="P01", help="participant name or file (P01)")
    p.add_argument("--lsl", default=DEFAULT_LSL, metavar="NAME", help="LSL stream name")
    p.add_argument("--seed", type=int, default=0, help="seed of the capture noise (0)")
    p.set_defaults(func=run)


def _interrupt(signum: int, frame: FrameType | None) -> None:
    raise KeyboardInterrupt


def run(args: argparse.Namespace) -> int:
    from fesdiagram.controller import participant_shoe
    from fesdiagram.participants import load_participant
    from fesdiagram.sim_lab import SimLab, SimLabParams
    from systems.hardware.fake_rehamove3 import FakeRehaMove3, FakeRehaMove3Params
    from systems.markers import LEGS

    person = load_participant(args.participant)
    shoes = {leg: participant_shoe(person, leg) for leg in LEGS}
    lab = SimLab(shoes, args.lsl, SimLabParams(seed=args.seed))
    fake = FakeRehaMove3(FakeRehaMove3Params())
    previous = signal.signal(signal.SIGTERM, _interrupt)
    try:
        fake.start()
        lab.start()
        print(f"port: {fake.device_path}", flush=True)
        print(f"lsl: {args.lsl}", flush=True)
        print(f"sim-lab: participant {args.participant}, noise seed {args.seed}; shoes on the "
              "belt at 0 deg", file=sys.stderr, flush=True)
        try:
            for line in sys.stdin:
                answer, keep = lab.command(line)
                if answer:
                    print(answer, flush=True)
                if not keep:
                    break
        except KeyboardInterrupt:
            pass
    finally:
        lab.stop()
        fake.stop()
        signal.signal(signal.SIGTERM, previous)
    return 0
