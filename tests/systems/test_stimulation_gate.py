"""StimulationGate: reproducible per-cycle draws at the paper's rate, whole cycles gated."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from pydrake.systems.framework import Context

from systems.stimulation_gate import (
    StimulationGate,
    StimulationGateParams,
    is_stimulated,
    splitmix64,
    uniform,
)


def step(gate: StimulationGate, ctx: Context, heel_strike: float) -> None:
    gate.GetInputPort("heel_strike").FixValue(ctx, [heel_strike])
    ctx.get_mutable_discrete_state().SetFrom(gate.EvalUniquePeriodicDiscreteUpdate(ctx))


def drawn_cycles(seed: int, probability: float, cycles: int) -> list[int]:
    """Step a gate through ``cycles`` heel strikes; record stimulated_cycle once per cycle.

    The commands are 0 at each heel strike (the previous window has ramped down), so each draw
    applies in the update that draws it."""
    gate = StimulationGate(StimulationGateParams(probability=probability, seed=seed))
    ctx = gate.CreateDefaultContext()
    gate.GetInputPort("pulse_width_us").FixValue(ctx, [0.0, 0.0])
    out = gate.GetOutputPort("stimulated_cycle")
    got = [int(out.Eval(ctx)[0])]
    for _ in range(cycles - 1):
        step(gate, ctx, 1.0)
        got.append(int(out.Eval(ctx)[0]))
    return got


def test_splitmix64_reference_value() -> None:
    # splitmix64 seeded with 0: the first output is 0xE220A8397B1DCDAF (published test vector)
    assert splitmix64(0, 0) == 0xE220A8397B1DCDAF
    assert 0.0 <= uniform(123, 4) < 1.0


@pytest.mark.parametrize("seed", [0, 1, 20251213, 2**64 - 1])
def test_empirical_rate_p025_over_10000_cycles(seed: int) -> None:
    draws = [is_stimulated(seed, k, 0.25) for k in range(10_000)]
    # binomial SD is 0.0043 for n = 10 000: +-0.02 is the tolerance (4.6 SD)
    assert abs(np.mean(draws) - 0.25) <= 0.02


def test_block_draws_match_the_pure_function_and_are_reproducible() -> None:
    got = drawn_cycles(seed=42, probability=0.25, cycles=400)
    # the block's cycle k is exactly the pure draw k (cycle 0 is the start)
    assert got == [int(is_stimulated(42, k, 0.25)) for k in range(400)]
    assert got == drawn_cycles(seed=42, probability=0.25, cycles=400)  # same seed, same draws
    assert got != drawn_cycles(seed=43, probability=0.25, cycles=400)  # other leg, other draws
    assert abs(np.mean(got) - 0.25) < 0.1  # 400 cycles: SD 0.022


def test_cloned_context_reproduces_future_draws() -> None:
    gate = StimulationGate(StimulationGateParams(seed=9))
    ctx = gate.CreateDefaultContext()
    gate.GetInputPort("pulse_width_us").FixValue(ctx, [0.0, 0.0])  # ramped down: draws apply
    for _ in range(17):
        step(gate, ctx, 1.0)
    clone = ctx.Clone()
    out = gate.GetOutputPort("stimulated_cycle")
    a, b = [], []
    for _ in range(50):
        step(gate, ctx, 1.0)
        step(gate, clone, 1.0)
        a.append(out.Eval(ctx)[0])
        b.append(out.Eval(clone)[0])
    # the state holds the whole RNG: the clone's draws equal the original's
    assert a == b
    assert gate.cycle_count(clone) == 67


def test_passes_or_zeroes_for_the_whole_cycle() -> None:
    gate = StimulationGate(StimulationGateParams(probability=0.5, seed=5))
    ctx = gate.CreateDefaultContext()
    pw_in = gate.GetInputPort("pulse_width_us")
    pw_out = gate.GetOutputPort("pulse_width_us")
    expected = [is_stimulated(5, k, 0.5) for k in range(1, 9)]
    assert True in expected and False in expected  # this seed shows both cases
    for k, stim in enumerate(expected, start=1):
        pw_in.FixValue(ctx, [0.0, 0.0])  # the previous window has ramped down by heel strike
        step(gate, ctx, 1.0)  # heel strike: draw cycle k
        assert gate.cycle_count(ctx) == k
        for j in range(60):  # the rest of the cycle: no new draw without a heel strike
            pw_in.FixValue(ctx, [10.0 + j, 400.0])
            want = [10.0 + j, 400.0] if stim else [0.0, 0.0]
            assert list(pw_out.Eval(ctx)) == want
            step(gate, ctx, 0.0)


def test_probability_extremes() -> None:
    assert drawn_cycles(1, 1.0, 50) == [1] * 50  # always stimulated
    assert drawn_cycles(1, 0.0, 50) == [0] * 50  # never: FES OFF


def test_feedthrough_only_from_pulse_width() -> None:
    gate = StimulationGate()
    hs, pw = 0, 1
    out_pw, out_stim = 0, 1
    assert gate.HasDirectFeedthrough(pw, out_pw)  # passes this step's command
    assert not gate.HasDirectFeedthrough(hs, out_pw)  # the draw is state
    assert not gate.HasDirectFeedthrough(hs, out_stim)
    assert not gate.HasDirectFeedthrough(pw, out_stim)


@pytest.mark.parametrize(
    "kwargs, words",
    [
        ({"probability": 1.5}, ["probability", "1.5", "[0, 1]"]),
        ({"probability": -0.1}, ["probability", "-0.1", "[0, 1]"]),
        ({"seed": -1}, ["seed", "-1", "[0, 2**64)"]),
        ({"seed": 1.5}, ["seed", "1.5", "integer"]),
        ({"num_channels": 0}, ["num_channels", "0", "[1, 8]"]),
    ],
)
def test_bad_params(kwargs: dict, words: list[str]) -> None:
    with pytest.raises(ValueError) as err:
        StimulationGateParams(**kwargs)
    for w in words:
        assert w in str(err.value)


def test_new_decision_waits_until_the_previous_ramp_down_ends() -> None:
    gate = StimulationGate(StimulationGateParams(probability=0.5, seed=5))
    ctx = gate.CreateDefaultContext()
    pw_in = gate.GetInputPort("pulse_width_us")
    pw_out = gate.GetOutputPort("pulse_width_us")
    stimulated = gate.GetOutputPort("stimulated_cycle")
    draws = [is_stimulated(5, k, 0.5) for k in range(13)]
    pairs = set(zip(draws, draws[1:], strict=False))
    assert (True, False) in pairs and (False, True) in pairs  # both transitions are exercised
    # a channel still ramping down through the 50 us slew limit after heel strike
    ramp = [[150.0, 75.0], [100.0, 50.0], [50.0, 25.0]]
    for k in range(1, 13):
        before, drawn = draws[k - 1], draws[k]
        pw_in.FixValue(ctx, ramp[0])
        step(gate, ctx, 1.0)  # heel strike while the ramp is still going
        assert gate.cycle_count(ctx) == k and gate.pending_decision(ctx) == drawn
        for pw in ramp[1:]:
            pw_in.FixValue(ctx, pw)
            # the previous decision still applies: the ramp continues (or stays blocked)
            assert list(pw_out.Eval(ctx)) == (pw if before else [0.0, 0.0])
            assert stimulated.Eval(ctx)[0] == float(before)
            step(gate, ctx, 0.0)
        pw_in.FixValue(ctx, [0.0, 0.0])
        step(gate, ctx, 0.0)  # every channel at 0: the drawn decision applies
        pw_in.FixValue(ctx, [40.0, 30.0])
        assert stimulated.Eval(ctx)[0] == float(drawn)
        assert list(pw_out.Eval(ctx)) == ([40.0, 30.0] if drawn else [0.0, 0.0])
        step(gate, ctx, 0.0)


def test_a_second_heel_strike_replaces_a_pending_decision() -> None:
    gate = StimulationGate(StimulationGateParams(probability=0.5, seed=5))
    ctx = gate.CreateDefaultContext()
    pw_in = gate.GetInputPort("pulse_width_us")
    pw_in.FixValue(ctx, [100.0, 0.0])  # one channel not yet at 0 (a NaN would also wait)
    step(gate, ctx, 1.0)
    step(gate, ctx, 1.0)  # two heel strikes before the ramp-down ends: cycle 2 is pending
    applied = gate.GetOutputPort("stimulated_cycle")
    assert bool(applied.Eval(ctx)[0]) == is_stimulated(5, 0, 0.5)  # still cycle 0's
    clone = ctx.Clone()
    for c in (ctx, clone):
        pw_in.FixValue(c, [0.0, 0.0])
        step(gate, c, 0.0)
        # cycle 2's draw applies (cycle 1's was superseded), in the clone too: pending is state
        assert bool(applied.Eval(c)[0]) == is_stimulated(5, 2, 0.5)
        assert gate.cycle_count(c) == 2


@given(
    commands=st.lists(
        st.tuples(st.floats(-50.0, 50.0), st.floats(-50.0, 50.0), st.booleans()),
        min_size=1,
        max_size=120,
    ),
    seed=st.integers(0, 2**64 - 1),
)
def test_property_the_gate_adds_no_jump_to_slew_limited_commands(
    commands: list[tuple[float, float, bool]], seed: int
) -> None:
    gate = StimulationGate(StimulationGateParams(probability=0.5, seed=seed))
    ctx = gate.CreateDefaultContext()
    pw_in = gate.GetInputPort("pulse_width_us")
    pw_out = gate.GetOutputPort("pulse_width_us")
    pw = [0.0, 0.0]
    prev_out = [0.0, 0.0]
    for d_ta, d_gs, heel_strike in commands:
        # commands in [0, 500] us moving by at most 50 us per step (the controllers' slew limit)
        pw = [min(500.0, max(0.0, pw[0] + d_ta)), min(500.0, max(0.0, pw[1] + d_gs))]
        pw_in.FixValue(ctx, pw)
        out = list(pw_out.Eval(ctx))
        # whatever the draws and heel strikes, the gate's output never steps by more than 50 us
        assert all(abs(o - p) <= 50.0 + 1e-9 for o, p in zip(out, prev_out, strict=True))
        prev_out = out
        step(gate, ctx, float(heel_strike))
