"""The iterative learning controller on the simulated walker (issue 16's check): on a
participant with a weak TA the low strides' MTC rises stride by stride, within limits."""

from __future__ import annotations

import numpy as np

from fesdiagram import logs
from fesdiagram.analysis.cycles import load_run, segment_runs
from fesdiagram.analysis.metrics import cycle_metrics
from fesdiagram.builders.diagram import log_arrays, make_diagram
from fesdiagram.runs.core import log_metadata, make_simulator
from fesdiagram.scenario.loading import load_scenario

WEAK_TA = """
name: ilc_weak_ta
participant: P01
participant_overrides:
  ankle: {dorsiflexor_strength: 0.3}
  ta_right: {max_torque_nm: 8.0, fatigue_time_s: 100000.0}
  gs_left: {fatigue_time_s: 100000.0}
  gs_right: {fatigue_time_s: 100000.0}
  response: {regulation_gain: 0.0, regulation_forgetting: 0.0, perturbation_memory: 0.0}
condition: ol_cl
controllers: {right: {ta: ilc}}
speed_m_s: 1.2
duration_s: 45.0
delivery_probability: 1.0
ilc: {learning_gain_us_per_mm: GAIN}
station: !SimulatedWalker {}
"""


def _walk(tmp_path, gain: float) -> tuple[np.ndarray, list[np.ndarray], tuple[float, float]]:
    """Per-stride MTC [mm] of the right leg, the ILC profile after every 0.5 s, calibration."""
    scenario = load_scenario(text=WEAK_TA.replace("GAIN", repr(gain)))
    built = make_diagram(scenario)
    simulator = make_simulator(scenario, built.diagram)
    context = simulator.get_mutable_context()
    ilc = built.controller.GetSubsystemByName("ta_right")
    ilc_context = ilc.GetMyContextFromRoot(context)
    simulator.Initialize()
    profiles = []
    for t in np.arange(0.5, scenario.duration_s + 1e-9, 0.5):
        simulator.AdvanceTo(float(t))
        profiles.append(ilc.GetOutputPort("profile_us").Eval(ilc_context).copy())
    data = built.logger.FindLog(context)
    arrays = log_arrays(built, data.sample_times().copy(), data.data().copy())
    path = logs.save(tmp_path / f"ilc_{gain:g}.npz", arrays, **log_metadata(scenario))
    cycles = segment_runs([load_run(path)])
    mtc = 1000.0 * cycle_metrics(cycles).mtc_m[(cycles.leg == "right") & cycles.stimulated]
    return mtc, profiles, ilc.calibration


def test_ilc_raises_the_low_strides_mtc_stride_by_stride_within_limits(tmp_path) -> None:
    """45 s at 1.2 m/s (38 strides), every stride stimulated, fatigue switched off so that
    learning is the only thing that changes the TA's effect from stride to stride; so is the
    person's regulation and anticipation (issue 23), which would give up part of what the
    learnt assist adds and learn the every-stride foot drop itself (measured with them on:
    p10 6.4 mm learnt against 6.3 mm unlearnt; docs/studies.md, the fatigue study).

    The simulated walker's own stride-to-stride variability and its slow drift (the unlearnt
    walk's MTC p5 falls from 5.4 to 2.2 mm over its three thirds) move a few strides' MTC 5th
    percentile by several mm, so the learning is measured against the very same walk without
    learning (learning gain 0, same seeds: the same disturbances stride for stride). The
    profile starts at u_thr, so the first stride is that walk's; the gain then builds up over
    the first strides and holds."""
    mtc, profiles, (u_thr, u_max) = _walk(tmp_path, 2.0)
    fixed, fixed_profiles, _ = _walk(tmp_path, 0.0)
    assert mtc.size == fixed.size >= 30  # one MTC per stimulated right stride
    gain = mtc - fixed
    # nothing learnt before the first stride: the same stride, to the marker noise's effect
    assert abs(gain[0]) < 0.1, gain[:3]
    # the gain builds up stride by stride: the first 3 strides' mean is well below the rest's
    # (measured 0.1 against 3.1 mm with issue 23's walker and issue 25's detector, whose toe-offs
    # move the stimulation window: the 4th stride already gains 6 mm; before both, the first 4
    # strides' mean was 1.1 against 3.7 mm)
    assert gain[:3].mean() + 1.5 < np.nanmean(gain[3:]), gain  # (a stride may have no MTC)
    # and it lifts the low strides once learnt. Over strides 5-38 (34 strides) the 5th
    # percentile is about the second-lowest stride, a single stride the TA may not help: on the
    # tested stack (Drake 1.51.1) it rises from 3.3 to 6.5 mm, on Drake 1.58 / numpy 2.5 (whose
    # walk differs in its last bits) it stays at 2.3 -> 2.2 mm. The 10th percentile (the 3rd-4th
    # lowest strides) is the robust figure: measured 3.8 -> 7.1 mm (1.51.1) and 5.3 -> 7.1 mm
    # (1.58); the median 10.5 -> 13.6 and 10.8 -> 13.6 mm. (With issue 23's walker on 1.51.1:
    # p10 5.6 -> 7.7 mm, median 10.5 -> 13.2 mm; with issue 25's detector as well: p10
    # 6.0 -> 7.7 mm, median 11.9 -> 13.1 mm: the unlearnt u_thr walk gains from the detector's
    # window, the learnt one ends where it did.)
    p10, p10_fixed = np.nanpercentile(mtc[4:], 10), np.nanpercentile(fixed[4:], 10)
    assert p10 > p10_fixed + 1.5, (p10, p10_fixed)
    median, median_fixed = np.nanmedian(mtc[4:]), np.nanmedian(fixed[4:])
    assert median > median_fixed + 0.8, (median, median_fixed)
    # The profile stays within the TA's calibration after every stride; it did learn (the
    # mid-swing bins rose above u_thr), and without learning it never left u_thr.
    stacked = np.array(profiles)
    assert np.all(stacked >= u_thr) and np.all(stacked <= u_max)
    assert stacked[-1].max() > u_thr + 50.0
    assert np.all(np.array(fixed_profiles) == u_thr)
