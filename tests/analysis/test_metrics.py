"""MTC, variability, TA profile and charge on synthetic logs with known answers."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from fesdiagram.analysis import (
    MetricOptions,
    charge_records,
    charge_reductions,
    cycle_metrics,
    load_run,
    minimum_toe_clearance,
    per_cycle_swing_sd,
    percentage_reduction,
    pointwise_swing_sd,
    segment_runs,
    summarize_conditions,
)
from tests.analysis import synthetic


def _cycles(tmp_path: Path, condition="ol_cl", speed=1.2, slope=0.0, seed=4, **kw):
    arrays, truth = synthetic.make_log(condition, speed, slope, "p01", seed=seed, **kw)
    run = load_run(synthetic.write_log(tmp_path, arrays, truth, seed))
    return run, truth, segment_runs([run])


def test_mtc_is_the_known_mid_swing_minimum(tmp_path: Path) -> None:
    _, truth, cycles = _cycles(tmp_path, slope=5.0, duration_s=20.0, no_mtc_cycles=[2, 5])
    m = cycle_metrics(cycles)
    for leg in ("left", "right"):
        sel = cycles.leg == leg
        expected = np.asarray(truth.legs[leg].mtc_true_m)
        # true clearance: the generator's mtc + delta exactly (the minimum at 80 % is a sample)
        np.testing.assert_allclose(m.mtc_true_m[sel], expected, atol=1e-12)
        # the estimate carries the estimator bias (0.5 mm), so the error is visible
        finite = np.isfinite(expected)
        err = (m.mtc_m - m.mtc_true_m)[sel][finite]
        np.testing.assert_allclose(err, synthetic.ESTIMATOR_BIAS_M, atol=1e-12)
        # and it falls at u = 0.5 of swing = 80 % of the cycle
        np.testing.assert_allclose(m.mtc_pct[sel][finite], 80.0)
    # cycles 2 and 5 of each leg have a single-hump swing: no MTC, counted not averaged
    assert (~m.has_mtc).sum() == 4
    rows = summarize_conditions(cycles, m)
    assert sum(r.n_no_mtc for r in rows) == 4


def test_mtc_window_excludes_minima_outside_it() -> None:
    pct = np.linspace(0, 100, 101)
    # swing from 60 %: a dip at 65 % (early swing, 12.5 % of swing) and one at 80 % (50 %)
    c = 0.03 - 0.02 * np.exp(-((pct - 65) / 1.5) ** 2) - 0.01 * np.exp(-((pct - 80) / 3) ** 2)
    mtc, where = minimum_toe_clearance(c[None, :], np.array([60.0]), (0.2, 0.8))
    # the deeper dip at 65 % is outside the mid-swing window: the MTC is the one at 80 %
    assert where[0] == 80.0
    np.testing.assert_allclose(mtc[0], 0.02, atol=1e-4)
    mtc, where = minimum_toe_clearance(c[None, :], np.array([60.0]), (0.0, 0.8))
    assert where[0] == 65.0  # a wider window finds it


def test_variability_known_answer(tmp_path: Path) -> None:
    _, truth, cycles = _cycles(tmp_path, condition="off", duration_s=40.0, delta_sd_m=0.003)
    m = cycle_metrics(cycles)
    (row,) = [r for r in summarize_conditions(cycles, m) if r.group == "OFF"]
    # Within a group cycles differ only by delta_k * sin(pi u) in swing: the SD across cycles
    # at swing point u is SD(delta) * sin(pi u). Swing points of the grid: 60, 61, ..., 100 %.
    deltas = np.concatenate([truth.legs[leg].delta_m for leg in ("left", "right")])
    u = (np.arange(60, 101) - 60) / 40
    sd_points = np.std(deltas, ddof=1) * np.sin(np.pi * u)
    assert row.n_cycles == deltas.size
    np.testing.assert_allclose(row.var_pointwise_mean_mm, sd_points.mean() * 1e3, rtol=1e-9)
    np.testing.assert_allclose(row.var_pointwise_sd_mm, sd_points.std(ddof=1) * 1e3, rtol=1e-9)
    # per cycle: the SD over the swing points of the closed-form swing curve of that cycle
    mtc = synthetic.group_mtc("OFF", 0.0)
    h, k = (mtc + synthetic.PEAK_SUM) / 2, (synthetic.PEAK_SUM - mtc) / 2
    per = [np.std(np.sin(np.pi * u) * (h - k * np.cos(4 * np.pi * u) + d), ddof=1) for d in deltas]
    np.testing.assert_allclose(row.var_cycle_mean_mm, np.mean(per) * 1e3, rtol=1e-9)
    np.testing.assert_allclose(row.var_cycle_sd_mm, np.std(per, ddof=1) * 1e3, rtol=1e-9)
    # true clearance differs from the estimate by a constant: same variability
    np.testing.assert_allclose(row.var_true_pointwise_mean_mm, row.var_pointwise_mean_mm)


def test_swing_sd_helpers_on_a_hand_example() -> None:
    curves = np.array([[0.0, 0.0, 1.0, 3.0], [0.0, 0.0, 2.0, 2.0]])
    to = np.array([50.0, 50.0])  # 4 points at 0, 33, 67, 100 %: swing = last two
    # cycle SDs over swing: sd(1, 3) = sqrt(2), sd(2, 2) = 0
    np.testing.assert_allclose(per_cycle_swing_sd(curves, to), [np.sqrt(2), 0.0])
    # across cycles at each swing point: sd(1, 2) and sd(3, 2), both sqrt(0.5)
    np.testing.assert_allclose(pointwise_swing_sd(curves, to), [np.sqrt(0.5)] * 2)


def test_charge_totals_and_reduction(tmp_path: Path) -> None:
    run, truth, cycles = _cycles(tmp_path, duration_s=30.0)
    records = {r.controller: r for r in charge_records([run], cycles)}
    # controllers of an OL+CL run: FD (GS both legs), OL (left TA), CL (right TA)
    assert set(records) == {"FD", "OL", "CL"}
    # logged cumulative charge = pulse width x current x pulses (the generator's sum)
    np.testing.assert_allclose(records["OL"].total_mc, truth.charge_total_mc["ta_left"])
    np.testing.assert_allclose(records["CL"].total_mc, truth.charge_total_mc["ta_right"])
    np.testing.assert_allclose(
        records["FD"].total_mc, truth.charge_total_mc["gs_left"] + truth.charge_total_mc["gs_right"]
    )
    for r in records.values():
        np.testing.assert_allclose(r.total_from_pulses_mc, r.total_mc)
    # stimulated cycles counted on the controller's leg
    assert records["OL"].n_stimulated_cycles == sum(truth.legs["left"].stimulated)
    # by hand: OL delivers 0.05625 mC per stimulated cycle (see test_cycles); CL's plateau is
    # 150 + 0.3 * (320 - 150) = 201 us: 201e-6 * 25 * 10 pulses = 0.05025 mC per cycle
    np.testing.assert_allclose(records["OL"].per_stimulated_cycle_mc, 0.05625)
    np.testing.assert_allclose(records["CL"].per_stimulated_cycle_mc, 0.05025)
    (per_participant, pooled, overall) = charge_reductions(list(records.values()))
    expected = 100 * (records["OL"].total_mc - records["CL"].total_mc) / records["OL"].total_mc
    assert per_participant.participant == "p01"
    np.testing.assert_allclose(per_participant.reduction_pct, expected)
    np.testing.assert_allclose(overall.reduction_pct, expected)  # one run: pooled = same


def test_percentage_reduction_arithmetic() -> None:
    assert percentage_reduction(2.0, 1.5) == pytest.approx(25.0)  # 0.5 of 2.0 saved
    assert percentage_reduction(1.0, 1.2) == pytest.approx(-20.0)  # closed loop used more
    assert np.isnan(percentage_reduction(0.0, 1.0))  # no open-loop charge: undefined


def test_metric_options_are_validated() -> None:
    with pytest.raises(ValueError, match="mtc_window"):
        MetricOptions(mtc_window=(0.8, 0.2))
