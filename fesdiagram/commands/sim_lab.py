"""``fesdiagram sim-lab [SCENARIO]``: a simulated lab (treadmill, participant, dynamometer) to
rehearse a session against, with no person and no device.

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
        help="a simulated lab to rehearse against (treadmill, walker, dynamometer)",
        description=(
            "Serve a simulated lab: an LSL marker stream (--lsl, default "
            f"{DEFAULT_LSL}, 100 Hz) of what is on the treadmill belt, the shoes' IMUs on "
            "stream '<name>-imu' (12 channels, 100 Hz), and a fake RehaMove3 on "
            "a pseudo-terminal whose decoded stimulation drives the simulated participant's "
            "muscles. Prints 'port: <pty>' and 'lsl: <name>' first, then reads console "
            "commands on stdin: 'speed V', 'slope DEG', 'shoes' (unloaded shoes on the belt), "
            "'stand', 'walk' (the scenario's walker at the console's speed and slope, in real "
            "time; 'walk sync': restarted at every Ml_init), 'stats' (frames, stalls), "
            "'dyno CHANNEL' (that muscle on a dynamometer; torque on LSL stream "
            "'<name>-force'), 'fault ...' (what goes wrong in a lab: 'fault slope DEG', "
            "'fault swap left|right|sides', 'fault slip MARKER MM', 'fault dropout MARKER S', "
            "'fault stall MS', 'fault unplug', 'fault ack-late MS', 'fault garble', 'fault "
            "clear'), 'quit'. See docs/hardware.md, 'Rehearsing: fesdiagram sim-lab' and 'The "
            "fault campaign'."
        ),
    )
    p.add_argument("scenario", nargs="?",
                   help="scenario YAML: its participant, speed, slope and walker seed (default: "
                        "the built-in scenario)")
    p.add_argument("--participant", default=None,
                   help="participant name or file (default: the scenario's)")
    p.add_argument("--lsl", default=DEFAULT_LSL, metavar="NAME", help="LSL stream name")
    p.add_argument("--seed", type=int, default=0,
                   help="seed of the static poses' capture noise and the dynamometer's (0); "
                        "the walker's seed is the scenario's")
    p.set_defaults(func=run)


def _interrupt(signum: int, frame: FrameType | None) -> None:
    raise KeyboardInterrupt


def run(args: argparse.Namespace) -> int:
    from fesdiagram.lab.sim_lab import sim_lab_of_scenario
    from fesdiagram.lab.sim_lab_imu import imu_stream_name
    from fesdiagram.scenario.loading import load_scenario

    scenario = load_scenario(args.scenario, participant=args.participant)
    lab, fake = sim_lab_of_scenario(scenario, args.lsl, args.seed)
    previous = signal.signal(signal.SIGTERM, _interrupt)
    try:
        fake.start()
        lab.start()
        print(f"port: {fake.device_path}", flush=True)
        print(f"lsl: {args.lsl}", flush=True)
        print(f"sim-lab: scenario {scenario.name}, participant {scenario.participant}, walker "
              f"seed {lab.walker_spec.seed}, noise seed {args.seed}; treadmill "
              f"{lab.speed_m_s:g} m/s "
              f"{lab.slope_deg:+g} deg; shoes on the belt; IMUs on LSL stream "
              f"{imu_stream_name(args.lsl)}", file=sys.stderr, flush=True)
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
