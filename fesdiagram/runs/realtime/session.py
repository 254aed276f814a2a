"""Session set-up of a hardware run: its scenario, the C3D session geometry, the banner."""

from __future__ import annotations

import copy
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fesdiagram.errors import UserInputError
from fesdiagram.runs.realtime.runner import staged_for_hardware
from fesdiagram.scenario.loading import load_scenario, with_changes
from fesdiagram.scenario.schema import (
    C3dStream,
    LiveMarkers,
    MarkerSource,
    RecordingStimulator,
    RehaMove3,
    Scenario,
)
from systems.channels import CHANNELS, CONTROL_PERIOD_S


@dataclass(frozen=True)
class HardwareConfig:
    """What a hardware run adds beside its scenario: the marker source and the stimulator.

    The command line builds it (``fesdiagram run --markers ... --port ...``,
    :func:`hardware_config`); the scenario file itself is not edited.
    """

    markers: MarkerSource
    stimulator: RehaMove3 | RecordingStimulator


def hardware_config(
    scenario: Scenario, *, port: str, markers: str | None = None, c3d_loop: bool = False
) -> HardwareConfig:
    """The hardware config of the command-line flags: ``--markers`` (a spec; None = the
    scenario's own ``!LiveMarkers`` source, else an error naming ``--markers``), ``--port`` (the
    RehaMove3's serial port), ``--c3d-loop``."""
    from fesdiagram.builders.marker_sources import parse_marker_spec

    if markers is None:
        station = scenario.station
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
    return HardwareConfig(markers=source, stimulator=RehaMove3(port=port))


def run_scenario(scenario: Scenario, hardware: HardwareConfig) -> Scenario:
    """The scenario a hardware run executes and logs: a copy of ``scenario`` with the station
    ``!LiveMarkers`` of ``hardware``, ``runner: hardware``, staged (:func:`staged_for_hardware`).
    Its parts are valid already (the loaded scenario and the config), so nothing is re-read."""
    station = LiveMarkers(
        markers=copy.deepcopy(hardware.markers), stimulator=copy.deepcopy(hardware.stimulator)
    )
    return staged_for_hardware(with_changes(scenario, station=station, runner="hardware"))


def hardware_scenario(
    scenario_path: str | Path | None,
    *,
    port: str,
    markers: str | None = None,
    participant: str | None = None,
    c3d_loop: bool = False,
) -> Scenario:
    """Load ``scenario_path`` (default: the built-in scenario) and return the scenario of a
    hardware run with these flags (:func:`hardware_config`, :func:`run_scenario`)."""
    scenario = load_scenario(scenario_path, participant=participant)
    config = hardware_config(scenario, port=port, markers=markers, c3d_loop=c3d_loop)
    return run_scenario(scenario, config)


def c3d_session(client: Any) -> tuple[Any, dict[str, str]]:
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


def banner(scenario: Scenario, *, duration_s: float, on_fault: str) -> str:
    """The confirmation text printed before a hardware run: port, markers, channels, limits."""
    from fesdiagram.builders.marker_sources import describe
    from fesdiagram.scenario.plan import make_plan

    plan = make_plan(scenario)
    sup = plan.supervisor
    station = scenario.station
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
