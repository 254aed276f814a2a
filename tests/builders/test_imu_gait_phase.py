"""The gait phase from the foot-worn IMU, wired (``gait_phase_source: imu``): the controller
takes its phase from ``imu_gait_events_<leg>`` (no marker gait-phase block), the trapezoid
stimulates the TA in the IMU's swing, the walker's true events are where it says, and the
scenario field reads back (its errors: ``tests/scenario/test_imu_section.py``)."""

from __future__ import annotations

import numpy as np
import pytest

from fesdiagram.builders.controller import build_controller
from fesdiagram.runs.core import run_to_end
from fesdiagram.scenario.loading import dump_scenario, load_scenario
from fesdiagram.scenario.schema import PROTOCOL_DIR, gait_phase_source
from systems.gait_codes import Phase

BASE = (PROTOCOL_DIR / "ol_cl_1.2ms_level.yaml").read_text()
IMU_PHASE = "gait_phase_source: imu\nimu: {preset: mtw_awinda}\n"


@pytest.fixture(scope="module")
def imu_phase_run() -> dict[str, np.ndarray]:
    scenario = load_scenario(text=BASE + IMU_PHASE)
    scenario.duration_s = 10.0
    scenario.delivery_probability = 1.0  # every cycle stimulated
    arrays, _ = run_to_end(scenario)
    return arrays


def test_the_controller_takes_its_phase_from_the_imu() -> None:
    controller = build_controller(load_scenario(text=BASE + IMU_PHASE))
    names = {controller.GetSubsystemByName(n).get_name() for n in
             ("imu_gait_events_left", "imu_gait_events_right")}
    assert names == {"imu_gait_events_left", "imu_gait_events_right"}
    for leg in ("left", "right"):
        with pytest.raises(RuntimeError):
            controller.GetSubsystemByName(f"gait_phase_{leg}")  # the marker detector is out


def test_the_trapezoid_stimulates_in_the_imus_swing(imu_phase_run) -> None:
    a = imu_phase_run
    t, phase = a["t"], a["left/phase"]
    ta = a["ta_left/pulse_width_us"]
    swing = phase == Phase.SWING
    # the open-loop TA runs in swing only (toe-off -> heel strike; its ramp down ends within
    # two ticks of the heel strike: the pipelined step, as on the markers' phase)
    after = swing | np.roll(swing, 1) | np.roll(swing, 2)
    assert ta.max() > 0.0 and np.all(ta[~after] == 0.0)
    # and it ran in every swing the IMU found (its ramp down may end before the heel strike)
    starts = np.flatnonzero(a["left/toe_off"] > 0)
    ends = np.flatnonzero(a["left/heel_strike"] > 0)
    for start in starts:
        later = ends[ends > start]
        if len(later):
            assert ta[start : later[0]].max() > 0.0, t[start]
    assert a["left/toe_off"].sum() >= 6 and a["left/heel_strike"].sum() >= 7
    # the IMU's events sit on the walker's true ones: its heel strikes 10-30 ms after them (the
    # walker's foot kinematics lag its tick by 20 ms, docs/imu.md "In the loop"), its toe-offs
    # within 30 ms
    for kind, low, high in (("heel_strike", 0.0, 0.035), ("toe_off", -0.035, 0.035)):
        shown, true = t[a[f"left/{kind}"] > 0], t[a[f"true/left/{kind}"] > 0]
        errors = [shown[np.argmin(np.abs(shown - x))] - x for x in true if x > shown[0] - 0.05]
        assert errors and low <= min(errors) and max(errors) <= high, (kind, errors)


def test_markers_is_the_default_and_leaves_the_dump_as_before() -> None:
    spelled = load_scenario(text="gait_phase_source: markers\n")
    assert spelled.gait_phase_source is None and gait_phase_source(spelled) == "markers"
    assert "gait_phase_source" not in dump_scenario(spelled)
    s = load_scenario(text=IMU_PHASE)
    again = load_scenario(text=dump_scenario(s))
    assert gait_phase_source(again) == "imu" and again.imu == s.imu
