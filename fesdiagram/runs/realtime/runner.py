"""The real-time run: the condition diagram paced at 1x against live markers and a stimulator.

``run_realtime(scenario, out, station=..., client=..., backend=...)`` builds the same diagram as
a simulation
(``fesdiagram/builders/diagram.py``) with the hardware station
(``fesdiagram/builders/stations/hardware.py``), always with staged control steps
(``systems/control_stages.py``: frame latch, phase, channel controllers, then gate + supervisor +
stimulator, so a frame reaches the device in the step that latched it), and writes the log of
``docs/logs.md`` incrementally (a chunk each second, so a crash loses at most the last
second), adding per step ``timing/*`` and ``device/status``.
User documentation: ``docs/hardware.md``, "Running a session" and "Latency and deadlines".

:class:`RealtimeRun` is the loop; its named parts live beside it: ``pacer.py`` (when a step
starts), ``timing.py`` (per-step latency and deadline), ``status_line.py`` (the terminal line),
``log_thread.py`` (the background log writer); ``session.py`` prepares a hardware session.
Building the diagram, the Simulator settings, the log's metadata and the stop of the
stimulator are the run core's (``fesdiagram/runs/core.py``), shared with simulate and replay.

Pacing (``pacing``):

- ``"frames"`` (default): each control step is triggered by the arrival of a marker frame.
  Step k owns the wall-clock window ``[nominal_k - period/2, nominal_k + period/2)`` with
  ``nominal_k = anchor + k * period`` (anchored on the first frame after start, so the
  simulated clock keeps the wall clock's pace whatever the stream's rate); it runs as soon as
  a frame arrives in its window (one ``AdvanceTo`` through all the step's stages, ending at
  the next step's latch instant, whose updates Drake leaves to the next call), or at
  the window's end with the previous frame when none arrives, so the marker age grows and the
  supervisor stops stimulation after ``stale_time_s``. Frame-to-bytes is then the step's own
  computation, for any stream at or above the control rate.
- ``"wall"``: Drake's ``Simulator.set_target_realtime_rate(1.0)`` on its own: steps at fixed
  wall-clock times, each frame waiting up to one period for the next step.

Scheduling (``scheduling.py``): the heap is frozen for the run and the control thread asks for
``SCHED_FIFO`` before the marker client starts (a refusal is a note in ``run/scheduling``).

Order: the marker client is started and must deliver a first frame; the backend is opened
(Ml_init); the live source is primed with the newest frame (so step 0 does not see an infinite
marker age); then the log is opened (a run that never got this far leaves no log at all) and
the Simulator starts. Whatever happens next — the end of the run, a latched fault, Ctrl-C
(SIGINT), SIGTERM or an exception — the ``finally`` block stops the stimulator (all channels
off, then Ml_stop), closes it, stops the client and finalises the log (or, if even that fails,
merges its chunks with ``fesdiagram.logs.recover``).

Faults: the runner looks at the safety supervisor's latch after every control step (frame
pacing: after each step's ``AdvanceTo``; wall pacing: a Simulator monitor). With
``on_fault="stop"`` (the default: the safe choice, nothing runs unattended after a fault) the run
ends at the first latched fault; with ``"continue"`` it keeps running (and logging) at zero
stimulation until the operator stops it or the duration ends — the supervisor never re-arms
without a reset, and the backend sends nothing after a device fault.
"""

from __future__ import annotations

import math
import signal
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, TextIO

import numpy as np

from fesdiagram.errors import UserInputError
from fesdiagram.runs.core import log_metadata, make_simulator, stop_stimulator
from fesdiagram.runs.realtime.log_thread import LogThread, set_static
from fesdiagram.runs.realtime.pacer import FIRST_FRAME_TIMEOUT_S, FramePacer
from fesdiagram.runs.realtime.scheduling import (
    SchedulingGrant,
    freeze_heap,
    lift_helper_thread,
    request_realtime_priority,
    thaw_heap,
)
from fesdiagram.runs.realtime.status_line import StatusLine, device_name, status_line
from fesdiagram.runs.realtime.timing import timing_for_steps
from fesdiagram.scenario.run_setup import RunSetup
from fesdiagram.scenario.schema import LiveMarkers, Scenario
from systems.channels import CONTROL_PERIOD_S

if TYPE_CHECKING:
    from fesdiagram.builders.geometry import SessionGeometry

ON_FAULT_CHOICES: tuple[str, ...] = ("stop", "continue")
PACING_CHOICES: tuple[str, ...] = ("frames", "wall")
SLICE_S: float = 0.25
"""Simulated seconds per AdvanceTo call: the log is handed over and the status line redrawn."""
CHUNK_S: float = 0.75
"""LogWriter chunk span; with 0.25 s slices a chunk is written every 1.0 s of run."""
GIL_SWITCH_INTERVAL_S: float = 0.0005
"""Python's thread switch interval during a run [s] (default 5 ms): when the log writer or a
marker client thread holds the interpreter as a frame arrives, the control step waits for it at
most this long instead of up to 5 ms."""


@dataclass
class RealtimeResult:
    """What one real-time run produced.

    end_reason: ``completed``, ``fault: ...``, ``stopped by SIGINT`` / ``SIGTERM``, or
    ``error: ...``; a fault of a set-up check says what it found (``fault: GROUND_MISMATCH (the
    feet in foot flat show the belt at ...)``). ``timing``: the per-step timing arrays of the
    whole run (the log's ``timing/*`` keys, without the NaN rows of steps that wrote nothing
    where relevant). ``interventions``: what the supervisor did that did not end the run (a
    foot's clearance invalid, with how long), one text each. ``start_monotonic_s``: the
    ``time.monotonic()`` of step 0 (run time t = 0), to place outside events on the log's time.
    """

    log_path: Path
    simulated_s: float
    wall_s: float
    end_reason: str
    fault_flags: int
    device_status: int
    device_error: str
    timing: dict[str, np.ndarray] = field(default_factory=dict)
    scheduling: str = ""
    interventions: list[str] = field(default_factory=list)
    start_monotonic_s: float = math.nan

    @property
    def missed_deadlines(self) -> int:
        met = self.timing.get("timing/deadline_met")
        return 0 if met is None else int(np.sum(met == 0))


def realtime_stage_spacing(scenario: Scenario) -> float:
    """The control stages' spacing of a real-time run [s]: the scenario's when it stages its
    steps, else :data:`systems.control_stages.HARDWARE_SPACING_S`. A real-time run always
    stages them, so a frame reaches the device in the step that latched it."""
    from systems.control_stages import HARDWARE_SPACING_S

    return scenario.stage_spacing_s if scenario.stage_spacing_s > 0.0 else HARDWARE_SPACING_S


def realtime_setup(scenario: Scenario, station: LiveMarkers) -> RunSetup:
    """What a real-time run sets beside ``scenario``: the ``!LiveMarkers`` station it runs
    against and staged control steps (:func:`realtime_stage_spacing`)."""
    return RunSetup(station=station, stage_spacing_s=realtime_stage_spacing(scenario))


class RealtimeRun:
    """One real-time run: the built diagram, its devices, and the loop's state.

    :meth:`run` is the whole run: :meth:`start` (marker client, side check, stimulator, primed
    source, Simulator), the step loop (:meth:`advance` one slice, :meth:`hand_over` the new
    samples to the log thread, :meth:`show_status`), then, whatever ended it,
    :meth:`clean_up` (stimulator off and closed, client stopped, log finalised with the
    runner's OPERATOR_STOP). Arguments: see :func:`run_realtime`.
    """

    def __init__(
        self,
        scenario: Scenario,
        out: str | Path,
        *,
        station: LiveMarkers,
        client: Any,
        backend: Any,
        geometry: SessionGeometry | None,
        on_fault: str,
        duration_s: float | None,
        status: TextIO | None,
        static: dict[str, str] | None,
        handle_signals: bool,
        verify_sides: bool,
        pacing: str,
        realtime_priority: bool = True,
        imu_client: Any = None,
    ) -> None:
        from fesdiagram.builders.diagram import make_diagram
        from fesdiagram.builders.stations.hardware import HardwareDevices, Rows
        from fesdiagram.scenario.plan import control_stages

        if on_fault not in ON_FAULT_CHOICES:
            raise UserInputError(f"--on-fault: got {on_fault!r}, allowed {ON_FAULT_CHOICES}")
        if pacing not in PACING_CHOICES:
            raise UserInputError(f"--pacing: got {pacing!r}, allowed {PACING_CHOICES}")
        self.setup = realtime_setup(scenario, station)
        self.stages = control_stages(scenario, self.setup)
        self.latch_lead_s = self.stages.latch_lead_s
        # Frame pacing: step k's AdvanceTo ends at the next step's latch instant, whose updates
        # Drake leaves to the next AdvanceTo; so the next frame's step starts with its latch
        # and the empty time advance to it runs after this step's bytes, not before them.
        self.next_latch_s = CONTROL_PERIOD_S - self.latch_lead_s
        duration = float(scenario.duration_s if duration_s is None else duration_s)
        if not (math.isfinite(duration) and duration > 0):
            raise UserInputError(f"--duration-s: got {duration!r}, must be > 0")
        self.duration = duration
        self.on_fault = on_fault
        self.pacing = pacing
        self.handle_signals = handle_signals
        self.verify_sides = verify_sides
        self.realtime_priority = realtime_priority
        self.grant = SchedulingGrant(False, "normal scheduling (not asked: --normal-priority)")
        devices = HardwareDevices.wrap(client, backend, imu_client)
        self.client = devices.client
        self.backend = devices.backend
        self.imu_client = imu_client
        self._imu_pose: Any = None  # the static pose (_start_imu), then the estimators
        self.built = make_diagram(scenario, setup=self.setup, geometry=geometry, devices=devices)
        self.diagram = self.built.diagram
        self.source = self.built.station.GetSubsystemByName("live_marker_source")
        self.supervisor = self.built.controller.GetSubsystemByName("supervisor")
        self.out, self._log_kwargs = _log_settings(out, scenario, self.setup, static)
        self.writer: Any = None  # opened once the run starts (start): no log before that
        self.log_thread: Any = None
        self.status = StatusLine(status)
        self.simulator = make_simulator(scenario, self.diagram, self.setup)
        self.root = self.simulator.get_mutable_context()
        self.sup_ctx = self.supervisor.GetMyContextFromRoot(self.root)
        self.stop_reason: str | None = None  # set by the signal handlers
        self.end_reason = "completed"
        self.complete = True
        self.fault_flags = 0
        self.simulated = 0.0
        self.wall = 0.0
        self._ref = [math.inf]
        self.triggers = Rows(1)  # per step k, in order: the monotonic time that triggered it
        self._pending_t: list[np.ndarray] = []
        self._pending_a: list[dict[str, np.ndarray]] = []
        self._latest: dict[str, np.ndarray] = {}
        self._previous_handlers: dict[int, Any] = {}
        self._previous_switch_interval = sys.getswitchinterval()
        self._wall_start = time.perf_counter()

    # -- signals and the Simulator's monitor ---------------------------------------------------

    def _on_signal(self, signum: int, frame: Any) -> None:
        name = signal.Signals(signum).name
        if self.stop_reason is not None and signum == signal.SIGINT:
            raise KeyboardInterrupt
        self.stop_reason = f"stopped by {name}"

    def _should_end(self) -> bool:
        """A signal arrived, or a fault is latched and ``on_fault`` is ``"stop"``."""
        return self.stop_reason is not None or (
            self.on_fault == "stop" and self.supervisor.is_latched(self.sup_ctx)
        )

    def _monitor(self, context: Any) -> Any:
        """Wall pacing's Simulator monitor (after every simulator step): :meth:`_should_end`.
        Frame pacing asks the same question once per control step instead, after its
        ``AdvanceTo`` (``loop``): the stages' three simulator steps then cost no Python
        callback of the runner's own, and a step is never cut between its latch and its
        delivery."""
        from pydrake.systems.framework import EventStatus

        if self._should_end():
            return EventStatus.ReachedTermination(self.diagram, self.stop_reason or "fault")
        return EventStatus.DidNothing()

    # -- the parts of the run ------------------------------------------------------------------

    def start(self) -> None:
        """Signals, marker client and its first frame, side check, stimulator, primed source,
        then the Simulator (nothing is stimulated before all of these succeeded)."""
        if self.handle_signals and threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._previous_handlers[sig] = signal.signal(sig, self._on_signal)
        sys.setswitchinterval(GIL_SWITCH_INTERVAL_S)
        freeze_heap()  # no full garbage collection inside a step (scheduling.py)
        if self.realtime_priority:
            # before the client starts: its thread (the frames' arrival stamps) inherits it
            self.grant = request_realtime_priority()
        try:
            self.client.start()
        except (OSError, RuntimeError, ValueError) as exc:
            raise UserInputError(f"markers: cannot start the marker client: {exc}") from None
        if not self.client.wait_for_frame(FIRST_FRAME_TIMEOUT_S):
            raise UserInputError(
                f"markers: no frame within {FIRST_FRAME_TIMEOUT_S:g} s; is the stream running?"
            )
        if self.imu_client is not None:
            self._start_imu()
        if self.verify_sides:
            try:
                side_m = self.client.verify_sides(timeout_s=2.0)
            except (ValueError, TimeoutError) as exc:
                raise UserInputError(f"markers: side check failed: {exc}") from None
            self.status.note(f"side check: LASI {side_m * 1e3:.0f} mm left of RASI")
        try:
            self.backend.open()
        except RuntimeError as exc:  # RehaMove3Error
            raise UserInputError(f"stimulator: {exc}") from None
        # Prime the live source with the newest frame: step 0 then sees a fresh marker age
        # instead of the initial infinity (which the supervisor would latch as stale markers).
        self.source.ExecuteForcedEvents(
            self.source.GetMyMutableContextFromRoot(self.root), publish=False
        )
        if self.imu_client is not None:  # its first tick's samples and a fresh age
            imu = self.built.station.GetSubsystemByName("live_imu_source")
            imu.ExecuteForcedEvents(imu.GetMyMutableContextFromRoot(self.root), publish=False)
            self._start_imu_estimators(imu)
        self._open_log()
        self.status.note(f"scheduling: {self.grant.note}")
        if self.pacing == "wall":
            self.simulator.set_target_realtime_rate(1.0)
            self.simulator.set_monitor(self._monitor)
        self.simulator.Initialize()
        self._wall_start = time.perf_counter()

    def _start_imu(self) -> None:
        """The IMU client, its first sample and the static pose the estimators start from
        (``fesdiagram/runs/realtime/imu_start.py``)."""
        from fesdiagram.runs.realtime.imu_start import (
            STATIC_POSE_S,
            record_static_pose,
            start_imu,
        )

        start_imu(self.imu_client)
        # the pose on the estimators' grid (the stream's own rate may differ: lsl_imu.py)
        rate = float(self.built.station.GetSubsystemByName("live_imu_source").rate_hz)
        self.status.note(f"imu: stand still: static pose of {STATIC_POSE_S:g} s")
        self._imu_pose = record_static_pose(self.imu_client, rate)

    def _start_imu_estimators(self, source: Any) -> None:
        """Start the IMU estimators from the static pose and the samples after it up to the
        live source's first window (primed), or at their first stance when the pose was not
        still (``fesdiagram/runs/realtime/imu_start.py``)."""
        from fesdiagram.logs.keys import IMU_PRELUDE_KEY
        from fesdiagram.runs.realtime.imu_start import (
            apply_prelude,
            bridge_samples,
            static_prelude,
        )

        pose = self._imu_pose
        first = source.window_start(source.GetMyContextFromRoot(self.root))
        bridge = None if first is None else bridge_samples(self.imu_client, pose, first)
        prelude, note = static_prelude(pose.samples, pose.rate_hz, bridge)
        if prelude is not None:
            apply_prelude(self.built.controller, self.root, prelude)
            # what the estimators started from, so the log re-runs them (imu_samples)
            self._log_kwargs["static"][IMU_PRELUDE_KEY] = prelude
        self.status.note(note)

    def _open_log(self) -> None:
        """The log and its writer thread (at the helper priority when the run got SCHED_FIFO):
        the run has started; from here on it always leaves a log."""
        from fesdiagram import logs

        self.writer = logs.LogWriter(self.out, **self._log_kwargs)
        self.log_thread = LogThread(self.writer)
        if self.grant.granted and not lift_helper_thread(self.log_thread.native_id):
            self.grant.note += "; log writer left at normal scheduling"

    def loop(self) -> None:
        """The steps, slice by slice, until the duration, a latched fault or a signal."""
        from pydrake.systems.analysis import SimulatorStatus

        from systems.gait_codes import Fault

        t_now = 0.0
        if self.stop_reason is not None:  # a signal during the set-up: never start stimulating
            self.end_reason = self.stop_reason
            t_now = self.duration
        pacer = FramePacer(self.client.inner, CONTROL_PERIOD_S) if self.pacing == "frames" else None
        steps_per_slice = max(1, round(SLICE_S / CONTROL_PERIOD_S))
        terminated = SimulatorStatus.ReturnReason.kReachedTerminationCondition
        next_step = 0  # frame pacing: the next step to run (its delivery at k * period)
        last_step = int(math.floor(self.duration / CONTROL_PERIOD_S + 1e-9))
        while t_now < self.duration - 1e-9:
            ended = False
            if pacer is None:
                result = self.simulator.AdvanceTo(min(self.duration, t_now + SLICE_S))
                ended = result.reason() == terminated
            else:
                # Step by step, each as soon as its frame arrives; hand over every slice.
                # Step 0 is the delivery at t = 0 (before any latch): it runs at once. The
                # end check (signal, latched fault) runs once per step, after its bytes.
                for _ in range(steps_per_slice):
                    k = next_step
                    self.triggers.add((time.monotonic() if k == 0 else pacer.wait(k),))
                    self.simulator.AdvanceTo(k * CONTROL_PERIOD_S + self.next_latch_s)
                    next_step = k + 1
                    ended = self._should_end()
                    if ended or k == last_step:
                        break
            t_now = self.duration if next_step > last_step else self.root.get_time()
            self.simulated = t_now
            self.hand_over(final=False)
            self.fault_flags |= int(self.supervisor.latched_faults(self.sup_ctx))
            self.show_status(t_now)
            if ended:
                if self.stop_reason is not None:
                    self.end_reason = self.stop_reason
                else:
                    latched = self.supervisor.latched_faults(self.sup_ctx)
                    names = "|".join(f.name or "" for f in Fault if f and latched & f)
                    found = set_up_findings(self.built, self.root, latched)
                    if latched & Fault.STIMULATOR:
                        found = "; ".join(filter(None, (found, self._device_text())))
                    self.end_reason = f"fault: {names}" + (f" ({found})" if found else "")
                break
            if self.log_thread.error is not None:
                raise RuntimeError(f"log writer failed: {self.log_thread.error!r}")

    def _device_text(self) -> str:
        """The stimulator's fault as the backend saw it: its status and last error."""
        from systems.gait_codes import DeviceStatus

        name = device_name(self.backend.status, DeviceStatus)
        error = self.backend.last_error
        return f"device {name}" + (f": {error}" if error else "")

    def hand_over(self, final: bool) -> None:
        """Move the logger's new samples (and their steps' timing) to the log thread."""
        from fesdiagram.builders.diagram import log_arrays

        log = self.built.logger.FindMutableLog(self.root)
        if log.num_samples():
            times = log.sample_times().copy()
            data = log.data().copy()
            log.Clear()
            arrays = log_arrays(self.built, times, data)
            t = arrays.pop("t")
            arrays.pop("marker_labels", None)
            self._pending_t.append(t)
            self._pending_a.append(arrays)
        if not self._pending_t:
            return
        t = np.concatenate(self._pending_t)
        arrays = {k: np.concatenate([a[k] for a in self._pending_a]) for k in self._pending_a[0]}
        self._pending_t.clear()
        self._pending_a.clear()
        steps = np.rint(t / CONTROL_PERIOD_S).astype(np.int64)
        ready = steps < self.backend.records.count
        if not final and not ready.all():
            cut = int(np.argmin(ready))
            self._pending_t.append(t[cut:])
            self._pending_a.append({k: v[cut:] for k, v in arrays.items()})
            t, steps = t[:cut], steps[:cut]
            arrays = {k: v[:cut] for k, v in arrays.items()}
        arrays.update(
            timing_for_steps(
                self.backend.records.view(),
                self.client.records.view(),
                self.triggers.view()[:, 0],
                steps,
                self._ref,
                self.latch_lead_s,
            )
        )
        self._latest = arrays
        self.log_thread.put(t, arrays)

    def show_status(self, t_now: float) -> None:
        from systems.gait_codes import DeviceStatus

        if self.status.stream is None or not self._latest:
            return
        fault_now = int(self._latest["supervisor/fault"][-1])
        device = device_name(self.backend.status, DeviceStatus)
        self.status.show(status_line(t_now, self.duration, self._latest, fault_now, device))

    def clean_up(self) -> Path | None:
        """Stimulator off and closed, client stopped, signals restored, log finalised (the
        runner's OPERATOR_STOP on its last sample; the chunks recovered if even that fails).
        None when the run never started (no log was opened)."""
        from fesdiagram import logs

        # 1. the stimulator: all channels off and Ml_stop (best effort), then release it
        stop_stimulator(self.diagram, close=True)
        try:
            self.client.stop()
        except Exception as exc:  # noqa: BLE001
            print(f"marker client cleanup: {exc!r}", file=sys.stderr)
        if self.imu_client is not None:
            try:
                self.imu_client.stop()
            except Exception as exc:  # noqa: BLE001
                print(f"IMU client cleanup: {exc!r}", file=sys.stderr)
        for sig, handler in self._previous_handlers.items():
            signal.signal(sig, handler)
        sys.setswitchinterval(self._previous_switch_interval)
        self.grant.restore()
        thaw_heap()
        self.wall = time.perf_counter() - self._wall_start
        self.status.end()
        if self.writer is None:  # never started: nothing was stimulated, nothing to log
            return None
        # 2. the log: the last samples, the end reason, then merge (recover if that fails)
        try:
            self.hand_over(final=True)
        except Exception as exc:  # noqa: BLE001
            print(f"log: last samples lost: {exc!r}", file=sys.stderr)
        self.log_thread.drain()
        try:
            set_static(
                self.writer.partial_dir,
                {
                    "run/end_reason": self.end_reason,
                    "run/scheduling": self.grant.note,
                    "device/last_error": self.backend.last_error,
                },
            )
            # the runner stopped stimulation (end, fault, signal or exception): OPERATOR_STOP
            return self.writer.close(complete=self.complete, operator_stop=True)
        except Exception as exc:  # noqa: BLE001
            print(f"log: merge failed ({exc!r}); recovering the chunks", file=sys.stderr)
            return logs.recover(self.writer.partial_dir)

    def run(self) -> RealtimeResult:
        """Start, loop, clean up (whatever ends the run); the result."""
        try:
            self.start()
            self.loop()
        except KeyboardInterrupt:
            self.end_reason = "stopped by KeyboardInterrupt"
        except BaseException as exc:
            self.end_reason = f"error: {exc!r}"
            self.complete = False
            raise
        finally:
            path = self.clean_up()
        rows_b = self.backend.records.view()
        timing = timing_for_steps(
            rows_b,
            self.client.records.view(),
            self.triggers.view()[:, 0],
            np.arange(len(rows_b)),
            [math.inf],
            self.latch_lead_s,
        )
        if path is None:  # interrupted before the run started: nothing was stimulated
            raise UserInputError(f"not started ({self.end_reason}); no log was written")
        return RealtimeResult(
            log_path=path,
            simulated_s=self.simulated,
            wall_s=self.wall,
            end_reason=self.end_reason,
            fault_flags=self.fault_flags,
            device_status=self.backend.status,
            device_error=self.backend.last_error,
            timing=timing,
            scheduling=self.grant.note,
            interventions=interventions(path),
            start_monotonic_s=(float(self.triggers.view()[0, 0]) if len(self.triggers.view())
                               else math.nan),
        )


def _log_settings(out: str | Path, scenario: Scenario, setup: RunSetup,
                  static: dict[str, str] | None) -> tuple[Path, dict[str, Any]]:
    """The log's path and the LogWriter's arguments, the log not opened yet (``RealtimeRun.
    start``); chunks an earlier run left at that path are refused now, before any device
    starts."""
    from fesdiagram import logs
    from systems.markers import MARKER_LABELS

    path = logs.log_path(out)
    if logs.partial_dir_for(path).exists():
        raise UserInputError(
            f"{logs.partial_dir_for(path)}: chunks of an earlier run are still there; recover "
            "them with 'fesdiagram recover DIR' or delete the folder"
        )
    return path, {
        **log_metadata(scenario, setup),
        "chunk_s": CHUNK_S,
        "static": {"marker_labels": np.asarray(MARKER_LABELS), **(static or {})},
    }


def set_up_findings(built: Any, root: Any, latched: int) -> str:
    """What the set-up checks found, for a fault of theirs in ``latched``: the ground monitor's
    measured and expected slope, the marker monitor's named markers ("" for other faults)."""
    from systems.gait_codes import Fault
    from systems.marker_monitor import describe_marker_check

    controller = built.controller
    texts: list[str] = []
    if latched & Fault.GROUND_MISMATCH:
        ground = controller.GetSubsystemByName("ground_check")
        texts.append(ground.mismatch(ground.GetMyContextFromRoot(root)).text())
    if latched & (Fault.MARKER_SWAP | Fault.MARKER_SLIP):
        markers = controller.GetSubsystemByName("marker_check")
        codes = markers.findings(markers.GetMyContextFromRoot(root))
        for leg, code in codes.items():
            text = describe_marker_check(leg, code)
            if text and text not in texts:
                texts.append(text)
    return "; ".join(texts)


def interventions(path: Path) -> list[str]:
    """The supervisor's interventions of a finished log that did not latch (a foot's clearance
    invalid, TA and GS of that leg held at 0): one text each, with when and for how long."""
    from fesdiagram import logs
    from systems.gait_codes import Fault

    try:
        log = logs.load(path)
        t, fault = log["t"], log.fault.astype(np.int64)
    except (UserInputError, OSError, ValueError, KeyError) as exc:
        return [f"the log could not be read back: {exc}"]
    texts = []
    for bit in (Fault.CLEARANCE_INVALID_LEFT, Fault.CLEARANCE_INVALID_RIGHT):
        on = (fault & int(bit)) != 0
        if on.any():
            first = int(np.argmax(on))
            texts.append(f"{bit.name} for {on.sum() * CONTROL_PERIOD_S:.2f} s (first at "
                         f"{t[first]:.2f} s): that leg's TA and GS held at 0")
    return texts


def run_realtime(
    scenario: Scenario,
    out: str | Path,
    *,
    station: LiveMarkers,
    client: Any,
    backend: Any,
    geometry: SessionGeometry | None = None,
    on_fault: str = "stop",
    duration_s: float | None = None,
    status: TextIO | None | str = "stderr",
    static: dict[str, str] | None = None,
    handle_signals: bool = True,
    verify_sides: bool = True,
    pacing: str = "frames",
    realtime_priority: bool = True,
    imu_client: Any = None,
) -> RealtimeResult:
    """Run ``scenario`` in real time against ``station``; write its log to ``out``.

    station: the ``!LiveMarkers`` station config the run uses (the scenario's own, or the one
    the command's flags name: :func:`fesdiagram.runs.realtime.session.hardware_station`); the
    scenario is not edited (:func:`realtime_setup`).
    client: an unstarted marker client (``fesdiagram.builders.marker_sources.make_marker_client``;
    any :class:`systems.mocap.marker_client.BackgroundMarkerClient`: frame pacing waits on
    its ``wait_for_arrival``).
    backend: an unopened stimulator backend (``make_backend``); both are wrapped for timing.
    geometry: the clearance estimators' :class:`~fesdiagram.builders.geometry.SessionGeometry`
    (a C3D session calibration, a session file's shoe and belt plane); None = the participant's
    shoe and the scenario's slope plane.
    on_fault: ``"stop"`` (default) ends the run at the first latched supervisor fault;
    ``"continue"`` keeps running at zero stimulation until the duration ends or a signal.
    duration_s: run length [s] (default ``scenario.duration_s``).
    status: where the live status line goes (``"stderr"``, the default: the process's stderr
    when the run starts; None: nowhere); redrawn 4 times a second.
    static: extra static log keys (e.g. ``recording/label_map``).
    handle_signals: install SIGINT/SIGTERM handlers that stop the run at the next step (only
    possible in the main thread; a second SIGINT raises KeyboardInterrupt at once).
    verify_sides: before starting, check that LASI is to the left of RASI in the stream
    (``client.verify_sides``): swapped labels would stimulate the wrong leg.
    pacing: ``"frames"`` (default: each step triggered by a frame's arrival) or ``"wall"``
    (Drake's real-time rate 1.0); see the module docstring.
    realtime_priority: ask for ``SCHED_FIFO`` for the control thread during the run
    (``fesdiagram/runs/realtime/scheduling.py``); a refusal is noted (``run/scheduling``), not
    raised.
    imu_client: the unstarted client of the live IMU stream (the scenario's ``imu.source:
    !LslImu``; ``fesdiagram.builders.stations.hardware.make_imu_client``), or None; started
    after the marker client, with a static pose before the run
    (``fesdiagram/runs/realtime/imu_start.py``), stopped with it.
    """
    return RealtimeRun(
        scenario,
        out,
        station=station,
        client=client,
        backend=backend,
        geometry=geometry,
        on_fault=on_fault,
        duration_s=duration_s,
        status=sys.stderr if status == "stderr" else status,
        static=static,
        handle_signals=handle_signals,
        verify_sides=verify_sides,
        pacing=pacing,
        realtime_priority=realtime_priority,
        imu_client=imu_client,
    ).run()
