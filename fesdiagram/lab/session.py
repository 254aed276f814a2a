"""One participant's lab session: the protocol's recordings on the hardware, one folder.

:func:`run_session` is the procedure behind ``fesdiagram session``: the protocol's recordings
(``scenarios/protocol/``, 18) in file order or a seeded random order, the operator asked to set
the treadmill's speed and slope before each (no questions with ``--yes``), each recorded by
:func:`fesdiagram.lab.recording.record` (pre-flight, banner, the same clean-up), logged into one
folder with ``session.yaml``; resumable: the same request again runs what is not done yet; at
the end, the folder's analysis (``fesdiagram/analysis/folder.py``). It says when the folder
holds unrecovered chunks (a run cut short).

``OUT/session.yaml`` (:class:`LabSession`, written atomically after every change, so an abort
or a crash leaves it as it was at the last recording)::

    fesdiagram_lab_session: 1
    participant: P01
    participant_yaml: |-            # the participant file as used
      ...
    calibration:                    # the session file's sections ('fesdiagram calibrate ...',
      source: /abs/sessions/P01.yaml  #  'fesdiagram identify --hardware'), as they were
      ground: {...}
      shoe: {...}
      muscles: {...}
    order: file                     # or 'random (seed 3)'
    created_utc: '...'
    recordings:                     # in the order they are run
      - {name: off_0.7ms_decline5, scenario: /abs/.../off_0.7ms_decline5.yaml,
         speed_m_s: 0.7, slope_deg: -5.0, status: pending}
      - {name: ..., status: done, started_utc: ..., ended_utc: ..., log: off_...npz,
         end_reason: completed, faults: none, missed_deadlines: 0, notes: [...]}

``status``: ``pending``, ``running`` (started; a crash or a kill leaves it so, with its
chunks), ``done`` (the run completed or the operator stopped it), ``fault`` (ended on a fault),
``refused`` (a pre-flight check failed, or the start was not confirmed), ``failed`` (it never
started: a bad input such as a corrupt or cut-short C3D file, a stimulator that does not
initialise, no marker frame; or an error out of the run; the reason says which),
``error`` (the run ended on an error of its own), ``skipped``. Resuming runs every recording
that is not ``done`` or ``skipped``, in the stored order.
"""

from __future__ import annotations

import dataclasses
import datetime
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from fesdiagram.errors import UserInputError
from fesdiagram.lab.operator import Console
from fesdiagram.lab.recording import RecordingRequest, RecordingResult
from fesdiagram.yaml_reading import read_yaml_file

FORMAT_KEY = "fesdiagram_lab_session"
FORMAT_VERSION = 1
SESSION_YAML = "session.yaml"
FINISHED = ("done", "skipped")
"""Statuses a resumed session does not run again."""
ORDERS: tuple[str, ...] = ("file", "random")


def utc_now() -> str:
    return datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")


def recording_order(files: list[Path], order: str, seed: int) -> list[Path]:
    """``file``: the files as given (sorted protocol order); ``random``: a permutation drawn
    with ``numpy.random.default_rng(seed)`` (recorded, so the order is reproducible)."""
    if order == "file":
        return list(files)
    if order == "random":
        rng = np.random.default_rng(seed)
        return [files[i] for i in rng.permutation(len(files))]
    raise UserInputError(f"--order: got {order!r}, must be 'file' or 'random'")


# ------------------------------------------------------------------------------ the folder


@dataclass
class RecordingEntry:
    """One recording of a session and what became of it (``session.yaml``'s ``recordings``).

    Times are UTC (``utc_now``); ``log`` is relative to the folder; ``faults`` the latched Fault
    names (``A|B`` or ``none``); ``device`` the stimulator's status and last error; ``extra``
    keeps any key this version does not know (nothing read is lost on rewriting)."""

    name: str
    scenario: str
    speed_m_s: float
    slope_deg: float
    status: str = "pending"
    started_utc: str | None = None
    ended_utc: str | None = None
    log: str | None = None
    end_reason: str | None = None
    faults: str | None = None
    device: str | None = None
    missed_deadlines: int | None = None
    duration_s: float | None = None
    notes: list[str] = field(default_factory=list)
    extra: dict[str, Any] = field(default_factory=dict)

    def note(self, text: str) -> None:
        self.notes.append(f"{utc_now()}: {text}")

    def as_dict(self) -> dict[str, Any]:
        doc = {k: v for k, v in dataclasses.asdict(self).items()
               if k not in ("notes", "extra") and v is not None}
        if self.notes:
            doc["notes"] = list(self.notes)
        return {**doc, **self.extra}

    @classmethod
    def from_dict(cls, doc: dict[str, Any]) -> RecordingEntry:
        names = {f.name for f in dataclasses.fields(cls)} - {"extra"}
        known = {k: v for k, v in doc.items() if k in names}
        known["notes"] = list(known.get("notes") or [])
        return cls(**known, extra={k: v for k, v in doc.items() if k not in names})


@dataclass
class LabSession:
    """A session folder's ``session.yaml`` (module docstring)."""

    participant: str
    participant_yaml: str
    calibration: dict[str, Any] | None
    order: str
    created_utc: str
    recordings: list[RecordingEntry]
    notes: list[str] = field(default_factory=list)

    def to_run(self) -> list[RecordingEntry]:
        """The recordings a (resumed) session still has to run, in order."""
        return [r for r in self.recordings if r.status not in FINISHED]

    def as_dict(self) -> dict[str, Any]:
        return {
            FORMAT_KEY: FORMAT_VERSION,
            "participant": self.participant,
            "participant_yaml": self.participant_yaml,
            "calibration": self.calibration,
            "order": self.order,
            "created_utc": self.created_utc,
            "recordings": [r.as_dict() for r in self.recordings],
            "notes": list(self.notes),
        }

    @classmethod
    def from_dict(cls, doc: dict[str, Any], where: str) -> LabSession:
        try:
            return cls(
                participant=str(doc["participant"]),
                participant_yaml=str(doc.get("participant_yaml", "")),
                calibration=doc.get("calibration"),
                order=str(doc.get("order", "file")),
                created_utc=str(doc.get("created_utc", "")),
                recordings=[RecordingEntry.from_dict(r) for r in doc.get("recordings") or []],
                notes=list(doc.get("notes") or []),
            )
        except (KeyError, TypeError) as exc:
            raise UserInputError(f"{where}: not a session written by 'fesdiagram session' "
                                 f"({exc!r})") from None


def session_path(folder: Path) -> Path:
    return Path(folder) / SESSION_YAML


def read_lab_session(folder: Path) -> LabSession | None:
    """The folder's session.yaml, or None when the folder has none yet."""
    p = session_path(folder)
    if not p.is_file():
        return None
    doc = read_yaml_file(p)
    if not isinstance(doc, dict) or doc.get(FORMAT_KEY) != FORMAT_VERSION:
        raise UserInputError(f"{p}: {FORMAT_KEY}: must be {FORMAT_VERSION} (a folder written "
                             "by 'fesdiagram session')")
    return LabSession.from_dict(doc, str(p))


def write_lab_session(folder: Path, session: LabSession) -> Path:
    p = session_path(folder)
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_name(p.name + ".tmp")
    tmp.write_text(yaml.safe_dump(session.as_dict(), sort_keys=False, default_flow_style=None))
    os.replace(tmp, p)
    return p


def new_lab_session(*, participant: str, participant_yaml: str,
                    calibration: dict[str, Any] | None, calibration_source: str | None,
                    files: list[Path], order: str, seed: int,
                    scenarios: dict[Path, Any]) -> LabSession:
    """A fresh session with every recording ``pending``."""
    return LabSession(
        participant=participant,
        participant_yaml=participant_yaml,
        calibration=({"source": calibration_source, **(calibration or {})}
                     if calibration_source else None),
        order="file" if order == "file" else f"random (seed {seed})",
        created_utc=utc_now(),
        recordings=[
            RecordingEntry(scenarios[f].name, str(Path(f).resolve()),
                           float(scenarios[f].speed_m_s), float(scenarios[f].slope_deg))
            for f in recording_order(files, order, seed)
        ],
    )


# ------------------------------------------------------------------------------ the procedure


@dataclass(frozen=True)
class SessionRequest:
    """A session's inputs (the flags of ``fesdiagram session``).

    participant: the participant (name or file). recording: the settings every recording
    shares (port, markers, session file, duration, pre-flight; its ``scenario`` is replaced by
    each protocol file). out: the session folder. protocol: the folder of scenario files
    (None: the packaged 18). only: run only these recordings (scenario names). order: ``file``
    or ``random`` (seeded by ``seed``). analyze: analyse the folder at the end, with
    ``permutations`` permutations per test. recalibrate_imu: with a foot-worn IMU
    (``recording.imu``), calibrate its mount again even when the session file has one.
    """

    participant: str
    recording: RecordingRequest
    out: Path
    protocol: Path | None = None
    only: tuple[str, ...] = ()
    order: str = "file"
    seed: int = 0
    analyze: bool = True
    permutations: int = 10_000
    recalibrate_imu: bool = False


@dataclass(frozen=True)
class SessionResult:
    """How a session call ended: the exit code (0 all finished or stopped by the operator; 1 a
    recording ended on a fault or an error; 2 a recording was refused), the folder's session,
    and whether every recording is finished."""

    exit_code: int
    session: LabSession
    finished: bool


def run_session(request: SessionRequest, console: Console) -> SessionResult:
    """Run (or resume) the session of ``request`` (module docstring); ``console.ask`` None:
    no questions (``--yes``). ``UserInputError`` for a request that cannot start (an unknown
    recording, a folder of another participant)."""
    out = Path(request.out)
    files = _protocol(request)
    session = _open(request, files, out, console)
    _warn_chunks(out, console)
    if request.recording.imu is not None:
        _imu_mount(request, files[0], session, console)
    for rec in session.recordings:
        if rec.status == "running":  # started, never finished: a crash or a kill
            rec.status = "interrupted"
            rec.note("found interrupted on resume")
    write_lab_session(out, session)
    pending = session.to_run()
    total = len(session.recordings)
    code = 0
    for rec in pending:
        i = session.recordings.index(rec) + 1
        answer = _before(rec, i, total, session, out, console)
        if answer == "q":
            console.say(f"session stopped before {rec.name}; run the same command to resume")
            write_lab_session(out, session)
            return SessionResult(0, session, False)
        if answer == "s":
            rec.status = "skipped"
            write_lab_session(out, session)
            continue
        code = _record(request, rec, session, out, console)
        if code == 2:  # refused: fix it, then resume
            return SessionResult(code, session, False)
        if code:
            break
    _warn_chunks(out, console)
    if code or session.to_run():
        return SessionResult(code, session, False)
    console.say(f"session {out}: all {total} recordings finished")
    if not request.analyze:
        return SessionResult(0, session, True)
    return SessionResult(_analyze(out, request.permutations, console), session, True)


def _protocol(request: SessionRequest) -> list[Path]:
    """The protocol files of the request (``--only`` checked against their names)."""
    from fesdiagram.scenario.schema import PROTOCOL_DIR, protocol_files

    files = protocol_files(request.protocol or PROTOCOL_DIR)
    if request.only:
        by_name = {f.stem: f for f in files}
        unknown = [n for n in request.only if n not in by_name]
        if unknown:
            raise UserInputError(f"--only: got {unknown}, allowed recordings are "
                                 f"{', '.join(sorted(by_name))}")
        files = [f for f in files if f.stem in request.only]
    return files


def _open(request: SessionRequest, files: list[Path], out: Path, console: Console) -> LabSession:
    """The folder's session: a new one (every scenario loaded once to check it), or the one
    there to resume (the same participant's)."""
    from fesdiagram.lab.session_file import read_session
    from fesdiagram.scenario.loading import load_scenario
    from fesdiagram.scenario.participants import dump_participant, load_participant

    person = load_participant(request.participant, field="--participant")
    scenarios = {f: load_scenario(f, participant=request.participant) for f in files}
    calibration_file = request.recording.session
    calibration = read_session(calibration_file) if calibration_file else None
    session = read_lab_session(out)
    if session is None:
        session = new_lab_session(
            participant=request.participant, participant_yaml=dump_participant(person),
            calibration={k: v for k, v in (calibration or {}).items()
                         if k not in ("fesdiagram_session", "participant")},
            calibration_source=str(Path(calibration_file).resolve()) if calibration_file else None,
            files=files, order=request.order, seed=request.seed, scenarios=scenarios)
        write_lab_session(out, session)
        console.say(f"session {out}: {len(session.recordings)} recordings, order "
                    f"{session.order}")
        return session
    if session.participant != request.participant:
        raise UserInputError(
            f"{session_path(out)}: participant: got {session.participant!r} in the folder, "
            f"{request.participant!r} asked; one folder holds one participant's session"
        )
    done = len(session.recordings) - len(session.to_run())
    console.say(f"session {out}: resuming, {done} of {len(session.recordings)} recordings done "
                f"(order {session.order})")
    return session


def _imu_mount(request: SessionRequest, first: Path, session: LabSession,
               console: Console) -> None:
    """The foot-worn IMU's mount for the session's recordings: the session file's
    ``imu_mount``, or calibrated now into it (none yet, or ``recalibrate_imu``:
    ``fesdiagram/lab/session_imu.py``); noted in the folder's session."""
    from fesdiagram.lab.session_file import read_session, session_imu_mounts, session_shoes
    from fesdiagram.lab.session_imu import calibrate_session_imu
    from fesdiagram.runs.realtime.imu_start import start_imu
    from fesdiagram.scenario.loading import load_scenario
    from fesdiagram.scenario.marker_specs import parse_imu_spec
    from fesdiagram.scenario.schema import resolved_participant
    from systems.mocap.lsl_imu import LslImuClient
    from systems.shoe import participant_shoes

    file = request.recording.session
    if file is None:
        console.say("imu mount: the scenario's (no --session file to calibrate it into)")
        return
    doc = read_session(file)
    found = session_imu_mounts(doc, where=str(file))
    if found is not None and not request.recalibrate_imu:
        console.say(f"imu mount: {found[1]}")
        return
    source = parse_imu_spec(request.recording.imu)
    scenario = load_scenario(first, participant=request.participant, imu=source)
    assert scenario.imu is not None
    shoes = session_shoes(doc, where=str(file))
    if shoes is None:
        person = resolved_participant(scenario)
        shoes = participant_shoes(person.shoe_mesh, person.shoe_markers)
    positions = {leg: scenario.imu.sensor_mount(shoes[leg]).position_m for leg in shoes}
    client = LslImuClient(source.name, rate_hz=scenario.imu.rate_hz)
    start_imu(client)
    try:
        section = calibrate_session_imu(
            client, Path(file), source=f"lsl:{source.name}", positions=positions,
            rate_hz=scenario.imu.rate_hz, say=console.say, ask=console.ask,
            calibrated_utc=utc_now())
    finally:
        client.stop()
    session.notes.append(f"{utc_now()}: imu mount calibrated into {file} ({section['how']})")
    if session.calibration is not None:
        session.calibration["imu_mount"] = section


def _warn_chunks(folder: Path, console: Console) -> list[Path]:
    from fesdiagram import logs

    pending = logs.unrecovered_chunk_dirs(folder) if folder.is_dir() else []
    if pending:
        console.note(f"warning: {folder} holds {len(pending)} unrecovered chunk folder(s) "
                     f"(recordings cut short): {', '.join(p.name for p in pending)}; "
                     f"'fesdiagram recover {folder}' turns them into logs")
    return pending


def _before(rec: RecordingEntry, i: int, total: int, session: LabSession, out: Path,
            console: Console) -> str:
    """Ask the operator before a recording: ``""`` start, ``s`` skip, ``q`` stop the session;
    any other text is kept as a note and the question asked again. No questions: start."""
    where = (f"recording {i}/{total} {rec.name}: set the treadmill to "
             f"{rec.speed_m_s:g} m/s and {rec.slope_deg:+g} deg, the participant walking")
    if console.ask is None:
        console.say(f"{where} (--yes)")
        return ""
    while True:
        answer = console.ask(f"{where}; Enter = start, s = skip, q = stop the session, "
                             "other text = a note: ")
        answer = "q" if answer is None else answer.strip()
        if answer in ("", "s", "q"):
            return answer
        rec.note(answer)
        write_lab_session(out, session)


def _record(request: SessionRequest, rec: RecordingEntry, session: LabSession, out: Path,
            console: Console) -> int:
    """Record one entry (status and outcome kept in the folder); the session's exit code if
    it must stop here (2 refused, 1 a fault or an error), else 0."""
    from fesdiagram.lab.recording import RecordingRefused, record

    rec.status, rec.started_utc = "running", utc_now()
    write_lab_session(out, session)
    try:
        result = record(dataclasses.replace(request.recording, scenario=Path(rec.scenario)),
                        console.without_questions())
    except UserInputError as exc:
        status = "refused" if isinstance(exc, RecordingRefused) else "failed"
        rec.status, rec.ended_utc, rec.end_reason = status, utc_now(), str(exc)
        write_lab_session(out, session)
        console.note(f"recording {rec.name} {rec.status}: {exc}\nfix it, then run the same "
                     "command to resume")
        return 2
    except Exception as exc:
        # an error out of the run itself (a bug, a failed client): said in the folder, then
        # raised as it came (the run's own clean-up has stopped the stimulator)
        rec.status, rec.ended_utc = "failed", utc_now()
        rec.end_reason = f"error: {type(exc).__name__}: {exc}"
        write_lab_session(out, session)
        console.note(f"recording {rec.name} failed: {rec.end_reason}")
        raise
    _outcome(rec, result, out)
    write_lab_session(out, session)
    console.say(f"recording {rec.name}: {rec.status} ({rec.end_reason}, faults {rec.faults}, "
                f"missed deadlines {rec.missed_deadlines})")
    if rec.status == "done":
        return 0
    console.say("session stopped; run the same command to resume (this recording runs again)")
    return result.exit_code or 1


def _fault_names(flags: int) -> str:
    from systems.gait_codes import Fault

    names = [f.name for f in Fault if f and (int(f) & flags) and f.name]
    return "|".join(names) or "none"


def _outcome(rec: RecordingEntry, result: RecordingResult, out: Path) -> None:
    """A finished recording's outcome into its entry."""
    run = result.run
    reason = run.end_reason
    if reason == "completed":
        status = "done"
    elif reason.startswith("stopped"):
        status = "stopped"
    elif reason.startswith("fault"):
        status = "fault"
    else:
        status = "error"
    log = Path(run.log_path)
    rec.status, rec.ended_utc = status, utc_now()
    rec.log = str(log.relative_to(out)) if log.is_relative_to(out) else str(log)
    rec.end_reason, rec.faults = reason, _fault_names(int(run.fault_flags))
    rec.device = f"{run.device_status} {run.device_error}".strip()
    rec.missed_deadlines = int(run.missed_deadlines)
    rec.duration_s = round(float(run.simulated_s), 2)


def _analyze(out: Path, permutations: int, console: Console) -> int:
    """The folder's analysis into ``out/report``, as ``fesdiagram analyze`` writes it (exit
    code 2, said as that command says it, when it cannot be written)."""
    from fesdiagram.analysis.folder import analyze_folder
    from fesdiagram.analysis.pipeline import AnalysisOptions

    report = out / "report"
    console.say(f"analysing: fesdiagram analyze {out} --out {report}")
    try:
        options = AnalysisOptions(n_permutations=permutations)
        done = analyze_folder(out, report, options, warn=console.note)
    except (UserInputError, ValueError) as exc:
        console.note(f"fesdiagram analyze: error: {exc}")
        return 2
    for line in done.lines():
        console.say(line)
    return 0

