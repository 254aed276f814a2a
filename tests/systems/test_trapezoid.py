"""TrapezoidGenerator: ramps, plateau, predicted window, early and late window ends, safety."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from systems.gait_codes import Phase
from systems.trapezoid import MEMORY_FIELDS, TrapezoidGenerator, TrapezoidParams, paper_peak_us

SW = int(Phase.SWING)
ES = int(Phase.EARLY_STANCE)
LS = int(Phase.LATE_STANCE)


class Stepper:
    def __init__(self, gen: TrapezoidGenerator) -> None:
        self.g = gen
        self.ctx = gen.CreateDefaultContext()

    def step(self, phase: float) -> float:
        self.g.GetInputPort("phase").FixValue(self.ctx, [float(phase)])
        self.ctx.get_mutable_discrete_state().SetFrom(
            self.g.EvalUniquePeriodicDiscreteUpdate(self.ctx)
        )
        return float(self.g.GetOutputPort("pulse_width_us").Eval(self.ctx)[0])

    def run(self, phase: float, n: int) -> list[float]:
        return [self.step(phase) for _ in range(n)]

    def predicted_window_s(self) -> float:
        return self.ctx.get_discrete_state(1).value()[MEMORY_FIELDS.index("predicted_window_s")]


def make(**kw: object) -> Stepper:
    return Stepper(TrapezoidGenerator(TrapezoidParams(**kw)))


def expected_swing(peak: float, ticks: int, predicted_ticks: int, ramp_ticks: int = 10) -> list:
    """Hand formula: peak * min(k/ramp, (D-k)/ramp, 1), clipped at 0, k = 1..ticks."""
    return [
        peak * max(0.0, min(k / ramp_ticks, (predicted_ticks - k) / ramp_ticks, 1.0))
        for k in range(1, ticks + 1)
    ]


def test_paper_rule_peak_and_full_trapezoid_over_the_predicted_swing() -> None:
    # u_thr 100, u_max 300 -> paper peak 100 + 200/2 = 200 us. Ramps 0.1 s = 10 steps of 20 us
    # (below the 50 us slew, so the slew limit is inactive). Initial prediction 0.4 s = 40 steps.
    s = make(u_thr_us=100.0, u_max_us=300.0)
    assert paper_peak_us(100.0, 300.0) == 200.0
    assert s.run(ES, 3) + s.run(LS, 3) == [0.0] * 6  # stance: nothing (TA window is swing)
    out = s.run(SW, 40)
    assert out[:3] == pytest.approx([20.0, 40.0, 60.0])  # ramp up 20 us per step
    assert out[9:30] == pytest.approx([200.0] * 21)  # plateau at the paper's peak
    assert out[30:] == pytest.approx([180.0 - 20.0 * i for i in range(10)])  # down to 0 at D
    assert out == pytest.approx(expected_swing(200.0, 40, 40))
    assert s.step(ES) == 0.0
    assert s.predicted_window_s() == pytest.approx(0.40)  # the observed 40-step swing


def test_early_window_end_ramps_down_through_slew_and_prediction_learns() -> None:
    s = make(u_thr_us=100.0, u_max_us=300.0)
    out = s.run(SW, 30)  # heel strike after 0.3 s while 0.4 s was predicted: still at plateau
    assert out[-1] == pytest.approx(200.0)
    # Window ended early: target 0, output falls 50 us per step (slew), then 0.
    assert s.run(ES, 5) == pytest.approx([150.0, 100.0, 50.0, 0.0, 0.0])
    assert s.predicted_window_s() == pytest.approx(0.30)
    # Next swing: ramp down scheduled to end at the predicted 30th step.
    assert s.run(SW, 30) == pytest.approx(expected_swing(200.0, 30, 30))


def test_window_outlasting_prediction_stays_at_zero_and_outliers_are_ignored() -> None:
    s = make(u_thr_us=100.0, u_max_us=300.0)
    out = s.run(SW, 50)  # 0.5 s swing, 0.4 s predicted: 0 from step 40 to the window's end
    assert out[39:] == [0.0] * 11
    s.run(ES, 2)
    assert s.predicted_window_s() == pytest.approx(0.50)
    s.run(SW, 300)  # 3 s "swing" (a missed heel strike) > max_window_s = 2 s: not learnt
    s.run(ES, 2)
    assert s.predicted_window_s() == pytest.approx(0.50)


def test_late_stance_and_swing_window_with_explicit_peak_and_slew() -> None:
    # GS induction: window mid-stance onset -> heel strike; explicit peak 160 us (just above
    # u_thr 150); ramps of one step: the target jumps, the slew limit spreads it to 50/step.
    s = make(u_thr_us=150.0, u_max_us=400.0, window="late_stance_and_swing", peak_us=160.0,
             ramp_up_s=0.01, ramp_down_s=0.01, initial_window_s=0.8)
    assert s.run(ES, 2) == [0.0, 0.0]
    out = s.run(LS, 5) + s.run(SW, 5)  # the window includes late stance and swing
    assert out[:4] == pytest.approx([50.0, 100.0, 150.0, 160.0])
    assert out[4:] == pytest.approx([160.0] * 6)
    assert s.run(ES, 4) == pytest.approx([110.0, 60.0, 10.0, 0.0])


def test_nan_phase_is_outside_the_window() -> None:
    s = make(u_thr_us=100.0, u_max_us=300.0)
    s.run(SW, 5)
    assert s.step(float("nan")) == pytest.approx(50.0)  # 100 -> target 0, slew 50


def test_ports_names_and_no_feedthrough() -> None:
    g = TrapezoidGenerator(TrapezoidParams(u_thr_us=100.0, u_max_us=300.0), name="ta_left_ol")
    assert g.get_name() == "ta_left_ol"
    assert TrapezoidGenerator(g.params).get_name() == "trapezoid"
    assert g.get_input_port(0).get_name() == "phase"
    assert g.get_output_port(0).get_name() == "pulse_width_us"
    assert not g.HasDirectFeedthrough(0, 0)  # state-backed output


@pytest.mark.parametrize(
    "kw, fragment",
    [
        (dict(u_max_us=50.0), "u_max_us: got 50.0, must be > u_thr_us (100.0)"),
        (
            dict(peak_us=350.0),
            "peak_us: got 350.0, must be in [u_thr_us, u_max_us] = [100.0, 300.0]",
        ),
        (dict(peak_us=50.0), "peak_us: got 50.0"),
        (dict(window="stance"), "window: got 'stance', allowed values are"),
        (dict(ramp_up_s=0.0), "ramp_up_s: got 0.0, must be a finite number > 0"),
        (dict(initial_window_s=5.0), "initial_window_s: got 5.0, must be in"),
        (dict(slew_us_per_step=-1.0), "slew_us_per_step: got -1.0"),
    ],
)
def test_bad_parameters(kw: dict, fragment: str) -> None:
    with pytest.raises(ValueError) as info:
        TrapezoidParams(**(dict(u_thr_us=100.0, u_max_us=300.0) | kw))
    assert fragment in str(info.value)


@given(
    u_thr=st.floats(0.0, 300.0),
    span=st.floats(1.0, 400.0),
    peak_frac=st.one_of(st.none(), st.floats(0.0, 1.0)),
    slew=st.floats(1.0, 100.0),
    ramp=st.floats(0.01, 0.3),
    window=st.sampled_from(["swing", "late_stance_and_swing"]),
    phases=st.lists(st.sampled_from([ES, LS, SW]), min_size=1, max_size=120),
)
def test_safety_invariants(u_thr, span, peak_frac, slew, ramp, window, phases) -> None:
    """Output in [0, peak] (peak <= u_max), |change| <= slew, never rising outside the window."""
    u_max = u_thr + span
    peak = None if peak_frac is None else u_thr + peak_frac * span
    p = TrapezoidParams(u_thr_us=u_thr, u_max_us=u_max, peak_us=peak, slew_us_per_step=slew,
                        ramp_up_s=ramp, ramp_down_s=ramp, window=window)
    s = Stepper(TrapezoidGenerator(p))
    previous = 0.0
    for phase in phases:
        y = s.step(phase)
        inside = phase == SW or (window == "late_stance_and_swing" and phase == LS)
        assert 0.0 <= y <= p.effective_peak_us + 1e-9 <= u_max + 1e-9
        assert abs(y - previous) <= slew + 1e-9
        if not inside:
            assert y <= previous + 1e-12
        previous = y
