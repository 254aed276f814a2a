"""Staged control steps (``stage_spacing_s`` > 0): a marker frame reaches the command in the
step that latched it, in simulation as on hardware (``systems/control_stages.py``)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from fesdiagram.builders.diagram import make_diagram
from fesdiagram.runs.simulate import simulate_arrays
from fesdiagram.scenario.loading import load_scenario
from systems.control_stages import ControlStages

SPACING_S = 0.00025


def _arrays(spacing: float) -> dict[str, np.ndarray]:
    scenario = dataclasses.replace(
        load_scenario(None), stage_spacing_s=spacing, delivery_probability=1.0, duration_s=8.0
    )
    arrays, _ = simulate_arrays(scenario)
    return arrays


@pytest.fixture(scope="module")
def pipelined() -> dict[str, np.ndarray]:
    return _arrays(0.0)


@pytest.fixture(scope="module")
def staged() -> dict[str, np.ndarray]:
    return _arrays(SPACING_S)


def test_the_builder_puts_each_block_in_its_stage() -> None:
    scenario = dataclasses.replace(load_scenario(None), stage_spacing_s=SPACING_S)
    built = make_diagram(scenario)
    stages = ControlStages(SPACING_S)
    controller = built.controller
    expected = {
        "gait_phase_left": "phase",
        "gait_phase_right": "phase",
        "ta_left": "control",  # trapezoid (OL)
        "ta_right": "control",  # assist-as-needed (CL)
        "gs_left": "control",
        "gate_left": "delivery",
        "supervisor": "delivery",
    }
    for name, stage in expected.items():
        system = controller.GetSubsystemByName(name)
        # the offset the block's periodic update is scheduled at
        offset = system.GetUniquePeriodicDiscreteUpdateAttribute().offset_sec()
        assert offset == pytest.approx(stages.offset_s(stage)), name


@pytest.mark.parametrize(("leg", "channel"), [("left", "ta_left"), ("right", "ta_right")])
def test_staged_ta_starts_in_the_toe_off_step_pipelined_one_step_later(
    pipelined, staged, leg: str, channel: str
) -> None:
    for arrays, delay in ((staged, 0), (pipelined, 1)):
        toe_off = np.flatnonzero(arrays[f"{leg}/toe_off"] > 0)
        pw = arrays[f"{channel}/pulse_width_us"]
        assert len(toe_off) >= 5  # 8 s at 1.2 m/s: about 7 strides
        # every cycle is stimulated (probability 1) and TA acts from toe-off: the trapezoid
        # ramps, the CL law sees c < c_thr in early swing. Staged, the command is in the very
        # step that detected toe-off; pipelined, the phase reaches the controller one period
        # later (and the frame reached the phase one period before that).
        for k in toe_off[1:]:  # the first cycle's gate draw may still be pending
            assert pw[k - 1] == 0.0
            assert pw[k + delay] > 0.0
            assert (pw[k : k + delay] == 0.0).all()


def test_staged_detects_toe_off_one_step_earlier(pipelined, staged) -> None:
    for leg in ("left", "right"):
        a = np.flatnonzero(staged[f"{leg}/toe_off"] > 0)
        b = np.flatnonzero(pipelined[f"{leg}/toe_off"] > 0)
        n = min(len(a), len(b))
        # the same walker, the same seeds: the frame reaches the phase estimator one period
        # sooner, so each event is logged one row earlier. Staged, the TA also starts one row
        # earlier, which moves the swing foot (and PP2) by a fraction of a millimetre, enough
        # to shift a threshold crossing by one more sample now and then.
        shift = b[:n] - a[:n]
        assert n >= 5
        assert np.median(shift) == 1
        assert set(shift.tolist()) <= {0, 1, 2}
