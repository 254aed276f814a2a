"""Stepping one Drake block tick by tick without a Simulator: fix the inputs, read the outputs,
apply the block's periodic discrete update. The exact sequence a diagram runs at each tick, so
a block's ports can be compared bit for bit with its offline counterpart."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from pydrake.systems.framework import LeafSystem


def step_block(system: LeafSystem, inputs: dict[str, np.ndarray], outputs: Sequence[str],
               *, feedthrough: bool = False) -> dict[str, np.ndarray]:
    """Run ``system`` over ticks: ``inputs[name]`` (T, size) is the input port's value during
    tick k; returns per output name (T, size) its value during tick k.

    A state-output block (``feedthrough=False``, the estimator) updates from tick k's inputs,
    then shows its new state. A feedthrough block (the sensor) shows tick k's reading of its
    input with the state of the tick, and its update at the next tick's start steps the state
    past that input (which is still on the port then)."""
    context = system.CreateDefaultContext()
    ticks = len(next(iter(inputs.values())))
    result = {name: [] for name in outputs}
    for k in range(ticks):
        for name, values in inputs.items():
            system.GetInputPort(name).FixValue(context, values[k])
        if not feedthrough:
            context.SetDiscreteState(system.EvalUniquePeriodicDiscreteUpdate(context))
        for name in outputs:
            result[name].append(np.array(system.GetOutputPort(name).Eval(context)))
        if feedthrough:
            context.SetDiscreteState(system.EvalUniquePeriodicDiscreteUpdate(context))
    return {name: np.array(rows) for name, rows in result.items()}
