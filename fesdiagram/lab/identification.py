"""``fesdiagram identify --hardware``: the method's muscle identification on the real stimulator.

Per channel (``docs/method.md``, "Per-participant calibration"): the pulse width is raised in
``step_us`` (50 us) steps at 25 Hz and ``current_ma`` (25 mA), each a ``burst_s`` (1 s) burst
followed by ``rest_s`` (5 s) of rest (:class:`~systems.plant.identification.IdentificationProtocol`,
the simulated identification's parameters; only bursts and rests may be shortened, for tests).
After each burst the dynamometer's peak reading is taken: from a force stream (``--force
lsl:NAME``: the peak over the burst and up to 0.3 s after it) or typed in by the operator.
``u_thr`` is the first step with a measurable reading, ``u_max`` the step at which the operator
reports discomfort (``d`` + Enter) or the reading saturates (the simulated identification's rule,
:func:`~systems.plant.identification.ladder_result`).

Safety: every command of a burst or a rest passes the safety supervisor's own rules
(:class:`~systems.safety_supervisor.SupervisorRules`, the compiled ``systems/safety_rules.py``
the supervisor block runs) with the scenario's ``supervisor`` limits (current, charge per pulse,
total charge per channel, pulse width up to the ladder's top): before a burst the rules are run
over it on a copy of their state, and a burst they would refuse ends the channel's ladder
before anything is sent; what is sent is what the rules let through. The rules' rise limit is
set out of the way (the method's bursts are steps; the ladder rises 50 us per burst). Any other
line typed during a burst or a rest aborts at once (every channel off, the device stopped); a
device fault, a fault of the rules and a force stream without a sample in a burst's window do
the same. Every burst and reading is recorded.

:func:`identify_session` is the whole procedure of the command (the participant, the force
stream, the stimulator opened and closed, the log and plot written, the session file's
``muscles`` section); :func:`identify_on_hardware` is the ladder on an opened backend.
"""

from __future__ import annotations

import dataclasses
import datetime
import math
import queue
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from systems.channels import CHANNELS, CONTROL_PERIOD_S, DEFAULT_FREQUENCY_HZ, NUM_CHANNELS
from systems.gait_codes import DeviceStatus, Fault
from systems.plant.identification import (
    PEAK_AFTER_BURST_S,
    IdentificationProtocol,
    IdentificationResult,
    ladder_result,
    ladder_widths,
)
from systems.safety_rules import CFG_MC_PER_US_MA
from systems.safety_supervisor import (
    DEVICE_MAX_PULSE_WIDTH_US,
    HEALTH_FIELDS,
    HEALTHY,
    SafetySupervisorConfig,
    SupervisorRules,
)

DISCOMFORT_KEY: str = "d"
"""The line the operator types when the participant reports discomfort."""
FREQUENCY_HZ: float = DEFAULT_FREQUENCY_HZ
"""Pulse frequency of the identification [Hz] (the method's 25 Hz; the backend's period)."""


class IdentificationAborted(RuntimeError):
    """The identification stopped before its end (a key, a device fault); stimulation is off."""


@dataclass
class BurstRecord:
    """One burst: its channel, pulse width [us], current [mA], start and end [s since the
    identification started], the reading (N*m or the typed unit; None: none given) and its
    source, and a note (``discomfort``, ``aborted``, ``device fault ...``)."""

    channel: str
    pulse_width_us: float
    current_ma: float
    start_s: float
    end_s: float
    reading: float | None = None
    source: str = ""
    note: str = ""


@dataclass
class IdentificationLog:
    """Everything the identification did, in order (written as YAML by the command)."""

    bursts: list[BurstRecord] = field(default_factory=list)
    events: list[str] = field(default_factory=list)

    def event(self, t_s: float, text: str) -> None:
        self.events.append(f"{t_s:9.3f} s  {text}")

    def as_dict(self) -> dict[str, Any]:
        return {"bursts": [asdict(b) for b in self.bursts], "events": list(self.events)}


class StdinOperator:
    """The operator at the keyboard: lines from ``stream`` (stdin), read by a thread so a key
    typed during a burst is seen within one 10 ms tick. ``prompt`` prints and waits for a line;
    ``key`` returns a line typed since the last call, or None."""

    def __init__(self, stream: Any = None, out: Any = None) -> None:
        self._stream = stream if stream is not None else sys.stdin
        self._out = out if out is not None else sys.stdout
        self._lines: queue.Queue[str | None] = queue.Queue()
        self._thread = threading.Thread(target=self._read, name="operator_keys", daemon=True)
        self._thread.start()

    def _read(self) -> None:
        for line in self._stream:
            self._lines.put(line.strip())
        self._lines.put(None)  # end of input

    def say(self, text: str) -> None:
        print(text, file=self._out, flush=True)

    def prompt(self, text: str) -> str:
        self.say(text)
        line = self._lines.get()
        if line is None:
            raise IdentificationAborted("end of operator input")
        return line

    def key(self) -> str | None:
        try:
            line = self._lines.get_nowait()
        except queue.Empty:
            return None
        return "" if line is None else line


class LslForce:
    """A force/torque LSL stream (first channel); :meth:`peak` is the largest sample *measured*
    in a window of ``time.monotonic()``.

    Each sample is placed at its capture time: its LSL timestamp (made local with the offset
    LSL measures between the sender's clock and this host's when the stream opens), as an age
    on LSL's clock subtracted from its arrival on the monotonic clock. A sample that arrives
    late (a loaded host, a network, a descheduled reader thread) still counts for the burst it
    was measured in, never for the next one: on a loaded host
    the last readings of one muscle's strongest burst arrived 80-130 ms late, after the next
    channel's first burst had begun, and were taken for that channel's threshold
    (``tests/lab/test_lab_rehearsal.py``)."""

    def __init__(self, name: str, *, resolve_timeout_s: float = 5.0) -> None:
        from systems.mocap.lsl_library import pylsl as lsl_module

        pylsl = lsl_module()  # liblsl's log kept off the terminal
        found = pylsl.resolve_byprop("name", name, 1, resolve_timeout_s)
        if not found:
            raise LookupError(f"no LSL stream named {name!r} found within {resolve_timeout_s} s")
        self.name = name
        self._local_clock = pylsl.local_clock
        self._inlet = pylsl.StreamInlet(found[0], max_buflen=30)
        self._inlet.open_stream(resolve_timeout_s)
        # the sender's clock minus this host's LSL clock (0 on one host; a network's offset)
        self._offset = float(self._inlet.time_correction(resolve_timeout_s))
        self._samples: list[tuple[float, float]] = []
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._pull, name="force_lsl", daemon=True)
        self._thread.start()

    def _pull(self) -> None:
        while not self._stop.is_set():
            sample, stamp = self._inlet.pull_sample(0.1)
            if sample is None:
                continue
            # a negative age (clock skew) counts as no delay
            age = max(0.0, self._local_clock() - (stamp + self._offset))
            with self._lock:
                self._samples.append((time.monotonic() - age, float(sample[0])))

    def peak(self, t0: float, t1: float) -> float | None:
        """Largest reading measured in ``[t0, t1]`` (monotonic s) and arrived by now; None when
        there is none."""
        with self._lock:
            values = [v for t, v in self._samples if t0 <= t <= t1]
            self._samples = [(t, v) for t, v in self._samples if t > t1 - 1.0]
        return max(values) if values else None

    def close(self) -> None:
        self._stop.set()
        self._thread.join(1.0)
        self._inlet.close_stream()


@dataclass(frozen=True)
class HardwareIdentification:
    """One identification run's settings: the protocol (ladder, bursts, rests, current,
    measurable reading, saturation), the supervisor's hard limits, the channels."""

    protocol: IdentificationProtocol = IdentificationProtocol()  # noqa: RUF009 (frozen)
    limits: SafetySupervisorConfig = field(default_factory=SafetySupervisorConfig)
    channels: tuple[str, ...] = CHANNELS

    def rules(self) -> SupervisorRules:
        """The supervisor's rules with these limits, a fresh state: the pulse width up to the
        limits' ``max_pulse_width_us`` (else the ladder's top, the discomfort limit), charge at
        :data:`FREQUENCY_HZ`, and no rise limit (the method's bursts are steps)."""
        params = self.limits.params(u_max_us=None, frequency_hz=FREQUENCY_HZ,
                                    period_s=CONTROL_PERIOD_S)
        top = self.limits.max_pulse_width_us
        params = dataclasses.replace(
            params,
            max_pulse_width_us=self.protocol.max_pulse_width_us if top is None else top,
            max_rise_us_per_step=DEVICE_MAX_PULSE_WIDTH_US,
        )
        return SupervisorRules(params)


def _command(channel: str | None, pw: float, ma: float) -> np.ndarray:
    """The stimulation vector (8: pulse widths then currents) of ``pw`` [us] at ``ma`` [mA]
    on ``channel`` and nothing on the others (None: all off)."""
    stim = np.zeros(2 * NUM_CHANNELS)
    if channel is not None:
        i = CHANNELS.index(channel)
        stim[i], stim[NUM_CHANNELS + i] = pw, ma
    return stim


def refusal(rules: SupervisorRules, channel: str, pw: float, ma: float, burst_s: float) -> str:
    """Why the rules would refuse a ``burst_s`` burst of ``pw`` [us] at ``ma`` [mA] on
    ``channel`` from their present state ('' = they let it through): the burst is run through
    them on a copy of their state, one step per control period."""
    trial = rules.copy()
    limits = rules.params
    i = CHANNELS.index(channel)
    steps = max(1, math.ceil(burst_s / CONTROL_PERIOD_S - 1e-9))
    per_step_mc = pw * ma * rules.config[CFG_MC_PER_US_MA]
    before_mc = float(trial.delivered_charge_mc()[i])
    for _ in range(steps):
        _, faults, _ = trial.step(_command(channel, pw, ma))
        if faults & Fault.PULSE_WIDTH_LIMIT:
            return f"pulse width {pw:g} us > {limits.max_pulse_width_us[i]:g} us"
        if faults & Fault.CURRENT_LIMIT:
            return f"current {ma:g} mA > {limits.max_current_ma[i]:g} mA"
        if faults & Fault.CHARGE_PER_PULSE_LIMIT:
            return (f"charge per pulse {pw * ma * 1e-3:g} uC > "
                    f"{limits.max_charge_per_pulse_uc[i]:g} uC")
        if faults & Fault.TOTAL_CHARGE_LIMIT:
            return (f"total charge {before_mc + steps * per_step_mc:.2f} mC > "
                    f"{limits.max_total_charge_mc[i]:g} mC")
        if faults:
            return f"fault {_names(faults)}"
    return ""


def _names(flags: int) -> str:
    """Fault flags as ``NAME|NAME``."""
    return "|".join(f.name or "" for f in Fault if f and flags & f)


class _Runner:
    """The bursts of one identification on an opened backend (see the module docstring)."""

    def __init__(self, backend: Any, settings: HardwareIdentification, *,
                 force: LslForce | None, operator: Any, log: IdentificationLog,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.backend, self.settings, self.force = backend, settings, force
        self.operator, self.log, self.clock = operator, log, clock
        self.rules = settings.rules()
        self.t0 = clock()

    def now(self) -> float:
        return self.clock() - self.t0

    def _apply(self, channel: str | None, pw: float) -> None:
        """One control period: the command through the rules, what they let through to the
        device; a fault of the rules or the device aborts (everything off)."""
        health = np.array(HEALTHY)
        health[HEALTH_FIELDS.index("device_fault")] = float(getattr(self.backend, "status", 0))
        sent, faults, _ = self.rules.step(
            _command(channel, pw, self.settings.protocol.current_ma), health
        )
        if faults:
            self.backend.apply(self.now(), [0.0] * NUM_CHANNELS, [0.0] * NUM_CHANNELS)
            raise IdentificationAborted(f"supervisor rules: {_names(faults)}; stimulation off")
        result = self.backend.apply(
            self.now(), sent[:NUM_CHANNELS].tolist(), sent[NUM_CHANNELS:].tolist()
        )
        if result.status != DeviceStatus.OK:
            error = getattr(self.backend, "last_error", "")
            raise IdentificationAborted(
                f"device fault: status {DeviceStatus(result.status).name} {error}".strip()
            )

    def _hold(self, channel: str | None, pw: float, seconds: float) -> str | None:
        """Send the command every 10 ms for ``seconds``; return a typed key at once (the
        channel is switched off first), or None."""
        end = self.clock() + seconds
        tick = self.clock()
        while self.clock() < end:
            key = self.operator.key()
            if key is not None:
                self._apply(None, 0.0)
                return key
            self._apply(channel, pw)
            tick += CONTROL_PERIOD_S
            time.sleep(max(0.0, tick - self.clock()))
        return None

    def _key(self, key: str, record: BurstRecord) -> str:
        """Handle a key typed during a burst or rest: discomfort ends the channel, anything
        else aborts the identification."""
        if key.lower() == DISCOMFORT_KEY:
            record.note = "discomfort"
            self.log.event(self.now(), f"{record.channel} {record.pulse_width_us:g} us: "
                                       "discomfort reported (channel off)")
            return "discomfort"
        record.note = "aborted"
        self.log.event(self.now(), f"aborted by the operator ({key!r}); stimulation off")
        raise IdentificationAborted(f"aborted by the operator (typed {key!r})")

    def _typed(self, record: BurstRecord) -> str | None:
        while True:
            text = self.operator.prompt(
                f"{record.channel} {record.pulse_width_us:g} us: dynamometer reading [N*m] "
                f"(a number; {DISCOMFORT_KEY} = discomfort; anything else aborts):")
            if not text:
                continue
            if text.lower() == DISCOMFORT_KEY:
                return self._key(text, record)
            try:
                record.reading = float(text)
            except ValueError:
                self._key(text, record)
            record.source = "typed"
            return None

    def channel(self, channel: str) -> IdentificationResult:
        p = self.settings.protocol
        widths, peaks = [], []
        after = min(PEAK_AFTER_BURST_S, p.rest_s)  # the force stream's window, within the rest
        for pw in ladder_widths(p):
            reason = refusal(self.rules, channel, pw, p.current_ma, p.burst_s)
            if reason:
                self.log.event(self.now(), f"{channel} {pw:g} us refused: supervisor limit "
                                           f"({reason})")
                return self._end(channel, widths, peaks, f"supervisor limit ({reason})")
            record = BurstRecord(channel, pw, p.current_ma, self.now(), self.now())
            self.log.bursts.append(record)
            start = self.clock()
            key = self._hold(channel, pw, p.burst_s)
            burst_end = self.clock()
            record.end_s = self.now()
            outcome = self._key(key, record) if key is not None else None
            if outcome is None:
                key = self._hold(None, 0.0, p.rest_s)
                if key is not None:
                    outcome = self._key(key, record)
            if self.force is not None:
                record.reading = self.force.peak(start, burst_end + after)
                record.source = f"lsl:{self.force.name}"
                if record.reading is None:  # a lost stream must not let the ladder climb
                    record.note = "no force reading"
                    self.log.event(self.now(), f"no sample from lsl:{self.force.name} during "
                                               f"the {pw:g} us burst; stimulation off")
                    raise IdentificationAborted(
                        f"force stream lsl:{self.force.name} lost: no reading during the "
                        f"{channel} {pw:g} us burst")
            elif outcome is None:
                outcome = self._typed(record)
            reading = record.reading if record.reading is not None else 0.0
            self.operator.say(f"  {channel} {pw:5.0f} us: reading {reading:7.2f}"
                              + (f"  ({record.note})" if record.note else ""))
            if outcome == "discomfort":
                u_thr = ladder_result(channel, widths + [pw], peaks + [reading], p, final=True)
                thr = u_thr.u_thr_us if u_thr is not None else None
                return IdentificationResult(channel, thr, pw if thr is not None else None,
                                            "discomfort", tuple(widths + [pw]),
                                            tuple(peaks + [reading]))
            widths.append(pw)
            peaks.append(reading)
            result = ladder_result(channel, widths, peaks, p, final=False)
            if result is not None:
                return result
        return self._end(channel, widths, peaks, "limit")

    def _end(self, channel: str, widths: list[float], peaks: list[float],
             reason: str) -> IdentificationResult:
        res = ladder_result(channel, widths, peaks, self.settings.protocol, final=True)
        assert res is not None
        if res.u_thr_us is None:
            return res
        return IdentificationResult(channel, res.u_thr_us, res.u_max_us, reason,
                                    res.pulse_widths_us, res.peak_torques_nm)


def identify_on_hardware(
    backend: Any,
    settings: HardwareIdentification,
    *,
    force: LslForce | None,
    operator: Any,
    log: IdentificationLog,
    before_channel: Callable[[str], None] | None = None,
) -> dict[str, IdentificationResult]:
    """Run the identification of every channel on an opened backend; the backend is stopped
    at the end, on an abort and on any error (every channel off, Ml_stop)."""
    runner = _Runner(backend, settings, force=force, operator=operator, log=log)
    results: dict[str, IdentificationResult] = {}
    try:
        for channel in settings.channels:
            if before_channel is not None:
                before_channel(channel)
            log.event(runner.now(), f"{channel}: ladder starts")
            results[channel] = res = runner.channel(channel)
            log.event(runner.now(), f"{channel}: u_thr {res.u_thr_us} us, u_max {res.u_max_us} "
                                    f"us ({res.limited_by})")
    finally:
        try:
            backend.apply(runner.now(), [0.0] * NUM_CHANNELS, [0.0] * NUM_CHANNELS)
        finally:
            backend.stop()
            log.event(runner.now(), "stimulation stopped")
    return results


def plot_identification(results: dict[str, IdentificationResult], path: Any, *,
                        unit: str = "N*m") -> None:
    """The force-pulse width plot: each channel's readings against pulse width, u_thr and
    u_max marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5))
    for channel, res in results.items():
        (line,) = ax.plot(res.pulse_widths_us, res.peak_torques_nm, "o-", label=channel)
        for u, marker in ((res.u_thr_us, "v"), (res.u_max_us, "^")):
            if u is not None and u in res.pulse_widths_us:
                i = res.pulse_widths_us.index(u)
                ax.plot([u], [res.peak_torques_nm[i]], marker, ms=11, color=line.get_color(),
                        mfc="none")
    ax.set_xlabel("pulse width [us]")
    ax.set_ylabel(f"peak reading [{unit}]")
    ax.set_title("muscle identification (v u_thr, ^ u_max)")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


# ------------------------------------------------------------------------------ the procedure


@dataclass(frozen=True)
class IdentificationRequest:
    """One identification on the hardware (the flags of ``identify --hardware``).

    participant: name or participant file. port: the stimulator's serial port. channels: the
    channels to identify, in order. protocol: the ladder (the method's, bursts and rests
    shortened only for rehearsals). force: ``lsl:NAME`` of the dynamometer's stream (None:
    typed readings). session: the session file the result goes into (section ``muscles``).
    out: the folder of the burst log and the plot. ask_before_channel: wait for the operator's
    Enter before each channel (False: ``--yes``). limits: the supervisor's limits.
    """

    participant: str
    port: str
    channels: tuple[str, ...] = CHANNELS
    protocol: IdentificationProtocol = IdentificationProtocol()  # noqa: RUF009 (frozen)
    force: str | None = None
    session: Path | None = None
    out: Path = Path("fesdiagram-out")
    ask_before_channel: bool = True
    limits: SafetySupervisorConfig = field(default_factory=SafetySupervisorConfig)


@dataclass(frozen=True)
class IdentificationOutcome:
    """What an identification produced: each channel's result, the burst log's file, the plot
    (None when aborted), the abort reason ('' when it ran to its end), when it ran, and whether
    the session file was written."""

    results: dict[str, IdentificationResult]
    log_path: Path
    plot_path: Path | None
    aborted: str
    identified_utc: str
    session_written: bool

    @property
    def exit_code(self) -> int:
        return 1 if self.aborted else 0


def identify_session(
    request: IdentificationRequest, operator: Any, say: Callable[[str], None]
) -> IdentificationOutcome:
    """The whole ``identify --hardware`` (module docstring): ``UserInputError`` for a request
    that cannot start (a participant, a channel, a force stream, a port); an abort (a key, a
    device fault, a lost force stream, Ctrl-C) ends with stimulation off, the log written and
    nothing written into the session file. ``say``: the procedure's report lines."""
    from fesdiagram.errors import UserInputError
    from fesdiagram.lab.session_file import write_section
    from fesdiagram.scenario.participants import load_participant
    from systems.hardware.rehamove3_backend import RehaMove3Backend, RehaMove3Error

    person = load_participant(request.participant, field="PARTICIPANT")
    for ch in request.channels:
        if ch not in CHANNELS:
            raise UserInputError(f"--muscle: got {ch!r}, allowed channels are {CHANNELS}")
    force = _force(request.force)
    protocol = request.protocol
    out = Path(request.out)
    out.mkdir(parents=True, exist_ok=True)
    stamp = time.strftime("%Y%m%d-%H%M%S")
    log_path = out / f"identify_{person.name}_{stamp}.yaml"
    say(f"identification on {request.port}: {', '.join(request.channels)}; "
        f"{protocol.step_us:g}-us steps from {protocol.start_us:g} to "
        f"{protocol.max_pulse_width_us:g} us at 25 Hz, {protocol.current_ma:g} mA, "
        f"{protocol.burst_s:g} s bursts, {protocol.rest_s:g} s rests; readings "
        f"{'from lsl:' + force.name if force else 'typed'}. During a burst: "
        "'d' + Enter = discomfort, any other line aborts.")

    def before(channel: str) -> None:
        if not request.ask_before_channel:
            return
        answer = operator.prompt(f"channel {channel}: electrodes on, the leg on the "
                                 "dynamometer; press Enter to start (anything else aborts):")
        if answer:
            raise IdentificationAborted(f"aborted before {channel} (typed {answer!r})")

    backend = RehaMove3Backend(request.port)
    try:
        backend.open()
    except RehaMove3Error as exc:
        raise UserInputError(f"--port: {exc}") from None
    settings = HardwareIdentification(protocol=protocol, limits=request.limits,
                                      channels=request.channels)
    log = IdentificationLog()
    started = time.monotonic()
    aborted = ""
    results: dict[str, IdentificationResult] = {}
    try:
        results = identify_on_hardware(backend, settings, force=force, operator=operator,
                                       log=log, before_channel=before)
    except (IdentificationAborted, KeyboardInterrupt) as exc:
        aborted = str(exc) or "Ctrl-C"
        log.event(time.monotonic() - started, f"ABORTED: {aborted}")
    finally:
        backend.close()
        if force is not None:
            force.close()
    when = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
    _write_log(log_path, request, person.name, force, protocol, aborted, results, log, when)
    if aborted:
        return IdentificationOutcome(results, log_path, None, aborted, when, False)
    plot_path = out / f"identify_{person.name}_{stamp}.png"
    plot_identification(results, plot_path)
    if request.session:
        section = {"identified_utc": when, "current_ma": protocol.current_ma,
                   "log": str(log_path.resolve()), **_results_doc(results)}
        write_section(request.session, "muscles", section, participant=person.name)
    return IdentificationOutcome(results, log_path, plot_path, "", when, bool(request.session))


def _force(spec: str | None) -> LslForce | None:
    """The dynamometer's stream of ``--force lsl:NAME`` (None: typed readings)."""
    from fesdiagram.errors import UserInputError

    if not spec:
        return None
    kind, _, name = spec.partition(":")
    if kind != "lsl" or not name:
        raise UserInputError(f"--force: got {spec!r}, must be lsl:NAME")
    try:
        return LslForce(name)
    except LookupError as exc:
        raise UserInputError(f"--force: {exc}") from None


def _results_doc(results: dict[str, IdentificationResult]) -> dict[str, Any]:
    return {c: {"u_thr_us": r.u_thr_us, "u_max_us": r.u_max_us, "limited_by": r.limited_by}
            for c, r in results.items()}


def _write_log(path: Path, request: IdentificationRequest, name: str, force: LslForce | None,
               protocol: IdentificationProtocol, aborted: str,
               results: dict[str, IdentificationResult], log: IdentificationLog,
               when: str) -> None:
    """The burst log (YAML): who, where, the protocol, the results and every burst and event."""
    import yaml

    doc = {
        "identified_utc": when, "participant": name, "port": request.port,
        "readings": f"lsl:{force.name}" if force else "typed",
        "protocol": {k: getattr(protocol, k) for k in (
            "step_us", "start_us", "burst_s", "rest_s", "current_ma", "max_pulse_width_us",
            "measurable_torque_nm", "saturation_fraction")},
        "aborted": aborted or None,
        "results": _results_doc(results),
        **log.as_dict(),
    }
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
