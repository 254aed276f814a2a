"""The stimulation gate's draw and step, compiled: one 10 ms step of ``N`` gates.

The draw is counter-based and pure (``systems/stimulation_gate.py``): ``u = splitmix64(
splitmix64(seed, 0), cycle) / 2**64`` on unsigned 64-bit integers, and the cycle is stimulated
when ``u < probability``; each instance draws from its own seed, so a batched gate gives each
instance exactly the draws a gate of one gives. ``NUMBA_DISABLE_JIT=1`` runs the same source
as plain Python (the integers then are numpy's ``uint64``, with the same wrap-around).

Array layouts (built once per block; ``n`` channels per instance):

* ``counter`` (N * 2,) float64, instance-major: per instance ``[heel strikes seen (the draw
  counter), pending decision (0/1)]``; ``stimulated`` (N,) float64: the applied decisions;
* ``heel_strike`` (N,) 0/1; ``pulse_width_us`` (N * n,) [us], instance-major;
* ``seeds`` (N,) uint64; ``probability`` (N,) float64.
"""

from __future__ import annotations

import numpy as np
from numba import njit, types

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31, _S11 = np.uint64(30), np.uint64(27), np.uint64(31), np.uint64(11)
_ONE = np.uint64(1)
_INV_2_53 = 1.0 / (1 << 53)


@njit("uint64(uint64, uint64)", cache=True)
def splitmix64(seed: int, counter: int) -> int:
    """64-bit hash of ``(seed, counter)``: the splitmix64 output for state ``seed + (counter + 1)
    * golden`` (Steele, Lea & Flood 2014), modulo 2**64. Pure: equal arguments give equal
    results."""
    z = seed + (counter + _ONE) * _GOLDEN
    z = (z ^ (z >> _S30)) * _MIX1
    z = (z ^ (z >> _S27)) * _MIX2
    return z ^ (z >> _S31)


@njit("float64(uint64, uint64)", cache=True)
def uniform(seed: int, counter: int) -> float:
    """A uniform number in [0, 1) from ``(seed, counter)`` (53 random bits).

    The seed is hashed first, so nearby seeds (one per leg: 42 and 43) give unrelated streams
    rather than streams shifted by a multiple of the splitmix increment."""
    return float(splitmix64(splitmix64(seed, np.uint64(0)), counter) >> _S11) * _INV_2_53


@njit("boolean(uint64, uint64, float64)", cache=True)
def is_stimulated(seed: int, counter: int, probability: float) -> bool:
    """Whether gait cycle ``counter`` (0 = the partial cycle before the first heel strike) is
    stimulated."""
    return uniform(seed, counter) < probability


@njit(
    "void(float64[::1], float64[::1], float64[::1], float64[::1], uint64[::1], float64[::1])",
    cache=True,
)
def gate_update(
    heel_strike: np.ndarray, pulse_width_us: np.ndarray, counter: np.ndarray,
    stimulated: np.ndarray, seeds: np.ndarray, probability: np.ndarray,
) -> None:
    """One update of every instance: a heel strike draws the new cycle's decision (pending);
    a pending decision is applied once every one of the instance's channels is at 0 (NaN or
    negative inputs count as not 0: keep waiting)."""
    batch = heel_strike.shape[0]
    n = pulse_width_us.shape[0] // batch
    for i in range(batch):
        if heel_strike[i] > 0.5:
            count = int(counter[2 * i]) + 1
            pending = 1.0 if is_stimulated(seeds[i], np.uint64(count), probability[i]) else 0.0
            counter[2 * i] = float(count)
            counter[2 * i + 1] = pending
        else:
            pending = counter[2 * i + 1]
        if pending != stimulated[i]:
            idle = True
            for c in range(n):
                if pulse_width_us[i * n + c] != 0.0:
                    idle = False
            if idle:
                stimulated[i] = pending


_VECTOR = types.Array(types.float64, 1, "C")
_READ_ONLY = types.Array(types.float64, 1, "C", readonly=True)  # a context's state, read


@njit(types.void(_VECTOR, _READ_ONLY, _VECTOR), cache=True)
def gate_pass(pulse_width_us: np.ndarray, stimulated: np.ndarray, out: np.ndarray) -> None:
    """The gated pulse widths: each instance's inputs in a stimulated cycle, 0 otherwise."""
    batch = stimulated.shape[0]
    n = pulse_width_us.shape[0] // batch
    for i in range(batch):
        on = stimulated[i] > 0.5
        for c in range(n):
            out[i * n + c] = pulse_width_us[i * n + c] if on else 0.0
