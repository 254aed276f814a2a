"""The fault campaign: every fault of a lab injected into a real-time run against sim-lab, and
what the system did about each.

:func:`run_campaign` starts ``fesdiagram sim-lab`` (its console is the treadmill operator's and
the fault injector's: ``fesdiagram/lab/sim_lab_faults.py``), calibrates the ground on it
(``calibrate ground``'s procedure, the operator setting 0 and 10 deg at its prompts), sets the
walker walking (``walk sync``) and records once per fault, as ``fesdiagram run --hardware``
does (``fesdiagram/lab/recording.py``): pre-flight, the real driver on the fake RehaMove3, the
real LSL client. 1.5 s after the run starts (the gait phase synchronised, every controller
under way) the fault is typed into sim-lab's console;
the run ends as it must (a latched fault stops it, a held leg lets it go on), and its log is
judged (:class:`FaultOutcome`): the fault **caught** (its fault bit, or the device status, in
the log after the injection), stimulation **stopped within one control step** of the detection
(every channel 0 from the step after the first sample showing it; for a foot's invalid
clearance that leg's TA and GS while it lasts), the **log intact** (complete, every 10 ms step
from 0 to the stop, no chunk folder left: nothing to ``recover``), and the run's **exit code
and message** (``fault: <NAME> (...)`` and exit 1, or completed with the intervention said and
exit 0). A run with nothing injected comes first: no fault at all on the right set-up.

A recording the host stalled (sim-lab's ``stats``: a gap over 50 ms between its frames) that did
not end as expected is tried again, once: a stalled simulated lab is not the system under test.
"""

from __future__ import annotations

import math
import subprocess
import sys
import threading
import time
import uuid
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from fesdiagram.errors import UserInputError
from fesdiagram.lab.operator import Console
from systems.channels import CHANNELS, CONTROL_PERIOD_S
from systems.gait_codes import DeviceStatus, Fault

START_TIMEOUT_S = 60.0
"""Longest wait for a recording to start (its log folder to appear) [s]."""


@dataclass(frozen=True)
class CampaignFault:
    """One fault of the campaign: ``command``, typed into sim-lab's console into the run (""
    for none); the Fault bit that must catch it (``expect``, 0: none may act), the
    device status the backend must report for it (``device``), and whether it ends the run
    (``latched``; else the run completes with the intervention said)."""

    name: str
    command: str
    expect: int = 0
    device: int = 0
    latched: bool = True


def campaign_faults(slope_deg: float) -> tuple[CampaignFault, ...]:
    """The campaign's faults for a scenario at ``slope_deg`` (the belt moved one protocol step,
    5 deg, away from it)."""
    moved = slope_deg + (5.0 if slope_deg <= 0.0 else -5.0)
    return (
        CampaignFault("none", "", 0, latched=False),
        CampaignFault("slope", f"fault slope {moved:g}", int(Fault.GROUND_MISMATCH)),
        CampaignFault("swap left", "fault swap left", int(Fault.MARKER_SWAP)),
        CampaignFault("swap right", "fault swap right", int(Fault.MARKER_SWAP)),
        CampaignFault("swap sides", "fault swap sides", int(Fault.MARKER_SWAP)),
        CampaignFault("slip", "fault slip LHEEL 12", int(Fault.MARKER_SLIP)),
        CampaignFault("dropout", "fault dropout left 0.5", int(Fault.CLEARANCE_INVALID_LEFT),
                      latched=False),
        CampaignFault("pelvis", "fault dropout LASI 0.5",
                      int(Fault.CLEARANCE_INVALID_LEFT | Fault.CLEARANCE_INVALID_RIGHT),
                      latched=False),
        CampaignFault("stall", "fault stall 200", int(Fault.MARKERS_STALE)),
        CampaignFault("unplug", "fault unplug", int(Fault.STIMULATOR),
                      int(DeviceStatus.DISCONNECTED)),
        CampaignFault("ack-late", "fault ack-late 300", int(Fault.STIMULATOR),
                      int(DeviceStatus.NO_ACK)),
        CampaignFault("garble", "fault garble", int(Fault.STIMULATOR),
                      int(DeviceStatus.CORRUPT_REPLY)),
    )


@dataclass(frozen=True)
class CampaignRequest:
    """A campaign (the flags of ``fesdiagram fault-campaign``).

    scenario: the recordings' scenario (None: the protocol's ``ol_cl_1.2ms_level``);
    participant: replaces the scenario's; out: the logs' folder (one folder per fault, the
    session file of the ground calibration beside them); only: the faults to run (names of
    :func:`campaign_faults`; empty: all); run_s: each recording's length [s]; inject_s: when the
    fault is typed in after the run starts [s]; preflight_s: the pre-flight window [s].
    """

    scenario: Path | None = None
    participant: str | None = None
    out: Path = Path("fesdiagram-campaign")
    only: tuple[str, ...] = ()
    run_s: float = 5.0
    inject_s: float = 1.5
    preflight_s: float = 0.5


@dataclass(frozen=True)
class FaultOutcome:
    """What one fault's recording showed (module docstring). Times are run times [s] (NaN:
    none); ``stimulating``: a channel the fault stops was on in the half second before the
    detection (so stopping it was a real stop); ``faults``: the fault bits seen after the
    injection; ``message``: the run's end and the interventions it reported, as ``fesdiagram
    run`` prints them."""

    fault: CampaignFault
    injected_s: float
    detected_s: float
    caught: bool
    stopped_in_one_step: bool
    stimulating: bool
    log_intact: bool
    exit_code: int
    message: str
    faults: str
    log: Path | None
    problems: tuple[str, ...] = ()

    @property
    def delay_ms(self) -> float:
        """Injection to detection [ms]."""
        return (self.detected_s - self.injected_s) * 1e3

    @property
    def passed(self) -> bool:
        return not self.problems


@dataclass(frozen=True)
class CampaignResult:
    """Every fault's outcome, in the campaign's order."""

    outcomes: list[FaultOutcome] = field(default_factory=list)

    def figure(self) -> str:
        """The campaign in one line: injected / caught / stopped within one step / logs intact
        (the run with nothing injected is the control, not counted)."""
        faults = [o for o in self.outcomes if o.fault.command]
        caught = sum(o.caught for o in faults)
        stopped = sum(o.stopped_in_one_step for o in faults)
        intact = sum(o.log_intact for o in faults)
        return (f"faults injected {len(faults)} / caught {caught} / stimulation stopped within "
                f"one step {stopped} / logs intact {intact}")

    def table(self) -> list[str]:
        """One line per fault: detection delay, the fault named, the outcome."""
        lines = [f"{'fault':<11} {'command':<23} {'delay':>8}  {'stim on':<7}  "
                 f"{'caught by':<36} exit  outcome"]
        for o in self.outcomes:
            delay = f"{o.delay_ms:6.0f} ms" if math.isfinite(o.delay_ms) else "       -"
            outcome = "ok" if o.passed else "FAILED: " + "; ".join(o.problems)
            stim = ("yes" if o.stimulating else "no") if o.fault.command else "-"
            lines.append(f"{o.fault.name:<11} {o.fault.command or '-':<23} {delay}  {stim:<7}  "
                         f"{o.faults or '-':<36} {o.exit_code:>4}  {outcome}")
        return lines


# -------------------------------------------------------------------------- the simulated lab


class SimLabProcess:
    """A running ``fesdiagram sim-lab`` and its console (one answer line per command)."""

    def __init__(self, scenario: Path | None, participant: str | None, name: str) -> None:
        cmd = [sys.executable, "-m", "fesdiagram.cli", "sim-lab", "--lsl", name]
        cmd += [str(scenario)] if scenario else []
        cmd += ["--participant", participant] if participant else []
        self.proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=subprocess.DEVNULL, text=True, bufsize=1)
        self._lock = threading.Lock()
        first, second = self.proc.stdout.readline(), self.proc.stdout.readline()
        if not first.startswith("port: ") or not second.startswith("lsl: "):
            self.close()
            raise UserInputError(f"sim-lab did not start: {first.strip()!r}")
        self.port, self.name = first.split()[1], name

    def say(self, line: str) -> str:
        with self._lock:
            self.proc.stdin.write(line + "\n")
            self.proc.stdin.flush()
            answer = self.proc.stdout.readline().strip()
        if answer.startswith("ok fault clear; port: "):
            self.port = answer.split("port: ")[1].split()[0]  # the cable plugged back in
        return answer

    def stalled(self) -> bool:
        """sim-lab's own frames were late since the last call (a host too busy for it)."""
        words = self.say("stats").split()
        stats = {words[i]: float(words[i + 1]) for i in range(2, len(words) - 1, 2)}
        return stats.get("max_gap_ms", 0.0) > 50.0 or stats.get("late_gaps", 0.0) > 0

    def close(self) -> None:
        if self.proc.poll() is None:
            try:
                self.say("quit")
                self.proc.wait(10)
            except (OSError, ValueError, subprocess.TimeoutExpired):
                self.proc.kill()
        self.proc.wait(10)


def calibrate_on(lab: SimLabProcess, session: Path, participant: str | None,
                 console: Console) -> None:
    """The ground calibration on the simulated belt (planes at the protocol's slopes into
    ``session``), the operator setting the treadmill at its prompts; the belt left at 0 deg."""
    from fesdiagram.lab.ground_calibration import GroundRequest, record_ground

    if lab.say("shoes") != "ok shoes":
        raise UserInputError("sim-lab: 'shoes' refused")

    def operator(text: str) -> str:
        deg = text.split("Set the treadmill to ")[1].split(" deg")[0]
        lab.say(f"slope {deg}")
        time.sleep(0.3)  # the frames at the new slope reach the client
        return ""

    record_ground(GroundRequest((f"lsl:{lab.name}",), session, participant, pose_s=1.0),
                  Console(say=lambda _: None, note=lambda _: None, ask=operator))
    lab.say("slope 0")
    console.say(f"ground calibrated on sim-lab's belt: {session}")


# -------------------------------------------------------------------------- one fault


def _inject_when_started(lab: SimLabProcess, folder: Path, fault: CampaignFault,
                         delay_s: float, done: threading.Event, record: dict[str, Any]) -> None:
    """Wait for the recording to start (its chunk folder appears), then ``delay_s``, then type
    the fault in; the monotonic time of the injection into ``record``."""
    deadline = time.monotonic() + START_TIMEOUT_S
    while not done.is_set() and time.monotonic() < deadline:
        if any(folder.glob("*.partial")):
            break
        time.sleep(0.005)
    else:
        return
    if done.wait(delay_s) or not fault.command:
        return
    record["at"] = time.monotonic()
    record["answer"] = lab.say(fault.command)


def _held_channels(fault: CampaignFault) -> list[tuple[str, int]]:
    """The channels ``fault`` stops and the bit that holds each (0: all, to the end, a latched
    fault); for a leg's invalid clearance, that leg's TA and GS while its bit is set."""
    if fault.latched:
        return [(ch, 0) for ch in CHANNELS]
    out = []
    for leg, bit in (("left", Fault.CLEARANCE_INVALID_LEFT),
                     ("right", Fault.CLEARANCE_INVALID_RIGHT)):
        if fault.expect & bit:
            out += [(f"ta_{leg}", int(bit)), (f"gs_{leg}", int(bit))]
    return out


def judge(fault: CampaignFault, result: Any, injected_mono: float, folder: Path) -> FaultOutcome:
    """A recording's outcome against what ``fault`` must cause (module docstring).

    Long: the four criteria, each a few lines on the log's arrays.
    """
    from fesdiagram import logs

    run = result.run
    log = logs.load(run.log_path)
    t = log["t"]
    fault_bits = log.fault.astype(np.int64) & ~int(Fault.OPERATOR_STOP)
    device = np.asarray(log["device/status"]).astype(np.int64)
    injected = injected_mono - run.start_monotonic_s if math.isfinite(injected_mono) else math.nan
    after = t >= injected - CONTROL_PERIOD_S if math.isfinite(injected) else np.ones(len(t), bool)
    problems: list[str] = []
    seen = fault_bits[after] if fault.command else fault_bits
    names = "|".join(f.name for f in Fault if f and f != Fault.OPERATOR_STOP
                     and int(np.bitwise_or.reduce(seen, initial=0)) & f) or ""
    # caught: the expected evidence after the injection; the first sample showing it
    evidence = ((fault_bits & fault.expect) != 0) if fault.expect else np.zeros(len(t), bool)
    if fault.device:
        evidence |= device == fault.device
    evidence &= after
    caught = bool(evidence.any()) if fault.command else not fault_bits.any()
    detected = float(t[np.argmax(evidence)]) if evidence.any() else math.nan
    if not caught:
        problems.append("not caught" if fault.command else f"faults without one: {names}")
    # stopped: from the step after the detection, the channels the fault concerns at 0 (all
    # of them to the end for a latched fault; a held leg's while its bit lasts otherwise)
    stopped, stimulating = bool(evidence.any()) or not fault.command, False
    if evidence.any():
        k = int(np.argmax(evidence))
        after_k = np.arange(len(t)) > k
        for ch, bit in _held_channels(fault):
            held = after_k & (((fault_bits & bit) != 0) if bit else True)
            pw = np.asarray(log[f"{ch}/pulse_width_us"])
            stimulating |= bool(np.any(pw[max(0, k - 50):k + 1] > 0.0))
            if np.any(pw[held] != 0.0):
                stopped = False
                problems.append(f"{ch} not 0 within one step of the detection")
    # the log: complete, every step from 0 to the stop, no chunks left to recover
    steps = np.rint(t / CONTROL_PERIOD_S)
    intact = (bool(log["complete"]) and len(t) > 0 and steps[0] == 0
              and np.array_equal(steps, np.arange(len(t)))
              and bool(log.fault[-1] & int(Fault.OPERATOR_STOP))
              and not any(folder.glob("*.partial")))
    if not intact:
        problems.append("log not intact")
    # the exit code and the message
    message = "; ".join([f"end: {run.end_reason}", *run.interventions])
    wanted_exit = 1 if fault.latched else 0
    if result.exit_code != wanted_exit:
        problems.append(f"exit {result.exit_code}, wanted {wanted_exit}")
    for bit in Fault:
        if bit and fault.expect & bit and bit.name not in message:
            problems.append(f"the message does not name {bit.name}")
    return FaultOutcome(fault, injected, detected, caught, stopped, stimulating, intact,
                        result.exit_code, message, names, run.log_path, tuple(problems))


def _record_one(lab: SimLabProcess, request: CampaignRequest, base: Any, fault: CampaignFault,
                folder: Path) -> FaultOutcome:
    """One recording with ``fault`` injected into it, judged."""
    from fesdiagram.lab.recording import record

    done, injected = threading.Event(), {}
    injector = threading.Thread(target=_inject_when_started, name="fault_injector",
                                args=(lab, folder, fault, request.inject_s, done, injected),
                                daemon=True)
    injector.start()
    quiet = Console(say=lambda _: None, note=lambda _: None, ask=None)
    try:
        result = record(replace(base, port=lab.port, out=folder), quiet)
    finally:
        done.set()
        injector.join(5.0)
    return judge(fault, result, injected.get("at", math.nan), folder)


def run_campaign(request: CampaignRequest, console: Console,
                 on_outcome: Callable[[FaultOutcome], None] | None = None, *,
                 lab: SimLabProcess | None = None,
                 session: Path | None = None) -> CampaignResult:
    """Run the campaign (module docstring); ``on_outcome`` sees each fault's outcome as it
    comes. ``lab``: a running sim-lab of the scenario's participant to use (left running;
    None: one of the campaign's own), with ``session`` its calibrated ground (None: calibrated
    here). ``UserInputError`` for an unknown fault name or a lab that does not start."""
    from fesdiagram.lab.recording import RecordingRequest
    from fesdiagram.scenario.loading import load_scenario
    from fesdiagram.scenario.schema import protocol_files

    source = request.scenario or next(
        p for p in protocol_files() if p.stem == "ol_cl_1.2ms_level")
    out = Path(request.out)
    out.mkdir(parents=True, exist_ok=True)
    # every cycle stimulated, so that each fault has stimulation to stop (the file's own text
    # with the one field added: the scenario is loaded once, from that file, and not edited)
    scenario_path = out / f"campaign_{Path(source).name}"
    try:
        text = Path(source).read_text()
    except OSError as exc:
        raise UserInputError(f"{source}: cannot read the scenario: {exc}") from None
    scenario_path.write_text(text.rstrip() + "\ndelivery_probability: 1.0\n")
    scenario = load_scenario(scenario_path, participant=request.participant)
    faults = campaign_faults(scenario.slope_deg)
    unknown = sorted(set(request.only) - {f.name for f in faults})
    if unknown:
        raise UserInputError(f"--only: got {unknown}, allowed: {[f.name for f in faults]}")
    chosen = [f for f in faults if not request.only or f.name in request.only]
    own = lab is None
    if lab is None:
        lab = SimLabProcess(scenario_path, request.participant, "fesdiagram-campaign-"
                            + uuid.uuid4().hex[:8])
    outcomes: list[FaultOutcome] = []
    try:
        if session is None:
            session = out / "session.yaml"
            calibrate_on(lab, session, scenario.participant, console)
        for line in (f"slope {scenario.slope_deg:g}", f"speed {scenario.speed_m_s:g}",
                     "walk sync"):
            if not lab.say(line).startswith("ok"):
                raise UserInputError(f"sim-lab refused {line!r}")
        base = RecordingRequest(scenario=Path(scenario_path), port=lab.port,
                                markers=f"lsl:{lab.name}", participant=scenario.participant,
                                duration_s=request.run_s, session=session,
                                preflight_s=request.preflight_s)
        for i, fault in enumerate(chosen):
            for attempt in (1, 2):
                lab.stalled()  # reset sim-lab's stall counters
                outcome = _record_one(lab, request, base, fault, out / f"{i:02d}_"
                                      f"{fault.name.replace(' ', '_')}_{attempt}")
                lab.say("fault clear")
                if outcome.passed or not lab.stalled() or attempt == 2:
                    break
                console.note(f"{fault.name}: sim-lab stalled during the recording; once more")
                time.sleep(2.0)
            outcomes.append(outcome)
            if on_outcome is not None:
                on_outcome(outcome)
            time.sleep(0.5)  # the walker walks on clean frames again before the next
    finally:
        if own:
            lab.close()
    return CampaignResult(outcomes)
