"""The figure functions take metrics and draw labelled, coloured panels."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.colors as mcolors  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from fesdiagram.analysis import AnalysisResult, figures, mtc_by_condition  # noqa: E402


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


def _main_axes(fig):
    return [ax for ax in fig.axes if "m/s" in ax.get_title()]


def test_toe_clearance_grid(protocol_result: AnalysisResult) -> None:
    fig = figures.plot_condition_curves(
        protocol_result.curves["clearance_m"], protocol_result.significance["clearance_m"]
    )
    main = _main_axes(fig)
    # 2 speeds x 3 slopes, each with a significance strip below: 12 axes
    assert len(main) == 6 and len(fig.axes) == 12
    assert main[0].get_title() == "0.7 m/s, -5° (downhill)"
    assert main[0].get_ylabel() == "Toe clearance [mm]"
    assert fig.axes[-1].get_xlabel().startswith("Gait cycle [%]")
    # the four condition colours, one mean line each (plus the toe-off line)
    colours = {mcolors.to_hex(line.get_color()) for line in main[0].get_lines()}
    assert {figures.COLORS[g] for g in ("OFF", "FD", "OL", "CL")} <= colours
    # the MTC window is shaded (a grey span) and the strip has one row per pair (6)
    strip = fig.axes[1]
    assert len(strip.get_yticks()) == 6
    # synthetic FD and OL differ at mid-swing: the strip has bars
    assert len(strip.collections) > 0


def test_angle_grid_in_swing(protocol_result: AnalysisResult) -> None:
    fig = figures.plot_condition_curves(
        protocol_result.curves["ankle_deg"], protocol_result.significance["ankle_deg"],
        mtc_window=None, swing_only=True,
    )
    main = _main_axes(fig)
    assert main[0].get_ylabel() == "Ankle dorsiflexion [deg]"
    lo, hi = main[0].get_xlim()
    # swing-only: from 10 % before toe-off (60 %), rounded down to 5 %, to heel strike
    assert (lo, hi) == (50.0, 100.0)


def test_mtc_distributions(protocol_result: AnalysisResult) -> None:
    dist = mtc_by_condition(protocol_result.cycles, protocol_result.cycle_metrics)
    fig = figures.plot_mtc_distributions(dist)
    assert len(fig.axes) == 6
    ax = fig.axes[0]
    assert ax.get_ylabel() == "MTC [mm]"
    labels = [t.get_text().split("\n")[0] for t in ax.get_xticklabels()]
    assert labels == ["OFF", "FD", "OL", "CL"]
    # the tick label names the cycle count of that condition in that scenario
    n_off = dist[(0.7, -5.0)]["OFF"].n_cycles
    assert f"n={n_off}" in ax.get_xticklabels()[0].get_text()


def test_ta_profiles_draw_every_cycle(protocol_result: AnalysisResult) -> None:
    summary = protocol_result.ta_profiles
    fig = figures.plot_ta_profiles(summary)
    assert len(fig.axes) == 6
    ax = fig.axes[0]
    assert ax.get_ylabel() == "TA pulse width [% of u_max]"
    per = summary.groups[(0.7, -5.0)]
    # one faint line per cycle and one mean line per group
    assert len(ax.get_lines()) == per["OL"].n + per["CL"].n + 2
    # drawn per group: its cycles, then its mean. OL plateau: p01 225/300 = 75 %, p02
    # 250/350 = 71.4 %; the mean lies between. CL: 201/320 = 62.8 %, 213/360 = 59.2 %.
    lines = ax.get_lines()
    assert 71.0 < np.max(lines[per["OL"].n].get_ydata()) < 75.1
    assert 59.0 < np.max(lines[-1].get_ydata()) < 63.0


def test_cumulative_charge(protocol_result: AnalysisResult) -> None:
    fig = figures.plot_cumulative_charge(protocol_result.charge)
    assert len(fig.axes) == 6
    ax = fig.axes[0]
    assert ax.get_ylabel() == "Cumulative charge [mC]"
    assert fig.axes[-1].get_xlabel() == "Time since start of walk [s]"
    # per scenario: 2 participants x (FD of the FD run + FD, OL, CL of the OL+CL run) = 8 lines
    assert len(ax.get_lines()) == 8
