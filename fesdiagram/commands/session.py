"""``fesdiagram session``: one participant's protocol recordings on the hardware, one folder.

Runs the protocol's recordings (``scenarios/protocol/``, 18) in file order or a seeded random
order, asking the operator to set the treadmill's speed and slope before each (``--yes``: no
questions, for scripts), each through ``fesdiagram run`` (pre-flight, banner, the same
clean-up), logging into one folder with ``session.yaml`` (``fesdiagram/lab/session.py``);
resumable: the same command again runs what is not done yet; at the end, ``fesdiagram
analyze`` on the folder. It says when the folder holds unrecovered chunks (a run cut short).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from fesdiagram.commands.hardware_confirm import require_hardware_port
from fesdiagram.errors import UserInputError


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


def _ask(text: str) -> str:
    """The operator's answer; end of input or Ctrl-C at the question stops the session."""
    try:
        return input(text)
    except (EOFError, KeyboardInterrupt):
        print()
        return "q"


def _fault_names(flags: int) -> str:
    from systems.gait_codes import Fault

    names = [f.name for f in Fault if f and (int(f) & flags) and f.name]
    return "|".join(names) or "none"


def _run_args(args: argparse.Namespace, scenario: str) -> argparse.Namespace:
    """The flags of ``fesdiagram run`` for one recording."""
    return argparse.Namespace(
        scenario=scenario, hardware=True, port=args.port, markers=args.markers,
        c3d_loop=args.c3d_loop, out=args.out, participant=args.participant,
        duration_s=args.duration_s, on_fault=args.on_fault, pacing="frames",
        session=args.session, force_start=args.force_start, preflight_s=args.preflight_s,
        normal_priority=args.normal_priority, yes=True,
    )


def _warn_chunks(folder: Path) -> list[Path]:
    from fesdiagram import logs

    pending = logs.unrecovered_chunk_dirs(folder) if folder.is_dir() else []
    if pending:
        print(f"warning: {folder} holds {len(pending)} unrecovered chunk folder(s) (recordings "
              f"cut short): {', '.join(p.name for p in pending)}; 'fesdiagram recover {folder}' "
              "turns them into logs", file=sys.stderr, flush=True)
    return pending


def run(args: argparse.Namespace) -> int:
    from fesdiagram.commands.run import run_recording
    from fesdiagram.lab.session import (
        check_same_plan,
        new_lab_session,
        read_lab_session,
        to_run,
        utc_now,
        write_lab_session,
    )
    from fesdiagram.lab.session_file import read_session
    from fesdiagram.scenario.loading import load_scenario
    from fesdiagram.scenario.participants import dump_participant, load_participant
    from fesdiagram.studies.protocol import PROTOCOL_DIR, protocol_files

    require_hardware_port(args, "refusing to start: 'fesdiagram session' drives a real "
                          "stimulator; pass --hardware --port DEV to confirm")
    files = protocol_files(args.protocol or PROTOCOL_DIR)
    if args.only:
        by_name = {f.stem: f for f in files}
        unknown = [n for n in args.only if n not in by_name]
        if unknown:
            raise UserInputError(f"--only: got {unknown}, allowed recordings are "
                                 f"{', '.join(sorted(by_name))}")
        files = [f for f in files if f.stem in args.only]
    person = load_participant(args.participant)
    scenarios = {f: load_scenario(f, participant=args.participant) for f in files}
    calibration = read_session(args.session) if args.session else None
    out = Path(args.out)
    doc = read_lab_session(out)
    if doc is None:
        doc = new_lab_session(
            participant=args.participant, participant_yaml=dump_participant(person),
            calibration={k: v for k, v in (calibration or {}).items()
                         if k not in ("fesdiagram_session", "participant")},
            calibration_source=str(Path(args.session).resolve()) if args.session else None,
            files=files, order=args.order, seed=args.seed, scenarios=scenarios)
        write_lab_session(out, doc)
        print(f"session {out}: {len(doc['recordings'])} recordings, order {doc['order']}",
              flush=True)
    else:
        check_same_plan(doc, args.participant, out)
        done = len(doc["recordings"]) - len(to_run(doc))
        print(f"session {out}: resuming, {done} of {len(doc['recordings'])} recordings done "
              f"(order {doc['order']})", flush=True)
    _warn_chunks(out)
    for rec in doc["recordings"]:
        if rec.get("status") == "running":  # started, never finished: a crash or a kill
            rec["status"] = "interrupted"
            rec.setdefault("notes", []).append(f"{utc_now()}: found interrupted on resume")
    write_lab_session(out, doc)
    pending = to_run(doc)
    total = len(doc["recordings"])
    code = 0
    for rec in pending:
        i = doc["recordings"].index(rec) + 1
        where = (f"recording {i}/{total} {rec['name']}: set the treadmill to "
                 f"{rec['speed_m_s']:g} m/s and {rec['slope_deg']:+g} deg, the participant "
                 "walking")
        if args.yes:
            print(f"{where} (--yes)", flush=True)
        else:
            while True:
                answer = _ask(f"{where}; Enter = start, s = skip, q = stop the session, "
                              "other text = a note: ").strip()
                if answer in ("", "s", "q"):
                    break
                rec.setdefault("notes", []).append(f"{utc_now()}: {answer}")
                write_lab_session(out, doc)
            if answer == "q":
                print(f"session stopped before {rec['name']}; run the same command to resume",
                      flush=True)
                write_lab_session(out, doc)
                return 0
            if answer == "s":
                rec["status"] = "skipped"
                write_lab_session(out, doc)
                continue
        rec.update(status="running", started_utc=utc_now())
        write_lab_session(out, doc)
        try:
            rc, result = run_recording(_run_args(args, rec["scenario"]))
        except UserInputError as exc:
            rec.update(status="refused", ended_utc=utc_now(), end_reason=str(exc))
            write_lab_session(out, doc)
            print(f"recording {rec['name']} refused: {exc}\nfix it, then run the same command "
                  "to resume", file=sys.stderr, flush=True)
            return 2
        rec.update(_outcome(result, out))
        write_lab_session(out, doc)
        print(f"recording {rec['name']}: {rec['status']} ({rec['end_reason']}, faults "
              f"{rec['faults']}, missed deadlines {rec['missed_deadlines']})", flush=True)
        if rec["status"] != "done":
            print("session stopped; run the same command to resume (this recording runs "
                  "again)", flush=True)
            code = rc or 1
            break
    _warn_chunks(out)
    if code or to_run(doc):
        return code
    print(f"session {out}: all {total} recordings finished", flush=True)
    if args.no_analyze:
        return 0
    return _analyze(out, args.permutations)


def _outcome(result: Any, out: Path) -> dict[str, Any]:
    from fesdiagram.lab.session import utc_now

    reason = result.end_reason
    if reason == "completed":
        status = "done"
    elif reason.startswith("stopped"):
        status = "stopped"
    elif reason.startswith("fault"):
        status = "fault"
    else:
        status = "error"
    log = Path(result.log_path)
    return {
        "status": status, "ended_utc": utc_now(),
        "log": str(log.relative_to(out)) if log.is_relative_to(out) else str(log),
        "end_reason": reason, "faults": _fault_names(int(result.fault_flags)),
        "device": f"{result.device_status} {result.device_error}".strip(),
        "missed_deadlines": int(result.missed_deadlines),
        "duration_s": round(float(result.simulated_s), 2),
    }


def _analyze(out: Path, permutations: int) -> int:
    from fesdiagram.cli import main

    report = out / "report"
    print(f"analysing: fesdiagram analyze {out} --out {report}", flush=True)
    try:
        return main(["analyze", str(out), "--out", str(report), "--permutations",
                     str(permutations)])
    except UserInputError as exc:
        print(f"analysis not written: {exc}", file=sys.stderr)
        return 2
