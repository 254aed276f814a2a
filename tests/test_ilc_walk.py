"""The iterative learning controller on the simulated walker (issue 16's check): on a
participant with a weak TA the MTC 5th percentile rises stride by stride, within limits."""

from __future__ import annotations

import numpy as np

from fesdiagram import logs
from fesdiagram.analysis.cycles import load_run, segment_runs
from fesdiagram.analysis.metrics import cycle_metrics
from fesdiagram.diagram import log_arrays, make_diagram
from fesdiagram.run_core import log_metadata, make_simulator
from fesdiagram.scenario_loading import load_scenario

WEAK_TA = """
name: ilc_weak_ta
participant: P01
participant_overrides:
  ankle: {dorsiflexor_strength: 0.3}
  ta_right: {max_torque_nm: 8.0, fatigue_time_s: 100000.0}
  gs_left: {fatigue_time_s: 100000.0}
  gs_right: {fatigue_time_s: 100000.0}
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


def test_ilc_raises_mtc_p5_stride_by_stride_within_limits(tmp_path) -> None:
    """45 s at 1.2 m/s (38 strides), every stride stimulated, fatigue switched off so that
    learning is the only thing that changes the TA's effect from stride to stride.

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
    # the gain builds up stride by stride: the first 4 strides' mean (measured 1.1 mm) is well
    # below the rest's (measured 3.7 mm)
    assert gain[:4].mean() + 1.5 < gain[4:].mean(), gain
    # and it lifts the worst strides once learnt: MTC p5 over strides 5-38 measured 6.5 mm with
    # the ILC against 3.3 mm without
    p5, p5_fixed = np.nanpercentile(mtc[4:], 5), np.nanpercentile(fixed[4:], 5)
    assert p5 > p5_fixed + 2.0, (p5, p5_fixed)
    # The profile stays within the TA's calibration after every stride; it did learn (the
    # mid-swing bins rose above u_thr), and without learning it never left u_thr.
    stacked = np.array(profiles)
    assert np.all(stacked >= u_thr) and np.all(stacked <= u_max)
    assert stacked[-1].max() > u_thr + 50.0
    assert np.all(np.array(fixed_profiles) == u_thr)
