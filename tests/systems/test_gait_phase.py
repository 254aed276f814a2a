"""GaitPhaseEstimator's paper method (``method="pp2_velocity"``) on a synthetic treadmill PP2
trajectory: events, dropped frames, noise. The adaptive default is tested in
``test_gait_events.py`` (real recordings, the walker, gaps, causality)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from systems.gait_codes import Phase
from systems.gait_phase import GaitPhaseEstimator, GaitPhaseParams
from systems.gait_phase_step import GAP, NUM_OUTPUTS, STATE_SIZE, VEL, gait_step
from systems.markers import MARKER_PORT_SIZE, NUM_MARKERS, marker_slice
from tests.interpreted import interpreted_results

DT = 0.01
BELT = 1.0  # m/s
CYCLE = 1.1  # s, heel strike to heel strike
SWING = 0.42  # s
STANCE = CYCLE - SWING
AMP = math.pi * BELT * CYCLE / (2 * SWING)  # swing bump amplitude so each cycle closes
OFFSET = 0.3  # s: the trajectory starts 0.3 s after a heel strike (early stance)


def pp2_x(tau: float) -> float:
    """Synthetic treadmill PP2 x [m] at trajectory time ``tau`` (heel strike at tau = 0).

    Stance: the belt carries the foot backwards at -BELT from +BELT*STANCE/2 (ahead of the
    pelvis at x = 0) to -BELT*STANCE/2. Swing: velocity -BELT + AMP sin(pi s), s in [0, 1].
    """
    tc = tau % CYCLE
    x_hs = BELT * STANCE / 2
    if tc < STANCE:
        return x_hs - BELT * tc
    ts = tc - STANCE
    return x_hs - BELT * tc + AMP * SWING / math.pi * (1 - math.cos(math.pi * ts / SWING))


def pp2_v(tau: float) -> float:
    tc = tau % CYCLE
    if tc < STANCE:
        return -BELT
    return -BELT + AMP * math.sin(math.pi * (tc - STANCE) / SWING)


def frame(t: float, *, pelvis_x: float = 0.0, noise: np.ndarray | None = None) -> np.ndarray:
    m = np.zeros(MARKER_PORT_SIZE)
    m[marker_slice("RPP2")] = [pp2_x(t + OFFSET) + pelvis_x, -0.1, 0.05]
    m[marker_slice("LPP2")] = [pelvis_x, 0.1, 0.05]
    m[marker_slice("LASI")] = [pelvis_x, 0.12, 1.0]
    m[marker_slice("RASI")] = [pelvis_x, -0.12, 1.0]
    if noise is not None:
        m = m + noise
    return m


PP2 = GaitPhaseParams(method="pp2_velocity")


def run(frames: list[np.ndarray], params: GaitPhaseParams | None = None) -> np.ndarray:
    """Step the block over ``frames``; row k = outputs visible at t = (k+1) DT."""
    est = GaitPhaseEstimator("right", params or PP2)
    ctx = est.CreateDefaultContext()
    port = est.GetInputPort("markers")
    names = ("phase", "cycle_index", "toe_off", "heel_strike", "mid_stance")
    outs = [est.GetOutputPort(n) for n in names]
    rows = []
    for k, m in enumerate(frames):
        ctx.SetTime(k * DT)
        port.FixValue(ctx, m)
        ctx.get_mutable_discrete_state().SetFrom(est.EvalUniquePeriodicDiscreteUpdate(ctx))
        rows.append([o.Eval(ctx)[0] for o in outs])
    return np.array(rows)


def event_times(rows: np.ndarray, col: int) -> np.ndarray:
    return (np.flatnonzero(rows[:, col] == 1) + 1) * DT


def crossing(t0: float, t1: float, f) -> float:
    """Root of f in [t0, t1] by bisection (f(t0) < 0 < f(t1))."""
    for _ in range(60):
        tm = 0.5 * (t0 + t1)
        t0, t1 = (tm, t1) if f(tm) < 0 else (t0, tm)
    return 0.5 * (t0 + t1)


N = int(6.0 / DT)
CLEAN = [frame(k * DT) for k in range(N)]


@pytest.fixture(scope="module")
def clean_rows() -> np.ndarray:
    return run(CLEAN)


def expected_window(t_cross: float, p: GaitPhaseParams) -> tuple[float, float]:
    """Where a detection can appear: the backward difference at t_k measures ~v(t_k - DT/2);
    ``confirm_frames`` samples beyond the threshold; the state shows one period later."""
    lo = t_cross + DT / 2 + p.confirm_frames * DT
    return lo - 1e-9, lo + DT + 1e-9


def test_events_within_one_frame_of_threshold_crossings(clean_rows: np.ndarray) -> None:
    p = PP2
    hs_true = [c * CYCLE - OFFSET for c in range(1, 6) if c * CYCLE - OFFSET < N * DT]
    to_true = [c * CYCLE + STANCE - OFFSET for c in range(0, 6)]
    to_true = [t for t in to_true if hs_true[0] < t < N * DT - 0.1]
    to_det = event_times(clean_rows, 2)
    hs_det = event_times(clean_rows, 3)
    ms_det = event_times(clean_rows, 4)
    # one toe-off per synchronised cycle (none before the first heel strike)
    assert len(to_det) == len(to_true)
    for t_true, t_det in zip(to_true, to_det, strict=True):
        t_cross = crossing(t_true, t_true + SWING / 2, lambda t: pp2_v(t + OFFSET) - 0.15)
        lo, hi = expected_window(t_cross, p)
        assert lo <= t_det <= hi, (t_true, t_cross, t_det)
    assert len(hs_det) == len(hs_true)  # one heel strike per cycle
    for t_true, t_det in zip(hs_true, hs_det, strict=True):
        t_cross = crossing(t_true - SWING / 2, t_true, lambda t: -0.10 - pp2_v(t + OFFSET))
        lo, hi = expected_window(t_cross, p)
        assert lo <= t_det <= hi, (t_true, t_cross, t_det)
    # mid-stance: PP2 passes the pelvis (x = 0) at STANCE/2 after heel strike; the block sees
    # the first sample with x <= 0 and shows it one period later
    for t_hs, t_det in zip(hs_true, ms_det, strict=True):
        t_pass = t_hs + STANCE / 2
        assert t_pass <= t_det <= t_pass + 2 * DT + 1e-9, (t_pass, t_det)


def test_phase_sequence_and_cycle_index(clean_rows: np.ndarray) -> None:
    phase, cycle = clean_rows[:, 0], clean_rows[:, 1]
    first_hs = int(np.flatnonzero(clean_rows[:, 3])[0])
    # before the first heel strike the phase is unknown and reported as early stance
    assert set(phase[:first_hs]) == {Phase.EARLY_STANCE}
    assert set(cycle[:first_hs]) == {0.0}
    # afterwards the only transitions are 0 -> 1 -> 2 -> 0 (no flicker)
    changes = [
        (int(a), int(b))
        for a, b in zip(phase[first_hs:-1], phase[first_hs + 1 :], strict=True)
        if a != b
    ]
    assert set(changes) == {(0, 1), (1, 2), (2, 0)}
    # cycle_index increments by one at each heel strike flag, nowhere else
    assert np.array_equal(np.diff(cycle), clean_rows[1:, 3])


def test_one_dropped_frame_changes_nothing_by_more_than_one_frame(clean_rows: np.ndarray) -> None:
    base = {c: event_times(clean_rows, c) for c in (2, 3, 4)}
    # drop each frame around every detected event and a few in between
    targets = sorted(
        {int(round(t / DT)) - 1 + d for c in base for t in base[c] for d in (-3, -2, -1, 0)}
    )
    for k in targets + [150, 250, 420]:
        frames = list(CLEAN)
        frames[k] = np.full(MARKER_PORT_SIZE, np.nan)
        rows = run(frames)
        # the NaN frame holds the phase, and the phase differs from the undropped run on at
        # most one step (the one event the drop delays)
        assert rows[k, 0] == rows[k - 1, 0], k
        assert np.count_nonzero(rows[:, 0] != clean_rows[:, 0]) <= 1, k
        for c in (2, 3, 4):
            got = event_times(rows, c)
            # same number of events, each at most one frame later (held during the NaN frame)
            assert len(got) == len(base[c]), (k, c)
            assert np.all((got - base[c] >= -1e-9) & (got - base[c] <= DT + 1e-9)), (k, c)


def test_one_noisy_frame_does_not_flip_the_phase(clean_rows: np.ndarray) -> None:
    # a 5 cm jump of PP2 for one frame (marker swap) mid-stance and mid-swing
    for k in (int(1.2 / DT), int(1.75 / DT)):
        frames = list(CLEAN)
        frames[k] = frames[k].copy()
        frames[k][marker_slice("RPP2")][0] += 0.05
        rows = run(frames)
        # confirm_frames = 2: the spike's +5 m/s is followed by -5 m/s, so nothing is confirmed
        assert np.array_equal(rows[:, 2:5], clean_rows[:, 2:5]), k


def test_marker_noise_gives_one_event_of_each_kind_per_cycle() -> None:
    rng = np.random.default_rng(7)
    frames = [frame(k * DT, noise=rng.normal(0, 0.0005, MARKER_PORT_SIZE)) for k in range(N)]
    rows = run(frames)
    # 0.5 mm noise (the walker's default) -> velocity noise ~0.09 m/s, far from the thresholds
    clean = run(CLEAN)
    for c in (2, 3, 4):
        assert len(event_times(rows, c)) == len(event_times(clean, c)), c
        assert np.max(np.abs(event_times(rows, c) - event_times(clean, c))) <= 2 * DT + 1e-9


def test_overground_equals_treadmill_with_pelvis_reference(clean_rows: np.ndarray) -> None:
    # overground = the treadmill trajectory with the whole body progressing at belt speed
    frames = [frame(k * DT, pelvis_x=BELT * k * DT) for k in range(N)]
    rows = run(frames)
    # relative to the pelvis the two recordings are the same, up to rounding of samples that
    # sit exactly on the pelvis (mid-stance) or a threshold: same events, within one frame
    for c in (2, 3, 4):
        got, want = event_times(rows, c), event_times(clean_rows, c)
        assert len(got) == len(want) and np.max(np.abs(got - want)) <= DT + 1e-9, c
    # the lab-frame reference fails overground: the stance foot stands still (v = 0 > -0.10),
    # so no heel strike is ever confirmed after the first swing
    lab = run(frames, GaitPhaseParams(method="pp2_velocity", velocity_reference="lab"))
    assert len(event_times(lab, 3)) < len(event_times(clean_rows, 3))


def test_starting_in_swing_emits_no_stance_or_swing_window_before_heel_strike() -> None:
    start = int(round((STANCE + 0.05 - OFFSET) / DT))  # start in early swing, behind the pelvis
    rows = run(CLEAN[start : start + 200])
    first_hs = int(np.flatnonzero(rows[:, 3])[0])
    # nothing opens a stimulation window before the first heel strike
    assert not rows[:first_hs, 2].any() and not rows[:first_hs, 4].any()
    assert set(rows[:first_hs, 0]) == {Phase.EARLY_STANCE}
    assert rows[first_hs, 1] == 1.0  # first detected heel strike is cycle 1


def test_walking_direction_sign_and_axis() -> None:
    # walking towards -Y: mirror the x trajectory onto -y; sign -1, axis 1 must reproduce it
    def swap(m: np.ndarray) -> np.ndarray:
        out = m.copy().reshape(NUM_MARKERS, 3)
        out[:, [0, 1]] = np.stack([out[:, 1], -out[:, 0]], axis=1)
        return out.reshape(MARKER_PORT_SIZE)

    rows = run([swap(m) for m in CLEAN], GaitPhaseParams(method="pp2_velocity", axis=1, sign=-1))
    assert np.array_equal(rows, run(CLEAN))


def test_outputs_are_state_backed() -> None:
    est = GaitPhaseEstimator("left")
    # no direct feedthrough: outputs read discrete state only (no algebraic loops)
    for k in range(est.num_output_ports()):
        assert not est.HasDirectFeedthrough(0, k)
    assert est.get_name() == "gait_phase_left"
    # a pure 100 Hz difference equation: one periodic update, no continuous state (the state is
    # split into groups, one per output, so IsDifferenceEquationSystem no longer applies)
    assert est.GetUniquePeriodicDiscreteUpdateAttribute().period_sec() == pytest.approx(0.01)
    assert est.num_continuous_states() == 0 and est.num_abstract_states() == 0


@pytest.mark.parametrize(
    "kwargs, words",
    [
        ({"axis": 3}, ["axis", "3", "0, 1, 2"]),
        ({"sign": 0}, ["sign", "0", "+1 or -1"]),
        ({"stance_enter_m_s": 0.2}, ["stance_enter_m_s", "0.2", "< swing_enter_m_s (0.15)"]),
        ({"min_swing_s": -1.0}, ["min_swing_s", "-1.0", "[0, 2]"]),
        ({"velocity_reference": "ground"}, ["velocity_reference", "ground", "pelvis"]),
        ({"confirm_frames": 0}, ["confirm_frames", "0", "[1, 10]"]),
        ({"period_s": 0.0}, ["period_s", "0.0", "(0, 0.1]"]),
    ],
)
def test_bad_params_name_parameter_value_and_range(kwargs: dict, words: list[str]) -> None:
    with pytest.raises(ValueError) as err:
        GaitPhaseParams(**kwargs)
    for w in words:
        assert w in str(err.value)


def test_bad_leg() -> None:
    with pytest.raises(ValueError, match="leg: got 'middle'"):
        GaitPhaseEstimator("middle")


# -- the compiled step equals its source run as plain Python ------------------------------------

KERNEL_PARAMS = (
    PP2,
    GaitPhaseParams(method="pp2_velocity", velocity_reference="lab"),
    GaitPhaseParams(
        method="pp2_velocity", smoothing_tau_s=0.02, confirm_frames=1, min_swing_s=0.0,
        max_gap_s=0.05,
    ),
)
KERNEL_STEPS = 3000

# Rebuilds the same frames from the same seeds, runs the kernel interpreted, saves the results.

def kernel_frames(seed: int, count: int) -> np.ndarray:
    """Noisy marker frames of the synthetic walk, treadmill then overground, with dropped
    frames, ASIS-only occlusions, PP2 gaps longer than ``max_gap_s``, marker jumps and a
    belt-speed change (the trajectory's time runs slower for a while)."""
    rng = np.random.default_rng(seed)
    frames = np.empty((count, MARKER_PORT_SIZE))
    tau = 0.0
    for k in range(count):
        tau += DT * (0.7 if count // 3 <= k < count // 2 else 1.0)
        pelvis = BELT * DT * max(0, k - count // 2)  # overground in the second half
        frames[k] = frame(tau, pelvis_x=pelvis, noise=rng.normal(0, 0.0005, MARKER_PORT_SIZE))
    pp2 = marker_slice("RPP2")
    frames[rng.random(count) < 0.03] = np.nan  # dropped frames
    frames[rng.random(count) < 0.02, marker_slice("LASI")] = np.nan  # one ASIS occluded
    jumps = np.flatnonzero(rng.random(count) < 0.01)
    frames[jumps, pp2.start] += 0.05  # marker swap for one frame
    for start in rng.integers(0, count - 30, 12):  # gaps of 2-25 frames
        frames[start : start + rng.integers(2, 26), pp2] = np.nan
    return frames


def kernel_results() -> dict[str, np.ndarray]:
    """State after every step and the change masks, per parameter set, of the kernel stepping
    the estimator's initial state over :func:`kernel_frames`."""
    results = {}
    for j, params in enumerate(KERNEL_PARAMS):
        est = GaitPhaseEstimator("right", params)
        x = np.array(est.CreateDefaultContext().get_discrete_state(0).value())
        states = np.empty((KERNEL_STEPS, STATE_SIZE))
        masks = np.empty(KERNEL_STEPS, dtype=np.int64)
        for k, m in enumerate(kernel_frames(20 + j, KERNEL_STEPS)):
            masks[k] = gait_step(x, m, est._config, est._layout)
            states[k] = x
        results[f"states{j}"] = states
        results[f"masks{j}"] = masks
    return results


def _bits(a: np.ndarray) -> np.ndarray:
    """The float64 bit patterns (sign of zero included), with every NaN as one pattern."""
    return np.where(np.isnan(a), np.nan, a).view(np.uint64)


def test_compiled_step_equals_interpreted(tmp_path: Path) -> None:
    interpreted = interpreted_results(f"{__name__}:kernel_results", tmp_path)
    compiled = kernel_results()
    assert gait_step.signatures  # this process ran the compiled kernel
    for j in range(len(KERNEL_PARAMS)):
        states, masks = compiled[f"states{j}"], compiled[f"masks{j}"]
        # every output changed at some step, and most steps changed none
        for bit in range(NUM_OUTPUTS):
            assert np.count_nonzero(masks >> bit & 1) > 10, (j, bit)
        assert np.count_nonzero(masks == 0) > KERNEL_STEPS // 2, j
        # the change mask is exactly the outputs that changed
        before = np.vstack([states[:1, :NUM_OUTPUTS] * np.nan, states[:-1, :NUM_OUTPUTS]])
        changed = (states[:, :NUM_OUTPUTS] != before).astype(np.int64) @ (1 << np.arange(5))
        np.testing.assert_array_equal(masks[1:], changed[1:])
        # gaps were held, and long ones restarted the velocity
        assert states[:, GAP].max() > 20 and np.isnan(states[KERNEL_STEPS // 10 :, VEL]).any()
        np.testing.assert_array_equal(_bits(states), _bits(interpreted[f"states{j}"]), str(j))
        np.testing.assert_array_equal(masks, interpreted[f"masks{j}"], str(j))
