"""``fesdiagram identify PARTICIPANT [--muscle CH]``: the muscle identification, on the simulated
muscles, or with ``--hardware --port DEV`` on the real stimulator (readings from ``--force
lsl:NAME`` or typed by the operator; ``fesdiagram/lab/identification.py``)."""

from __future__ import annotations

import argparse
from pathlib import Path

from fesdiagram.commands.hardware_confirm import require_hardware_port


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "identify",
        help="run the paper's muscle identification (simulated, or --hardware)",
        description=(
            "Run the paper's per-muscle calibration: pulse width raised in 50 us steps at 25 Hz "
            "and 25 mA, 1 s bursts and 5 s rests. u_thr is the first step with measurable "
            "torque, u_max the step where the torque saturates (or the pulse-width limit, or, "
            "on the hardware, the participant's discomfort). Without --hardware: against the "
            "simulated muscles and dynamometer, printed next to the participant file's "
            "u_thr/u_max. With --hardware --port DEV: on the stimulator, the dynamometer read "
            "from --force lsl:NAME or typed in after each burst; type 'd' + Enter for "
            "discomfort, any other line during a burst or rest aborts at once; the result is "
            "written into --session with the date, every burst into a log, and a force-pulse "
            "width plot beside it. See docs/hardware.md, 'Muscle identification'."
        ),
    )
    parser.add_argument(
        "participant",
        metavar="PARTICIPANT",
        help="participant name (e.g. P01, from scenarios/participants/) or a participant YAML",
    )
    parser.add_argument(
        "--muscle",
        metavar="CH",
        action="append",
        help="channel to identify: ta_left, ta_right, gs_left or gs_right (repeatable; "
        "default: all four)",
    )
    parser.add_argument(
        "--max-us",
        type=float,
        default=600.0,
        help="highest pulse width tried, the discomfort limit (600 us)",
    )
    parser.add_argument(
        "--steps", action="store_true", help="also print the peak torque of every step"
    )
    hw = parser.add_argument_group("on the hardware")
    hw.add_argument("--hardware", action="store_true",
                    help="identify on the real stimulator (required with --port)")
    hw.add_argument("--port", help="the stimulator's serial port")
    hw.add_argument("--force", metavar="lsl:NAME",
                    help="read the dynamometer from this LSL stream (default: typed readings)")
    hw.add_argument("--session", metavar="FILE",
                    help="session file the result is written into (section 'muscles')")
    hw.add_argument("--out", type=Path, default=None,
                    help="folder of the burst log and the plot (default: beside --session, "
                         "else ./fesdiagram-out/)")
    hw.add_argument("--burst-s", type=float, default=None,
                    help="burst length [s] (default: the method's 1 s; shorten only for "
                         "rehearsals)")
    hw.add_argument("--rest-s", type=float, default=None,
                    help="rest after each burst [s] (default: the method's 5 s; shorten only "
                         "for rehearsals)")
    hw.add_argument("--current-ma", type=float, default=None,
                    help="current [mA] (default: the method's 25 mA)")
    hw.add_argument("--measurable", type=float, default=None,
                    help="smallest reading counted as a response (default: the protocol's "
                         "0.3 N*m)")
    hw.add_argument("--yes", action="store_true",
                    help="start each channel without asking (scripts)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.hardware or args.port or args.force:
        return run_hardware(args)
    from fesdiagram.errors import UserInputError
    from systems.channels import CHANNELS
    from systems.plant.identification import IdentificationProtocol, identify_muscle
    from systems.plant.participant import load_participant

    try:
        participant = load_participant(args.participant)
    except (FileNotFoundError, ValueError, RuntimeError) as exc:
        raise UserInputError(f"participant {args.participant!r}: {exc}") from None
    channels = tuple(args.muscle) if args.muscle else CHANNELS
    for ch in channels:
        if ch not in CHANNELS:
            raise UserInputError(f"--muscle: got {ch!r}, allowed channels are {CHANNELS}")
    try:
        protocol = IdentificationProtocol(max_pulse_width_us=args.max_us)
    except ValueError as exc:
        raise UserInputError(f"--max-us: {exc}") from None

    print(
        f"participant {participant.name}: 50-us steps at 25 Hz, {protocol.current_ma:g} mA, "
        f"1 s bursts, 5 s rests (simulated dynamometer)"
    )
    print(
        f"{'channel':<10} {'u_thr found':>11} {'file':>6} {'u_max found':>11} {'file':>6}  "
        "limited by"
    )
    ok = True
    for ch in channels:
        res = identify_muscle(participant, ch, protocol)
        m = participant.muscle(ch)
        print(
            f"{ch:<10} {_fmt(res.u_thr_us):>11} {m.u_thr_us:>6.0f} {_fmt(res.u_max_us):>11} "
            f"{m.u_max_us:>6.0f}  {res.limited_by}"
        )
        if args.steps:
            for pw, tq in zip(res.pulse_widths_us, res.peak_torques_nm, strict=True):
                print(f"    {pw:6.0f} us  {tq:7.2f} N*m")
        if res.u_thr_us is None or res.u_max_us is None:
            ok = False
        else:
            ok &= abs(res.u_thr_us - m.u_thr_us) <= protocol.step_us
            ok &= abs(res.u_max_us - m.u_max_us) <= protocol.step_us
    print("all within one step of the file" if ok else "some differ by more than one step")
    return 0


def run_hardware(args: argparse.Namespace) -> int:
    """``identify --hardware --port DEV``: the ladder on the stimulator
    (:func:`fesdiagram.lab.identification.identify_session`), its results printed."""
    from fesdiagram.errors import UserInputError
    from fesdiagram.lab.identification import (
        IdentificationRequest,
        StdinOperator,
        identify_session,
    )
    from systems.channels import CHANNELS
    from systems.plant.identification import IdentificationProtocol

    require_hardware_port(args, "refusing to stimulate: pass --hardware with --port DEV "
                          "(without them, identify runs on the simulated muscles)")
    given = {"burst_s": args.burst_s, "rest_s": args.rest_s, "current_ma": args.current_ma,
             "measurable_torque_nm": args.measurable}
    try:  # the protocol's defaults are the method's (IdentificationProtocol); flags replace
        protocol = IdentificationProtocol(max_pulse_width_us=args.max_us,
                                          **{k: v for k, v in given.items() if v is not None})
    except ValueError as exc:
        raise UserInputError(f"identification options: {exc}") from None
    request = IdentificationRequest(
        participant=args.participant,
        port=args.port,
        channels=tuple(args.muscle) if args.muscle else CHANNELS,
        protocol=protocol,
        force=args.force,
        session=Path(args.session) if args.session else None,
        out=args.out or (Path(args.session).parent if args.session else Path("fesdiagram-out")),
        ask_before_channel=not args.yes,
    )
    outcome = identify_session(request, StdinOperator(), lambda text: print(text, flush=True))
    print(f"log:  {outcome.log_path}")
    if outcome.aborted:
        print(f"identification ABORTED: {outcome.aborted}; stimulation stopped; nothing written "
              "to the session", flush=True)
        return outcome.exit_code
    print(f"plot: {outcome.plot_path}")
    print(f"{'channel':<10} {'u_thr':>6} {'u_max':>6}  limited by")
    for c, r in outcome.results.items():
        print(f"{c:<10} {_fmt(r.u_thr_us):>6} {_fmt(r.u_max_us):>6}  {r.limited_by}")
    if outcome.session_written:
        print(f"session: {args.session} (muscles, {outcome.identified_utc})")
    return outcome.exit_code


def _fmt(value: float | None) -> str:
    return "-" if value is None else f"{value:.0f}"
