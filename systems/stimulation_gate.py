"""Per-cycle random delivery of one leg's stimulation (the paper's probability 0.25).

In the paper's FES FD and FES OL+CL conditions the targeted muscles are stimulated in a gait cycle
with probability 0.25, so participants cannot anticipate it (``paper-method.md``, "Protocol").
The gate draws once at start and once at every detected heel strike, and for the whole cycle
passes its channels unchanged (stimulated cycle) or outputs 0 us.

The draw is counter-based and pure: ``u = splitmix64(key(seed), cycle_count) / 2**64`` and the cycle
is stimulated when ``u < probability``. Only the cycle count lives in the context, so a cloned
context draws the same future, and a run is reproducible from its seed alone. The builder gives
each leg its own seed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import BasicVector, Context, DiscreteValues, LeafSystem

from systems.channels import CONTROL_PERIOD_S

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
    """

    probability: float = 0.25
    seed: int = 0
    num_channels: int = 2
    period_s: float = CONTROL_PERIOD_S

    def __post_init__(self) -> None:
        if not (isinstance(self.probability, int | float) and 0.0 <= self.probability <= 1.0):
            raise ValueError(f"probability: got {self.probability}, must be in [0, 1]")
        if not (isinstance(self.seed, int) and 0 <= self.seed < 2**64):
            raise ValueError(f"seed: got {self.seed!r}, must be an integer in [0, 2**64)")
        if not (isinstance(self.num_channels, int) and 1 <= self.num_channels <= 8):
            raise ValueError(f"num_channels: got {self.num_channels}, must be an int in [1, 8]")
        if not (math.isfinite(self.period_s) and 0.0 < self.period_s <= 0.1):
            raise ValueError(f"period_s: got {self.period_s}, must be in (0, 0.1] s")


class StimulationGate(LeafSystem):
    """Passes or zeroes ``num_channels`` pulse widths for a whole gait cycle.

    Inputs: ``heel_strike`` (1, 0/1 one-step flag from the GaitPhaseEstimator),
    ``pulse_width_us`` (num_channels, us). Outputs: ``pulse_width_us`` (num_channels, us; the
    input in a stimulated cycle, 0 otherwise: feedthrough from the input, gated by state) and
    ``stimulated_cycle`` (1, 0/1; state-backed). The update seeing ``heel_strike = 1`` at ``t``
    draws the new cycle, which takes effect at ``t + period``: stimulation windows open at
    mid-stance or toe-off, >= 0.2 s after heel strike, so this step of latency never matters.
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
        # Group 0: the draw counter (heel strikes seen); group 1: 1 if the current cycle is
        # stimulated, served by Drake in C++ as ``stimulated_cycle`` (no Python callback).
        self._count = self.DeclareDiscreteState(1)
        self._stimulated = self.DeclareDiscreteState(
            np.array([float(is_stimulated(params.seed, 0, params.probability))])
        )
        self.DeclarePeriodicDiscreteUpdateEvent(params.period_s, 0.0, self._update)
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
        # ``discrete_state`` starts as a copy of the current state: nothing to write between
        # heel strikes.
        if self._heel_strike.Eval(context)[0] > 0.5:
            count = int(context.get_discrete_state(self._count_i).GetAtIndex(0)) + 1
            p = self.params
            discrete_state.get_mutable_value(self._count_i)[0] = float(count)
            discrete_state.get_mutable_value(self._stimulated_i)[0] = float(
                is_stimulated(p.seed, count, p.probability)
            )

    def _calc_pw(self, context: Context, output: BasicVector) -> None:
        if context.get_discrete_state(self._stimulated_i).GetAtIndex(0) > 0.5:
            output.SetFromVector(self._pw.Eval(context))
        else:
            output.SetFromVector(self._zeros)

    def cycle_count(self, context: Context) -> int:
        """Heel strikes the gate has seen (its draw counter)."""
        return int(context.get_discrete_state(self._count).GetAtIndex(0))
