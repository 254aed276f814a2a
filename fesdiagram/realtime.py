"""The real-time runner: the condition diagram paced at 1x against live markers and a stimulator.

``run_realtime(scenario, out, client=..., backend=...)`` builds the same diagram as a simulation
(``fesdiagram/diagram.py``) with the hardware station (``fesdiagram/stations/hardware.py``),
always with staged control steps (``systems/control_stages.py``: frame latch, phase, channel
controllers, then gate + supervisor + stimulator, so a frame reaches the device in the step
that latched it), and writes the log of ``docs/logs.md`` incrementally (a chunk each second, so
a crash loses at most the last second), adding per step ``timing/*`` and ``device/status``.
User documentation: ``docs/hardware.md``, "Running a session" and "Latency and deadlines".

Pacing (``pacing``):

- ``"frames"`` (default): each control step is triggered by the arrival of a marker frame.
  Step k owns the wall-clock window ``[nominal_k - period/2, nominal_k + period/2)`` with
  ``nominal_k = anchor + k * period`` (anchored on the first frame after start, so the
  simulated clock keeps the wall clock's pace whatever the stream's rate); it runs as soon as
  a frame arrives in its window (``AdvanceTo`` through all the step's stages at once), or at
  the window's end with the previous frame when none arrives, so the marker age grows and the
  supervisor stops stimulation after ``stale_time_s``. Frame-to-bytes is then the step's own
  computation, for any stream at or above the control rate.
- ``"wall"``: Drake's ``Simulator.set_target_realtime_rate(1.0)`` on its own: steps at fixed
  wall-clock times, each frame waiting up to one period for the next step.

Order: the marker client is started and must deliver a first frame; the backend is opened
(Ml_init); the live source is primed with the newest frame (so step 0 does not see an infinite
marker age); only then does the Simulator start. Whatever happens next — the end of the run, a
latched fault, Ctrl-C (SIGINT), SIGTERM or an exception — the ``finally`` block stops the
stimulator (all channels off, then Ml_stop), closes it, stops the client and finalises the log
(or, if even that fails, merges its chunks with ``fesdiagram.logs.recover``).

Faults: a Simulator monitor looks at the safety supervisor's latch after every step. With
``on_fault="stop"`` (the default: the safe choice, nothing runs unattended after a fault) the run
ends at the first latched fault; with ``"continue"`` it keeps running (and logging) at zero
stimulation until the operator stops it or the duration ends — the supervisor never re-arms
without a reset, and the backend sends nothing after a device fault.
"""

from __future__ import annotations

import math
import queue
import signal
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from fesdiagram.errors import UserInputError
from fesdiagram.run_core import log_metadata
from fesdiagram.scenario import Scenario
from systems.channels import CHANNELS, CONTROL_PERIOD_S

ON_FAULT_CHOICES: tuple[str, ...] = ("stop", "continue")
PACING_CHOICES: tuple[str, ...] = ("frames", "wall")
SLICE_S: float = 0.25
"""Simulated seconds per AdvanceTo call: the log is handed over and the status line redrawn."""
CHUNK_S: float = 0.75
"""LogWriter chunk span; with 0.25 s slices a chunk is written every 1.0 s of run."""
DEADLINE_S: float = CONTROL_PERIOD_S
"""A step meets its deadline when its stimulator command is done within this of its start."""
FIRST_FRAME_TIMEOUT_S: float = 5.0
GIL_SWITCH_INTERVAL_S: float = 0.0005
"""Python's thread switch interval during a run [s] (default 5 ms): when the log writer or a
marker client thread holds the interpreter as a frame arrives, the control step waits for it at
most this long instead of up to 5 ms."""
"""How long the runner waits for the first marker frame before refusing to start [s]."""

TIMING_KEYS: tuple[str, ...] = (
    "timing/trigger_to_write_s",
    "timing/frame_to_write_s",
    "timing/step_to_write_s",
    "timing/step_lateness_s",
    "timing/deadline_met",
    "device/status",
)


@dataclass
class RealtimeResult:
    """What one real-time run produced.

    end_reason: ``completed``, ``fault: ...``, ``stopped by SIGINT`` / ``SIGTERM``, or
    ``error: ...``. ``timing``: the per-step timing arrays of the whole run (the log's
    ``timing/*`` keys, without the NaN rows of steps that wrote nothing where relevant).
    """

    log_path: Path
    simulated_s: float
    wall_s: float
    end_reason: str
    fault_flags: int
    device_status: int
    device_error: str
    timing: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def missed_deadlines(self) -> int:
        met = self.timing.get("timing/deadline_met")
        return 0 if met is None else int(np.sum(met == 0))


class _Stop:
    """Set by the signal handlers; read by the monitor (a flag, no exception through C++)."""

    def __init__(self) -> None:
        self.reason: str | None = None


class _FramePacer:
    """When each step of a frame-paced run starts (see the module docstring, "Pacing").

    ``wait(k)`` blocks until a frame arrives in step k's window ``[nominal_k - period/2,
    nominal_k + period/2)`` and returns its arrival, or returns the window's end when none
    arrives. The first call anchors ``nominal`` on the first frame arriving from then on, so a
    stream at the control rate triggers each step in the middle of its window.
    """

    def __init__(self, client: Any, period_s: float) -> None:
        self._client = client
        self._period = period_s
        self._anchor: float | None = None
        self._last_arrival = -math.inf

    def wait(self, k: int) -> float:
        """Block until step k may start; return the time that triggered it (monotonic s)."""
        half = 0.5 * self._period
        if self._anchor is None:
            now = time.monotonic()
            first = self._client.wait_for_arrival(now, now + FIRST_FRAME_TIMEOUT_S)
            self._anchor = (now if first is None else first) - k * self._period
        nominal = self._anchor + k * self._period
        after = max(nominal - half, math.nextafter(self._last_arrival, math.inf))
        arrival = self._client.wait_for_arrival(after, nominal + half)
        if arrival is None:
            return nominal + half
        self._last_arrival = arrival
        return arrival


class _LogThread:
    """Hands log blocks to a LogWriter in a background thread so that a chunk's write and fsync
    never delay a control step."""

    def __init__(self, writer: Any) -> None:
        self.writer = writer
        self.error: BaseException | None = None
        self._queue: queue.Queue[tuple[np.ndarray, dict[str, np.ndarray]] | None] = queue.Queue()
        self._thread = threading.Thread(target=self._run, name="log_writer", daemon=True)
        self._thread.start()

    def put(self, t: np.ndarray, arrays: dict[str, np.ndarray]) -> None:
        if len(t):
            self._queue.put((t, arrays))

    def _run(self) -> None:
        while True:
            item = self._queue.get()
            if item is None:
                return
            try:
                self.writer.append(*item)
            except BaseException as exc:  # noqa: BLE001 - reported by the runner
                self.error = exc

    def drain(self) -> None:
        self._queue.put(None)
        self._thread.join()


def _timing_for_steps(
    backend_rows: np.ndarray,
    client_rows: np.ndarray,
    triggers: np.ndarray,
    steps: np.ndarray,
    ref: list[float],
    latch_lead_s: float,
) -> dict[str, np.ndarray]:
    """The ``timing/*`` and ``device/status`` values of control steps ``steps`` (indices k).

    backend_rows: TimedBackend records (t, entry, exit, wrote_at, status), one per step, in
    order (the delivery at ``t = k * period``); client_rows: TimedMarkerClient records (called,
    arrival): row 0 is the runner's priming call and row k (k >= 1) the live source's latch of
    step k, ``latch_lead_s`` of simulated time before its delivery (the staged step), so row k
    holds the frame every output of step k was computed from. triggers: per step, the
    monotonic time that triggered it (frame-paced: the frame's arrival or the window's end;
    NaN: wall-paced, the step's scheduled time ``latch time + ref`` is used, ``ref`` = [min
    over steps of start - latch time], updated here).
    """
    n = len(steps)
    out = {key: np.full(n, np.nan) for key in TIMING_KEYS}
    out["timing/deadline_met"] = np.full(n, -1, dtype=np.int8)  # -1: no step ran (run ended)
    out["device/status"] = np.zeros(n, dtype=np.int8)
    have = (steps >= 0) & (steps < len(backend_rows)) & (steps < len(client_rows))
    k = steps[have]
    if not len(k):
        return out
    b = backend_rows[k]
    t, entry, exit_, wrote, status = b[:, 0], b[:, 1], b[:, 2], b[:, 3], b[:, 4]
    latched = k >= 1  # step 0 is the delivery at t = 0, before any latch
    start = np.where(latched, client_rows[k, 0], entry)
    arrival = client_rows[k, 1]
    latch_t = np.where(latched, t - latch_lead_s, t)
    ref[0] = min(ref[0], float(np.min(start - latch_t)))
    trigger = np.full(len(k), np.nan)
    in_range = k < len(triggers)
    trigger[in_range] = triggers[k[in_range]]
    trigger = np.where(np.isnan(trigger), latch_t + ref[0], trigger)
    done = np.where(np.isnan(wrote), exit_, wrote)
    out["timing/trigger_to_write_s"][have] = wrote - trigger
    # step 0 latched no frame (its command is the initial zeros): no frame-to-bytes
    out["timing/frame_to_write_s"][have] = np.where(latched, wrote - arrival, np.nan)
    out["timing/step_to_write_s"][have] = wrote - start
    out["timing/step_lateness_s"][have] = start - trigger
    out["timing/deadline_met"][have] = (done - trigger <= DEADLINE_S).astype(np.int8)
    out["device/status"][have] = status.astype(np.int8)
    return out


def staged_for_hardware(scenario: Scenario) -> Scenario:
    """``scenario`` with staged control steps (``stage_spacing_s`` > 0): unchanged when it
    already sets a spacing, else a copy with :data:`systems.control_stages.HARDWARE_SPACING_S`.
    A real-time run always stages its steps, so a frame reaches the device in one step."""
    from fesdiagram.scenario_loading import with_changes
    from systems.control_stages import HARDWARE_SPACING_S

    if scenario.stage_spacing_s > 0.0:
        return scenario
    return with_changes(scenario, stage_spacing_s=HARDWARE_SPACING_S)


def _set_static(partial_dir: Path, values: dict[str, str]) -> None:
    """Add static keys to the chunk folder's ``meta.npz`` (atomic rewrite; docs/logs.md layout)."""
    import os

    meta_path = partial_dir / "meta.npz"
    with np.load(meta_path, allow_pickle=False) as f:
        meta = {k: f[k] for k in f.files}
    meta.update({k: np.asarray(str(v)) for k, v in values.items()})
    tmp = meta_path.with_name("meta.npz.tmp")
    with open(tmp, "wb") as fh:
        np.savez(fh, **meta)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, meta_path)


def _device_name(status: int, codes: Any) -> str:
    try:
        return codes(status).name
    except ValueError:
        return str(status)


def status_line(
    t: float, duration: float, arrays: dict[str, np.ndarray], fault: int, device: str
) -> str:
    """One terminal line: time, per-leg phase and clearance, pulse widths, faults, device."""
    from systems.gait_codes import Fault, Phase

    def last(key: str) -> float:
        v = arrays.get(key)
        return float(v[-1]) if v is not None and len(v) else math.nan

    parts = [f"t {t:6.1f}/{duration:.0f} s"]
    for leg in ("left", "right"):
        phase = last(f"{leg}/phase")
        name = Phase(int(phase)).name.lower() if phase == phase else "-"
        c = last(f"{leg}/clearance_m")
        valid = last(f"{leg}/clearance_valid") > 0.5
        clearance = f"{c * 1e3:5.0f} mm" if valid and c == c else "   -- mm"
        parts.append(f"{leg[0].upper()} {name:<12} {clearance}")
    pw = " ".join(f"{last(f'{ch}/pulse_width_us'):3.0f}" for ch in CHANNELS)
    parts.append(f"pw [us] {pw}")
    names = "|".join(f.name or "" for f in Fault if f and fault & f) or "none"
    parts.append(f"fault {names}")
    parts.append(f"device {device}")
    return " | ".join(parts)


def run_realtime(
    scenario: Scenario,
    out: str | Path,
    *,
    client: Any,
    backend: Any,
    geometry: Any = None,
    on_fault: str = "stop",
    duration_s: float | None = None,
    status: TextIO | None = sys.stderr,
    static: dict[str, str] | None = None,
    handle_signals: bool = True,
    verify_sides: bool = True,
    pacing: str = "frames",
) -> RealtimeResult:
    """Run ``scenario`` (station ``!LiveMarkers``) in real time; write its log to ``out``.

    client: an unstarted marker client (``fesdiagram.stations.hardware.make_marker_client``;
    any :class:`systems.mocap.marker_client.BackgroundMarkerClient`: frame pacing waits on
    its ``wait_for_arrival``).
    backend: an unopened stimulator backend (``make_backend``); both are wrapped for timing.
    geometry: ``{leg: (ShoeModel, GroundPlane)}`` for the clearance estimators (a C3D session
    calibration); None = the participant's shoe and the scenario's slope plane.
    on_fault: ``"stop"`` (default) ends the run at the first latched supervisor fault;
    ``"continue"`` keeps running at zero stimulation until the duration ends or a signal.
    duration_s: run length [s] (default ``scenario.duration_s``).
    status: where the live status line goes (None: nowhere); redrawn 4 times a second.
    static: extra static log keys (e.g. ``recording/label_map``).
    handle_signals: install SIGINT/SIGTERM handlers that stop the run at the next step (only
    possible in the main thread; a second SIGINT raises KeyboardInterrupt at once).
    verify_sides: before starting, check that LASI is to the left of RASI in the stream
    (``client.verify_sides``): swapped labels would stimulate the wrong leg.
    pacing: ``"frames"`` (default: each step triggered by a frame's arrival) or ``"wall"``
    (Drake's real-time rate 1.0); see the module docstring.
    """
    from pydrake.systems.analysis import Simulator, SimulatorStatus
    from pydrake.systems.framework import EventStatus

    from fesdiagram import logs
    from fesdiagram.diagram import log_arrays, make_diagram
    from fesdiagram.stations.hardware import (
        Rows,
        TimedBackend,
        TimedMarkerClient,
        hardware_devices,
    )
    from systems.gait_codes import DeviceStatus, Fault

    if on_fault not in ON_FAULT_CHOICES:
        raise UserInputError(f"--on-fault: got {on_fault!r}, allowed {ON_FAULT_CHOICES}")
    if pacing not in PACING_CHOICES:
        raise UserInputError(f"--pacing: got {pacing!r}, allowed {PACING_CHOICES}")
    from fesdiagram.plan import control_stages

    scenario = staged_for_hardware(scenario)
    stages = control_stages(scenario)
    latch_lead_s = -stages.offset_s("markers") % CONTROL_PERIOD_S
    duration = float(scenario.duration_s if duration_s is None else duration_s)
    if not (math.isfinite(duration) and duration > 0):
        raise UserInputError(f"--duration-s: got {duration!r}, must be > 0")
    timed_client = TimedMarkerClient(client)
    timed_backend = TimedBackend(backend)
    with hardware_devices(timed_client, timed_backend):
        built = make_diagram(scenario, geometry=geometry)
    diagram = built.diagram
    station = built.station
    source = station.GetSubsystemByName("live_marker_source")
    supervisor = built.controller.GetSubsystemByName("supervisor")

    from systems.markers import MARKER_LABELS

    writer = logs.LogWriter(
        out,
        **log_metadata(scenario),
        chunk_s=CHUNK_S,
        static={"marker_labels": np.asarray(MARKER_LABELS), **(static or {})},
    )
    log_thread = _LogThread(writer)
    stop = _Stop()
    end_reason = "completed"
    complete = True
    fault_flags = 0
    ref = [math.inf]
    triggers = Rows(1)  # per step k, in order: the monotonic time that triggered it
    pending_t: list[np.ndarray] = []
    pending_a: list[dict[str, np.ndarray]] = []
    status_arrays: dict[str, np.ndarray] = {}
    wall_start = time.perf_counter()
    simulated = 0.0
    previous_handlers: dict[int, Any] = {}
    previous_switch_interval = sys.getswitchinterval()
    interactive = status is not None and getattr(status, "isatty", lambda: False)()
    last_plain_status = -math.inf

    def on_signal(signum: int, frame: Any) -> None:
        name = signal.Signals(signum).name
        if stop.reason is not None and signum == signal.SIGINT:
            raise KeyboardInterrupt
        stop.reason = f"stopped by {name}"

    logger = built.logger
    simulator = Simulator(diagram)
    root = simulator.get_mutable_context()
    sup_ctx = supervisor.GetMyContextFromRoot(root)

    def monitor(context: Any) -> Any:
        if stop.reason is not None:
            return EventStatus.ReachedTermination(diagram, stop.reason)
        if on_fault == "stop" and supervisor.is_latched(sup_ctx):
            return EventStatus.ReachedTermination(diagram, "fault")
        return EventStatus.DidNothing()

    def hand_over(final: bool) -> None:
        """Move the logger's new samples (and their steps' timing) to the log thread."""
        log = logger.FindMutableLog(root)
        if log.num_samples():
            times = log.sample_times().copy()
            data = log.data().copy()
            log.Clear()
            arrays = log_arrays(built, times, data)
            t = arrays.pop("t")
            arrays.pop("marker_labels", None)
            pending_t.append(t)
            pending_a.append(arrays)
        if not pending_t:
            return
        t = np.concatenate(pending_t)
        arrays = {k: np.concatenate([a[k] for a in pending_a]) for k in pending_a[0]}
        pending_t.clear()
        pending_a.clear()
        steps = np.rint(t / CONTROL_PERIOD_S).astype(np.int64)
        ready = steps < timed_backend.records.count
        if not final and not ready.all():
            cut = int(np.argmin(ready)) if not ready.all() else len(t)
            pending_t.append(t[cut:])
            pending_a.append({k: v[cut:] for k, v in arrays.items()})
            t, steps = t[:cut], steps[:cut]
            arrays = {k: v[:cut] for k, v in arrays.items()}
        arrays.update(
            _timing_for_steps(
                timed_backend.records.view(),
                timed_client.records.view(),
                triggers.view()[:, 0],
                steps,
                ref,
                latch_lead_s,
            )
        )
        status_arrays.clear()
        status_arrays.update(arrays)
        log_thread.put(t, arrays)

    try:
        if handle_signals and threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                previous_handlers[sig] = signal.signal(sig, on_signal)
        sys.setswitchinterval(GIL_SWITCH_INTERVAL_S)
        try:
            timed_client.start()
        except (OSError, RuntimeError, ValueError) as exc:
            raise UserInputError(f"markers: cannot start the marker client: {exc}") from None
        if not timed_client.wait_for_frame(FIRST_FRAME_TIMEOUT_S):
            raise UserInputError(
                f"markers: no frame within {FIRST_FRAME_TIMEOUT_S:g} s; is the stream running?"
            )
        if verify_sides:
            try:
                side_m = timed_client.verify_sides(timeout_s=2.0)
            except (ValueError, TimeoutError) as exc:
                raise UserInputError(f"markers: side check failed: {exc}") from None
            if status is not None:
                status.write(f"side check: LASI {side_m * 1e3:.0f} mm left of RASI\n")
        try:
            timed_backend.open()
        except RuntimeError as exc:  # RehaMove3Error
            raise UserInputError(f"stimulator: {exc}") from None
        # Prime the live source with the newest frame: step 0 then sees a fresh marker age
        # instead of the initial infinity (which the supervisor would latch as stale markers).
        source.ExecuteForcedEvents(source.GetMyMutableContextFromRoot(root), publish=False)
        if pacing == "wall":
            simulator.set_target_realtime_rate(1.0)
        simulator.set_monitor(monitor)
        simulator.Initialize()
        wall_start = time.perf_counter()
        t_now = 0.0
        if stop.reason is not None:  # a signal during the set-up: never start stimulating
            end_reason = stop.reason
            t_now = duration
        pacer = _FramePacer(timed_client.inner, CONTROL_PERIOD_S) if pacing == "frames" else None
        steps_per_slice = max(1, round(SLICE_S / CONTROL_PERIOD_S))
        terminated = SimulatorStatus.ReturnReason.kReachedTerminationCondition
        next_step = 0  # frame pacing: the next step to run (its delivery at k * period)
        last_step = int(math.floor(duration / CONTROL_PERIOD_S + 1e-9))
        while t_now < duration - 1e-9:
            if pacer is None:
                result = simulator.AdvanceTo(min(duration, t_now + SLICE_S))
            else:
                # Step by step, each as soon as its frame arrives; hand over every slice.
                # Step 0 is the delivery at t = 0 (before any latch): it runs at once.
                for _ in range(steps_per_slice):
                    k = next_step
                    triggers.add((time.monotonic() if k == 0 else pacer.wait(k),))
                    result = simulator.AdvanceTo(k * CONTROL_PERIOD_S + stages.step_end_s)
                    next_step = k + 1
                    if result.reason() == terminated or k == last_step:
                        break
            t_now = duration if next_step > last_step else root.get_time()
            simulated = t_now
            hand_over(final=False)
            fault_flags |= int(supervisor.latched_faults(sup_ctx))
            if status is not None and status_arrays:
                fault_now = int(status_arrays["supervisor/fault"][-1])
                device = _device_name(timed_backend.status, DeviceStatus)
                line = status_line(t_now, duration, status_arrays, fault_now, device)
                if interactive:
                    status.write("\r" + line[:160].ljust(160))
                    status.flush()
                elif time.monotonic() - last_plain_status >= 1.0:
                    status.write(line + "\n")
                    status.flush()
                    last_plain_status = time.monotonic()
            if result.reason() == SimulatorStatus.ReturnReason.kReachedTerminationCondition:
                if stop.reason is not None:
                    end_reason = stop.reason
                else:
                    latched = supervisor.latched_faults(sup_ctx)
                    names = "|".join(f.name or "" for f in Fault if f and latched & f)
                    end_reason = f"fault: {names}"
                break
            if log_thread.error is not None:
                raise RuntimeError(f"log writer failed: {log_thread.error!r}")
    except KeyboardInterrupt:
        end_reason = "stopped by KeyboardInterrupt"
    except BaseException as exc:
        end_reason = f"error: {exc!r}"
        complete = False
        raise
    finally:
        # 1. the stimulator: all channels off and Ml_stop (best effort), then release it
        for action in (timed_backend.stop, timed_backend.close):
            try:
                action()
            except Exception as exc:  # noqa: BLE001 - keep cleaning up
                print(f"stimulator cleanup: {exc!r}", file=sys.stderr)
        try:
            timed_client.stop()
        except Exception as exc:  # noqa: BLE001
            print(f"marker client cleanup: {exc!r}", file=sys.stderr)
        for sig, handler in previous_handlers.items():
            signal.signal(sig, handler)
        sys.setswitchinterval(previous_switch_interval)
        wall = time.perf_counter() - wall_start
        if interactive and status is not None:
            status.write("\n")
        # 2. the log: the last samples, the end reason, then merge (recover if that fails)
        try:
            hand_over(final=True)
        except Exception as exc:  # noqa: BLE001
            print(f"log: last samples lost: {exc!r}", file=sys.stderr)
        log_thread.drain()
        device_error = timed_backend.last_error
        try:
            _set_static(
                writer.partial_dir,
                {"run/end_reason": end_reason, "device/last_error": device_error},
            )
            # the runner stopped stimulation (end, fault, signal or exception): OPERATOR_STOP
            path = writer.close(complete=complete, operator_stop=True)
        except Exception as exc:  # noqa: BLE001
            print(f"log: merge failed ({exc!r}); recovering the chunks", file=sys.stderr)
            path = logs.recover(writer.partial_dir)
    rows_b = timed_backend.records.view()
    steps = np.arange(len(rows_b))
    timing = _timing_for_steps(
        rows_b, timed_client.records.view(), triggers.view()[:, 0], steps, [math.inf], latch_lead_s
    )
    return RealtimeResult(
        log_path=path,
        simulated_s=simulated,
        wall_s=wall,
        end_reason=end_reason,
        fault_flags=fault_flags,
        device_status=timed_backend.status,
        device_error=device_error,
        timing=timing,
    )


# ------------------------------------------------------------------------------ session set-up


def hardware_scenario(
    scenario_path: str | Path | None,
    *,
    port: str,
    markers: str | None = None,
    participant: str | None = None,
) -> Scenario:
    """The scenario of a hardware run: the file's (default: built-in) with its station replaced
    by ``!LiveMarkers {host: MARKERS, stimulator: !RehaMove3 {port: PORT}}`` and
    ``runner: hardware``, staged (:func:`staged_for_hardware`). ``markers`` None = the file's
    own ``!LiveMarkers`` host, else an error naming ``--markers``."""
    from fesdiagram.scenario import LiveMarkers, RehaMove3
    from fesdiagram.scenario_loading import load_scenario, validate
    from fesdiagram.stations.hardware import MARKER_KINDS

    scenario = load_scenario(scenario_path, participant=participant)
    old = scenario.station
    if markers is None:
        if not isinstance(old, LiveMarkers):
            raise UserInputError(
                f"--markers: missing; the scenario's station is !{type(old).__name__}, so name "
                "the motion-capture stream: --markers lsl:NAME, --markers vicon:HOST or "
                "--markers c3d:FILE"
            )
        markers = old.host
    kind, sep, arg = markers.partition(":")
    if not sep or not arg or kind.lower() not in MARKER_KINDS:
        raise UserInputError(
            f"--markers: got {markers!r}, allowed forms lsl:NAME, vicon:HOST[/SUBJECT], c3d:FILE"
        )
    if not port:
        raise UserInputError("--port: missing; name the stimulator's serial port")
    scenario.station = LiveMarkers(host=markers, stimulator=RehaMove3(port=port))
    scenario.runner = "hardware"
    scenario = staged_for_hardware(scenario)
    validate(scenario, str(scenario_path or "default scenario"))
    return scenario


def c3d_session(client: Any) -> tuple[Any, dict[str, str]]:
    """Session geometry and static log keys for a C3D stream client (markers ``c3d:FILE``).

    Public recordings carry no shoe scan, so the clearance needs the recording's own session
    calibration (as ``fesdiagram replay`` does): returns ``(geometry, static)`` with
    ``recording/label_map`` and ``recording/calibration`` for the log.
    """
    from fesdiagram.replay import calibration_yaml, session_geometry

    recording = client.recording
    geometry, calibration = session_geometry(recording.resampled(CONTROL_PERIOD_S))
    static = {
        "recording/label_map": recording.label_map_yaml(),
        "recording/calibration": calibration_yaml(calibration, "session"),
    }
    return geometry, static


def banner(scenario: Scenario, *, duration_s: float, on_fault: str) -> str:
    """The confirmation text printed before a hardware run: port, markers, channels, limits."""
    from fesdiagram.plan import make_plan

    plan = make_plan(scenario)
    sup = plan.supervisor
    station = scenario.station
    lines = [
        "=" * 72,
        "HARDWARE RUN: a real stimulator will deliver current.",
        f"  stimulator port : {station.stimulator.port}",
        f"  markers         : {station.host}",
        f"  scenario        : {scenario.name} (condition {scenario.condition}, participant "
        f"{scenario.participant}), {duration_s:g} s, on fault: {on_fault}",
        f"  frequency       : {scenario.stimulation.frequency_hz:g} Hz, delivery probability "
        f"{scenario.delivery_probability:g}",
        "  channel     controller         current   max pw   max I   max Q/pulse  max total",
    ]
    for i, ch in enumerate(CHANNELS):
        c = plan.channels[ch]
        lines.append(
            f"  {ch:<10}  {c.kind:<17}  {c.current_ma:5.1f} mA  {sup.max_pulse_width_us[i]:4.0f} us"
            f"  {sup.max_current_ma[i]:4.0f} mA  {sup.max_charge_per_pulse_uc[i]:6.1f} uC"
            f"  {sup.max_total_charge_mc[i]:6.1f} mC"
        )
    lines.append(
        f"  stale markers   : > {sup.stale_time_s * 1e3:.0f} ms stops stimulation"
        + (" (latched)" if sup.latch_stale_markers else "")
    )
    lines.append("=" * 72)
    return "\n".join(lines)
