"""Controller builders: one per condition, each a Drake Diagram that knows nothing of the station.

Per leg: ``clearance_<leg>`` (ClearanceEstimator, its ``estimate`` port split into clearance
and validity by the C++ Demultiplexer ``clearance_split_<leg>``) and ``gait_phase_<leg>``
(GaitPhaseEstimator) read the station's markers; ``ta_<leg>`` and ``gs_<leg>`` are the channel
controllers the scenario names (TrapezoidGenerator, AssistAsNeededController,
IterativeLearningController, whose ``stimulated_cycle`` input is the leg's gate's draw so that
catch cycles teach it nothing, or nothing); ``gate_<leg>`` (StimulationGate, 2 channels: the
leg's TA and GS share one draw per cycle, as the paper stimulates "the targeted muscles" of a
cycle with probability 0.25). Then, in C++ primitives: ``pulse_split_<leg>`` (Demultiplexer)
splits each leg's gated TA and GS pulse widths, ``stimulation_mux`` (Multiplexer) gathers them
in the ``stimulation`` layout of ``systems/channels.py`` (``CHANNELS`` order) with the constant
currents (``currents``, ConstantVectorSource), ``supervisor_health`` (Multiplexer) gathers
marker age, both legs' clearance validity, the device status and the set-up checks into the
supervisor's ``health`` input, and ``supervisor`` (SafetySupervisor) limits or zeroes them
before the exported ``stimulation`` output. The set-up checks read the same markers:
``ground_check`` (GroundMonitor, with ``ground_check_gait`` gathering both legs' phase and cycle
count: the belt against the ground plane) and ``marker_check`` (MarkerMonitor: a slipped or
swapped shoe marker).

Exported ports (the controller's contract with the top builder, ``fesdiagram/builders/diagram.py``):

==========================  ====  =====  ====================================================
port                        dir   size   unit / meaning
==========================  ====  =====  ====================================================
``markers``                 in    3M     m, the layout of ``systems/markers.py`` (M markers)
``marker_age``              in    1      s
``device_fault``            in    1      ``DeviceStatus`` of the stimulator
``stimulation``             out   8      us then mA, after gate and supervisor
``fault``                   out   1      ``Fault`` flags (latched)
``<leg>.clearance``         out   1      m, estimated (NaN invalid)
``<leg>.clearance_valid``   out   1      0/1
``<leg>.phase``             out   1      ``Phase`` code
``<leg>.cycle_index``       out   1      heel strikes counted
``<leg>.toe_off``           out   1      0/1 one-step flag
``<leg>.heel_strike``       out   1      0/1 one-step flag
``<leg>.mid_stance``        out   1      0/1 one-step flag
``<leg>.stimulated_cycle``  out   1      0/1, the gate's draw for this cycle
``ground_slope_error_deg``  out   2      deg, per foot: the belt's foot-flat slope vs plane
``marker_check``            out   2      per shoe: the marker monitor's code (0 = fine)
``shoe_fit_residual_m``     out   2      m, per shoe: the labelled fit's RMS residual
==========================  ====  =====  ====================================================

With an ``imu`` section (``docs/imu.md``) the controller also has the input ``imu`` (the
station's feet's IMU), split per foot into ``imu_clearance_<leg>`` (ImuClearanceEstimator,
``fesdiagram/builders/imu.py``), and exports their signals (``fesdiagram.logs.keys.IMU_SIGNALS``);
with ``clearance_source: imu`` the leg's ``clearance`` and ``clearance_valid`` are the IMU's.

The Diagram is built from the plan of blocks (``fesdiagram/scenario/plan.py``: the scenario's
block sections with the participant's calibration and the stage offsets) and the clearance
geometry (``fesdiagram/builders/geometry.py``); this module only wires. The per-leg signals are
``fesdiagram.logs.LEG_SIGNALS``, the one list the top diagram logs.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from fesdiagram.builders.geometry import SessionGeometry
from fesdiagram.logs.keys import CHECK_SIGNALS, IMU_SIGNALS, LEG_SIGNALS
from fesdiagram.scenario.plan import (
    AssistAsNeededPlan,
    ChannelPlan,
    ControllerPlan,
    IterativeLearningPlan,
    make_plan,
)
from fesdiagram.scenario.schema import Scenario, resolved_participant
from systems.batch import add_gather, add_split, shared
from systems.channels import CHANNELS, MUSCLES, NUM_CHANNELS, channel_index, channel_name
from systems.markers import LEGS

PHASE_SIGNALS: tuple[str, ...] = ("phase", "cycle_index", "toe_off", "heel_strike", "mid_stance")
"""The gait phase's outputs, the same from either detector (``gait_phase_source``)."""
CLEARANCE_DRIVEN: tuple[str, ...] = ("assist_as_needed", "ilc")
"""The channel controllers that read the clearance; with ``clearance_source: imu`` the
supervisor guards their leg with the IMU clearance's validity, the other legs (a trapezoid
needs only the markers' gait phase) with the markers'."""

__all__ = [
    "ChannelPlan",
    "ControllerPlan",
    "build_batch_controller",
    "build_controller",
    "make_controller",
]


# --------------------------------------------------------------------------------------------
# The instances of a batch
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Instances:
    """What one controller is built from: per instance (one recording each; ``batch`` of them,
    one for an ordinary run) its scenario, plan of blocks and clearance geometry."""

    scenarios: tuple[Scenario, ...]
    plans: tuple[ControllerPlan, ...]
    geometries: tuple[SessionGeometry, ...]
    imu_preludes: tuple[Any, ...] = ()
    """Per instance what its foot-worn IMUs read before t = 0 (2, S, 6), or None (a live
    session's); only with an ``imu`` section (``fesdiagram/builders/imu.py``)."""

    @property
    def batch(self) -> int:
        return len(self.scenarios)

    def channel(self, channel: str) -> list[ChannelPlan]:
        """Each instance's plan of ``channel``; they share its kind (the condition's shape)."""
        plans = [plan.channels[channel] for plan in self.plans]
        shared(f"controllers ({channel})", plans, key=lambda ch: ch.kind)
        return plans


# --------------------------------------------------------------------------------------------
# One leg
# --------------------------------------------------------------------------------------------


@dataclass
class _Leg:
    """One leg's systems and the ports the rest of the controller wires."""

    clearance: Any  # ClearanceEstimator
    phase: Any  # GaitPhaseEstimator (None: the gait phase is the IMU's)
    signals: dict[str, Any]  # LEG_SIGNALS port name -> output port
    pulse_width_us: dict[str, Any]  # muscle -> its gated pulse width [us], one port (batch)


def _add_estimators(
    builder: Any, inst: _Instances, leg: str, marker_phase: bool = True
) -> tuple[Any, Any, dict[str, Any]]:
    """The leg's clearance estimator (its ``estimate`` split in C++) and, with
    ``marker_phase``, its marker gait-phase estimator (else None: the IMU's gives the phase);
    returns both systems and their output ports by signal name."""
    from systems.clearance_estimator import ClearanceEstimator
    from systems.gait_phase import GaitPhaseEstimator, GaitPhaseParams

    n = inst.batch
    clearance = builder.AddNamedSystem(
        f"clearance_{leg}",
        ClearanceEstimator([g.shoes[leg] for g in inst.geometries],
                           [g.floor for g in inst.geometries], leg, batch=n,
                           name=f"clearance_{leg}"),
    )
    # The estimator's one ``estimate`` port [clearance, clearance_valid], split in C++.
    estimate, (c_port, valid_port) = add_split(builder, f"clearance_split_{leg}", [1, 1], n)
    builder.Connect(clearance.GetOutputPort("estimate"), estimate)
    ports = {"clearance": c_port, "clearance_valid": valid_port}
    if not marker_phase:
        return clearance, None, ports
    params = [
        GaitPhaseParams(
            offset_s=plan.stages.offset_s("phase"),
            method=scenario.gait_phase.method,
            toe_off_lead_s=scenario.gait_phase.toe_off_lead_s,
        )
        for scenario, plan in zip(inst.scenarios, inst.plans, strict=True)
    ]
    phase = builder.AddNamedSystem(
        f"gait_phase_{leg}", GaitPhaseEstimator(leg, params, batch=n, name=f"gait_phase_{leg}")
    )
    ports.update({p: phase.GetOutputPort(p) for p in PHASE_SIGNALS})
    return clearance, phase, ports


def _add_channel(
    builder: Any, channels: list[ChannelPlan], name: str, ports: dict[str, Any]
) -> Any:
    """The controller of one channel (None for ``none``), its inputs wired from the leg's
    ``ports``; ``channels``: the channel's plan in each instance (one kind)."""
    from systems.assist_as_needed import AssistAsNeededController
    from systems.ilc import IterativeLearningController
    from systems.trapezoid import TrapezoidGenerator

    kind, n = channels[0].kind, len(channels)
    if kind == "trapezoid":
        system = builder.AddNamedSystem(
            name, TrapezoidGenerator([ch.params for ch in channels], batch=n, name=name)
        )
        builder.Connect(ports["phase"], system.GetInputPort("phase"))
        return system
    if kind not in ("assist_as_needed", "ilc"):
        return None
    # the two clearance-driven laws: the same calibration, stage offset and inputs
    laws: list[AssistAsNeededPlan | IterativeLearningPlan] = [ch.params for ch in channels]
    block = AssistAsNeededController if kind == "assist_as_needed" else (
        IterativeLearningController
    )
    system = builder.AddNamedSystem(
        name,
        block([law.config for law in laws],  # type: ignore[arg-type]
              u_thr_us=[law.u_thr_us for law in laws], u_max_us=[law.u_max_us for law in laws],
              offset_s=shared(f"{name} offset_s", [law.offset_s for law in laws]), batch=n,
              name=name),
    )
    for port in ("clearance", "clearance_valid", "phase"):
        builder.Connect(ports[port], system.GetInputPort(port))
    return system


def _add_gate(
    builder: Any,
    inst: _Instances,
    leg: str,
    channels: dict[str, Any],
    ports: dict[str, Any],
    learners: list[Any],
) -> tuple[Any, Any]:
    """The leg's gate over its TA and GS controllers (a channel without one sends 0), or, when
    the leg stimulates nothing, constant zeros and no drawn cycle; returns the leg's gated
    pulse widths (2 per instance: TA, GS) and its ``stimulated_cycle``. ``learners``: the leg's
    ILC blocks, whose ``stimulated_cycle`` input is the gate's draw (catch cycles teach them
    nothing)."""
    from pydrake.systems.primitives import ConstantVectorSource

    from systems.stimulation_gate import StimulationGate

    n = inst.batch
    if all(system is None for system in channels.values()):
        # Nothing to stimulate on this leg: no gate; both pulse widths are 0 and no cycle is
        # drawn (stimulated_cycle = 0), so the log does not claim stimulation that never was.
        zeros = builder.AddNamedSystem(
            f"no_stimulation_{leg}", ConstantVectorSource([0.0] * (len(MUSCLES) * n))
        )
        never = builder.AddNamedSystem(f"not_stimulated_{leg}", ConstantVectorSource([0.0] * n))
        return zeros.get_output_port(), never.get_output_port()
    inputs, gathered = add_gather(builder, f"pulse_mux_{leg}", [1] * len(MUSCLES), n)
    for i, muscle in enumerate(MUSCLES):
        system = channels[muscle]
        if system is None:
            zero = builder.AddNamedSystem(f"{muscle}_{leg}_off", ConstantVectorSource([0.0] * n))
            port = zero.get_output_port()
        else:
            port = system.GetOutputPort("pulse_width_us")
        builder.Connect(port, inputs[i])
    gate_name = f"gate_{leg}"
    gate = builder.AddNamedSystem(
        gate_name,
        StimulationGate([plan.gates[leg] for plan in inst.plans], batch=n, name=gate_name),
    )
    builder.Connect(ports["heel_strike"], gate.GetInputPort("heel_strike"))
    builder.Connect(gathered, gate.GetInputPort("pulse_width_us"))
    for system in learners:  # state-backed on both ends: no algebraic loop
        builder.Connect(gate.GetOutputPort("stimulated_cycle"),
                        system.GetInputPort("stimulated_cycle"))
    return gate.GetOutputPort("pulse_width_us"), gate.GetOutputPort("stimulated_cycle")


def _add_leg(builder: Any, inst: _Instances, leg: str, imu: dict[str, Any] | None) -> _Leg:
    """One leg's estimator, phase, channel controllers and gate; ``imu``: the leg's IMU
    estimator's ports (a scenario with an ``imu`` section), whose clearance the controllers
    take with ``clearance_source: imu`` (the markers' is then logged beside)."""
    imu_phase = imu is not None and "imu_phase" in imu
    clearance, phase, ports = _add_estimators(builder, inst, leg, marker_phase=not imu_phase)
    # the validity the supervisor guards the leg with: the clearance its controllers use
    ports["health_clearance_valid"] = ports["clearance_valid"]
    if imu is not None:
        ports["marker_clearance"] = ports["clearance"]
        ports["marker_clearance_valid"] = ports["clearance_valid"]
        ports.update(imu)
        if imu_phase:  # the gait phase from the IMU; its gait validity the sensor's being there
            ports.update({p: imu[f"imu_{p}"] for p in PHASE_SIGNALS})
            ports["health_gait"] = imu["imu_seen"]
        if shared("clearance_source", [plan.imu.controls for plan in inst.plans]):
            ports["clearance"] = imu["imu_clearance"]
            ports["clearance_valid"] = imu["imu_clearance_valid"]
            ta = inst.plans[0].channels[channel_name("ta", leg)].kind
            # a trapezoid needs only the gait phase: with the markers' it is guarded by the
            # markers' validity, with the IMU's (the leg on the IMU alone) by the IMU's
            if ta in CLEARANCE_DRIVEN or imu_phase:
                ports["health_clearance_valid"] = imu["imu_clearance_valid"]
    channels = {
        muscle: _add_channel(builder, inst.channel(channel_name(muscle, leg)),
                             f"{muscle}_{leg}", ports)
        for muscle in MUSCLES
    }
    learners = [channels[m] for m in MUSCLES
                if inst.plans[0].channels[channel_name(m, leg)].kind == "ilc"]
    gated, ports["stimulated_cycle"] = _add_gate(builder, inst, leg, channels, ports, learners)
    # the gated pair [TA, GS] split, so the channels can be gathered in CHANNELS order
    pair, pulses = add_split(builder, f"pulse_split_{leg}", [1] * len(MUSCLES), inst.batch)
    builder.Connect(gated, pair)
    return _Leg(clearance, phase, ports, dict(zip(MUSCLES, pulses, strict=True)))


# --------------------------------------------------------------------------------------------
# The controller
# --------------------------------------------------------------------------------------------


def _add_checks(builder: Any, inst: _Instances, legs: dict[str, _Leg]) -> tuple[Any, Any]:
    """The set-up checks on the markers: the ground monitor (fed both legs' phase and cycle
    count, gathered in C++) and the marker monitor, each with ``inst.batch`` instances (each
    instance's shoes, floor and check parameters); returns both (markers not yet wired)."""
    from systems.ground_monitor import GroundMonitor
    from systems.marker_monitor import MarkerMonitor

    n = inst.batch
    ground = builder.AddNamedSystem(
        "ground_check",
        GroundMonitor([g.shoes for g in inst.geometries], [g.floor for g in inst.geometries],
                      [plan.ground_check for plan in inst.plans], batch=n, name="ground_check"),
    )
    gait, gathered = add_gather(builder, "ground_check_gait", [1] * 4, n)
    for i, leg in enumerate(LEGS):
        builder.Connect(legs[leg].signals["phase"], gait[i])
        builder.Connect(legs[leg].signals["cycle_index"], gait[2 + i])
    builder.Connect(gathered, ground.GetInputPort("gait"))
    markers = builder.AddNamedSystem(
        "marker_check",
        MarkerMonitor([g.shoes for g in inst.geometries],
                      [plan.marker_check for plan in inst.plans], batch=n, name="marker_check"),
    )
    return ground, markers


def _add_supervisor(builder: Any, inst: _Instances, legs: dict[str, _Leg],
                    checks: tuple[Any, Any]) -> Any:
    """The stimulation gathered in ``CHANNELS`` order with the currents, into the supervisor
    with its health inputs (the set-up ``checks``' flags among them) and a reset that never
    fires; returns the supervisor."""
    from pydrake.systems.primitives import ConstantVectorSource

    from systems.safety_supervisor import HEALTH_FIELDS, SafetySupervisor

    n = inst.batch
    currents = builder.AddNamedSystem(
        "currents",
        ConstantVectorSource([plan.channels[ch].current_ma for plan in inst.plans
                              for ch in CHANNELS]),
    )
    inputs, gathered = add_gather(
        builder, "stimulation_mux", [1] * NUM_CHANNELS + [NUM_CHANNELS], n
    )
    for leg in LEGS:
        for muscle in MUSCLES:
            index = channel_index(channel_name(muscle, leg))
            builder.Connect(legs[leg].pulse_width_us[muscle], inputs[index])
    builder.Connect(currents.get_output_port(), inputs[NUM_CHANNELS])
    supervisor = builder.AddNamedSystem(
        "supervisor",
        SafetySupervisor([plan.supervisor for plan in inst.plans], batch=n, name="supervisor"),
    )
    builder.Connect(gathered, supervisor.GetInputPort("stimulation"))
    # The supervisor's ``health`` input (HEALTH_FIELDS), gathered in C++.
    health, health_out = add_gather(builder, "supervisor_health", [1] * len(HEALTH_FIELDS), n)
    builder.ExportInput(health[HEALTH_FIELDS.index("marker_age_s")], "marker_age")
    builder.ExportInput(health[HEALTH_FIELDS.index("device_fault")], "device_fault")
    for leg in LEGS:
        builder.Connect(
            legs[leg].signals["health_clearance_valid"],
            health[HEALTH_FIELDS.index(f"clearance_valid_{leg}")],
        )
    ground, markers = checks
    for field, system, port in (("ground_mismatch", ground, "ground_mismatch"),
                                ("marker_swap", markers, "marker_swap"),
                                ("marker_slip", markers, "marker_slip")):
        builder.Connect(system.GetOutputPort(port), health[HEALTH_FIELDS.index(field)])
    # each leg's gait markers (its PP2 and the pelvis): without them its gait phase holds
    seen, gait = add_split(builder, "gait_markers_split", [1, 1], n)
    builder.Connect(markers.GetOutputPort("gait_markers_seen"), seen)
    for i, leg in enumerate(LEGS):
        # (with the IMU's gait phase, its sensor being there: ``imu_seen``)
        builder.Connect(legs[leg].signals.get("health_gait", gait[i]),
                        health[HEALTH_FIELDS.index(f"gait_markers_{leg}")])
    builder.Connect(health_out, supervisor.GetInputPort("health"))
    reset = builder.AddNamedSystem("supervisor_reset", ConstantVectorSource([0.0] * n))
    builder.Connect(reset.get_output_port(), supervisor.GetInputPort("reset"))
    return supervisor


def _build(inst: _Instances, name: str) -> Any:
    """The controller Diagram of ``inst`` (one instance, or a batch of them)."""
    from pydrake.systems.framework import DiagramBuilder

    builder = DiagramBuilder()
    imu_legs: dict[str, Any] = {leg: None for leg in LEGS}
    if shared("imu section", [plan.imu is not None for plan in inst.plans]):
        from fesdiagram.builders.imu import add_imu_estimators

        imu_in, imu_legs = add_imu_estimators(builder, inst.scenarios, inst.plans,
                                              inst.geometries, inst.imu_preludes)
        builder.ExportInput(imu_in, "imu")
    legs = {leg: _add_leg(builder, inst, leg, imu_legs[leg]) for leg in LEGS}
    checks = _add_checks(builder, inst, legs)
    # One exported ``markers`` input fans out to both legs' estimators and phase detectors
    # and to the set-up checks.
    builder.ExportInput(legs["left"].clearance.GetInputPort("markers"), "markers")
    for system in (*(s for leg in LEGS for s in (legs[leg].clearance, legs[leg].phase)),
                   *checks):
        if system is not None and system is not legs["left"].clearance:
            builder.ConnectInput("markers", system.GetInputPort("markers"))
    supervisor = _add_supervisor(builder, inst, legs, checks)
    builder.ExportOutput(supervisor.GetOutputPort("stimulation"), "stimulation")
    builder.ExportOutput(supervisor.GetOutputPort("fault"), "fault")
    for leg in LEGS:
        for signal in LEG_SIGNALS:
            builder.ExportOutput(legs[leg].signals[signal.port], f"{leg}.{signal.port}")
        if imu_legs[leg] is not None:
            for signal in IMU_SIGNALS:
                builder.ExportOutput(legs[leg].signals[signal.port], f"{leg}.{signal.port}")
    ground, markers = checks
    outputs = {"ground_slope_error_deg": ground.GetOutputPort("slope_error_deg"),
               "marker_check": markers.GetOutputPort("marker_check"),
               "shoe_fit_residual_m": markers.GetOutputPort("fit_residual_m")}
    for check in CHECK_SIGNALS:
        builder.ExportOutput(outputs[check.port], check.port)
    diagram = builder.Build()
    diagram.set_name(name)
    return diagram


def build_controller(
    scenario: Scenario,
    *,
    name: str = "controller",
    plan: ControllerPlan | None = None,
    geometry: SessionGeometry | None = None,
    imu_prelude: Any = None,
) -> Any:
    """The controller Diagram for any per-channel combination (the per-condition builders call
    this with the condition's defaults already folded into ``scenario.controllers``).

    plan: the plan of blocks (default: :func:`make_plan` of the scenario). geometry: a session's
    shoes and floor (default: the participant's shoes over the scenario's slope plane).
    imu_prelude: with an ``imu`` section, what the station's IMUs read before t = 0 (2, S, 6;
    ``fesdiagram.builders.imu.estimator_prelude``, which ``make_diagram`` passes);
    ``NO_PRELUDE``: none (a live session: the estimators start at the first stance, or from the
    static pose the runner records); None: the scenario's own simulated walker's, or none."""
    from fesdiagram.builders.imu import NO_PRELUDE

    plan = plan if plan is not None else make_plan(scenario)
    if geometry is None:
        geometry = _participant_geometry(scenario)
    if plan.imu is not None and imu_prelude is None:
        imu_prelude = _simulated_prelude(scenario)
    if isinstance(imu_prelude, str) and imu_prelude == NO_PRELUDE:
        imu_prelude = None
    return _build(_Instances((scenario,), (plan,), (geometry,), (imu_prelude,)), name)


def _simulated_prelude(scenario: Scenario) -> Any:
    """The prelude of the scenario's own station's IMUs when it is the simulated walker
    (None otherwise)."""
    from fesdiagram.builders.imu import estimator_prelude, station_shoes
    from fesdiagram.scenario.schema import SimulatedWalker

    if not isinstance(scenario.station, SimulatedWalker):
        return None
    return estimator_prelude(scenario, scenario.station, station_shoes(scenario))


def build_batch_controller(
    scenarios: Sequence[Scenario],
    *,
    name: str = "controller",
    plans: Sequence[ControllerPlan] | None = None,
) -> Any:
    """The controller Diagram of ``len(scenarios)`` recordings of one condition shape
    (``fesdiagram/builders/batch_shape.py``) in one batch: every block built with ``batch =
    N`` and each instance's parameters (calibration, seeds, shoes over its slope plane), every
    port N times its one-recording size, instance-major (``docs/ports.md``, "Batches").

    plans: each recording's plan of blocks (default: :func:`make_plan` of each scenario).
    Raises ``ValueError`` naming what differs when two recordings do not share a shape."""
    if plans is None:
        plans = [make_plan(s) for s in scenarios]
    inst = _Instances(tuple(scenarios), tuple(plans),
                      tuple(_participant_geometry(s) for s in scenarios),
                      tuple(_simulated_prelude(s) if p.imu is not None else None
                            for s, p in zip(scenarios, plans, strict=True)))
    return _build(inst, name)


def _participant_geometry(scenario: Scenario) -> SessionGeometry:
    """The participant's shoes over the scenario's slope plane."""
    return SessionGeometry.of_participant(resolved_participant(scenario), scenario.slope_deg)


def build_off_controller(scenario: Scenario, **kwargs: Any) -> Any:
    """FES OFF: estimators and phase only; every channel ``none`` unless the file says otherwise.
    ``kwargs``: those of :func:`build_controller`."""
    _expect(scenario, "fes_off")
    return build_controller(scenario, **kwargs)


def build_fd_controller(scenario: Scenario, **kwargs: Any) -> Any:
    """FES FD: GS of both legs by a trapezoid from mid-stance to heel strike, peak
    ``u_thr + trapezoid.gs_peak_above_thr_us``, gated per leg with ``delivery_probability``."""
    _expect(scenario, "fd")
    return build_controller(scenario, **kwargs)


def build_ol_cl_controller(scenario: Scenario, **kwargs: Any) -> Any:
    """FES FD + OL + CL: the fd GS trapezoids, plus left TA by a swing trapezoid (peak
    ``u_thr + (u_max - u_thr)/2``) and right TA by the assist-as-needed controller; each leg's
    TA shares its GS gate (one draw per leg and cycle)."""
    _expect(scenario, "ol_cl")
    return build_controller(scenario, **kwargs)


def _expect(scenario: Scenario, condition: str) -> None:
    if scenario.condition != condition:
        raise ValueError(
            f"condition: got {scenario.condition!r}, this builder builds {condition!r}"
        )


CONTROLLER_BUILDERS: dict[str, Callable[..., Any]] = {
    "fes_off": build_off_controller,
    "fd": build_fd_controller,
    "ol_cl": build_ol_cl_controller,
}
"""The controller builder of each condition."""


def make_controller(
    scenario: Scenario,
    *,
    name: str = "controller",
    plan: ControllerPlan | None = None,
    geometry: SessionGeometry | None = None,
    imu_prelude: Any = None,
) -> Any:
    """The controller Diagram of the scenario's condition (``plan``, ``geometry``,
    ``imu_prelude``: see :func:`build_controller`)."""
    return CONTROLLER_BUILDERS[scenario.condition](
        scenario, name=name, plan=plan, geometry=geometry, imu_prelude=imu_prelude
    )
