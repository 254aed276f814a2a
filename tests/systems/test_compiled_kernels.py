"""The compiled per-step kernels (clearance fit, safety rules, the set-up checks) compute exactly
what their source computes as plain Python: the same frames and step sequences run once compiled
(in this process) and once with ``NUMBA_DISABLE_JIT=1`` (in a subprocess), and the results must
be bit-identical. A compiler that reordered or fused the floating-point operations would show here.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from systems.clearance_estimator import ClearanceEstimator
from systems.ground_plane import GroundPlane
from systems.markers import NUM_MARKERS, foot_marker_indices
from systems.safety_rules import LATCHED
from systems.safety_supervisor import SafetySupervisor, SafetySupervisorParams
from systems.shoe import ShoeModel
from tests.interpreted import interpreted_results


def _frames(seed: int, count: int) -> np.ndarray:
    """Marker vectors of the right shoe in random poses, with noise and random occlusions."""
    shoe = ShoeModel.default("right")
    rng = np.random.default_rng(seed)
    frames = np.full((count, NUM_MARKERS * 3), np.nan)
    idx = list(foot_marker_indices("right"))
    for k in range(count):
        rot = Rotation.from_euler("zyx", rng.uniform(-40, 40, 3), degrees=True).as_matrix()
        m = np.full((NUM_MARKERS, 3), np.nan)
        m[idx] = shoe.markers_in_lab(rot, rng.uniform(-0.1, 0.3, 3))
        m[idx] += rng.normal(scale=rng.choice([0.0005, 0.004, 0.01]), size=(4, 3))
        hidden = rng.random(4) < 0.15
        m[np.array(idx)[hidden]] = np.nan
        frames[k] = m.ravel()
    return frames


def clearance_results() -> np.ndarray:
    """(clearance, valid) of 400 frames over a 5 degree incline."""
    est = ClearanceEstimator(ShoeModel.default("right"), GroundPlane.from_slope(5.0), "right")
    return np.array([est.estimate(f) for f in _frames(7, 400)])


def supervisor_results() -> dict[str, np.ndarray]:
    """Outputs, state and flags of 600 random supervisor steps (limits, NaNs, stale data,
    device faults and resets all occur)."""
    sup = SafetySupervisor(
        SafetySupervisorParams(latch_limits=False, max_total_charge_mc=5.0, stale_time_s=0.03)
    )
    ctx = sup.CreateDefaultContext()
    rng = np.random.default_rng(11)
    outs, states, flags = [], [], []
    for _ in range(600):
        stim = np.concatenate([rng.uniform(0, 450, 4), rng.uniform(0, 35, 4)])
        wild = rng.random(8) < 0.02  # out of range or NaN now and then
        stim[wild] = rng.choice([-10.0, 900.0, np.nan], size=int(wild.sum()))
        health = np.array(
            [rng.choice([0.0, 0.01, 0.06], p=[0.6, 0.37, 0.03]), rng.random() < 0.9,
             rng.random() < 0.9, rng.random() < 0.01, rng.random() < 0.003,
             rng.random() < 0.003, rng.random() < 0.003, rng.random() < 0.97,
             rng.random() < 0.97],
            dtype=float,
        )
        sup.GetInputPort("stimulation").FixValue(ctx, stim)
        sup.GetInputPort("health").FixValue(ctx, health)
        sup.GetInputPort("reset").FixValue(ctx, [float(rng.random() < 0.2)])
        out, fault, x = sup._evaluate(ctx)
        outs.append(out)
        states.append(x)
        flags.append((fault[0], x[LATCHED]))
        ctx.SetDiscreteState(0, x)
    return {"outputs": np.array(outs), "states": np.array(states), "flags": np.array(flags)}


def set_up_check_results() -> dict[str, np.ndarray]:
    """The ground and marker monitors' states over a synthetic walk on a belt the plane does
    not match, with noise, exchanged labels and lost frames (every branch of both kernels)."""
    from systems.ground_monitor import GroundMonitor
    from systems.marker_monitor import MarkerMonitor
    from tests.systems.treadmill_walk import exchange, treadmill_walk

    shoes = {leg: ShoeModel.default(leg) for leg in ("left", "right")}
    walk = treadmill_walk(2.0, noise_m=0.0005, seconds=5.0, seed=8)
    frames = walk.frames.copy()
    frames[::11, :12] = np.nan
    frames[300:] = exchange(frames[300:], "RPP2", "RHEEL")
    frames[150:, 3 * 3] += 0.009  # LHEEL slipped 9 mm
    ground = GroundMonitor(shoes, GroundPlane.from_slope(-3.0))
    markers = MarkerMonitor(shoes)
    gx = np.array(ground.CreateDefaultContext().get_discrete_state(0).value())
    mx = np.array(markers.CreateDefaultContext().get_discrete_state(0).value())
    ground_states, marker_states = [], []
    for k in range(len(frames)):
        ground.step(gx, frames[k], walk.gait[k])
        markers.step(mx, frames[k])
        ground_states.append(gx.copy())
        marker_states.append(mx.copy())
    return {"ground": np.array(ground_states), "markers": np.array(marker_states)}


def all_results() -> dict[str, np.ndarray]:
    """Everything this test compares: clearance frames, supervisor steps, set-up checks."""
    return {"clearance": clearance_results(), **supervisor_results(), **set_up_check_results()}


def test_compiled_equals_interpreted(tmp_path: Path) -> None:
    interpreted = interpreted_results(f"{__name__}:all_results", tmp_path)
    clearance = clearance_results()
    # both valid and invalid frames occur, so every branch of the kernel ran
    assert 50 < np.count_nonzero(clearance[:, 1]) < 390
    np.testing.assert_array_equal(clearance, interpreted["clearance"])
    compiled = supervisor_results()
    flags = compiled["flags"]
    # faults acted and latched in this sequence, and some steps passed unchanged
    assert np.count_nonzero(flags[:, 0]) > 50 and np.count_nonzero(flags[:, 1]) > 10
    assert np.count_nonzero(flags[:, 0] == 0) > 10
    for key in ("outputs", "states", "flags"):
        np.testing.assert_array_equal(compiled[key], interpreted[key], err_msg=key)
    checks = set_up_check_results()
    # the belt is 5 deg off the plane (latched), the left heel slipped, the right toe and heel
    # exchanged: every outcome of both kernels happened
    assert checks["ground"][-1, 0] == 1.0 and checks["markers"][-1, :2].tolist() == [1.0, 1.0]
    for key in ("ground", "markers"):
        np.testing.assert_array_equal(checks[key], interpreted[key], err_msg=key)
