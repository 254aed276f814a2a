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
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import BasicVector, Context, DiscreteValues, LeafSystem

from systems.batch import per_instance, shared
from systems.channels import CONTROL_PERIOD_S
from systems.control_stages import check_offset
from systems.stimulation_gate_step import gate_pass, gate_update, is_stimulated, splitmix64, uniform

__all__ = [
    "StimulationGate",
    "StimulationGateParams",
    "is_stimulated",
    "splitmix64",
    "uniform",
]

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

    Inputs: ``heel_strike`` (N, 0/1 one-step flag from the GaitPhaseEstimator),
    ``pulse_width_us`` (N x num_channels, us). Outputs: ``pulse_width_us`` (N x num_channels,
    us; the input in a stimulated cycle, 0 otherwise: feedthrough from the input, gated by
    state) and ``stimulated_cycle`` (N, 0/1; state-backed: the *applied* decision). The update
    seeing ``heel_strike = 1`` at ``t`` draws the new cycle's decision, which becomes pending;
    the first update (that one or a later one) seeing every ``pulse_width_us`` input at 0
    applies it, from the next step on. Stimulation windows open at mid-stance or toe-off,
    >= 0.2 s after heel strike, and the previous cycle's ramp-down lasts a few steps, so the
    delay never matters. A heel strike arriving while a decision is still pending replaces it
    with the new draw.

    The draw and the step are compiled (``systems/stimulation_gate_step.py``). ``batch`` = N
    gates in one block (``systems/batch.py``), each drawing from its own seed: ``params`` is
    one :class:`StimulationGateParams` for all or one per instance; they share
    ``num_channels``, ``period_s`` and ``offset_s``.
    """

    def __init__(
        self,
        params: StimulationGateParams | Sequence[StimulationGateParams] = StimulationGateParams(),
        *,
        batch: int = 1,
        name: str = "gate",
    ) -> None:
        super().__init__()
        instances = per_instance("params", params, batch, StimulationGateParams)
        n = shared("num_channels", [p.num_channels for p in instances])
        period = shared("period_s", [p.period_s for p in instances])
        offset = shared("offset_s", [p.offset_s for p in instances])
        self.params = instances[0]
        self.instance_params = tuple(instances)
        self.batch = batch
        self.set_name(name)
        self._seeds = np.array([p.seed for p in instances], dtype=np.uint64)
        self._probability = np.array([float(p.probability) for p in instances])
        self._heel_strike = self.DeclareVectorInputPort("heel_strike", batch)
        self._pw = self.DeclareVectorInputPort("pulse_width_us", batch * n)
        # Group 0: per instance [draw counter (heel strikes seen), pending decision 0/1]; group
        # 1: the applied decisions (1 if the current cycle is stimulated), served by Drake in
        # C++ as ``stimulated_cycle`` (no Python callback). Cycle 0's draw is applied from the
        # start.
        first = np.array([float(is_stimulated(p.seed, 0, p.probability)) for p in instances])
        counter = np.zeros(2 * batch)
        counter[1::2] = first
        self._count = self.DeclareDiscreteState(counter)
        self._stimulated = self.DeclareDiscreteState(first)
        self.DeclarePeriodicDiscreteUpdateEvent(period, offset, self._update)
        self.DeclareVectorOutputPort(
            "pulse_width_us",
            batch * n,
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
        # ``discrete_state`` starts as a copy of the current state: the compiled step draws at
        # heel strikes and applies pending decisions in place.
        gate_update(
            self._heel_strike.Eval(context), self._pw.Eval(context),
            discrete_state.get_mutable_value(self._count_i),
            discrete_state.get_mutable_value(self._stimulated_i), self._seeds,
            self._probability,
        )

    def _calc_pw(self, context: Context, output: BasicVector) -> None:
        gate_pass(self._pw.Eval(context), context.get_discrete_state(self._stimulated_i).value(),
                  output.get_mutable_value())

    def cycle_count(self, context: Context, instance: int = 0) -> int:
        """Heel strikes the gate (its ``instance``) has seen (its draw counter)."""
        return int(context.get_discrete_state(self._count).GetAtIndex(2 * instance))

    def pending_decision(self, context: Context, instance: int = 0) -> bool:
        """The latest draw of ``instance`` (applied, or waiting for every input to reach 0)."""
        return context.get_discrete_state(self._count).GetAtIndex(2 * instance + 1) > 0.5
