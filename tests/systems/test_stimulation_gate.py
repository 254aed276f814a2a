"""StimulationGate: reproducible per-cycle draws at the paper's rate, whole cycles gated."""

from __future__ import annotations

import numpy as np
import pytest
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
    """Step a gate through ``cycles`` heel strikes; record stimulated_cycle once per cycle."""
    gate = StimulationGate(StimulationGateParams(probability=probability, seed=seed))
    ctx = gate.CreateDefaultContext()
    gate.GetInputPort("pulse_width_us").FixValue(ctx, [300.0, 200.0])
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
    gate.GetInputPort("pulse_width_us").FixValue(ctx, [1.0, 1.0])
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
