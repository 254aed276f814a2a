"""``fesdiagram identify --hardware``: the method's muscle identification on the real stimulator.

Per channel (paper-method.md, "Per-participant calibration"): the pulse width is raised in
``step_us`` (50 us) steps at 25 Hz and ``current_ma`` (25 mA), each a ``burst_s`` (1 s) burst
followed by ``rest_s`` (5 s) of rest (:class:`~systems.plant.identification.IdentificationProtocol`,
the simulated identification's parameters; only bursts and rests may be shortened, for tests).
After each burst the dynamometer's peak reading is taken: from a force stream (``--force
lsl:NAME``: the peak over the burst and up to 0.3 s after it) or typed in by the operator.
``u_thr`` is the first step with a measurable reading, ``u_max`` the step at which the operator
reports discomfort (``d`` + Enter) or the reading saturates (the simulated identification's rule,
:func:`~systems.plant.identification.ladder_result`).

Safety: any other line typed during a burst or a rest aborts at once (every channel off, the
device stopped); a device fault and a force stream without a sample in a burst's window do the
same; the supervisor's hard limits (current, charge per
pulse, total charge per channel: :class:`~systems.safety_supervisor.SafetySupervisorConfig`)
end a channel's ladder before a burst would exceed them. Every burst and reading is recorded.
"""

from __future__ import annotations

import queue
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any

from systems.channels import CHANNELS, CONTROL_PERIOD_S, DEFAULT_FREQUENCY_HZ, NUM_CHANNELS
from systems.gait_codes import DeviceStatus
from systems.plant.identification import (
    PEAK_AFTER_BURST_S,
    IdentificationProtocol,
    IdentificationResult,
    ladder_result,
    ladder_widths,
)
from systems.safety_supervisor import SafetySupervisorConfig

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
        import pylsl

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


def _limit_reason(pw: float, ma: float, delivered_mc: float, burst_s: float,
                  limits: SafetySupervisorConfig) -> str:
    """Which hard limit a burst at ``pw`` [us] and ``ma`` [mA] would exceed ('' = none)."""
    if ma > limits.max_current_ma:
        return f"current {ma:g} mA > {limits.max_current_ma:g} mA"
    per_pulse_uc = pw * ma * 1e-3
    if per_pulse_uc > limits.max_charge_per_pulse_uc:
        return f"charge per pulse {per_pulse_uc:g} uC > {limits.max_charge_per_pulse_uc:g} uC"
    burst_mc = per_pulse_uc * 1e-3 * FREQUENCY_HZ * burst_s
    if delivered_mc + burst_mc > limits.max_total_charge_mc:
        return (f"total charge {delivered_mc + burst_mc:.2f} mC > "
                f"{limits.max_total_charge_mc:g} mC")
    return ""


class _Runner:
    """The bursts of one identification on an opened backend (see the module docstring)."""

    def __init__(self, backend: Any, settings: HardwareIdentification, *,
                 force: LslForce | None, operator: Any, log: IdentificationLog,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.backend, self.settings, self.force = backend, settings, force
        self.operator, self.log, self.clock = operator, log, clock
        self.t0 = clock()

    def now(self) -> float:
        return self.clock() - self.t0

    def _apply(self, channel: str | None, pw: float) -> None:
        pws, mas = [0.0] * NUM_CHANNELS, [0.0] * NUM_CHANNELS
        if channel is not None:
            i = CHANNELS.index(channel)
            pws[i], mas[i] = pw, self.settings.protocol.current_ma
        result = self.backend.apply(self.now(), pws, mas)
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
        delivered_mc = 0.0
        after = min(PEAK_AFTER_BURST_S, p.rest_s)  # the force stream's window, within the rest
        for pw in ladder_widths(p):
            reason = _limit_reason(pw, p.current_ma, delivered_mc, p.burst_s,
                                   self.settings.limits)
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
            delivered_mc += pw * p.current_ma * 1e-6 * FREQUENCY_HZ * (burst_end - start)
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
