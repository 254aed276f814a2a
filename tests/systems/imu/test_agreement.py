"""The agreement statistics the IMU benchmark quotes: swings, MTC pairs, bias, limits, RMSE."""

from __future__ import annotations

import numpy as np
import pytest

from systems.imu.agreement import agreement, pooled, swings


def _profile(s: np.ndarray, mtc: float) -> np.ndarray:
    """A swing profile with MX1 at 20 %, MTC ``mtc`` at 50 %, MX2 at 85 % [m]."""
    return mtc + 0.02 * np.sin(np.pi * s / 0.6) ** 2 * (s < 0.6) + 0.05 * (s > 0.6) * np.sin(
        np.pi * (s - 0.6) / 0.5) ** 2


def test_swings_pair_each_toe_off_with_the_next_heel_strike() -> None:
    assert swings([0.5, 1.6, 2.7], [1.0, 2.0, 4.0]) == [(0.5, 1.0), (1.6, 2.0)]
    # a heel strike after the next toe-off does not close the swing
    assert swings([0.5, 0.7], [1.0]) == [(0.7, 1.0)]


def test_bias_and_limits_of_agreement_are_bland_altman_s() -> None:
    t = np.arange(0.0, 10.0, 0.01)
    reference = np.zeros_like(t)
    estimate = np.zeros_like(t)
    offsets = [0.001, 0.003, -0.001, 0.002]
    intervals = []
    for k, off in enumerate(offsets):
        to, hs = 1.0 + 2.0 * k, 1.4 + 2.0 * k
        sel = (t >= to) & (t <= hs)
        s = (t[sel] - to) / (hs - to)
        reference[sel] = _profile(s, 0.012)
        estimate[sel] = _profile(s, 0.012) + off
        intervals.append((to, hs))
    estimate[:50] = np.nan  # invalid at the start: 50 of the reference's valid ticks
    a = agreement(t, estimate, reference, intervals)
    d = np.array(offsets)
    assert a.bias_m == pytest.approx(d.mean())
    assert a.limits_m[1] - a.bias_m == pytest.approx(1.96 * d.std(ddof=1))
    assert a.valid_share == pytest.approx(1 - 50 / len(t))
    assert a.swing_rmse_m == pytest.approx(np.sqrt(np.mean(np.repeat(d, 41) ** 2)), rel=0.02)
    both = pooled([a, a])
    assert len(both.differences_m) == 8 and both.bias_m == pytest.approx(a.bias_m)
    # a window leaves the swings outside it out
    assert agreement(t, estimate, reference, intervals, window=(4.0, 10.0)).swings == 2
