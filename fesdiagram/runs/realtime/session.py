"""Session set-up of a hardware run: its station from the flags, a C3D stream's session
geometry, the banner.

The scenario is loaded once and not edited: a hardware run takes its ``!LiveMarkers`` station
(the scenario's own, or the one ``--markers`` and ``--port`` name: :func:`hardware_station`) as
an argument, beside the scenario (:func:`fesdiagram.runs.realtime.runner.realtime_setup`).
"""

from __future__ import annotations

import copy
from typing import Any

from fesdiagram.builders.geometry import SessionGeometry
from fesdiagram.errors import UserInputError
from fesdiagram.runs.realtime.runner import realtime_setup
from fesdiagram.scenario.schema import C3dStream, LiveMarkers, NoMarkers, RehaMove3, Scenario
from systems.channels import CHANNELS, CONTROL_PERIOD_S


def hardware_station(
    scenario: Scenario, *, port: str, markers: str | None = None, c3d_loop: bool = False,
    imu: bool = False,
) -> LiveMarkers:
    """The ``!LiveMarkers`` station of the command-line flags: ``--markers`` (a spec; None =
    the scenario's own ``!LiveMarkers`` source; with ``imu``, a live IMU stream given, and no
    such source, ``!NoMarkers``: the IMUs alone; else an error naming ``--markers``),
    ``--port`` (the RehaMove3's serial port), ``--c3d-loop``. The scenario is not changed."""
    from fesdiagram.scenario.marker_specs import parse_marker_spec

    if markers is None:
        station = scenario.station
        if not isinstance(station, LiveMarkers) and imu:
            station = LiveMarkers(markers=NoMarkers())
        if not isinstance(station, LiveMarkers):
            raise UserInputError(
                f"--markers: missing; the scenario's station is !{type(station).__name__}, so "
                "name the motion-capture stream: --markers lsl:NAME, --markers vicon:HOST or "
                "--markers c3d:FILE"
            )
        source = copy.deepcopy(station.markers)
        if isinstance(source, C3dStream) and c3d_loop:
            source.loop = True
    else:
        source = parse_marker_spec(markers, loop=c3d_loop)
    if not port:
        raise UserInputError("--port: missing; name the stimulator's serial port")
    return LiveMarkers(markers=source, stimulator=RehaMove3(port=port))


def c3d_session(client: Any) -> tuple[SessionGeometry, dict[str, str]]:
    """Session geometry and static log keys for a C3D stream client (markers ``c3d:FILE``).

    Public recordings carry no shoe scan, so the clearance needs the recording's own session
    calibration (as ``fesdiagram replay`` does): returns ``(geometry, static)`` with
    ``recording/label_map`` and ``recording/calibration`` for the log.
    """
    from fesdiagram.runs.replay import recording_calibration, session_geometry

    recording = client.recording
    geometry, calibration = session_geometry(recording.resampled(CONTROL_PERIOD_S))
    static = {
        "recording/label_map": recording.label_map_yaml(),
        "recording/calibration": recording_calibration(calibration, "session").to_yaml(),
    }
    return geometry, static


def banner(scenario: Scenario, station: LiveMarkers, *, duration_s: float, on_fault: str) -> str:
    """The confirmation text printed before a hardware run on ``station``: port, markers,
    channels, limits."""
    from fesdiagram.scenario.marker_specs import describe
    from fesdiagram.scenario.plan import make_plan

    plan = make_plan(scenario, setup=realtime_setup(scenario, station))
    sup = plan.supervisor
    lines = [
        "=" * 72,
        "HARDWARE RUN: a real stimulator will deliver current.",
        f"  stimulator port : {station.stimulator.port}",
        f"  markers         : {describe(station.markers)}",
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
