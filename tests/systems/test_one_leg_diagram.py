"""One leg end to end: fixed marker array -> estimator -> phase -> controller -> sink, 10 s.

The markers are a synthetic treadmill gait (pelvis fixed, stance foot carried back at belt
speed, swing foot brought forward and lifted) with a mid-swing clearance dip below c_min, so
every branch of the closed-loop law is visited. The assertions check that the signals make
physical sense together: stimulation only in (detected) swing or on the slew ramp down after
it, within [0, u_max], charge rising only while stimulating and equal to the hand computation
from the commands the backend recorded.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import (
    ConstantVectorSource,
    Demultiplexer,
    LogVectorOutput,
    Multiplexer,
    TrajectorySource,
)
from pydrake.trajectories import PiecewisePolynomial

from systems.assist_as_needed import AssistAsNeededController
from systems.channels import CHANNELS, channel_index
from systems.clearance_estimator import ClearanceEstimator
from systems.gait_codes import Phase
from systems.gait_phase import GaitPhaseEstimator
from systems.ground_plane import GroundPlane
from systems.markers import FOOT_MARKERS, MARKER_PORT_SIZE, foot_marker_labels, marker_slice
from systems.shoe import ShoeModel
from systems.stimulator_sink import RecordingBackend, StimulatorSink

CYCLE_S = 1.1  # gait cycle at about 0.8 m/s
STANCE_S = 0.62 * CYCLE_S  # stance about 62 % of the cycle
BELT_M_S = 0.8
STEP_M = BELT_M_S * STANCE_S  # AP excursion of the foot relative to the pelvis
U_THR, U_MAX, SLEW = 150.0, 300.0, 50.0
CURRENT_MA, FREQ_HZ, PERIOD_S = 25.0, 25.0, 0.01
DURATION_S = 10.0


def foot_x_z(t: float, offset_s: float) -> tuple[float, float]:
    """PP2 AP position relative to the pelvis [m] and sole height above the belt [m]."""
    s = (t + offset_s) % CYCLE_S
    if s < STANCE_S:
        return STEP_M / 2 - BELT_M_S * s, 0.0
    u = (s - STANCE_S) / (CYCLE_S - STANCE_S)
    x = -STEP_M / 2 + STEP_M * (u - math.sin(2 * math.pi * u) / (2 * math.pi))
    # Two humps, min toe clearance 4 mm at mid-swing (< c_min = 10 mm), peak about 21 mm.
    z = 0.018 * math.sin(math.pi * u) + 0.014 * math.sin(3 * math.pi * u)
    return x, z


def marker_array(times: np.ndarray) -> np.ndarray:
    """(N, MARKER_PORT_SIZE) markers: both shoes flat (pure translation), left half a cycle
    out of phase."""
    out = np.zeros((len(times), MARKER_PORT_SIZE))
    for leg, y, offset in (("right", -0.1, 0.0), ("left", 0.1, CYCLE_S / 2)):
        shoe = ShoeModel.default(leg)
        pp2_x = shoe.marker_positions[FOOT_MARKERS.index("PP2"), 0]
        for k, t in enumerate(times):
            x, z = foot_x_z(t, offset)
            lab = shoe.markers_in_lab(np.eye(3), [x - pp2_x, y, z])
            for label, row in zip(foot_marker_labels(leg), lab, strict=True):
                out[k, marker_slice(label)] = row
    out[:, marker_slice("LASI")] = [0.0, 0.12, 0.95]
    out[:, marker_slice("RASI")] = [0.0, -0.12, 0.95]
    return out


@pytest.fixture(scope="module")
def run() -> dict:
    times = np.arange(0.0, DURATION_S + 0.02, PERIOD_S)
    builder = DiagramBuilder()
    trajectory = PiecewisePolynomial.FirstOrderHold(times, marker_array(times).T)
    markers = builder.AddNamedSystem("markers", TrajectorySource(trajectory))
    clearance = builder.AddSystem(
        ClearanceEstimator(ShoeModel.default("right"), GroundPlane.from_slope(0.0), "right")
    )
    phase = builder.AddSystem(GaitPhaseEstimator("right"))
    controller = builder.AddSystem(
        AssistAsNeededController(u_thr_us=U_THR, u_max_us=U_MAX, name="aan_right")
    )
    for port in ("markers",):
        builder.Connect(markers.get_output_port(), clearance.GetInputPort(port))
        builder.Connect(markers.get_output_port(), phase.GetInputPort(port))
    # the estimator's one output [clearance, clearance_valid], split as the controller does
    split = builder.AddSystem(Demultiplexer([1, 1]))
    builder.Connect(clearance.GetOutputPort("estimate"), split.get_input_port(0))
    builder.Connect(split.get_output_port(0), controller.GetInputPort("clearance"))
    builder.Connect(split.get_output_port(1), controller.GetInputPort("clearance_valid"))
    builder.Connect(phase.GetOutputPort("phase"), controller.GetInputPort("phase"))
    # stimulation = [ta_left, ta_right, gs_left, gs_right pulse widths, then 4 currents].
    assert CHANNELS[:2] == ("ta_left", "ta_right")
    mux = builder.AddSystem(Multiplexer([1, 1, 2, 4]))
    builder.Connect(builder.AddSystem(ConstantVectorSource([0.0])).get_output_port(),
                    mux.get_input_port(0))
    builder.Connect(controller.get_output_port(), mux.get_input_port(1))
    builder.Connect(builder.AddSystem(ConstantVectorSource([0.0, 0.0])).get_output_port(),
                    mux.get_input_port(2))
    builder.Connect(builder.AddSystem(ConstantVectorSource([CURRENT_MA] * 4)).get_output_port(),
                    mux.get_input_port(3))
    backend = RecordingBackend()
    sink = builder.AddSystem(StimulatorSink(backend))
    builder.Connect(mux.get_output_port(), sink.GetInputPort("stimulation"))
    loggers = {
        "pw": LogVectorOutput(controller.get_output_port(), builder, PERIOD_S),
        "phase": LogVectorOutput(phase.GetOutputPort("phase"), builder, PERIOD_S),
        "c": LogVectorOutput(split.get_output_port(0), builder, PERIOD_S),
        "valid": LogVectorOutput(split.get_output_port(1), builder, PERIOD_S),
        "charge": LogVectorOutput(sink.GetOutputPort("charge_mc"), builder, PERIOD_S),
        "fault": LogVectorOutput(sink.GetOutputPort("device_fault"), builder, PERIOD_S),
    }
    simulator = Simulator(builder.Build())
    simulator.AdvanceTo(DURATION_S)
    ctx = simulator.get_context()
    result = {name: log.FindLog(ctx).data() for name, log in loggers.items()}
    result["t"] = loggers["pw"].FindLog(ctx).sample_times()
    result["backend"] = backend
    return result


def test_it_ran_10_s_and_visited_the_interesting_states(run: dict) -> None:
    t, pw, phase, c = run["t"], run["pw"][0], run["phase"][0], run["c"][0]
    assert t[-1] == pytest.approx(DURATION_S) and len(t) == 1001  # 100 Hz logs, t = 0 .. 10
    assert np.all(run["valid"][0] == 1.0)  # all markers visible: clearance always valid
    swing = phase == int(Phase.SWING)
    # The shoe is flat (pure translation) and its flat sole is at z = 0 in the shoe frame, so
    # the estimated clearance is the generated sole height (0 on the belt, humps in swing).
    true_c = np.array([foot_x_z(tk, 0.0)[1] for tk in t])
    np.testing.assert_allclose(c, true_c, atol=1e-6)
    # The detected swing contains the mid-swing dip below c_min = 10 mm (the PID branch acts).
    assert np.min(c[swing]) < 0.005
    # 10 s / 1.1 s: 9 cycles, minus the first (unsynchronised) one -> at least 7 swings seen.
    onsets = np.flatnonzero(swing[1:] & ~swing[:-1])
    assert len(onsets) >= 7
    # Every detected swing was stimulated, with commands above u_thr (the law was active).
    for k in onsets:
        assert np.max(pw[k + 1 : k + 40]) > U_THR


def test_stimulation_only_in_swing_within_bounds_and_slew_limited(run: dict) -> None:
    pw, phase = run["pw"][0], run["phase"][0]
    # pw[k] is the output of the update at t[k-1], which read phase[k-1] (logs see the state
    # before the update at their own instant).
    prev_pw, prev_swing = pw[:-1], phase[:-1] == int(Phase.SWING)
    now = pw[1:]
    assert np.all((now >= 0.0) & (now <= U_MAX))  # never above u_max
    assert np.all(np.abs(now - prev_pw) <= SLEW + 1e-9)  # at most 50 us per 10 ms
    ramp_down = np.isclose(now, np.maximum(0.0, prev_pw - SLEW))
    # Outside swing the only non-zero output is the slew ramp down to 0.
    assert np.all(prev_swing | (now == 0.0) | ramp_down)
    # Each value is 0, in [u_thr, u_max], or on a slew ramp (the documented invariant).
    on_ramp = np.isclose(np.abs(now - prev_pw), SLEW)
    assert np.all((now == 0.0) | (now >= U_THR) | on_ramp)


def test_charge_rises_only_while_stimulating_and_matches_the_recorded_commands(run: dict) -> None:
    pw, charge = run["pw"][0], run["charge"]
    backend: RecordingBackend = run["backend"]
    ta_right = channel_index("ta_right")
    # The sink's update at t[k] sent the controller's output logged at t[k]: 1000 updates.
    assert backend.num_rows == 1000
    np.testing.assert_allclose(backend.times, run["t"][:1000], atol=1e-9)
    np.testing.assert_array_equal(backend.pulse_width_us[:, ta_right], pw[:1000])
    np.testing.assert_array_equal(backend.current_ma, np.full((1000, 4), CURRENT_MA))
    # Per step: 25 mA x pw x 25 Hz x 10 ms [nC] = x 1e-6 mC; charge[k+1] includes step k.
    per_step = CURRENT_MA * pw[:-1] * FREQ_HZ * PERIOD_S * 1e-6
    np.testing.assert_allclose(np.diff(charge[ta_right]), per_step, rtol=1e-9, atol=1e-15)
    assert np.array_equal(np.diff(charge[ta_right]) > 0, pw[:-1] > 0)
    # Total = sum over recorded commands of current x width x pulses per step.
    hand = float(np.sum(backend.current_ma * backend.pulse_width_us)) * FREQ_HZ * PERIOD_S * 1e-6
    assert charge[ta_right, -1] == pytest.approx(hand, rel=1e-9)
    assert hand > 0.1  # several swings at >= 150 us: a few tenths of a mC
    # Channels commanded 0 us carry no charge even at 25 mA; the device stayed healthy.
    others = [i for i in range(4) if i != ta_right]
    assert np.all(charge[others] == 0.0)
    assert np.all(run["fault"] == 0.0)
