"""``fesdiagram replay C3D [SCENARIO] [--out DIR]``: a recorded walk through a controller.

``fesdiagram replay --example [SCENARIO]`` replays the real recording shipped with the package
(``fesdiagram/data/example/``, its provenance and licence beside it)."""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

DEFAULT_OUT = Path("fesdiagram-out")
EVENTS_FROM = {"annotations": "annotations", "force-plates": "force_plates"}
"""``--events-from`` choices and the ``!C3dReplay`` ``events`` value each sets."""

def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "replay",
        help="run a C3D recording through a controller and write its log",
        description=(
            "Replay a C3D walking recording through the scenario's controllers as fast as "
            "possible (default scenario: the built-in scenarios/default.yaml, FES OL left + CL "
            "right) and write <out>/<scenario>_<c3d>.npz: the log of a simulation with the "
            "truths NaN and the recording's own events and label map beside the detected ones. "
            "Clearance uses a session calibration made from the recording's markers (an "
            "approximation: public recordings have no shoe scan); legs with fewer than 3 shoe "
            "markers have no valid clearance and get no stimulation."
        ),
    )
    parser.add_argument("c3d", nargs="?", help="the C3D recording (or --example)")
    parser.add_argument("scenario", nargs="?", help="scenario YAML file (default: built-in)")
    parser.add_argument("--example", action="store_true",
                        help="replay the small real recording shipped with the package (a 3.4 s "
                        "Plug-in Gait overground walk with Vicon events, MIT licence; see "
                        "fesdiagram/data/example/PROVENANCE.md) instead of a C3D file")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT,
                        help=f"output folder (default: ./{DEFAULT_OUT}/)")
    parser.add_argument("--participant", help="participant name or YAML file (replaces the "
                        "scenario's participant: its u_thr/u_max set the stimulation range)")
    parser.add_argument("--shoe", choices=("session", "participant"), default="session",
                        help="clearance geometry: 'session' (default) calibrates the shoe and "
                        "floor from the recording; 'participant' uses the participant's shoe "
                        "scan and the scenario's slope plane")
    parser.add_argument("--events-from", choices=EVENTS_FROM, default=None,
                        help="where the recording's reference gait events come from: "
                        "'annotations' (its EVENT group; the default, or the scenario's "
                        "!C3dReplay events) or 'force-plates' (each plate's loading and "
                        "unloading through 20 N where one foot's heel, or toe, end is on it; the "
                        "report lists every plate contact and why it was used or not)")
    parser.add_argument("--events-csv", type=Path, metavar="FILE",
                        help="also write the detected vs recorded gait events, one row per "
                        "event (leg, event, recorded_s, detected_s, error_ms, status)")
    parser.set_defaults(func=run)


def recording_and_scenario(args: argparse.Namespace) -> tuple[Path, str | None]:
    """The C3D to replay and the scenario file (None: built-in) from the arguments: with
    ``--example`` the one positional argument, if any, is the scenario."""
    from fesdiagram.errors import UserInputError
    from fesdiagram.runs.replay import EXAMPLE_C3D

    if not args.example:
        if args.c3d is None:
            raise UserInputError("replay: give a C3D recording, or --example for the one "
                                 "shipped with the package")
        return Path(args.c3d), args.scenario
    if args.scenario is not None:
        raise UserInputError(
            f"replay --example: got a C3D file and a scenario ({args.c3d}, {args.scenario}); "
            "--example replays the packaged recording, give at most a scenario"
        )
    if args.c3d is not None and Path(args.c3d).suffix.lower() == ".c3d":
        raise UserInputError(
            f"replay --example: got the C3D file {args.c3d}; give either a C3D file or "
            "--example, not both"
        )
    return EXAMPLE_C3D, args.c3d


def run(args: argparse.Namespace) -> int:
    from fesdiagram.runs.replay import load_replay, run_replay

    c3d, scenario_path = recording_and_scenario(args)
    events = None if args.events_from is None else EVENTS_FROM[args.events_from]
    scenario, setup = load_replay(c3d, scenario_path, participant=args.participant,
                                  events=events)
    log_path = Path(args.out) / f"{setup.name_of(scenario)}.npz"
    result = run_replay(scenario, log_path, setup=setup, shoe=args.shoe,
                        events_csv=args.events_csv)
    for line in report_lines(result):
        print(line)
    if args.events_csv is not None:
        print(f"events: {args.events_csv}")
    return 0


def _ms(x: float) -> str:
    return f"{x * 1e3:+.0f}"


def report_lines(result: Any) -> list[str]:
    """The human-readable summary the command prints (also used by tests)."""
    from systems.gait_codes import Fault
    from systems.markers import MARKER_LABELS

    rec = result.recording
    lines = [f"log:  {result.log_path}"]
    lines.append(
        f"recording: {Path(rec.source).name}, {rec.rate_hz:g} Hz, {rec.duration_s:.2f} s, "
        f"walking {rec.progression.direction} ({rec.progression.method})"
    )
    lines.append("label map (layout <- recorded):")
    for label in MARKER_LABELS:
        entry = rec.label_map[label]
        raw = entry["raw"] or "-"
        note = f"  [{entry['kind']}] {entry['note']}" if entry["kind"] != "recorded" else ""
        lines.append(f"  {label:<6} <- {raw}{note}")

    lines += _event_source_lines(rec)
    calibration = result.calibration
    if calibration is not None:
        lines.append(
            "clearance geometry: session calibration from the recording (APPROXIMATION: the "
            "default shoe mesh under the session's own markers, no shoe scan; see docs/markers.md)"
        )
        for note in calibration.floor.notes:
            lines.append(f"  {note}")
    else:
        lines.append("clearance geometry: the participant's shoe and the scenario's slope plane")
    lines.append("clearance per leg:")
    for leg, report in result.legs.items():
        lines.append(f"  {leg}: {_clearance_text(leg, report, calibration)}")

    lines.append("gait events, detected vs recorded (error: + = detected late):")
    for leg, report in result.legs.items():
        for kind, match in (("heel strike", report.heel_strike), ("toe-off", report.toe_off)):
            if match.recorded == 0:
                lines.append(
                    f"  {leg} {kind}: none recorded; {match.detected} detected"
                )
                continue
            errors = ", ".join(f"{_ms(e)} ms" for e in match.errors_s) or "-"
            missed = (
                f"; not detected: {', '.join(f'{u:.2f} s' for u in match.unmatched_s)}"
                if match.unmatched_s else ""
            )
            mean = (
                f", mean |error| {match.mean_abs_error_s * 1e3:.0f} ms"
                if match.errors_s else ""
            )
            if match.extra_s:
                missed += f"; extra: {', '.join(f'{d:.2f} s' for d in match.extra_s)}"
            lines.append(
                f"  {leg} {kind}: {match.recorded} recorded, {match.detected} detected{mean} "
                f"({errors}){missed}"
            )
    lines.append(
        "  (the phase estimator starts at its first detected heel strike: a short recording "
        "loses up to one gait cycle before it)"
    )
    pulses = ", ".join(
        f"{ch} {pw:.0f}" for report in result.legs.values()
        for ch, pw in report.max_pulse_width_us.items()
    )
    lines.append(f"max pulse width sent [us]: {pulses}")
    if result.fault_flags:
        names = [f for f in Fault if f and result.fault_flags & f]
        text = " | ".join(f.name or "" for f in names)
        lines.append(f"supervisor interventions: {text} (docs/logs.md, 'Fault bits')")
    else:
        lines.append("supervisor interventions: none")
    lines.append(
        f"replayed {result.simulated_s:g} s in {result.wall_s:.2f} s "
        f"({result.realtime_factor:.0f}x real time)"
    )
    return lines


def _event_source_lines(rec: Any) -> list[str]:
    """Where the recording's reference events come from and, for force plates, every plate
    contact and what was made of it (the reader's notes)."""
    plates = [n for n in rec.notes if n.startswith(("events from", "force plate"))]
    if not plates:
        return ["reference events: the recording's annotations (its EVENT group)"]
    return ["reference events: " + plates[0]] + [f"  {n}" for n in plates[1:]]


def _clearance_text(leg: str, report: Any, calibration: Any) -> str:
    channels = " and ".join(report.max_pulse_width_us)
    if report.valid_fraction == 0.0:
        why = report.reason or "the shoe model does not fit the markers"
        return (
            f"INVALID throughout ({why}); the safety supervisor keeps {channels} at zero; "
            "the gait phase is still estimated"
        )
    parts = [f"valid in {report.valid_fraction:.0%} of samples"]
    if calibration is not None and calibration.shoes[leg] is not None:
        cal = calibration.shoes[leg]
        parts.append(
            f"session shoe from {', '.join(cal.markers_used)} (fit residual median "
            f"{float(_nanmedian(cal.residual_m)) * 1e3:.1f} mm)"
        )
    if report.minimum_swing_clearance_mm:
        mtc = ", ".join(f"{m:.1f}" for m in report.minimum_swing_clearance_mm)
        parts.append(f"minimum swing clearance {mtc} mm")
    if not math.isnan(report.foot_flat_clearance_mm):
        parts.append(f"foot-flat stance {report.foot_flat_clearance_mm:.1f} mm")
    return "; ".join(parts)


def _nanmedian(values: Any) -> float:
    import numpy as np

    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    return float(np.median(v)) if len(v) else math.nan
