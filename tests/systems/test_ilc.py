"""IterativeLearningController alone: the learning law on hand-computed strides, the swing
bins, catch strides, and hypothesis properties of its limits (output and profile)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from systems.gait_codes import Phase
from systems.ilc import (
    MEMORY_FIELDS,
    IterativeLearningConfig,
    IterativeLearningController,
    learn_profile,
)

SW = int(Phase.SWING)
ST = int(Phase.EARLY_STANCE)
NAN = float("nan")
U_THR, U_MAX = 150.0, 350.0


class Stepper:
    """Fix the inputs, run the one periodic update, keep the new state; returns the output."""

    def __init__(self, controller: IterativeLearningController) -> None:
        self.c = controller
        self.ctx = controller.CreateDefaultContext()

    def step(self, clearance_mm: float, phase: int, *, valid: float = 1.0,
             stimulated: float = 1.0) -> float:
        c = self.c
        c.GetInputPort("clearance").FixValue(self.ctx, [clearance_mm / 1000.0])
        c.GetInputPort("clearance_valid").FixValue(self.ctx, [valid])
        c.GetInputPort("phase").FixValue(self.ctx, [float(phase)])
        c.GetInputPort("stimulated_cycle").FixValue(self.ctx, [stimulated])
        values = c.EvalUniquePeriodicDiscreteUpdate(self.ctx)
        self.ctx.get_mutable_discrete_state().SetFrom(values)
        return float(c.GetOutputPort("pulse_width_us").Eval(self.ctx)[0])

    @property
    def profile(self) -> np.ndarray:
        return self.c.GetOutputPort("profile_us").Eval(self.ctx).copy()

    def field(self, name: str) -> float:
        return float(self.ctx.get_discrete_state(2).value()[MEMORY_FIELDS.index(name)])


def make(**kw: object) -> Stepper:
    return Stepper(IterativeLearningController(IterativeLearningConfig(**kw), u_thr_us=U_THR,
                                               u_max_us=U_MAX))


def test_learning_law_by_hand() -> None:
    # 4 bins, c_ref 20, L 2 us/mm, no lead, no Q-filter, no forgetting.
    cfg = IterativeLearningConfig(num_bins=4, c_ref_mm=20.0, learning_gain_us_per_mm=2.0,
                                  lead_bins=0, q_width_bins=1, error_clip_mm=15.0)
    u = np.array([150.0, 200.0, 340.0, 160.0])
    lowest = np.array([10.0, np.inf, 0.0, 50.0])
    # e = [10, 0 (no valid sample), 15 (clipped from 20), -15 (clipped from -30)]
    # v = u + 2 e = [170, 200, 370 -> 350 (u_max), 130 -> 150 (u_thr)]
    np.testing.assert_allclose(learn_profile(u, lowest, cfg, U_THR, U_MAX),
                               [170.0, 200.0, 350.0, 150.0])


def test_lead_shift_and_q_filter_by_hand() -> None:
    cfg = IterativeLearningConfig(num_bins=4, c_ref_mm=20.0, learning_gain_us_per_mm=1.0,
                                  lead_bins=1, q_width_bins=3, forgetting=0.5)
    u = np.array([250.0, 250.0, 250.0, 250.0])
    lowest = np.array([20.0, 10.0, 20.0, 20.0])  # error 10 mm in bin 1 only
    # lead 1: bin 0 gets bin 1's error: shifted e = [10, 0, 0, 0];
    # forgetting 0.5 towards u_thr: 150 + 0.5 * 100 = 200; v = [210, 200, 200, 200];
    # Q (3-wide centred mean, edges over the bins that exist): [205, 203.33, 200, 200].
    np.testing.assert_allclose(learn_profile(u, lowest, cfg, U_THR, U_MAX),
                               [205.0, 610.0 / 3.0, 200.0, 200.0])


def _stride(s: Stepper, clearances_mm: list[float], *, stimulated: float = 1.0) -> list[float]:
    out = [s.step(c, SW, stimulated=stimulated) for c in clearances_mm]
    out.append(s.step(0.0, ST, stimulated=stimulated))  # heel strike: the stride ends
    return out


def test_one_stride_teaches_the_profile_and_the_next_stride_uses_it() -> None:
    # 4 bins over a predicted 0.4 s swing (40 steps, 10 per bin); no lead, no Q-filter.
    s = make(num_bins=4, lead_bins=0, q_width_bins=1, learning_gain_us_per_mm=2.0)
    assert np.all(s.profile == U_THR)  # initial_fraction 0: the profile starts at u_thr
    out = _stride(s, [30.0] * 10 + [12.0] * 10 + [30.0] * 10 + [30.0] * 10)
    # Output: slew ramp 0 -> 50 -> 100 -> 150 (= u_thr) then the profile value u_thr.
    assert out[:4] == [50.0, 100.0, 150.0, 150.0]
    # Bin 1 lowest 12 mm: error 8 mm -> +16 us; the others 30 mm: -10 mm -> clipped at u_thr.
    np.testing.assert_allclose(s.profile, [150.0, 166.0, 150.0, 150.0])
    assert s.field("strides_learned") == 1.0
    out = _stride(s, [30.0] * 40)
    assert max(out) == 166.0 and out[15] == 166.0  # bin 1 (steps 10-19) plays 166 us


def test_a_catch_stride_teaches_nothing() -> None:
    s = make(num_bins=4, lead_bins=0, q_width_bins=1)
    _stride(s, [0.0] * 40, stimulated=0.0)  # the gate drew "no stimulation"
    assert np.all(s.profile == U_THR)
    assert s.field("strides_learned") == 0.0


def test_an_implausible_swing_teaches_nothing_and_is_not_predicted() -> None:
    s = make(num_bins=4, min_swing_s=0.15)
    _stride(s, [0.0] * 5)  # 50 ms: a detection glitch, not a swing
    assert np.all(s.profile == U_THR)
    assert s.field("predicted_swing_ticks") == 40.0  # still default_swing_s / period


def test_a_stride_without_enough_valid_clearance_teaches_nothing() -> None:
    s = make(num_bins=4, min_valid_fraction=0.5)
    for k in range(40):
        s.step(0.0 if k < 10 else NAN, SW, valid=1.0 if k < 10 else 0.0)
    s.step(0.0, ST)
    assert np.all(s.profile == U_THR)  # 1 bin of 4 seen < 50 %


def test_swing_length_is_predicted_from_the_last_plausible_swing() -> None:
    s = make(num_bins=4)
    _stride(s, [20.0] * 30)
    assert s.field("predicted_swing_ticks") == 30.0


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [
        ("num_bins", 1, "num_bins: got 1"),
        ("c_ref_mm", -1.0, "c_ref_mm: got -1.0"),
        ("learning_gain_us_per_mm", math.nan, "learning_gain_us_per_mm"),
        ("lead_bins", 20, r"lead_bins: got 20, must be an integer in \[0, num_bins\)"),
        ("q_width_bins", 2, "q_width_bins: got 2, must be an odd integer"),
        ("forgetting", 1.0, r"forgetting: got 1.0, must be in \[0, 1\)"),
        ("default_swing_s", 2.0, "default_swing_s: got 2.0"),
        ("slew_us_per_step", 0.0, "slew_us_per_step: got 0.0"),
    ],
)
def test_bad_config_names_the_field(field: str, value: object, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        IterativeLearningController(IterativeLearningConfig(**{field: value}), u_thr_us=U_THR,
                                    u_max_us=U_MAX)


def test_bad_calibration_is_rejected() -> None:
    with pytest.raises(ValueError, match="u_max_us: got 100.0"):
        IterativeLearningController(u_thr_us=150.0, u_max_us=100.0)


def test_no_direct_feedthrough() -> None:
    # Outputs from state only: the loop through the gate (stimulated_cycle) has no algebraic
    # loop.
    c = IterativeLearningController(u_thr_us=U_THR, u_max_us=U_MAX)
    assert not c.HasAnyDirectFeedthrough()


_samples = st.tuples(
    st.one_of(st.floats(-50.0, 200.0), st.just(NAN), st.just(math.inf)),
    st.sampled_from([SW, SW, SW, ST, int(Phase.LATE_STANCE)]),
    st.sampled_from([0.0, 1.0, 1.0]),
    st.sampled_from([0.0, 1.0, 1.0]),
)


@given(
    steps=st.lists(_samples, min_size=1, max_size=300),
    gain=st.floats(0.0, 100.0),
    u_thr=st.floats(0.0, 400.0),
    span=st.floats(1.0, 600.0),
    slew=st.floats(1.0, 100.0),
)
def test_output_and_profile_stay_within_limits(steps, gain, u_thr, span, slew) -> None:
    """Whatever the clearance (NaN, inf, negative), phase and draws: the output is never above
    u_max or below 0, moves by at most one slew step per step, and is 0, in [u_thr, u_max], or
    on a slew ramp below u_thr; the profile is always within [u_thr, u_max]."""
    u_max = u_thr + span
    c = IterativeLearningController(
        IterativeLearningConfig(learning_gain_us_per_mm=gain, slew_us_per_step=slew,
                                min_swing_s=0.02, num_bins=5, lead_bins=1),
        u_thr_us=u_thr, u_max_us=u_max)
    s = Stepper(c)
    previous = 0.0
    for clearance, phase, valid, stimulated in steps:
        out = s.step(clearance, phase, valid=valid, stimulated=stimulated)
        assert 0.0 <= out <= u_max + 1e-9
        assert abs(out - previous) <= slew + 1e-9
        assert out == 0.0 or u_thr - 1e-9 <= out or abs(abs(out - previous) - slew) < 1e-9
        p = s.profile
        assert np.all(p >= u_thr - 1e-9) and np.all(p <= u_max + 1e-9)
        previous = out


@given(
    u=st.lists(st.floats(150.0, 350.0), min_size=20, max_size=20),
    lowest=st.lists(st.one_of(st.floats(-1e6, 1e6), st.just(math.inf)), min_size=20,
                    max_size=20),
    gain=st.floats(0.0, 100.0),
    forgetting=st.floats(0.0, 0.99),
)
def test_learned_profile_is_within_calibration(u, lowest, gain, forgetting) -> None:
    cfg = IterativeLearningConfig(learning_gain_us_per_mm=gain, forgetting=forgetting)
    new = learn_profile(np.array(u), np.array(lowest), cfg, U_THR, U_MAX)
    assert np.all(new >= U_THR) and np.all(new <= U_MAX) and np.all(np.isfinite(new))
