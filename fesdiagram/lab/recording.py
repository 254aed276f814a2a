"""One recording on the hardware: pre-flight, confirmation, the real-time run, its log.

:func:`record` is the lab procedure behind ``fesdiagram run --hardware`` and each recording of
``fesdiagram session``: it loads the scenario once (with the session file's identified muscles,
if any), makes the station the flags name (``!LiveMarkers``: the marker stream and the
stimulator's port, beside the scenario, never written into it), makes the marker client and the
stimulator backend once, runs the pre-flight checks on them (``fesdiagram/lab/preflight.py``),
shows the banner and asks for the operator's confirmation, then runs the recording on the same
two devices (``fesdiagram/runs/realtime/``) and returns a :class:`RecordingResult`.

What the clearance measures from (logged as ``run/ground_plane``): for a ``c3d:`` stream the
recording's own session calibration; for live markers the session file's shoe (``calibrate
shoe``, else the participant's) over its belt plane for the scenario's slope (``calibrate
ground``) when that check passes, else the ideal slope plane through the origin.

Refusals (a pre-flight FAIL without ``force_start``, no confirmation: :class:`RecordingRefused`)
and bad input (a corrupt C3D file, a device that does not initialise) raise
:class:`~fesdiagram.errors.UserInputError` before anything is stimulated, and leave no log.
The operator is met through a :class:`~fesdiagram.lab.operator.Console`: the pre-flight list,
the banner and notes go to its ``note``, and its ``ask`` (None: ``--yes``) asks to type
``start``.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fesdiagram.builders.geometry import SessionGeometry
from fesdiagram.errors import UserInputError
from fesdiagram.lab.operator import Console
from fesdiagram.lab.preflight import Check, GroundSetUp, PreflightLimits, report, run_preflight
from fesdiagram.runs.realtime.runner import RealtimeResult
from fesdiagram.scenario.schema import C3dStream, LiveMarkers, NoMarkers, Scenario

DEFAULT_OUT = Path("fesdiagram-out")
"""Where a recording's log goes by default (``<out>/<scenario>_<date-time>.npz``)."""


@dataclass(frozen=True)
class RecordingRequest:
    """One recording's inputs (the flags of ``fesdiagram run``).

    scenario: the scenario file (None: the built-in default). port: the stimulator's serial
    port. markers: the marker stream spec (``lsl:NAME``, ``vicon:HOST[/SUBJECT]``,
    ``c3d:FILE``; None: the scenario's own ``!LiveMarkers`` source); imu: a live foot-worn IMU
    stream (``lsl:NAME``; the controller then takes its clearance from it, the markers'
    logged beside, ``docs/imu.md``; None: the scenario's); ``c3d_loop`` plays a
    ``c3d:`` stream again at its end. out: the log's folder. participant: replaces the
    scenario's. duration_s: the run's length [s] (None: the scenario's). on_fault: ``stop`` or
    ``continue`` at a latched fault. pacing: ``frames`` or ``wall``. session: the participant's
    session file (its calibrations). force_start: start despite failed pre-flight checks.
    preflight_s: the pre-flight marker window [s]. realtime_priority: ask for SCHED_FIFO.
    """

    scenario: Path | None
    port: str
    markers: str | None = None
    imu: str | None = None
    c3d_loop: bool = False
    out: Path = DEFAULT_OUT
    participant: str | None = None
    duration_s: float | None = None
    on_fault: str = "stop"
    pacing: str = "frames"
    session: Path | None = None
    force_start: bool = False
    preflight_s: float = 2.0
    realtime_priority: bool = True


@dataclass(frozen=True)
class RecordingResult:
    """What one recording produced: the real-time run's result (log, end, faults, timing), the
    pre-flight checks and the ground plane and shoe the clearance used."""

    run: RealtimeResult
    checks: list[Check] = field(default_factory=list)
    ground: str = ""

    @property
    def completed(self) -> bool:
        """The run reached its end or the operator stopped it (not a fault, not an error)."""
        reason = self.run.end_reason
        return reason == "completed" or reason.startswith("stopped")

    @property
    def exit_code(self) -> int:
        """0 for a completed or stopped run, 1 for a fault or an error."""
        return 0 if self.completed else 1


@dataclass(frozen=True)
class _Devices:
    """The recording's marker client and stimulator backend, made once from its station."""

    client: Any
    backend: Any


START_QUESTION = "Type 'start' to begin (anything else aborts): "


def record(request: RecordingRequest, console: Console) -> RecordingResult:
    """Run one recording (module docstring); ``UserInputError`` for a refusal."""
    from fesdiagram.builders.marker_sources import make_marker_client
    from fesdiagram.builders.stations.hardware import make_backend, make_imu_client
    from fesdiagram.runs.realtime import banner, c3d_session, hardware_station, run_realtime

    say = console.note
    scenario = _load(request, say)
    station = hardware_station(
        scenario, port=request.port, markers=request.markers, c3d_loop=request.c3d_loop,
        imu=request.imu is not None,
    )
    markerless = isinstance(station.markers, NoMarkers)
    if markerless:
        _without_markers(scenario, say)
    imu_client = make_imu_client(scenario)
    devices = _Devices(make_marker_client(station.markers, imu_client),
                       make_backend(scenario, station))
    geometry, static = (None, {})
    if isinstance(station.markers, C3dStream):
        geometry, static = c3d_session(devices.client)
    if markerless:
        checks, ground = _preflight_without_markers(request, station, devices, say)
        static["run/markerless"] = MARKERLESS_NOTE
    else:
        geometry, checks, ground = _preflight(request, scenario, station, devices, geometry,
                                              say)
    static["run/preflight"] = report(checks)
    static["run/ground_plane"] = ground
    if scenario.imu is not None:
        geometry, static["run/imu_mount"] = _imu_mounts(request, scenario, geometry)
        say(f"imu mount: {static['run/imu_mount']}")
    duration = float(request.duration_s if request.duration_s is not None
                     else scenario.duration_s)
    say(banner(scenario, station, duration_s=duration, on_fault=request.on_fault))
    if console.ask is not None:
        answer = console.ask(START_QUESTION) or ""
        if answer.strip().lower() != "start":
            raise RecordingRefused("not started (no confirmation; --yes skips the question)", [])
    stamp = time.strftime("%Y%m%d-%H%M%S")
    result = run_realtime(
        scenario,
        Path(request.out) / f"{scenario.name}_{stamp}.npz",
        station=station,
        client=devices.client,
        backend=devices.backend,
        geometry=geometry,
        on_fault=request.on_fault,
        duration_s=duration,
        static=static,
        pacing=request.pacing,
        realtime_priority=request.realtime_priority,
        imu_client=imu_client,
        verify_sides=not markerless,
    )
    return RecordingResult(result, checks, ground)


def _imu_mounts(request: RecordingRequest, scenario: Scenario,
                geometry: SessionGeometry | None) -> tuple[SessionGeometry | None, str]:
    """The geometry with the session file's calibrated IMU mounts (``imu_mount``, written by
    ``fesdiagram session --imu``) when it has them, and which mount the run uses (said on the
    terminal, logged as ``run/imu_mount``); else the scenario's ``imu.mount``."""
    import dataclasses

    from fesdiagram.lab.session_file import read_session, session_imu_mounts
    from fesdiagram.scenario.schema import resolved_participant

    found = None
    if request.session is not None:
        found = session_imu_mounts(read_session(request.session), where=str(request.session))
    if found is None:
        mount = scenario.imu.mount
        where = "on the instep" if mount.position_m is None else f"at {mount.position_m} m"
        return geometry, (f"the scenario's imu.mount ({where}, rpy {mount.rpy_deg} deg; no "
                          "calibrated imu_mount in a --session file)")
    mounts, how = found
    if geometry is None:
        geometry = SessionGeometry.of_participant(resolved_participant(scenario),
                                                  scenario.slope_deg)
    return dataclasses.replace(geometry, imu_mounts=mounts), f"calibrated, {how}"


MARKERLESS_NOTE = (
    "no markers (!NoMarkers): the gait phase and the clearance from the foot IMUs "
    "(gait_phase_source: imu, clearance_source: imu); the marker clearance, the marker and "
    "ground checks and the side check have no markers and hold; the stream age the "
    "supervisor watches is the IMU's, and each leg is held while its IMU is lost or its "
    "clearance invalid"
)
"""Said on the terminal and logged (``run/markerless``) when a run has no markers."""


def _without_markers(scenario: Scenario, say: Callable[[str], None]) -> None:
    """A run without markers takes its gait phase and clearance from the IMUs, and says so;
    ``UserInputError`` when the scenario has no ``imu`` section (``--imu`` gives one)."""
    if scenario.imu is None:
        raise UserInputError("markers: none given (no --markers, no !LiveMarkers station): a "
                             "run without markers needs the foot IMUs, --imu lsl:NAME")
    scenario.gait_phase_source = "imu"
    scenario.clearance_source = "imu"
    say(MARKERLESS_NOTE)


def _preflight_without_markers(
    request: RecordingRequest, station: LiveMarkers, devices: _Devices,
    say: Callable[[str], None],
) -> tuple[list[Check], str]:
    """The pre-flight of a run without markers: the stimulator (the IMU stream is checked at
    the start: its first sample and the static pose, ``fesdiagram/runs/realtime/imu_start.py``);
    ``UserInputError`` on a FAIL without ``force_start``."""
    from fesdiagram.lab.preflight import stimulator_check

    checks = [Check("markers", True, "none: the run goes on the foot IMUs alone"),
              stimulator_check(devices.backend, str(getattr(station.stimulator, "port", "")))]
    say(report(checks))
    _refuse_failed(request, checks, say)
    return checks, "none (no markers: the IMU clearance's own ground, the scenario's slope)"


def _refuse_failed(request: RecordingRequest, checks: list[Check],
                   say: Callable[[str], None]) -> None:
    """``RecordingRefused`` when a check failed and ``force_start`` was not given."""
    failed = [c.name for c in checks if not c.passed]
    if failed:
        if not request.force_start:
            raise RecordingRefused(
                f"pre-flight FAILED ({', '.join(failed)}): not started; fix them, or pass "
                "--force-start to start anyway",
                [c for c in checks if not c.passed],
            )
        say(f"starting despite FAILED checks ({', '.join(failed)}): --force-start")


def _load(request: RecordingRequest, say: Callable[[str], None]) -> Scenario:
    """The recording's scenario, loaded once: the participant the request names, with the
    session file's identified muscles (``identify --hardware``) when it has them."""
    from fesdiagram.lab.session_file import read_session, session_muscles
    from fesdiagram.scenario.loading import load_scenario

    muscles = None
    if request.session:
        muscles = session_muscles(read_session(request.session), where=str(request.session))
    imu = None
    if request.imu is not None:
        from fesdiagram.scenario.marker_specs import parse_imu_spec

        imu = parse_imu_spec(request.imu)
    scenario = load_scenario(request.scenario, participant=request.participant, muscles=muscles,
                             imu=imu)
    if muscles is not None:
        say(f"muscles: u_thr/u_max from {request.session} (identified {muscles.identified_utc})")
    return scenario


def _preflight(
    request: RecordingRequest,
    scenario: Scenario,
    station: LiveMarkers,
    devices: _Devices,
    geometry: SessionGeometry | None,
    say: Callable[[str], None],
) -> tuple[SessionGeometry | None, list[Check], str]:
    """Run the pre-flight checks on the recording's devices and report them;
    ``UserInputError`` on a FAIL without ``force_start``. Returns the run's clearance geometry
    (the session's belt plane for live markers, when calibrated), the checks, and which ground
    plane and shoe the clearance uses."""
    from fesdiagram.lab.session_file import read_session

    c3d = isinstance(station.markers, C3dStream)
    session = read_session(request.session) if request.session else None
    shoes, shoe_text, calibrated = _shoes(request, scenario, session, geometry)
    try:
        limits = PreflightLimits(window_s=request.preflight_s)
    except ValueError as exc:
        raise UserInputError(f"--preflight-s: {exc}") from None
    plane, plane_text, from_session = _run_plane(request, scenario, session, geometry)
    source = (f"{request.session}, calibrated for {scenario.slope_deg:+g} deg" if from_session
              else plane_text)
    checks = run_preflight(
        devices.client,
        devices.backend,
        shoes=shoes,
        slope_deg=scenario.slope_deg,
        session=session,
        session_name=str(request.session),
        c3d=c3d,
        port=str(getattr(station.stimulator, "port", "")),
        set_up=_ground_set_up(scenario, plane, source),
        limits=limits,
        not_recorded=_not_recorded(devices.client) if c3d else (),
    )
    say(report(checks))
    _refuse_failed(request, checks, say)
    if c3d:
        ground = "the recording's session calibration (c3d:)"
    elif from_session:
        geometry, ground = SessionGeometry(shoes, plane), plane_text
    else:
        ground = f"uncalibrated: the ideal {scenario.slope_deg:+g} deg plane through the origin"
        if calibrated:  # a calibrated shoe over the ideal plane (--force-start)
            geometry = SessionGeometry(shoes, plane)
    return geometry, checks, f"{ground}; shoe: {shoe_text}"


class RecordingRefused(UserInputError):
    """The recording was refused before anything was stimulated: a pre-flight FAIL (not
    ``--force-start``; ``failed``: the checks that failed) or no confirmation (none)."""

    def __init__(self, message: str, failed: list[Check]) -> None:
        super().__init__(message)
        self.failed = failed


def _run_plane(
    request: RecordingRequest,
    scenario: Scenario,
    session: dict[str, Any] | None,
    geometry: SessionGeometry | None,
) -> tuple[Any, str, bool]:
    """The ground plane the run's clearance will use, its description, and whether it is the
    session's calibrated one: a ``c3d:`` stream's own floor; the session file's belt plane for
    the scenario's slope; else the ideal slope plane through the origin."""
    from fesdiagram.lab.session_file import ground_plane
    from systems.ground_plane import GroundPlane

    slope = scenario.slope_deg
    if geometry is not None:
        return geometry.floor, "the recording's own session calibration", False
    if session is not None:
        try:
            plane = ground_plane(session, slope, where=str(request.session))
        except UserInputError:
            pass
        else:
            return plane, (f"{request.session} at {slope:+g} deg: point {plane.point.tolist()} "
                           f"m, normal {plane.normal.tolist()}"), True
    return GroundPlane.from_slope(slope), f"uncalibrated: the ideal {slope:+g} deg plane", False


def _ground_set_up(scenario: Scenario, plane: Any, text: str) -> GroundSetUp:
    """The ground the pre-flight checks the walk against, with the run's own parameters (the
    gait phase, the ground and marker monitors of the scenario's plan)."""
    from fesdiagram.scenario.plan import make_plan
    from systems.gait_phase import GaitPhaseParams

    plan = make_plan(scenario)
    gait = GaitPhaseParams(method=scenario.gait_phase.method,
                           toe_off_lead_s=scenario.gait_phase.toe_off_lead_s)
    return GroundSetUp(plane, text, gait, plan.ground_check, plan.marker_check)


def _shoes(
    request: RecordingRequest,
    scenario: Scenario,
    session: dict[str, Any] | None,
    geometry: SessionGeometry | None,
) -> tuple[dict[str, Any], str, bool]:
    """The shoes the recording's clearance uses, where they come from (a ``c3d:`` stream's
    session calibration, else the session file's calibrated shoe, else the participant's), and
    whether the session file has a calibrated shoe."""
    from fesdiagram.lab.session_file import session_shoes
    from fesdiagram.scenario.schema import resolved_participant
    from systems.shoe import participant_shoes

    calibrated = session_shoes(session, where=str(request.session)) if session else None
    has_shoe = calibrated is not None
    if geometry is not None:
        return dict(geometry.shoes), "the recording's session calibration (c3d:)", has_shoe
    if calibrated is not None:
        assert session is not None
        return calibrated, f"{request.session}: {session['shoe']['mesh']}", has_shoe
    person = resolved_participant(scenario)
    shoes = participant_shoes(person.shoe_mesh, person.shoe_markers)
    return shoes, shoes["right"].source, has_shoe


def _not_recorded(client: Any) -> tuple[str, ...]:
    """Layout markers a ``c3d:`` recording never carries: named by the pre-flight, not failed
    (no labelling can fix a file)."""
    import numpy as np

    from systems.markers import MARKER_LABELS

    seen = np.isfinite(client.recording.markers.reshape(-1, len(MARKER_LABELS), 3))
    return tuple(
        m for m, s in zip(MARKER_LABELS, seen.all(axis=2).any(axis=0), strict=True) if not s
    )
