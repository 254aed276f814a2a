"""The slew limit on stimulation commands: one definition, used by every controller.

The paper: "All controllers limit the change of pulse width to 50 us per time step (10 ms)"
(``docs/method.md``, "Controllers"). Each controller keeps its previous output in discrete state
and passes it here with the new target at every control step.
"""

from __future__ import annotations

import math

from numba import njit


@njit("float64(float64, float64, float64)", cache=True)
def slew_limit(previous: float, target: float, max_step: float) -> float:
    """Move from ``previous`` towards ``target`` by at most ``max_step`` (same unit, e.g. us).

    ``|result - previous| <= max_step`` always holds (up to the rounding of
    ``previous +/- max_step``) and the result never overshoots ``target``. A NaN ``target``
    holds ``previous`` (a corrupt command never moves the output), and a negative or NaN
    ``max_step`` is treated as 0 (no change): the limit can only make a command gentler.

    Compiled (numba, declared types: loaded when this module is imported): the controllers'
    compiled steps call it per instance; ``NUMBA_DISABLE_JIT=1`` runs the same source.
    """
    if not max_step > 0.0:  # also catches NaN
        return previous
    if math.isnan(target):
        return previous
    upper = previous + max_step
    if target > upper:
        return upper
    lower = previous - max_step
    if target < lower:
        return lower
    return target


def check_slew_step(name: str, value: float) -> None:
    """Raise ``ValueError`` unless ``value`` (a slew step parameter called ``name``) is > 0."""
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f"{name}: got {value!r}, must be a finite number > 0")
