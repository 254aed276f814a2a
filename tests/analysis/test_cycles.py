"""Cycle segmentation on synthetic logs whose cycles are known."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from fesdiagram.analysis import CycleOptions, load_run, segment_runs
from fesdiagram.analysis.cycles import leg_group
from tests.analysis import synthetic


def _one(tmp_path: Path, condition: str = "ol_cl", speed: float = 1.2, **kw):
    arrays, truth = synthetic.make_log(condition, speed, 0.0, "p01", seed=4, **kw)
    path = synthetic.write_log(tmp_path, arrays, truth, 4)
    return load_run(path), truth


def test_counts_groups_and_stimulated_flags_match_the_generator(tmp_path: Path) -> None:
    run, truth = _one(tmp_path, duration_s=30.0)
    cycles = segment_runs([run])
    for leg in ("left", "right"):
        m = cycles.leg == leg
        t = truth.legs[leg]
        # every complete cycle of the log is kept (nothing implausible in it)
        assert m.sum() == len(t.starts)
        # the gate's draw and the condition give the group (left = OL, right = CL)
        assert cycles.group[m].tolist() == t.groups
        assert cycles.stimulated[m].tolist() == t.stimulated
        # cycles start at the logged heel strikes
        np.testing.assert_allclose(cycles.start_s[m], np.asarray(t.starts) * synthetic.DT)
    # 30 s (3000 samples) of 1.0 s cycles: heel strikes at 37, 137, ..., 2937 (left) and
    # 87, ..., 2987 (right): 30 each, so 29 complete cycles per leg
    assert (cycles.leg == "left").sum() == 29 and (cycles.leg == "right").sum() == 29
    # one partial cycle at each end of each leg is dropped as incomplete
    assert cycles.dropped_total()["incomplete"] == 4
    np.testing.assert_allclose(cycles.duration_s, 1.0)
    np.testing.assert_allclose(cycles.toe_off_pct, 60.0)


def test_resampled_curves_follow_the_generated_signal(tmp_path: Path) -> None:
    run, truth = _one(tmp_path, speed=0.7, duration_s=15.0)
    cycles = segment_runs([run])
    # 1.2 s cycle = 120 samples; point k of 101 sits at sample 1.2 k: every 5th point is a
    # sample, so the curve there is the logged value exactly.
    i = 0
    start = truth.legs["left"].starts[i]
    logged = run.log.leg("left").clearance_m[start : start + 121]
    got = cycles.curves["clearance_m"][cycles.leg == "left"][i]
    np.testing.assert_allclose(got[::5], logged[::6], atol=1e-15)
    assert cycles.curves["clearance_m"].shape[1] == 101


def test_implausible_cycles_are_dropped_with_their_reason(tmp_path: Path) -> None:
    run, truth = _one(
        tmp_path,
        duration_s=30.0,
        missed_heel_strikes=[3],  # cycles 3 and 4 merge into one 2 s cycle
        extra_toe_off_cycles=[8],  # a second toe-off at 20 % of cycle 8
        occlude_cycles=[12],  # half of cycle 12 without valid clearance (> 20 %)
        fault_cycles=[16],  # supervisor fault during cycle 16
    )
    cycles = segment_runs([run])
    dropped = cycles.dropped_total()
    # per leg: the merged cycle (2 s, median 1 s) is irregular; 8 -> toe_off; 12 -> invalid.
    assert dropped["irregular"] == 2
    assert dropped["toe_off"] == 2
    assert dropped["invalid_clearance"] == 2
    # fault samples at 37 + 1610 and 87 + 1610 (one per leg's cycle 16): both fall in the left
    # cycle 1637-1737, and in two right cycles (1587-1687, 1687-1787): 3 cycles.
    assert dropped["fault"] == 3
    left = cycles.leg == "left"
    # 29 complete cycles, minus 2 merged into 1 dropped, minus 3 more dropped: 24 kept
    assert left.sum() == 29 - 2 - 3


def test_longer_limits_turn_the_merged_cycle_into_too_long(tmp_path: Path) -> None:
    run, _ = _one(tmp_path, duration_s=20.0, missed_heel_strikes=[2])
    cycles = segment_runs([run], CycleOptions(max_duration_s=1.5))
    # 2 s > 1.5 s: now rejected by the absolute limit first
    assert cycles.dropped_total()["too_long"] == 2 and cycles.dropped_total()["irregular"] == 0


def test_true_events_can_cut_the_cycles(tmp_path: Path) -> None:
    run, truth = _one(tmp_path, duration_s=20.0, missed_heel_strikes=[2])
    detected = segment_runs([run])
    true = segment_runs([run], CycleOptions(events="true"))
    # the missed (detected) heel strike is present in the true events: 2 more cycles per leg
    assert true.num_cycles == detected.num_cycles + 2 * 2


def test_off_runs_are_off_and_catch_cycles_are_kept_apart(tmp_path: Path) -> None:
    run_off, _ = _one(tmp_path, condition="off", duration_s=10.0)
    run_fd, truth_fd = _one(tmp_path, condition="fd", duration_s=20.0)
    cycles = segment_runs([run_off, run_fd])
    assert set(cycles.group[cycles.run_condition == "off"]) == {"OFF"}
    fd = cycles.run_condition == "fd"
    n_stim = sum(sum(t.stimulated) for t in truth_fd.legs.values())
    n_all = sum(len(t.starts) for t in truth_fd.legs.values())
    # FD = stimulated cycles; the rest of the FD run are "FD-catch"
    assert (cycles.group[fd] == "FD").sum() == n_stim
    assert (cycles.group[fd] == "FD-catch").sum() == n_all - n_stim
    counts = cycles.counts()
    assert counts["FD"] == n_stim and counts["OL"] == 0


def test_cycle_charge_is_pulse_width_times_current_times_pulses(tmp_path: Path) -> None:
    run, truth = _one(tmp_path, duration_s=20.0)
    cycles = segment_runs([run])
    for leg in ("left", "right"):
        m = cycles.leg == leg
        np.testing.assert_allclose(cycles.ta_charge_mc[m], truth.legs[leg].ta_charge_mc)
        np.testing.assert_allclose(cycles.gs_charge_mc[m], truth.legs[leg].gs_charge_mc)
    # by hand: p01's left TA (u_thr 150, u_max 300) OL peak 225 us over the 40 swing samples,
    # 25 mA, 25 Hz x 10 ms = 0.25 pulses per sample: 225e-6 s * 25 mA * 10 pulses = 0.05625 mC
    ol = cycles.group == "OL"
    np.testing.assert_allclose(cycles.ta_charge_mc[ol], 0.05625)
    # GS: 170 us from 30 % to heel strike (70 samples) = 17.5 pulses: 0.074375 mC
    np.testing.assert_allclose(cycles.gs_charge_mc[ol], 170e-6 * 25 * 17.5)


def test_normalised_ta_profile_uses_the_participants_u_max(tmp_path: Path) -> None:
    run, _ = _one(tmp_path, duration_s=15.0)
    cycles = segment_runs([run])
    ol = cycles.group == "OL"
    # OL plateau u_thr + (u_max - u_thr)/2 = 225 us over u_max 300 us = 0.75 during swing
    swing = np.linspace(0, 100, 101) > 61
    np.testing.assert_allclose(cycles.curves["ta_norm"][ol][:, swing][:, :-1], 0.75)


@pytest.mark.parametrize(
    "condition, leg, stimulated, group",
    [("off", "left", True, "OFF"), ("fd", "right", True, "FD"), ("fd", "left", False, "FD-catch"),
     ("ol_cl", "left", True, "OL"), ("ol_cl", "right", True, "CL"),
     ("ol_cl", "right", False, "CL-catch")],
)
def test_leg_group(condition: str, leg: str, stimulated: bool, group: str) -> None:
    assert leg_group(condition, leg, stimulated) == group
