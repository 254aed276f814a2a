"""AssistAsNeededController: the paper's law on hand-computed sequences, options, safety."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from systems.assist_as_needed import (
    MEMORY_FIELDS,
    AssistAsNeededConfig,
    AssistAsNeededController,
)
from systems.gait_codes import Phase

SW = int(Phase.SWING)
ST = int(Phase.EARLY_STANCE)
LS = int(Phase.LATE_STANCE)
NAN = float("nan")


class Stepper:
    """Fix the inputs, run the one periodic update, keep the new state; returns the output."""

    def __init__(self, controller: AssistAsNeededController) -> None:
        self.c = controller
        self.ctx = controller.CreateDefaultContext()

    def step(self, clearance_mm: float, phase: int, valid: float = 1.0) -> float:
        c = self.c
        c.GetInputPort("clearance").FixValue(self.ctx, [clearance_mm / 1000.0])
        c.GetInputPort("clearance_valid").FixValue(self.ctx, [valid])
        c.GetInputPort("phase").FixValue(self.ctx, [float(phase)])
        values = c.EvalUniquePeriodicDiscreteUpdate(self.ctx)
        self.ctx.get_mutable_discrete_state().SetFrom(values)
        return float(c.GetOutputPort("pulse_width_us").Eval(self.ctx)[0])

    def memory(self) -> list[float]:
        return self.ctx.get_discrete_state(1).value().tolist()

    def field(self, name: str) -> float:
        return self.memory()[MEMORY_FIELDS.index(name)]


_CONSTRUCTOR_ARGS = ("u_thr_us", "u_max_us", "period_s", "offset_s")
"""Calibration and stage: constructor arguments; every other keyword is a config field."""


def controller(**kw: object) -> AssistAsNeededController:
    args = {k: v for k, v in kw.items() if k in _CONSTRUCTOR_ARGS}
    config = AssistAsNeededConfig(**{k: v for k, v in kw.items() if k not in _CONSTRUCTOR_ARGS})
    return AssistAsNeededController(config, **args)


def make(**kw: object) -> Stepper:
    return Stepper(controller(**kw))


def test_each_branch_of_the_law_boundaries_and_saturation() -> None:
    # Large slew so the law and the clip are seen alone; u_thr 100, u_max 1000; paper gains.
    s = make(u_thr_us=100.0, u_max_us=1000.0, slew_us_per_step=1e4)
    # c=8 mm, first sample (toe-off resets I; no previous clearance -> derivative 0):
    # I = 2*0.01 = 0.02; u = 25*2 + 0 + 1*0.02 = 50.02 -> raised to u_thr = 100.
    assert s.step(8.0, SW) == pytest.approx(100.0)
    # c=4: de/dt = (8-4)/0.01 = 400 mm/s; I = 0.02 + 6*0.01 = 0.08;
    # u = 25*6 + 0.7*400 + 0.08 = 430.08 (PID branch, inside [u_thr, u_max]).
    assert s.step(4.0, SW) == pytest.approx(430.08)
    # c=4 again: de/dt = 0; I = 0.14; u = 150 + 0.14.
    assert s.step(4.0, SW) == pytest.approx(150.14)
    # c=15 (derivative-only branch) rising: de/dt = (4-15)/0.01 < 0 -> max(0, .) = 0 -> u_thr.
    assert s.step(15.0, SW) == pytest.approx(100.0)
    # c=12 falling: de/dt = 300 mm/s -> u = 0.7*300 = 210.
    assert s.step(12.0, SW) == pytest.approx(210.0)
    # c=30 > c_thr: u = 0 -> raised to u_thr in swing.
    assert s.step(30.0, SW) == pytest.approx(100.0)
    # c == c_thr = 25 belongs to the derivative branch: de/dt = 500 -> 350 (zero branch: 100).
    assert s.step(25.0, SW) == pytest.approx(350.0)
    # c == c_min = 10: derivative branch, de/dt = 1500 -> 1050 -> saturated at u_max = 1000.
    assert s.step(10.0, SW) == pytest.approx(1000.0)
    # The integral did not move outside c < c_min: still 0.14 mm*s.
    assert s.field("integral_mm_s") == pytest.approx(0.14)


def test_slew_limit_swing_only_and_ramp_down() -> None:
    # u_thr 150, u_max 300, paper slew 50 us/step. c = 0 in swing: e_min = 10 mm.
    s = make(u_thr_us=150.0, u_max_us=300.0)
    # Stance with the foot on the ground (c < c_min): no stimulation outside swing.
    assert [s.step(0.0, ST), s.step(0.0, LS)] == [0.0, 0.0]
    # Swing, step k: I = 0.1k, target = 250 + 0.1k; the output climbs 50 us per step from 0
    # (through the sub-threshold ramp 50, 100) and then tracks the target.
    out = [s.step(0.0, SW) for _ in range(6)]
    assert out == pytest.approx([50.0, 100.0, 150.0, 200.0, 250.0, 250.6])
    # Heel strike: the target is 0 and the output ramps down 50 per step, then stays 0.
    out = [s.step(0.0, ST) for _ in range(7)]
    assert out == pytest.approx([200.6, 150.6, 100.6, 50.6, 0.6, 0.0, 0.0])


def test_integral_reset_at_toe_off_default_and_not_accumulated_in_stance() -> None:
    gains = dict(kp_us_per_mm=0.0, kd_us_s_per_mm=0.0, ki_us_per_mm_s=2000.0)
    for reset, second_swing in (("toe_off", 100.0), ("never", 400.0)):
        s = make(u_thr_us=50.0, u_max_us=1000.0, slew_us_per_step=1e4, integral_reset=reset,
                 **gains)
        # c = 5 mm: I grows 0.05 mm*s per step -> u = 2000*I = 100, 200, 300.
        assert [s.step(5.0, SW) for _ in range(3)] == pytest.approx([100.0, 200.0, 300.0])
        assert [s.step(0.0, ST), s.step(0.0, ST)] == [0.0, 0.0]
        # Next toe-off: reset -> I = 0.05 -> 100; never -> I = 0.15 + 0.05 = 0.20 -> 400
        # (had stance integrated c = 0 for two steps, it would be 0.40 -> 800).
        assert s.step(5.0, SW) == pytest.approx(second_swing), reset


def test_integral_reset_on_leaving_c_min() -> None:
    s = make(u_thr_us=50.0, u_max_us=1000.0, slew_us_per_step=1e4, integral_reset="leave_c_min",
             kp_us_per_mm=0.0, kd_us_s_per_mm=0.0, ki_us_per_mm_s=2000.0)
    assert [s.step(5.0, SW), s.step(5.0, SW)] == pytest.approx([100.0, 200.0])
    # c = 12 >= c_min: derivative branch (kd = 0) -> u_thr, and the integral resets.
    assert s.step(12.0, SW) == pytest.approx(50.0)
    # Back below c_min: I = 0.05 -> 100 (without the reset: 0.15 -> 300).
    assert s.step(5.0, SW) == pytest.approx(100.0)


def test_invalid_clearance_holds_the_command_without_poisoning_state() -> None:
    s = make(u_thr_us=150.0, u_max_us=300.0, slew_us_per_step=1e4)
    assert s.step(0.0, SW) == pytest.approx(250.1)  # 25*10 + 1*0.1
    # Occluded (valid 0, NaN clearance): the last command is held, memory stays finite.
    assert s.step(NAN, SW, valid=0.0) == pytest.approx(250.1)
    # valid flag 1 but NaN clearance is treated as invalid too.
    assert s.step(NAN, SW, valid=1.0) == pytest.approx(250.1)
    # An absurd clearance (1e306 mm, would overflow) is invalid too, not a NaN in the state.
    assert s.step(1e306, SW, valid=1.0) == pytest.approx(250.1)
    assert all(math.isfinite(v) for v in s.memory())
    # Valid again at c = 5: the derivative restarts at 0 (no difference across the gap):
    # I = 0.1 + 0.05 = 0.15, u = 25*5 + 0 + 0.15 = 125.15 -> raised to u_thr 150.
    # (differencing 0 -> 5 mm over the gap would have given 0.7*(-500) and the same clip,
    # so check the stored derivative directly.)
    assert s.step(5.0, SW) == pytest.approx(150.0)
    assert s.field("derivative_mm_per_s") == 0.0  # derivative restarted
    assert s.field("integral_mm_s") == pytest.approx(0.15)  # integral frozen during the gap


def test_invalid_clearance_hold_is_still_slew_limited_and_raised_to_u_thr() -> None:
    s = make(u_thr_us=150.0, u_max_us=300.0)
    # Invalid from toe-off: no command to hold yet, the law's minimum in swing is u_thr,
    # reached through the slew limit.
    assert [s.step(NAN, SW, valid=0.0) for _ in range(4)] == pytest.approx(
        [50.0, 100.0, 150.0, 150.0]
    )
    # Outside swing an invalid clearance still means 0 (ramped).
    assert [s.step(NAN, ST, valid=0.0) for _ in range(4)] == pytest.approx(
        [100.0, 50.0, 0.0, 0.0]
    )


def test_invalid_clearance_zero_policy_ramps_down() -> None:
    s = make(u_thr_us=150.0, u_max_us=300.0, invalid_clearance="zero")
    [s.step(0.0, SW) for _ in range(6)]  # up to 250.6 (see the slew test)
    assert [s.step(NAN, SW, valid=0.0) for _ in range(3)] == pytest.approx([200.6, 150.6, 100.6])


def test_derivative_filter() -> None:
    # tau = period -> a = 0.5. c = 15 then 12 (derivative branch): raw de/dt = 300 mm/s,
    # filtered 0 + 0.5*(300 - 0) = 150 -> u = 0.7*150 = 105 (unfiltered: 210).
    s = make(u_thr_us=50.0, u_max_us=1000.0, slew_us_per_step=1e4, derivative_tau_s=0.01)
    assert s.step(15.0, SW) == pytest.approx(50.0)
    assert s.step(12.0, SW) == pytest.approx(105.0)


def test_ports_and_no_direct_feedthrough() -> None:
    c = AssistAsNeededController(u_thr_us=150.0, u_max_us=300.0)
    assert c.get_name() == "assist_as_needed"
    assert [c.get_input_port(i).get_name() for i in range(3)] == [
        "clearance", "clearance_valid", "phase"]
    assert c.get_output_port(0).get_name() == "pulse_width_us"
    # State-backed output: no input reaches it in the same step (no algebraic loops).
    assert not any(c.HasDirectFeedthrough(i, 0) for i in range(3))
    # One periodic update at the 10 ms control period.
    assert c.GetUniquePeriodicDiscreteUpdateAttribute().period_sec() == pytest.approx(0.01)
    u_thr, u_max = c.calibration
    named = AssistAsNeededController(c.config, u_thr_us=u_thr, u_max_us=u_max, name="aan_right")
    assert named.get_name() == "aan_right"
    # The controller keeps its own copy: changing the config afterwards changes nothing.
    config = AssistAsNeededConfig()
    kept = AssistAsNeededController(config, u_thr_us=150.0, u_max_us=300.0)
    config.kp_us_per_mm = 99.0
    assert kept.config.kp_us_per_mm == 25.0


@pytest.mark.parametrize(
    "kw, fragment",
    [
        (dict(u_thr_us=150.0, u_max_us=100.0), "u_max_us: got 100.0, must be > u_thr_us (150.0)"),
        (dict(u_thr_us=-1.0, u_max_us=100.0), "u_thr_us: got -1.0, must be a finite number >= 0"),
        (dict(kp_us_per_mm=-25.0), "kp_us_per_mm: got -25.0, must be a finite number >= 0"),
        (dict(kd_us_s_per_mm=-0.7), "kd_us_s_per_mm: got -0.7"),
        (dict(ki_us_per_mm_s=-1.0), "ki_us_per_mm_s: got -1.0"),
        (dict(c_thr_mm=10.0), "c_thr_mm: got 10.0, must be > c_min_mm (10.0)"),
        (dict(c_min_mm=30.0), "c_thr_mm: got 25.0, must be > c_min_mm (30.0)"),
        (dict(slew_us_per_step=0.0), "slew_us_per_step: got 0.0, must be a finite number > 0"),
        (dict(integral_reset="swing"), "integral_reset: got 'swing', allowed values are"),
        (dict(invalid_clearance="drop"), "invalid_clearance: got 'drop'"),
    ],
)
def test_bad_parameters_name_value_and_range(kw: dict, fragment: str) -> None:
    full = dict(u_thr_us=150.0, u_max_us=300.0) | kw
    with pytest.raises(ValueError) as info:
        controller(**full)
    assert fragment in str(info.value)


sample = st.tuples(
    st.one_of(st.floats(-20.0, 60.0), st.just(NAN)),  # clearance [mm]
    st.sampled_from([0.0, 1.0]),  # valid
    st.sampled_from([ST, LS, SW]),
)


@given(
    u_thr=st.floats(0.0, 300.0),
    span=st.floats(1.0, 400.0),
    slew=st.floats(1.0, 100.0),
    reset=st.sampled_from(["toe_off", "leave_c_min", "never"]),
    policy=st.sampled_from(["hold", "zero"]),
    samples=st.lists(sample, min_size=1, max_size=60),
)
def test_safety_invariants(
    u_thr: float, span: float, slew: float, reset: str, policy: str, samples: list
) -> None:
    """Documented invariants: in [0, u_max]; |change| <= slew; 0, in [u_thr, u_max], or on a
    slew ramp (exactly one slew step from the previous output); outside swing never rising and
    0 once ramped down."""
    u_max = u_thr + span
    s = make(u_thr_us=u_thr, u_max_us=u_max, slew_us_per_step=slew, integral_reset=reset,
             invalid_clearance=policy)
    previous = 0.0
    outside = 0  # consecutive non-swing steps
    ramp_steps = math.ceil(u_max / slew)
    for c_mm, valid, phase in samples:
        y = s.step(c_mm, phase, valid)
        outside = 0 if phase == SW else outside + 1
        assert 0.0 <= y <= u_max + 1e-9
        assert abs(y - previous) <= slew + 1e-9
        on_ramp = abs(abs(y - previous) - slew) <= 1e-9
        assert y == 0.0 or u_thr - 1e-9 <= y or on_ramp
        if outside:
            assert y <= previous + 1e-12  # never rising outside swing
        if outside >= ramp_steps:
            assert y == 0.0
        assert all(math.isfinite(v) for v in s.memory())
        previous = y
