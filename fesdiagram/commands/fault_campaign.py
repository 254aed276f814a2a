"""``fesdiagram fault-campaign [SCENARIO] --out DIR``: every fault of a lab injected into a
real-time run against sim-lab, and what the system did about each (docs/hardware.md, "The fault
campaign")."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "fault-campaign",
        help="inject every fault of a lab into real-time runs against sim-lab; a table of "
             "what was caught and how fast",
        description=(
            "Start a simulated lab (fesdiagram sim-lab), calibrate its ground, and record one "
            "real-time run per fault as 'fesdiagram run --hardware' does (pre-flight, the real "
            "driver on the fake RehaMove3, the real LSL client), typing the fault into "
            "sim-lab's console 1.5 s into the run: the belt moved, toe and heel or the "
            "two shoes' labels exchanged, a marker slipped, a shoe or a pelvis marker hidden, the "
            "capture stalled, "
            "the stimulator unplugged, late or corrupt answers. Each run is judged: caught "
            "(its fault in the log), stimulation stopped within one control step, the log "
            "intact, the exit code and message. Prints the table and one line: faults "
            "injected / caught / stopped within one step / logs intact; exit 1 when any fault "
            "fails a criterion. See docs/hardware.md, 'The fault campaign'."
        ),
    )
    p.add_argument("scenario", nargs="?",
                   help="the recordings' scenario (default: scenarios/protocol/"
                        "ol_cl_1.2ms_level.yaml; every cycle is stimulated)")
    p.add_argument("--participant", default=None, help="participant name or file")
    p.add_argument("--out", type=Path, required=True,
                   help="folder for the runs' logs and the ground calibration")
    p.add_argument("--only", action="append", default=[], metavar="FAULT",
                   help="run only this fault (repeatable): none, slope, swap left, swap right, "
                        "swap sides, slip, dropout, pelvis, stall, unplug, ack-late, garble")
    p.add_argument("--run-s", type=float, default=5.0, help="each run's length [s] (5)")
    p.add_argument("--inject-s", type=float, default=1.5,
                   help="when the fault is typed in after the run starts [s] (1.5)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from fesdiagram.errors import UserInputError
    from fesdiagram.lab.fault_campaign import CampaignRequest, run_campaign
    from fesdiagram.lab.operator import Console

    if not (1.0 <= args.run_s <= 120.0):
        raise UserInputError(f"--run-s: got {args.run_s}, must be in [1, 120] s")
    if not (0.2 <= args.inject_s < args.run_s):
        raise UserInputError(f"--inject-s: got {args.inject_s}, must be in [0.2, --run-s) s")
    request = CampaignRequest(
        scenario=Path(args.scenario) if args.scenario else None, participant=args.participant,
        out=args.out, only=tuple(args.only), run_s=args.run_s, inject_s=args.inject_s,
    )
    console = Console()
    result = run_campaign(request, console,
                          on_outcome=lambda o: console.say(f"{o.fault.name}: {o.message}"))
    for line in result.table():
        print(line)
    print(result.figure())
    return 0 if all(o.passed for o in result.outcomes) else 1
