"""The typed plan of blocks: one function turns (scenario, participant) into every block's settings.

:func:`make_plan` is the only place a scenario's sections meet a participant's calibration. Each
block's YAML-facing configuration is the block's own dataclass (``systems/``), embedded in the
scenario; here it is combined with what is not configuration: the muscle's calibration
(``u_thr_us``, ``u_max_us``), the stage offset of its update (``systems/control_stages.py``) and
the gate's seed. The plan is pure data (no Drake system is built), so loading a scenario can make
it once to report a value a block rejects before anything runs, without importing a builder.
The controller builder (``fesdiagram/builders/controller.py``) builds the Diagram from it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from fesdiagram.scenario.run_setup import RunSetup
from fesdiagram.scenario.schema import (
    C3dReplay,
    LiveMarkers,
    Scenario,
    SimulatedWalker,
    clearance_source,
    condition_controllers,
    gait_phase_source,
    resolved_participant,
)
from systems.assist_as_needed import AssistAsNeededConfig, check_calibration
from systems.channels import CHANNELS, MUSCLES, channel_name
from systems.clearance_estimator import ClearanceParams
from systems.control_stages import ControlStages
from systems.ground_monitor import GroundMonitorParams
from systems.ilc import IterativeLearningConfig
from systems.imu.clearance_estimator import ImuClearanceParams
from systems.imu.config import ImuConfig, LslImu
from systems.marker_monitor import MarkerMonitorParams
from systems.markers import LEGS
from systems.plant.participant import Participant
from systems.safety_supervisor import SafetySupervisorParams
from systems.stimulation_gate import StimulationGateParams
from systems.trapezoid import TrapezoidParams


@dataclass(frozen=True)
class AssistAsNeededPlan:
    """The assist-as-needed controller of one channel: its config and this TA's calibration."""

    config: AssistAsNeededConfig
    u_thr_us: float
    u_max_us: float
    offset_s: float


@dataclass(frozen=True)
class IterativeLearningPlan:
    """The iterative learning controller of one TA: its config and this TA's calibration."""

    config: IterativeLearningConfig
    u_thr_us: float
    u_max_us: float
    offset_s: float


@dataclass(frozen=True)
class ChannelPlan:
    """What drives one channel: the controller kind and its block settings (None for none)."""

    channel: str
    kind: str
    params: TrapezoidParams | AssistAsNeededPlan | IterativeLearningPlan | None
    current_ma: float


@dataclass(frozen=True)
class ImuPlan:
    """The foot-worn IMU's estimators (a scenario with an ``imu`` section): the section, the
    estimator's settings (the phase stage, so the clearance is on the port for the same
    step's controllers, as the marker estimator's), the ground's velocity under the feet
    [m/s] and whether the controller takes its clearance from it (``clearance_source``)."""

    config: ImuConfig
    estimator: ImuClearanceParams
    ground_velocity_m_s: tuple[float, float, float]
    controls: bool
    replay: bool = False
    """The run replays a recording: its IMU is synthesised on the session's shoes."""
    gait_phase: bool = False
    """The gait phase comes from the IMU (``gait_phase_source: imu``,
    ``systems/imu/gait_events.py``) instead of the markers."""


def belt_velocity(scenario: Scenario, station: object) -> tuple[float, float, float]:
    """The ground's velocity under the feet [m/s]: a treadmill belt's,
    ``-v (cos a, 0, sin a)`` for the simulated walker and a live session (on the lab's
    treadmill at the scenario's speed and slope); 0 for a replay (the shipped recordings are
    overground)."""
    if isinstance(station, C3dReplay):
        return (0.0, 0.0, 0.0)
    a = math.radians(scenario.slope_deg)
    v = scenario.speed_m_s
    return (-v * math.cos(a), 0.0, -v * math.sin(a))


def imu_plan(scenario: Scenario, stages: ControlStages, station: object) -> ImuPlan | None:
    """The IMU plan of a scenario run against ``station`` (None: no ``imu`` section).
    ``ValueError`` naming the field when the section does not fit the station: a live one
    needs ``source: !LslImu``; the simulated walker moves once per tick (100 Hz). The other
    stations make their own IMU whatever the ``source`` (a file that runs live simulates)."""
    if scenario.imu is None:
        return None
    if isinstance(station, LiveMarkers) and not isinstance(scenario.imu.source, LslImu):
        raise ValueError("field 'imu.source': got !StationImu, a live station (!LiveMarkers) "
                         "needs !LslImu {name: STREAM} (or 'fesdiagram run --imu lsl:NAME')")
    if isinstance(station, SimulatedWalker) and scenario.imu.rate_hz != 100.0:
        raise ValueError(f"field 'imu.rate_hz': got {scenario.imu.rate_hz!r}, the simulated "
                         "walker moves once per 10 ms tick, allowed 100 Hz")
    return ImuPlan(scenario.imu, ImuClearanceParams(offset_s=stages.offset_s("phase")),
                   belt_velocity(scenario, station), clearance_source(scenario) == "imu",
                   isinstance(station, C3dReplay), gait_phase_source(scenario) == "imu")


@dataclass(frozen=True)
class ControllerPlan:
    """Everything the controller diagram is built from (pure data, built before any system)."""

    channels: dict[str, ChannelPlan]
    gates: dict[str, StimulationGateParams]
    supervisor: SafetySupervisorParams
    stages: ControlStages = field(default_factory=ControlStages)
    ground_check: GroundMonitorParams = field(default_factory=GroundMonitorParams)
    marker_check: MarkerMonitorParams = field(default_factory=MarkerMonitorParams)
    imu: ImuPlan | None = None


def _calibration(participant: Participant, channel: str) -> tuple[float, float]:
    m = participant.muscle(channel)
    return float(m.u_thr_us), float(m.u_max_us)


def control_stages(scenario: Scenario, setup: RunSetup | None = None) -> ControlStages:
    """The stage timing of the scenario's diagram (``stage_spacing_s``, or the run's: a
    real-time run stages its steps, ``fesdiagram/runs/realtime/runner.py``)."""
    spacing = scenario.stage_spacing_s if setup is None else setup.stage_spacing_of(scenario)
    try:
        return ControlStages(spacing_s=float(spacing))
    except ValueError as exc:
        raise ValueError(f"stage_spacing_s: {exc}") from None


def make_plan(
    scenario: Scenario, participant: Participant | None = None, *, setup: RunSetup | None = None
) -> ControllerPlan:
    """Every block's settings for a loaded scenario and its participant (default: the one the
    scenario was loaded with), with the run's control stages (``setup``; None: the
    scenario's). Raises ``ValueError`` naming the channel, the scenario section and the field
    when a block rejects a value."""
    participant = participant if participant is not None else resolved_participant(scenario)
    kinds = condition_controllers(scenario)
    stages = control_stages(scenario, setup)
    control_offset = stages.offset_s("control")
    channels: dict[str, ChannelPlan] = {}
    for leg in LEGS:
        for muscle in MUSCLES:
            ch = channel_name(muscle, leg)
            kind = kinds[leg][muscle]
            params: TrapezoidParams | AssistAsNeededPlan | IterativeLearningPlan | None = None
            u_thr, u_max = _calibration(participant, ch)
            where = (
                f"{ch} ({kind}; section '{kind}' with participant {scenario.participant}'s "
                f"u_thr_us {u_thr:g}, u_max_us {u_max:g})"
            )
            try:
                if kind == "trapezoid":
                    params = scenario.trapezoid.params(
                        muscle, u_thr_us=u_thr, u_max_us=u_max, offset_s=control_offset
                    )
                elif kind == "assist_as_needed":
                    check_calibration(u_thr, u_max)
                    params = AssistAsNeededPlan(
                        scenario.assist_as_needed, u_thr, u_max, control_offset
                    )
                elif kind == "ilc":
                    if muscle != "ta":
                        raise ValueError("the iterative learning controller drives a TA only")
                    check_calibration(u_thr, u_max)
                    params = IterativeLearningPlan(scenario.ilc, u_thr, u_max, control_offset)
            except ValueError as exc:
                raise ValueError(f"{where}: {exc}") from None
            current = scenario.stimulation.current_ma if kind != "none" else 0.0
            channels[ch] = ChannelPlan(ch, kind, params, current)
    gates = {
        leg: StimulationGateParams(
            probability=scenario.delivery_probability,
            seed=int(getattr(scenario.seeds, f"gate_{leg}")),
            num_channels=len(MUSCLES),  # a leg's TA and GS share one draw per cycle
            offset_s=stages.offset_s("delivery"),
        )
        for leg in LEGS
    }
    try:
        supervisor = scenario.supervisor.params(
            u_max_us=[_calibration(participant, ch)[1] for ch in CHANNELS],
            frequency_hz=scenario.stimulation.frequency_hz,
            offset_s=stages.offset_s("delivery"),
        )
    except ValueError as exc:
        raise ValueError(f"supervisor: {exc}") from None
    # the set-up checks read the markers of the step the phase stage latched; a frame whose
    # shoe fit the clearance estimator would refuse is not theirs either
    residual = ClearanceParams().residual_threshold_m
    try:
        ground_check = scenario.ground_check.params(
            offset_s=stages.offset_s("phase"), max_residual_m=residual
        )
    except ValueError as exc:
        raise ValueError(f"ground_check: {exc}") from None
    try:
        marker_check = scenario.marker_check.params(
            offset_s=stages.offset_s("phase"), bad_residual_m=residual
        )
    except ValueError as exc:
        raise ValueError(f"marker_check: {exc}") from None
    station = (setup or RunSetup()).station_of(scenario)
    return ControllerPlan(channels, gates, supervisor, stages, ground_check, marker_check,
                          imu_plan(scenario, stages, station))
