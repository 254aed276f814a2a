"""Session set-up of a hardware run: its scenario, the C3D session geometry, the banner."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from fesdiagram.errors import UserInputError
from fesdiagram.realtime.runner import staged_for_hardware
from fesdiagram.scenario import Scenario
from systems.channels import CHANNELS, CONTROL_PERIOD_S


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
