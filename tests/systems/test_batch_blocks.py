"""Every block with ``batch = N`` gives each instance exactly what N blocks of one give.

Each block is stepped with per-instance inputs and parameters that differ (calibrations,
gains, seeds, slopes, participants) through long random sequences, once as one batched block and
once as N blocks of one; every output of every instance must agree bit for bit at every step
(NaN equal to NaN, the sign of zero included). The batched diagram of whole recordings is
tested in ``tests/runs/test_batch.py``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from systems.assist_as_needed import AssistAsNeededConfig, AssistAsNeededController
from systems.batch import add_gather, add_split, per_instance, shared
from systems.clearance_estimator import ClearanceEstimator, ClearanceParams
from systems.gait_codes import Fault, Phase
from systems.gait_phase import GaitPhaseEstimator, GaitPhaseParams
from systems.ground_plane import GroundPlane
from systems.ilc import IterativeLearningConfig, IterativeLearningController
from systems.safety_supervisor import (
    HEALTH_FIELDS,
    HEALTHY,
    SafetySupervisor,
    SafetySupervisorParams,
)
from systems.shoe import ShoeModel, ShoeParams
from systems.stimulation_gate import StimulationGate, StimulationGateParams
from systems.stimulator_sink import RecordingBackend, StimulatorSink, StimulatorSinkParams
from systems.trapezoid import TrapezoidGenerator, TrapezoidParams
from tests.interpreted import interpreted_results
from tests.systems.test_compiled_kernels import _frames
from tests.systems.test_gait_phase import kernel_frames

Inputs = dict[str, np.ndarray]
PHASES = np.array([float(Phase.EARLY_STANCE), float(Phase.LATE_STANCE), float(Phase.SWING)])


def _bits(a: np.ndarray) -> np.ndarray:
    """Float64 bit patterns (the sign of zero included), every NaN as one pattern."""
    return np.where(np.isnan(a), np.nan, a).view(np.uint64)


def _run(system: object, steps: Sequence[Inputs]) -> list[dict[str, np.ndarray]]:
    """Each step: fix the inputs, read every output (feedthrough ones see these inputs), run the
    periodic update; the outputs of every step."""
    ctx = system.CreateDefaultContext()
    has_update = system.num_discrete_state_groups() > 0
    seen = []
    for inputs in steps:
        for name, value in inputs.items():
            system.GetInputPort(name).FixValue(ctx, value)
        seen.append({system.get_output_port(k).get_name():
                     np.array(system.get_output_port(k).Eval(ctx), dtype=float)
                     for k in range(system.num_output_ports())})
        if has_update:
            ctx.get_mutable_discrete_state().SetFrom(system.EvalUniquePeriodicDiscreteUpdate(ctx))
    return seen


def assert_batch_is_solo(
    make: Callable[[object, int], object], params: Sequence[object],
    steps: Sequence[Sequence[Inputs]],
) -> None:
    """``make(params, batch)`` built once with every instance's ``params`` and once per
    instance alone, stepped with ``steps[i]`` (instance i's inputs per step): equal outputs."""
    n = len(params)
    solo = [_run(make(p, 1), steps[i]) for i, p in enumerate(params)]
    stacked = [{name: np.concatenate([steps[i][k][name] for i in range(n)])
                for name in steps[0][k]} for k in range(len(steps[0]))]
    batched = _run(make(list(params), n), stacked)
    for k, outputs in enumerate(batched):
        for name, value in outputs.items():
            size = value.size // n
            for i in range(n):
                got, want = value[size * i : size * (i + 1)], solo[i][k][name]
                assert np.array_equal(_bits(got), _bits(want)), (name, k, i, got, want)


def _phase_walk(rng: np.random.Generator, count: int) -> np.ndarray:
    """Gait phases that stay a while, with a NaN now and then."""
    phase = PHASES[np.cumsum(rng.random(count) < 0.08) % 3]
    phase[rng.random(count) < 0.01] = np.nan
    return phase


Case = tuple[Callable[[object, int], object], list, list]
"""``(make, params, steps)`` of :func:`assert_batch_is_solo`."""


def trapezoid_case() -> Case:
    params = [
        TrapezoidParams(u_thr_us=100.0, u_max_us=300.0),
        TrapezoidParams(u_thr_us=150.0, u_max_us=400.0, window="late_stance_and_swing",
                        peak_us=160.0),
        TrapezoidParams(u_thr_us=80.0, u_max_us=250.0, ramp_up_s=0.3, ramp_down_s=0.05,
                        slew_us_per_step=20.0, initial_window_s=0.3),
    ]
    rng = np.random.default_rng(1)
    steps = [[{"phase": np.array([p])} for p in _phase_walk(rng, 1500)] for _ in params]
    return (lambda p, n: TrapezoidGenerator(p, batch=n)), params, steps


def _clearance_inputs(rng: np.random.Generator, count: int, extra: bool = False) -> list[Inputs]:
    phase = _phase_walk(rng, count)
    c = 0.001 * np.clip(np.cumsum(rng.normal(0, 1.5, count)) % 45 - 5, -5, 40)
    c[rng.random(count) < 0.02] = np.nan
    valid = (rng.random(count) > 0.05).astype(float)
    steps = [{"clearance": np.array([c[k]]), "clearance_valid": np.array([valid[k]]),
              "phase": np.array([phase[k]])} for k in range(count)]
    if extra:
        stim = (rng.random(count) < 0.6).astype(float)
        for k, step in enumerate(steps):
            step["stimulated_cycle"] = np.array([stim[k]])
    return steps


def assist_as_needed_case() -> Case:
    configs = [AssistAsNeededConfig(), AssistAsNeededConfig(kp_us_per_mm=40.0, integral_reset=
               "leave_c_min", invalid_clearance="zero", derivative_tau_s=0.03),
               AssistAsNeededConfig(c_min_mm=5.0, c_thr_mm=30.0, integral_reset="never")]
    calibration = [(100.0, 300.0), (150.0, 420.0), (90.0, 200.0)]
    rng = np.random.default_rng(2)
    steps = [_clearance_inputs(rng, 1500) for _ in configs]

    def make(p: object, n: int) -> AssistAsNeededController:
        cal = calibration if n > 1 else [calibration[configs.index(p)]]
        return AssistAsNeededController(p, u_thr_us=[u for u, _ in cal],
                                        u_max_us=[u for _, u in cal], batch=n)

    return make, configs, steps


def ilc_case() -> Case:
    configs = [IterativeLearningConfig(), IterativeLearningConfig(lead_bins=0, q_width_bins=5,
               forgetting=0.1, learning_gain_us_per_mm=5.0, min_valid_fraction=0.2),
               IterativeLearningConfig(q_width_bins=1, initial_fraction=0.5, c_ref_mm=15.0)]
    calibration = [(100.0, 300.0), (150.0, 420.0), (90.0, 200.0)]
    rng = np.random.default_rng(3)
    steps = [_clearance_inputs(rng, 2500, extra=True) for _ in configs]

    def make(p: object, n: int) -> IterativeLearningController:
        cal = calibration if n > 1 else [calibration[configs.index(p)]]
        return IterativeLearningController(p, u_thr_us=[u for u, _ in cal],
                                           u_max_us=[u for _, u in cal], batch=n)

    return make, configs, steps


def gate_case() -> Case:
    """Gates of other seeds and probabilities (one draws from 2**64 - 1, each its own)."""
    params = [StimulationGateParams(seed=s, probability=p)
              for s, p in ((1, 0.25), (2, 0.25), (2**64 - 1, 0.5), (42, 1.0), (43, 0.0))]
    rng = np.random.default_rng(4)
    steps = []
    for _ in params:
        hs = (rng.random(2000) < 0.02).astype(float)
        pw = np.where(rng.random((2000, 2)) < 0.5, 0.0, rng.uniform(0, 300, (2000, 2)))
        pw[rng.random((2000, 2)) < 0.005] = np.nan
        steps.append([{"heel_strike": np.array([hs[k]]), "pulse_width_us": pw[k]}
                      for k in range(2000)])
    return (lambda p, n: StimulationGate(p, batch=n)), params, steps


def _supervisor_steps(rng: np.random.Generator, count: int) -> list[Inputs]:
    steps = []
    for _ in range(count):
        stim = np.concatenate([rng.uniform(0, 450, 4), rng.uniform(0, 35, 4)])
        wild = rng.random(8) < 0.02  # out of range or NaN now and then
        stim[wild] = rng.choice([-10.0, 900.0, np.nan], size=int(wild.sum()))
        # HEALTH_FIELDS: marker age, clearance valid (2), device, the set-up checks' flags (3,
        # rare: each latches), each leg's gait markers seen (2)
        health = np.array([rng.choice([0.0, 0.01, 0.06], p=[0.6, 0.37, 0.03]),
                           rng.random() < 0.9, rng.random() < 0.9, rng.random() < 0.01,
                           *(rng.random(3) < 0.002), *(rng.random(2) < 0.95)], float)
        steps.append({"stimulation": stim, "health": health,
                      "reset": np.array([float(rng.random() < 0.1)])})
    return steps


def supervisor_case() -> Case:
    params = [SafetySupervisorParams(),
              SafetySupervisorParams(latch_limits=False, max_total_charge_mc=5.0,
                                     stale_time_s=0.03),
              SafetySupervisorParams(max_pulse_width_us=(300.0, 350.0, 400.0, 450.0),
                                     latch_invalid_clearance=True)]
    rng = np.random.default_rng(5)
    steps = [_supervisor_steps(rng, 800) for _ in params]
    return (lambda p, n: SafetySupervisor(p, batch=n)), params, steps


@settings(max_examples=25, deadline=None)
@given(st.lists(st.integers(0, 2**32 - 1), min_size=2, max_size=6),
       st.integers(0, 7))
def test_a_fault_in_one_supervisor_never_touches_another(seeds: list[int], hit: int) -> None:
    # N supervisors with healthy inputs of their own; instance ``hit`` (mod N) gets a device
    # fault at step 10. It latches and sends nothing from then on; every other instance sends
    # exactly what it sends with no fault anywhere, and flags nothing.
    n = len(seeds)
    hit %= n
    rngs = [np.random.default_rng(s) for s in seeds]
    clean = [[{"stimulation": np.concatenate([r.uniform(0, 300, 4), np.full(4, 25.0)]),
               "health": np.array(HEALTHY), "reset": np.zeros(1)}
              for _ in range(30)] for r in rngs]
    faulty = [[dict(step) for step in steps] for steps in clean]
    for k in range(10, 30):
        faulty[hit][k]["health"] = np.array(HEALTHY)
        faulty[hit][k]["health"][HEALTH_FIELDS.index("device_fault")] = 3.0
    stack = lambda steps: [{name: np.concatenate([steps[i][k][name] for i in range(n)])  # noqa: E731
                            for name in steps[0][k]} for k in range(30)]
    with_fault = _run(SafetySupervisor(batch=n), stack(faulty))
    without = _run(SafetySupervisor(batch=n), stack(clean))
    for k in range(30):
        for i in range(n):
            got = with_fault[k]["stimulation"][8 * i : 8 * i + 8]
            if i == hit and k >= 10:
                assert not got.any() and int(with_fault[k]["fault"][i]) & Fault.STIMULATOR
            else:
                assert np.array_equal(got, without[k]["stimulation"][8 * i : 8 * i + 8])
                assert with_fault[k]["fault"][i] == without[k]["fault"][i] == 0.0


def sink_case() -> Case:
    params = [StimulatorSinkParams(), StimulatorSinkParams(frequency_hz=40.0),
              StimulatorSinkParams(frequency_hz=20.0)]
    rng = np.random.default_rng(6)
    steps = []
    for _ in params:
        stim = np.concatenate([rng.uniform(-50, 400, (600, 4)), rng.uniform(-5, 30, (600, 4))], 1)
        stim[rng.random((600, 8)) < 0.02] = np.nan
        stim[rng.random((600, 8)) < 0.01] = np.inf
        steps.append([{"stimulation": stim[k]} for k in range(600)])
    return (lambda p, n: StimulatorSink(RecordingBackend(batch=n), p, batch=n)), params, steps


def test_sink_batch_records_every_instance_in_one_backend() -> None:
    _, params, steps = sink_case()
    backend = RecordingBackend(batch=3)
    sink = StimulatorSink(backend, params, batch=3)
    _run(sink, [{"stimulation": np.concatenate([s[k]["stimulation"] for s in steps])}
                for k in range(5)])
    # one row per step holds every instance's sanitised command
    assert backend.pulse_width_us.shape == (5, 3, 4)
    assert np.isfinite(backend.pulse_width_us).all() and (backend.current_ma >= 0).all()
    with pytest.raises(ValueError, match="backend.batch"):
        StimulatorSink(RecordingBackend(), params, batch=3)


def clearance_case() -> Case:
    """Estimators over other slopes, shoes and thresholds."""
    # three soles of different hull sizes (the kernel stacks them)
    shoes = [ShoeModel.default("right"), ShoeModel.default("right", ShoeParams(anterior_fraction=
             0.3)), ShoeModel.default("right", ShoeParams(sole_height_m=0.004))]
    grounds = [GroundPlane.from_slope(s) for s in (5.0, 0.0, -5.0)]
    params = [ClearanceParams(), ClearanceParams(residual_threshold_m=0.002),
              ClearanceParams(min_markers=4)]
    frames = [_frames(10 + i, 300) for i in range(3)]
    steps = [[{"markers": f} for f in frames[i]] for i in range(3)]
    instances = list(zip(shoes, grounds, params, strict=True))
    assert len({ClearanceEstimator(s, g, "right").num_sole_points() for s, g in
                zip(shoes, grounds, strict=True)}) == 3

    def make(p: object, n: int) -> ClearanceEstimator:
        chosen = [p] if n == 1 else p
        return ClearanceEstimator([s for s, _, _ in chosen], [g for _, g, _ in chosen], "right",
                                  [q for _, _, q in chosen], batch=n)

    return make, instances, steps


def gait_phase_case(method: str) -> Case:
    params = [GaitPhaseParams(method=method), GaitPhaseParams(method=method, confirm_frames=3),
              GaitPhaseParams(method=method, min_swing_s=0.2, max_gap_s=0.05)]
    steps = [[{"markers": f} for f in kernel_frames(30 + i, 1500)] for i in range(3)]
    return (lambda p, n: GaitPhaseEstimator("right", p, batch=n)), params, steps


def ground_monitor_case() -> Case:
    """Monitors over other planes (one the wrong one: it latches), windows (other state sizes)
    and tolerances, each on its own walk."""
    from systems.ground_monitor import GroundMonitor, GroundMonitorParams
    from tests.systems.treadmill_walk import treadmill_walk

    shoes = {leg: ShoeModel.default(leg) for leg in ("left", "right")}
    walks = [treadmill_walk(b, noise_m=0.0005, seed=20 + i, seconds=4.0)
             for i, b in enumerate((5.0, 0.0, -5.0))]
    instances = [(GroundPlane.from_slope(5.0), GroundMonitorParams()),
                 (GroundPlane.from_slope(5.0), GroundMonitorParams(window_frames=8)),
                 (GroundPlane.from_slope(-5.0), GroundMonitorParams(window_frames=12,
                  max_slope_error_deg=1.0, confirm_stances=1))]
    steps = [[{"markers": w.frames[k], "gait": w.gait[k]} for k in range(len(w.frames))]
             for w in walks]

    def make(p: object, n: int) -> GroundMonitor:
        chosen = [p] if n == 1 else p
        return GroundMonitor(shoes, [g for g, _ in chosen], [q for _, q in chosen], batch=n)

    return make, instances, steps


def marker_monitor_case() -> Case:
    """Monitors of other thresholds on walks with two labels exchanged, one healthy and one
    whose pelvis markers drop out now and then (the gait markers' flags)."""
    from systems.marker_monitor import MarkerMonitor, MarkerMonitorParams
    from systems.markers import marker_index
    from tests.systems.treadmill_walk import exchange, treadmill_walk

    shoes = {leg: ShoeModel.default(leg) for leg in ("left", "right")}
    walks = [treadmill_walk(0.0, noise_m=0.0005, seed=30 + i, seconds=3.0) for i in range(3)]
    frames = [exchange(walks[0].frames, "LPP2", "LHEEL"), walks[1].frames,
              walks[2].frames.copy()]
    gone = np.random.default_rng(8).random(len(frames[2])) < 0.05
    lasi = 3 * marker_index("LASI")
    frames[2][gone, lasi : lasi + 3] = np.nan
    params = [MarkerMonitorParams(), MarkerMonitorParams(swap_frames=3, slip_frames=20),
              MarkerMonitorParams(bad_residual_m=0.002, swap_residual_m=0.001)]
    steps = [[{"markers": f} for f in fr] for fr in frames]

    def make(p: object, n: int) -> MarkerMonitor:
        return MarkerMonitor(shoes, p, batch=n)

    return make, params, steps


def test_a_batch_shares_its_shape_and_names_what_differs() -> None:
    with pytest.raises(ValueError, match="offset_s: instance 1"):
        TrapezoidGenerator([TrapezoidParams(100.0, 300.0),
                            TrapezoidParams(100.0, 300.0, offset_s=0.005)], batch=2)
    with pytest.raises(ValueError, match="method"):
        GaitPhaseEstimator("left", [GaitPhaseParams(), GaitPhaseParams(method="pp2_velocity")],
                           batch=2)
    with pytest.raises(ValueError, match="num_bins"):
        IterativeLearningController([IterativeLearningConfig(), IterativeLearningConfig(
            num_bins=10)], u_thr_us=100.0, u_max_us=300.0, batch=2)
    with pytest.raises(ValueError, match=r"params: .*sequence of batch \(3\)"):
        StimulationGate([StimulationGateParams()] * 2, batch=3)
    with pytest.raises(ValueError, match="batch: got 0"):
        per_instance("x", 1.0, 0, float)
    assert shared("x", [2, 2, 2]) == 2


def test_split_and_gather_are_exact_copies_with_nan() -> None:
    # 3 instances of fields (1, 2): the split takes field j of each instance, the gather puts
    # them back; a NaN stays in its entry (plain copies, no arithmetic)
    values = np.arange(9.0)
    values[4] = np.nan
    builder = DiagramBuilder()
    source = builder.AddSystem(ConstantVectorSource(values))
    into, parts = add_split(builder, "split", [1, 2], 3)
    builder.Connect(source.get_output_port(), into)
    ins, back = add_gather(builder, "gather", [1, 2], 3)
    for part, port in zip(parts, ins, strict=True):
        builder.Connect(part, port)
        builder.ExportOutput(part)
    builder.ExportOutput(back)
    diagram = builder.Build()
    ctx = diagram.CreateDefaultContext()
    first, second, whole = (diagram.get_output_port(k).Eval(ctx) for k in range(3))
    assert first.tolist() == [0.0, 3.0, 6.0]
    assert np.array_equal(second, [1.0, 2.0, np.nan, 5.0, 7.0, 8.0], equal_nan=True)
    assert np.array_equal(whole, values, equal_nan=True)


def walker_case() -> Case:
    """Walkers of other participants, speeds, slopes, seeds and measurement models."""
    from systems.plant import Treadmill, WalkerOptions, load_participant, make_simulated_walker

    people = [load_participant(name) for name in ("P01", "P02", "P03")]
    belts = [Treadmill(1.2, 0.0), Treadmill(0.7, 5.0), Treadmill(1.0, -5.0)]
    options = [WalkerOptions(), WalkerOptions(occlusion_rate_hz=0.5),
               WalkerOptions(marker_noise_m=0.0)]
    instances = list(zip(people, belts, (1, 2, 3), options, strict=True))
    rng = np.random.default_rng(7)
    steps = []
    for _ in instances:
        pw = np.where(rng.random((250, 4)) < 0.7, 0.0, rng.uniform(0, 400, (250, 4)))
        steps.append([{"stimulation": np.concatenate([pw[k], np.full(4, 25.0)])}
                      for k in range(250)])

    def make(p: object, n: int) -> object:
        chosen = [p] if n == 1 else p
        return make_simulated_walker([c[0] for c in chosen], [c[1] for c in chosen],
                                     seed=[c[2] for c in chosen], options=[c[3] for c in chosen],
                                     batch=n)

    return make, instances, steps


CASES: dict[str, Callable[[], Case]] = {
    "trapezoid": trapezoid_case,
    "assist_as_needed": assist_as_needed_case,
    "ilc": ilc_case,
    "gate": gate_case,
    "supervisor": supervisor_case,
    "sink": sink_case,
    "clearance": clearance_case,
    "adaptive_velocity": lambda: gait_phase_case("adaptive_velocity"),
    "pp2_velocity": lambda: gait_phase_case("pp2_velocity"),
    "walker": walker_case,
    "ground_monitor": ground_monitor_case,
    "marker_monitor": marker_monitor_case,
}


@pytest.mark.parametrize("block", sorted(CASES))
def test_batch_equals_solo(block: str) -> None:
    assert_batch_is_solo(*CASES[block]())


def batched_results() -> dict[str, np.ndarray]:
    """Every case's batched outputs over its first 200 steps (the compiled-vs-interpreted
    reference of the batch kernels)."""
    results = {}
    for block, case in CASES.items():
        make, params, steps = case()
        n = len(params)
        stacked = [{name: np.concatenate([steps[i][k][name] for i in range(n)])
                    for name in steps[0][k]} for k in range(200)]
        for outputs in _run(make(list(params), n), stacked):
            for name, value in outputs.items():
                results.setdefault(f"{block}/{name}", []).append(value)
    return {key: np.array(values) for key, values in results.items()}


def test_batch_kernels_compiled_equal_interpreted(tmp_path: Path) -> None:
    # the same source with numba's JIT off, in a subprocess: every output bit for bit
    interpreted = interpreted_results(f"{__name__}:batched_results", tmp_path)
    compiled = batched_results()
    assert compiled.keys() == interpreted.keys()
    for key, value in compiled.items():
        assert np.array_equal(_bits(value), _bits(interpreted[key])), key
