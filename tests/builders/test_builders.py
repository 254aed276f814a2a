"""Builders: every condition's diagram wires, names everything, and simulates 10 s sensibly."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from fesdiagram.builders.controller import CONTROLLER_BUILDERS, make_controller
from fesdiagram.builders.diagram import make_diagram
from fesdiagram.builders.station import STATION_OUTPUTS, make_station
from fesdiagram.logs import LEG_SIGNALS
from fesdiagram.runs.simulate import simulate_arrays
from fesdiagram.scenario.loading import load_scenario
from fesdiagram.scenario.participants import load_participant
from systems.gait_codes import Phase
from systems.markers import MARKER_PORT_SIZE

SWING = int(Phase.SWING)


def _scenario(tmp_path: Path, condition: str, extra: str = ""):
    path = tmp_path / f"{condition}.yaml"
    # p = 1: every cycle stimulated, so the assertions below do not depend on the draw.
    path.write_text(
        f"condition: {condition}\nduration_s: 10\ndelivery_probability: 1.0\nseed: 3\n{extra}"
    )
    return load_scenario(path)


def _all_systems(system, prefix: str = ""):
    """(path, system) of every system inside a diagram, recursively."""
    out = []
    get = getattr(system, "GetSystems", None)
    if get is None:
        return out
    for child in get():
        path = f"{prefix}/{child.get_name()}"
        out.append((path, child))
        out.extend(_all_systems(child, path))
    return out


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, dict[str, np.ndarray]]:
    tmp = tmp_path_factory.mktemp("builders")
    return {c: simulate_arrays(_scenario(tmp, c))[0] for c in ("fes_off", "fd", "ol_cl")}


@pytest.mark.parametrize("condition", ["fes_off", "fd", "ol_cl"])
def test_every_system_and_port_is_named(tmp_path: Path, condition: str) -> None:
    built = make_diagram(_scenario(tmp_path, condition))
    systems = _all_systems(built.diagram)
    names = [path for path, _ in systems]
    # No Drake default names (they look like "drake/systems/Multiplexer@0000...").
    assert not [n for n in names if "@" in n or n.endswith("/")], names
    # Names are unique inside each diagram (paths unique overall).
    assert len(names) == len(set(names))
    for _, system in systems:
        for i in range(system.num_input_ports()):
            assert system.get_input_port(i).get_name(), system.get_name()
        for i in range(system.num_output_ports()):
            assert system.get_output_port(i).get_name(), system.get_name()
    # The top level holds station, controller and the logger.
    assert {"station", "controller", "logger", "log_mux"} <= {s.get_name() for s in
                                                             built.diagram.GetSystems()}


def test_condition_builders_hold_the_paper_controllers(tmp_path: Path) -> None:
    def children(condition: str) -> set[str]:
        controller = make_controller(_scenario(tmp_path, condition))
        return {s.get_name() for s in controller.GetSystems()}

    off, fd, olcl = children("fes_off"), children("fd"), children("ol_cl")
    common = {"clearance_left", "clearance_right", "gait_phase_left", "gait_phase_right",
              "supervisor"}
    assert common <= off and common <= fd and common <= olcl
    # FES OFF: no channel controller, no gate.
    assert not {"ta_left", "gs_left", "ta_right", "gs_right", "gate_left", "gate_right"} & off
    # FES FD: GS trapezoids on both legs, each gated.
    assert {"gs_left", "gs_right", "gate_left", "gate_right"} <= fd
    assert not {"ta_left", "ta_right"} & fd
    # FES OL + CL: all four channels.
    assert {"ta_left", "ta_right", "gs_left", "gs_right", "gate_left", "gate_right"} <= olcl
    from systems.assist_as_needed import AssistAsNeededController
    from systems.trapezoid import TrapezoidGenerator

    controller = make_controller(_scenario(tmp_path, "ol_cl"))
    assert isinstance(controller.GetSubsystemByName("ta_right"), AssistAsNeededController)
    assert isinstance(controller.GetSubsystemByName("ta_left"), TrapezoidGenerator)
    assert set(CONTROLLER_BUILDERS) == {"fes_off", "fd", "ol_cl"}


def test_builders_export_the_contract_ports(tmp_path: Path) -> None:
    s = _scenario(tmp_path, "ol_cl")
    station = make_station(s)
    for port in (*STATION_OUTPUTS, "true_clearance_m", "joint_angles_deg", "true_events",
                 "muscle_activation", "fatigue"):
        assert station.HasOutputPort(port), port
    # docs/ports.md sizes.
    assert station.GetInputPort("stimulation").size() == 8
    assert station.GetOutputPort("markers").size() == MARKER_PORT_SIZE
    assert station.GetOutputPort("charge_mc").size() == 4
    controller = make_controller(s)
    assert controller.GetOutputPort("stimulation").size() == 8
    for leg in ("left", "right"):
        for signal in LEG_SIGNALS:
            assert controller.GetOutputPort(f"{leg}.{signal.port}").size() == 1


def test_explicit_combination_is_one_file_away(tmp_path: Path) -> None:
    s = _scenario(tmp_path, "fes_off", "controllers: {left: {ta: assist_as_needed}}\n")
    names = {x.get_name() for x in make_controller(s).GetSystems()}
    # Only the one channel named in the file, plus its leg's gate.
    assert {"ta_left", "gate_left"} <= names
    assert not {"gs_left", "ta_right", "gs_right", "gate_right"} & names


def test_off_never_stimulates(runs: dict) -> None:
    log = runs["fes_off"]
    for ch in ("ta_left", "ta_right", "gs_left", "gs_right"):
        # FES OFF: nothing is sent and no charge accumulates.
        assert np.all(log[f"{ch}/pulse_width_us"] == 0.0)
        assert log[f"{ch}/charge_mc"][-1] == 0.0
    # And no cycle is claimed as stimulated.
    assert not log["left/stimulated_cycle"].any() and not log["right/stimulated_cycle"].any()


def test_fd_stimulates_gs_only_in_late_stance_and_swing(runs: dict) -> None:
    log = runs["fd"]
    for leg in ("left", "right"):
        assert np.all(log[f"ta_{leg}/pulse_width_us"] == 0.0)  # no TA in FES FD
        gs = log[f"gs_{leg}/pulse_width_us"]
        phase = log[f"{leg}/phase"]
        # Walking 10 s with p = 1: the GS trapezoid runs in every cycle.
        assert gs.max() > 0.0
        # GS window is mid-stance -> heel strike: never in early stance, except while the output
        # ramps to 0 through the 50 us/step slew limit after the heel strike that closed it
        # (at most ceil(peak / 50) + 1 = 5 steps for a 175 us peak).
        early = phase == int(Phase.EARLY_STANCE)
        settled = early & np.all([np.roll(early, k) for k in range(6)], axis=0)
        assert settled.sum() > 100  # the test is not vacuous: there is early stance to check
        assert np.all(gs[settled] == 0.0)
        # Peak just above GS u_thr: u_thr + trapezoid.gs_peak_above_thr_us (10 us by default).
        u_thr = load_participant("P01").muscle(f"gs_{leg}").u_thr_us
        assert gs.max() == pytest.approx(u_thr + 10.0)


def test_ol_cl_channels_follow_their_windows(runs: dict) -> None:
    log = runs["ol_cl"]
    for leg in ("left", "right"):
        ta = log[f"ta_{leg}/pulse_width_us"]
        phase = log[f"{leg}/phase"]
        # TA is stimulated in swing (both the open- and the closed-loop controller).
        assert ta[phase == SWING].max() > 0.0
        # Current is the paper's 25 mA on every active channel.
        assert np.all(log[f"ta_{leg}/current_ma"] == 25.0)
        assert log[f"ta_{leg}/charge_mc"][-1] > 0.0
    # The supervisor never intervened on a healthy simulated run.
    assert np.all(log["supervisor/fault"] == 0)


def test_log_has_every_docs_logs_key(runs: dict) -> None:
    from fesdiagram.logs import CHANNEL_FIELDS, CHANNELS, LEG_FIELDS, LEGS

    log = runs["ol_cl"]
    n = log["t"].shape[0]
    # 10 s at 10 ms, both ends included.
    assert n == 1001
    assert np.allclose(np.diff(log["t"]), 0.01)
    for leg in LEGS:
        for name in LEG_FIELDS:
            assert log[f"{leg}/{name}"].shape == (n,), name
    for ch in CHANNELS:
        for name in CHANNEL_FIELDS:
            assert log[f"{ch}/{name}"].shape == (n,)
    assert log["markers"].shape == (n, MARKER_PORT_SIZE)
    # Simulation: the true clearance and angles are there, finite.
    assert np.isfinite(log["right/clearance_true_m"]).all()
    assert np.isfinite(log["left/knee_deg"]).all()


def test_ilc_is_wired_to_its_leg_and_gate(tmp_path: Path) -> None:
    from systems.ilc import IterativeLearningController

    s = _scenario(tmp_path, "ol_cl", "controllers: {right: {ta: ilc}}\nilc: {num_bins: 10}\n")
    controller = make_controller(s)
    ilc = controller.GetSubsystemByName("ta_right")
    assert isinstance(ilc, IterativeLearningController)
    assert ilc.config.num_bins == 10  # the scenario's ilc section reaches the block
    # P01's right TA calibration (scenarios/participants/P01.yaml).
    assert ilc.calibration == (150.0, 350.0)
    arrays, _ = simulate_arrays(s)
    pw = arrays["ta_right/pulse_width_us"]
    swing = arrays["right/phase"] == SWING
    # Stimulation in swing only (with the slew ramp down after it), never above u_max.
    assert pw[swing].max() > 0.0 and pw.max() <= 350.0
    assert np.all(arrays["supervisor/fault"] == 0)  # behind the same supervisor, untouched
    assert np.all(pw[~swing & ~np.roll(swing, 1) & ~np.roll(swing, 2) & ~np.roll(swing, 3)]
                  == 0.0)


def test_ilc_on_a_gs_channel_is_rejected(tmp_path: Path) -> None:
    from fesdiagram.errors import UserInputError

    with pytest.raises(UserInputError, match="gs_left.*drives a TA only"):
        _scenario(tmp_path, "fd", "controllers: {left: {gs: ilc}}\n")
