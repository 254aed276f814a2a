"""The paper's muscle identification, run on the simulated muscles."""

from __future__ import annotations

import pytest

from fesdiagram.cli import main
from systems.channels import CHANNELS
from systems.plant import load_participant
from systems.plant.identification import IdentificationProtocol, identify_muscle


@pytest.mark.parametrize("name", ["P01", "P02", "P03", "P04", "P05", "P06"])
def test_identification_recovers_each_default_participant(name):
    p = load_participant(name)
    for ch in CHANNELS:
        res = identify_muscle(p, ch)
        m = p.muscle(ch)
        # Issue: recover each default participant's u_thr and u_max within one 50-us step.
        assert res.u_thr_us is not None and res.u_max_us is not None
        assert abs(res.u_thr_us - m.u_thr_us) <= 50.0
        assert abs(res.u_max_us - m.u_max_us) <= 50.0
        assert res.limited_by == "saturation"


def test_threshold_step_gives_measurable_torque_and_step_below_none():
    p = load_participant("P01")
    res = identify_muscle(p, "gs_left")
    torques = dict(zip(res.pulse_widths_us, res.peak_torques_nm, strict=True))
    # First measurable step (0.3 N*m dynamometer resolution) is u_thr; the step below reads
    # only the dynamometer's noise.
    assert torques[p.gs_left.u_thr_us] >= 0.3
    assert torques[p.gs_left.u_thr_us - 50.0] < 0.3


def test_discomfort_limit_caps_u_max():
    p = load_participant("P04")
    res = identify_muscle(p, "gs_left", IdentificationProtocol(max_pulse_width_us=350.0))
    # u_max of P04's left GS is 500 us; a 350 us discomfort limit stops the ladder there.
    assert res.u_max_us == 350.0
    assert res.limited_by == "limit"


def test_cli_identify(capsys):
    assert main(["identify", "P02", "--muscle", "ta_left"]) == 0
    out = capsys.readouterr().out
    assert "ta_left" in out and "within one step" in out
    assert main(["identify", "P02", "--muscle", "soleus"]) == 2
    assert main(["identify", "nobody"]) == 2
