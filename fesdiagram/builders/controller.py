"""Controller builders: one per condition, each a Drake Diagram that knows nothing of the station.

Per leg: ``clearance_<leg>`` (ClearanceEstimator, its ``estimate`` port split into clearance
and validity by the C++ Demultiplexer ``clearance_split_<leg>``) and ``gait_phase_<leg>``
(GaitPhaseEstimator) read the station's markers; ``ta_<leg>`` and ``gs_<leg>`` are the channel
controllers the scenario names (TrapezoidGenerator, AssistAsNeededController,
IterativeLearningController, whose ``stimulated_cycle`` input is the leg's gate's draw so that
catch cycles teach it nothing, or nothing); ``gate_<leg>`` (StimulationGate, 2 channels: the
leg's TA and GS share one draw per cycle, as the paper stimulates "the targeted muscles" of a
cycle with probability 0.25). Then, in C++ primitives:
``stimulation_mux`` (Multiplexer) gathers both gates' pulse widths and the constant currents
(``currents``, ConstantVectorSource), ``stimulation_order`` (MatrixGain, a permutation) puts them
in the ``stimulation`` layout of ``systems/channels.py``, ``supervisor_health`` (Multiplexer)
gathers marker age, both legs' clearance validity and the device status into the supervisor's
``health`` input, and ``supervisor`` (SafetySupervisor) limits or zeroes them before the exported
``stimulation`` output.

Exported ports (the controller's contract with the top builder, ``fesdiagram/builders/diagram.py``):

==========================  ====  =====  ====================================================
port                        dir   size   unit / meaning
==========================  ====  =====  ====================================================
``markers``                 in    30     m, the layout of ``systems/markers.py``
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
==========================  ====  =====  ====================================================

The Diagram is built from the plan of blocks (``fesdiagram/scenario/plan.py``: the scenario's block
sections with the participant's calibration and the stage offsets); this module only wires.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from fesdiagram.scenario.plan import (
    AssistAsNeededPlan,
    ChannelPlan,
    ControllerPlan,
    IterativeLearningPlan,
    SessionGeometry,
    make_plan,
)
from fesdiagram.scenario.schema import Scenario, resolved_participant
from systems.channels import CHANNELS, NUM_CHANNELS, STIMULATION_PORT_SIZE, channel_name
from systems.markers import LEGS

__all__ = ["ChannelPlan", "ControllerPlan", "build_controller", "make_controller"]

LEG_SIGNALS: tuple[str, ...] = (
    "clearance",
    "clearance_valid",
    "phase",
    "cycle_index",
    "toe_off",
    "heel_strike",
    "mid_stance",
    "stimulated_cycle",
)
"""Per-leg scalar outputs the controller exports as ``<leg>.<signal>``."""


# --------------------------------------------------------------------------------------------
# Builders
# --------------------------------------------------------------------------------------------


def _add_leg(
    builder: Any,
    scenario: Scenario,
    plan: ControllerPlan,
    leg: str,
    geometry: SessionGeometry | None = None,
) -> dict[str, Any]:
    """Add one leg's estimator, phase, channel controllers and gate; return its output ports.

    ``geometry``: ``{leg: (ShoeModel, GroundPlane)}`` replacing the participant's shoe and the
    scenario's slope plane (a replay's session calibration); None = those."""
    from pydrake.systems.primitives import ConstantVectorSource, Demultiplexer, Multiplexer

    from systems.assist_as_needed import AssistAsNeededController
    from systems.clearance_estimator import ClearanceEstimator
    from systems.gait_phase import GaitPhaseEstimator, GaitPhaseParams
    from systems.ground_plane import GroundPlane
    from systems.ilc import IterativeLearningController
    from systems.stimulation_gate import StimulationGate
    from systems.trapezoid import TrapezoidGenerator

    if geometry is not None:  # hook for replay: the recording's session shoe and floor
        shoe, ground = geometry[leg]
    else:
        shoe = participant_shoe(resolved_participant(scenario), leg)
        ground = GroundPlane.from_slope(scenario.slope_deg)
    clearance = builder.AddNamedSystem(
        f"clearance_{leg}", ClearanceEstimator(shoe, ground, leg, name=f"clearance_{leg}")
    )
    # The estimator's one ``estimate`` port [clearance, clearance_valid], split in C++.
    split = builder.AddNamedSystem(f"clearance_split_{leg}", Demultiplexer([1, 1]))
    builder.Connect(clearance.GetOutputPort("estimate"), split.get_input_port(0))
    phase = builder.AddNamedSystem(
        f"gait_phase_{leg}",
        GaitPhaseEstimator(
            leg,
            GaitPhaseParams(
                offset_s=plan.stages.offset_s("phase"),
                method=scenario.gait_phase.method,
                toe_off_lead_s=scenario.gait_phase.toe_off_lead_s,
            ),
            name=f"gait_phase_{leg}",
        ),
    )
    out: dict[str, Any] = {
        "clearance": split.get_output_port(0),
        "clearance_valid": split.get_output_port(1),
        "phase": phase.GetOutputPort("phase"),
        "cycle_index": phase.GetOutputPort("cycle_index"),
        "toe_off": phase.GetOutputPort("toe_off"),
        "heel_strike": phase.GetOutputPort("heel_strike"),
        "mid_stance": phase.GetOutputPort("mid_stance"),
        "_clearance_system": clearance,
        "_phase_system": phase,
    }

    pulse_ports = []
    learners = []  # ILC blocks: their stimulated_cycle input comes from the leg's gate
    for muscle in ("ta", "gs"):
        ch = plan.channels[channel_name(muscle, leg)]
        name = f"{muscle}_{leg}"
        if ch.kind == "trapezoid":
            system = builder.AddNamedSystem(name, TrapezoidGenerator(ch.params, name=name))
            builder.Connect(phase.GetOutputPort("phase"), system.GetInputPort("phase"))
            pulse_ports.append(system.GetOutputPort("pulse_width_us"))
        elif ch.kind in ("assist_as_needed", "ilc"):
            # the two clearance-driven laws: the same calibration, stage offset and inputs
            law: AssistAsNeededPlan | IterativeLearningPlan = ch.params
            block = (
                AssistAsNeededController if ch.kind == "assist_as_needed"
                else IterativeLearningController
            )
            system = builder.AddNamedSystem(
                name,
                block(
                    law.config,
                    u_thr_us=law.u_thr_us,
                    u_max_us=law.u_max_us,
                    offset_s=law.offset_s,
                    name=name,
                ),
            )
            builder.Connect(out["clearance"], system.GetInputPort("clearance"))
            builder.Connect(out["clearance_valid"], system.GetInputPort("clearance_valid"))
            builder.Connect(phase.GetOutputPort("phase"), system.GetInputPort("phase"))
            pulse_ports.append(system.GetOutputPort("pulse_width_us"))
            if ch.kind == "ilc":
                learners.append(system)
        else:
            pulse_ports.append(None)

    if all(p is None for p in pulse_ports):
        # Nothing to stimulate on this leg: no gate; both pulse widths are 0 and no cycle is
        # drawn (stimulated_cycle = 0), so the log does not claim stimulation that never was.
        zeros = builder.AddNamedSystem(f"no_stimulation_{leg}", ConstantVectorSource(np.zeros(2)))
        never = builder.AddNamedSystem(f"not_stimulated_{leg}", ConstantVectorSource([0.0]))
        out["pulse_width_us"] = zeros.get_output_port()
        out["stimulated_cycle"] = never.get_output_port()
        return out

    mux = builder.AddNamedSystem(f"pulse_mux_{leg}", Multiplexer([1, 1]))
    for i, port in enumerate(pulse_ports):
        if port is None:
            muscle = ("ta", "gs")[i]
            zero = builder.AddNamedSystem(f"{muscle}_{leg}_off", ConstantVectorSource([0.0]))
            port = zero.get_output_port()
        builder.Connect(port, mux.get_input_port(i))
    gate_name = f"gate_{leg}"
    gate = builder.AddNamedSystem(gate_name, StimulationGate(plan.gates[leg], name=gate_name))
    builder.Connect(phase.GetOutputPort("heel_strike"), gate.GetInputPort("heel_strike"))
    builder.Connect(mux.get_output_port(0), gate.GetInputPort("pulse_width_us"))
    out["pulse_width_us"] = gate.GetOutputPort("pulse_width_us")
    out["stimulated_cycle"] = gate.GetOutputPort("stimulated_cycle")
    for system in learners:  # state-backed on both ends: no algebraic loop
        builder.Connect(gate.GetOutputPort("stimulated_cycle"),
                        system.GetInputPort("stimulated_cycle"))
    return out


def participant_shoe(participant: Any, leg: str) -> Any:
    """The participant's shoe scan for ``leg`` (the packaged default shoe when none is given);
    the left shoe is the mirror image of the scanned right one, as in the simulated walker."""
    from systems.shoe import ShoeModel

    if participant.shoe_mesh:
        right = ShoeModel.load(participant.shoe_mesh, participant.shoe_markers)
        return right if leg == "right" else right.mirrored()
    return ShoeModel.default(leg)


def _order_matrix() -> np.ndarray:
    """Permutation from ``[ta_l, gs_l, ta_r, gs_r, currents...]`` to the stimulation layout."""
    gathered = ["ta_left", "gs_left", "ta_right", "gs_right"]
    p = np.zeros((STIMULATION_PORT_SIZE, STIMULATION_PORT_SIZE))
    for row, ch in enumerate(CHANNELS):
        p[row, gathered.index(ch)] = 1.0
    for k in range(NUM_CHANNELS):
        p[NUM_CHANNELS + k, NUM_CHANNELS + k] = 1.0
    return p


def build_controller(
    scenario: Scenario,
    *,
    name: str = "controller",
    plan: ControllerPlan | None = None,
    geometry: SessionGeometry | None = None,  # a session's shoes and floor (scenario.plan)
) -> Any:
    """The controller Diagram for any per-channel combination (the per-condition builders call
    this with the condition's defaults already folded into ``scenario.controllers``)."""
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import (
        ConstantVectorSource,
        MatrixGain,
        Multiplexer,
    )

    from systems.safety_supervisor import HEALTH_FIELDS, SafetySupervisor

    plan = plan if plan is not None else make_plan(scenario)
    builder = DiagramBuilder()

    legs = {leg: _add_leg(builder, scenario, plan, leg, geometry) for leg in LEGS}
    # One exported ``markers`` input fans out to both legs' estimators and phase detectors.
    builder.ExportInput(legs["left"]["_clearance_system"].GetInputPort("markers"), "markers")
    for leg in LEGS:
        for key in ("_clearance_system", "_phase_system"):
            port = legs[leg][key].GetInputPort("markers")
            if leg == "left" and key == "_clearance_system":
                continue
            builder.ConnectInput("markers", port)

    currents = builder.AddNamedSystem(
        "currents", ConstantVectorSource([plan.channels[ch].current_ma for ch in CHANNELS])
    )
    gather = builder.AddNamedSystem("stimulation_mux", Multiplexer([2, 2, NUM_CHANNELS]))
    builder.Connect(legs["left"]["pulse_width_us"], gather.get_input_port(0))
    builder.Connect(legs["right"]["pulse_width_us"], gather.get_input_port(1))
    builder.Connect(currents.get_output_port(), gather.get_input_port(2))
    order = builder.AddNamedSystem("stimulation_order", MatrixGain(_order_matrix()))
    builder.Connect(gather.get_output_port(0), order.get_input_port())

    supervisor = builder.AddNamedSystem(
        "supervisor", SafetySupervisor(plan.supervisor, name="supervisor")
    )
    builder.Connect(order.get_output_port(), supervisor.GetInputPort("stimulation"))
    # The supervisor's ``health`` input (HEALTH_FIELDS), gathered in C++.
    health = builder.AddNamedSystem("supervisor_health", Multiplexer([1] * len(HEALTH_FIELDS)))
    builder.ExportInput(health.get_input_port(HEALTH_FIELDS.index("marker_age_s")), "marker_age")
    builder.ExportInput(health.get_input_port(HEALTH_FIELDS.index("device_fault")), "device_fault")
    for leg in LEGS:
        builder.Connect(
            legs[leg]["clearance_valid"],
            health.get_input_port(HEALTH_FIELDS.index(f"clearance_valid_{leg}")),
        )
    builder.Connect(health.get_output_port(0), supervisor.GetInputPort("health"))
    reset = builder.AddNamedSystem("supervisor_reset", ConstantVectorSource([0.0]))
    builder.Connect(reset.get_output_port(), supervisor.GetInputPort("reset"))
    builder.ExportOutput(supervisor.GetOutputPort("stimulation"), "stimulation")
    builder.ExportOutput(supervisor.GetOutputPort("fault"), "fault")

    for leg in LEGS:
        for signal in LEG_SIGNALS:
            builder.ExportOutput(legs[leg][signal], f"{leg}.{signal}")

    diagram = builder.Build()
    diagram.set_name(name)
    return diagram


def build_off_controller(scenario: Scenario, *, name: str = "controller") -> Any:
    """FES OFF: estimators and phase only; every channel ``none`` unless the file says otherwise."""
    _expect(scenario, "fes_off")
    return build_controller(scenario, name=name)


def build_fd_controller(scenario: Scenario, *, name: str = "controller") -> Any:
    """FES FD: GS of both legs by a trapezoid from mid-stance to heel strike, peak
    ``u_thr + trapezoid.gs_peak_above_thr_us``, gated per leg with ``delivery_probability``."""
    _expect(scenario, "fd")
    return build_controller(scenario, name=name)


def build_ol_cl_controller(scenario: Scenario, *, name: str = "controller") -> Any:
    """FES FD + OL + CL: the fd GS trapezoids, plus left TA by a swing trapezoid (peak
    ``u_thr + (u_max - u_thr)/2``) and right TA by the assist-as-needed controller; each leg's
    TA shares its GS gate (one draw per leg and cycle)."""
    _expect(scenario, "ol_cl")
    return build_controller(scenario, name=name)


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
    scenario: Scenario, *, name: str = "controller", geometry: SessionGeometry | None = None
) -> Any:
    """The controller Diagram of the scenario's condition (``geometry``: see ``_add_leg``)."""
    if geometry is not None:  # hook for replay: same wiring, the session shoes and floor
        return build_controller(scenario, name=name, geometry=geometry)
    return CONTROLLER_BUILDERS[scenario.condition](scenario, name=name)
