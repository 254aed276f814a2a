"""Per-cycle random delivery of one leg's stimulation (the paper's probability 0.25).

In the paper's FES FD and FES OL+CL conditions the targeted muscles are stimulated in a gait cycle
with probability 0.25, so participants cannot anticipate it (``docs/method.md``, "Protocol").
The gate draws once at start and once at every detected heel strike, and for the whole cycle
passes its channels unchanged (stimulated cycle) or outputs 0 us.

A decision drawn at a heel strike is *pending* until every input channel is 0: stimulation
windows end at heel strike and the controllers then ramp down through their slew limit, so the
previous cycle's stimulation finishes its ramp before the new decision applies. Applying it at
once would cut a channel still ramping down straight to 0, or open the gate mid-ramp so the
command jumps up, both faster than the paper's slew limit of 50 us per step.

The draw is counter-based and pure: ``u = splitmix64(key(seed), cycle_count) / 2**64`` and the cycle
is stimulated when ``u < probability``. Only the cycle count and the pending and applied
decisions live in the context, so a cloned context draws the same future, and a run is
reproducible from its seed alone. The builder gives each leg its own seed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import BasicVector, Context, DiscreteValues, LeafSystem

from systems.channels import CONTROL_PERIOD_S
from systems.control_stages import check_offset

_MASK64 = (1 << 64) - 1
_GOLDEN = 0x9E3779B97F4A7C15


def splitmix64(seed: int, counter: int) -> int:
    """64-bit hash of ``(seed, counter)``: the splitmix64 output for state ``seed + (counter + 1)
    * golden`` (Steele, Lea & Flood 2014). Pure: equal arguments give equal results."""
    z = (seed + (counter + 1) * _GOLDEN) & _MASK64
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & _MASK64
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & _MASK64
    return z ^ (z >> 31)


def uniform(seed: int, counter: int) -> float:
    """A uniform number in [0, 1) from ``(seed, counter)`` (53 random bits).

    The seed is hashed first, so nearby seeds (one per leg: 42 and 43) give unrelated streams
    rather than streams shifted by a multiple of the splitmix increment."""
    return (splitmix64(splitmix64(seed, 0), counter) >> 11) * (1.0 / (1 << 53))


def is_stimulated(seed: int, counter: int, probability: float) -> bool:
    """Whether gait cycle ``counter`` (0 = the partial cycle before the first heel strike) is
    stimulated."""
    return uniform(seed, counter) < probability


@dataclass(frozen=True)
class StimulationGateParams:
    """Parameters of :class:`StimulationGate`.

    probability: chance that a gait cycle is stimulated (the paper: 0.25; 1 = always, 0 = never).
    seed: integer in [0, 2**64); give each leg its own.
    num_channels: width of the ``pulse_width_us`` ports (2: the leg's TA and GS).
    period_s: update period [s].
    offset_s: when in each period the update runs [s], in [0, period_s) (the control stage,
        ``systems/control_stages.py``; default 0, the period's start).
    """

    probability: float = 0.25
    seed: int = 0
    num_channels: int = 2
    period_s: float = CONTROL_PERIOD_S
    offset_s: float = 0.0

    def __post_init__(self) -> None:
        if not (isinstance(self.probability, int | float) and 0.0 <= self.probability <= 1.0):
            raise ValueError(f"probability: got {self.probability}, must be in [0, 1]")
        if not (isinstance(self.seed, int) and 0 <= self.seed < 2**64):
            raise ValueError(f"seed: got {self.seed!r}, must be an integer in [0, 2**64)")
        if not (isinstance(self.num_channels, int) and 1 <= self.num_channels <= 8):
            raise ValueError(f"num_channels: got {self.num_channels}, must be an int in [1, 8]")
        if not (math.isfinite(self.period_s) and 0.0 < self.period_s <= 0.1):
            raise ValueError(f"period_s: got {self.period_s}, must be in (0, 0.1] s")
        check_offset("offset_s", self.offset_s, self.period_s)


class StimulationGate(LeafSystem):
    """Passes or zeroes ``num_channels`` pulse widths for a whole gait cycle.

    Inputs: ``heel_strike`` (1, 0/1 one-step flag from the GaitPhaseEstimator),
    ``pulse_width_us`` (num_channels, us). Outputs: ``pulse_width_us`` (num_channels, us; the
    input in a stimulated cycle, 0 otherwise: feedthrough from the input, gated by state) and
    ``stimulated_cycle`` (1, 0/1; state-backed: the *applied* decision). The update seeing
    ``heel_strike = 1`` at ``t`` draws the new cycle's decision, which becomes pending; the first
    update (that one or a later one) seeing every ``pulse_width_us`` input at 0 applies it, from
    the next step on. Stimulation windows open at mid-stance or toe-off, >= 0.2 s after heel
    strike, and the previous cycle's ramp-down lasts a few steps, so the delay never matters.
    A heel strike arriving while a decision is still pending replaces it with the new draw.
    """

    def __init__(
        self, params: StimulationGateParams = StimulationGateParams(), *, name: str = "gate"
    ) -> None:
        super().__init__()
        self.params = params
        self.set_name(name)
        n = params.num_channels
        self._heel_strike = self.DeclareVectorInputPort("heel_strike", 1)
        self._pw = self.DeclareVectorInputPort("pulse_width_us", n)
        # Group 0: [draw counter (heel strikes seen), pending decision 0/1]; group 1: the
        # applied decision (1 if the current cycle is stimulated), served by Drake in C++ as
        # ``stimulated_cycle`` (no Python callback). Cycle 0's draw is applied from the start.
        first = float(is_stimulated(params.seed, 0, params.probability))
        self._count = self.DeclareDiscreteState(np.array([0.0, first]))
        self._stimulated = self.DeclareDiscreteState(np.array([first]))
        self.DeclarePeriodicDiscreteUpdateEvent(params.period_s, params.offset_s, self._update)
        self._zeros = np.zeros(n)
        self.DeclareVectorOutputPort(
            "pulse_width_us",
            n,
            self._calc_pw,
            prerequisites_of_calc={
                self.input_port_ticket(self._pw.get_index()),
                self.discrete_state_ticket(self._stimulated),
            },
        )
        self.DeclareStateOutputPort("stimulated_cycle", self._stimulated)
        self._count_i = int(self._count)  # plain ints index faster on the hot path
        self._stimulated_i = int(self._stimulated)

    def _update(self, context: Context, discrete_state: DiscreteValues) -> None:
        # ``discrete_state`` starts as a copy of the current state (read there: cheaper than the
        # context): between heel strikes, with no decision pending, nothing is written and
        # ``pulse_width_us`` is not even evaluated.
        counter = discrete_state.get_mutable_value(self._count_i)
        if self._heel_strike.Eval(context)[0] > 0.5:
            count = int(counter[0]) + 1
            p = self.params
            pending = float(is_stimulated(p.seed, count, p.probability))
            counter[0] = float(count)
            counter[1] = pending
        else:
            pending = counter[1]
        stimulated = discrete_state.get_mutable_value(self._stimulated_i)
        if pending != stimulated[0]:
            # apply only once the previous cycle's stimulation has ramped down to 0 on every
            # channel (NaN or negative inputs count as not 0: keep waiting)
            if not self._pw.Eval(context).any():
                stimulated[0] = pending

    def _calc_pw(self, context: Context, output: BasicVector) -> None:
        if context.get_discrete_state(self._stimulated_i).GetAtIndex(0) > 0.5:
            output.SetFromVector(self._pw.Eval(context))
        else:
            output.SetFromVector(self._zeros)

    def cycle_count(self, context: Context) -> int:
        """Heel strikes the gate has seen (its draw counter)."""
        return int(context.get_discrete_state(self._count).GetAtIndex(0))

    def pending_decision(self, context: Context) -> bool:
        """The latest draw (applied, or waiting for every input to reach 0)."""
        return context.get_discrete_state(self._count).GetAtIndex(1) > 0.5
