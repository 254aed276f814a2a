"""``fesdiagram identify PARTICIPANT [--muscle CH]``: the muscle identification, in simulation."""

from __future__ import annotations

import argparse


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "identify",
        help="run the paper's muscle identification on a simulated participant",
        description=(
            "Run the paper's per-muscle calibration against the simulated muscles: pulse width "
            "raised in 50 us steps at 25 Hz and 25 mA, 1 s bursts and 5 s rests, ankle torque "
            "from a simulated dynamometer. u_thr is the first step with measurable torque, "
            "u_max the step where the torque saturates (or the pulse-width limit). Prints what "
            "was found next to the participant file's u_thr/u_max."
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
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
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

    def fmt(v: float | None) -> str:
        return "-" if v is None else f"{v:.0f}"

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
            f"{ch:<10} {fmt(res.u_thr_us):>11} {m.u_thr_us:>6.0f} {fmt(res.u_max_us):>11} "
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
