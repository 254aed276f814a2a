"""slew_limit: the one slew-limit function."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from systems.slew import check_slew_step, slew_limit


def test_limits_rises_and_falls_and_passes_small_changes() -> None:
    assert slew_limit(0.0, 200.0, 50.0) == 50.0  # rise capped at one step
    assert slew_limit(200.0, 0.0, 50.0) == 150.0  # fall capped at one step
    assert slew_limit(100.0, 130.0, 50.0) == 130.0  # within one step: reached exactly
    assert slew_limit(100.0, 50.0, 50.0) == 50.0  # exactly one step: reached


def test_nan_target_and_bad_step_hold_the_previous_value() -> None:
    assert slew_limit(120.0, math.nan, 50.0) == 120.0  # a corrupt command never moves it
    assert slew_limit(120.0, 0.0, math.nan) == 120.0
    assert slew_limit(120.0, 0.0, -5.0) == 120.0


def test_check_slew_step() -> None:
    check_slew_step("slew_us_per_step", 50.0)
    message = r"slew_us_per_step: got -1.0, must be a finite number > 0"
    with pytest.raises(ValueError, match=message):
        check_slew_step("slew_us_per_step", -1.0)


@given(
    previous=st.floats(-1e4, 1e4),
    target=st.floats(-1e4, 1e4),
    step=st.floats(1e-3, 1e3),
)
def test_never_more_than_one_step_and_moves_towards_target(
    previous: float, target: float, step: float
) -> None:
    y = slew_limit(previous, target, step)
    # Up to the rounding of previous +/- step (a few ulps of |previous|).
    assert abs(y - previous) <= step + 4 * math.ulp(abs(previous)) + 1e-15
    # Between previous and target (never overshoots), and reaches it when it is close enough.
    assert min(previous, target) <= y <= max(previous, target)
    if previous - step <= target <= previous + step:
        assert y == target
