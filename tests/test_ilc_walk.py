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

    The simulated walker's own stride-to-stride variability (and its slow drift) moves a
    12-stride block's MTC 5th percentile by several mm, so the learning is measured against
    the very same walk without learning (learning gain 0, same seeds: the same disturbances
    stride for stride): the ILC's gain in MTC p5 over it must grow from each third of the
    walk to the next, and be clearly positive (> 2 mm) in the last third."""
    mtc, profiles, (u_thr, u_max) = _walk(tmp_path, 2.0)
    fixed, fixed_profiles, _ = _walk(tmp_path, 0.0)
    assert mtc.size == fixed.size >= 30  # one MTC per stimulated right stride
    gain = [np.nanpercentile(a, 5) - np.nanpercentile(b, 5)
            for a, b in zip(np.array_split(mtc, 3), np.array_split(fixed, 3), strict=True)]
    assert gain[0] < gain[1] < gain[2], gain
    assert gain[2] > 2.0, gain
    # Mean MTC too: learning lifts the whole swing, not just the worst strides.
    assert np.nanmean(mtc[-12:]) > np.nanmean(fixed[-12:]) + 2.0
    # The profile stays within the TA's calibration after every stride; it did learn (the
    # mid-swing bins rose above u_thr), and without learning it never left u_thr.
    stacked = np.array(profiles)
    assert np.all(stacked >= u_thr) and np.all(stacked <= u_max)
    assert stacked[-1].max() > u_thr + 50.0
    assert np.all(np.array(fixed_profiles) == u_thr)
