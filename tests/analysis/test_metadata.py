"""Reading condition, speed, slope, participant and u_max from the logs' YAML."""

from __future__ import annotations

import math

import pytest
import yaml

from fesdiagram.analysis.metadata import extract_metadata
from fesdiagram.errors import UserInputError


def test_packaged_layout_with_tags_and_off_as_boolean() -> None:
    scenario = (
        "name: off_0.7ms_level\nparticipant: P01\ncondition: off\nspeed_m_s: 0.7\n"
        "slope_deg: -5.0\nstation: !SimulatedWalker {marker_noise_m: 0.0005}\n"
        "stimulation: {current_ma: 25.0, frequency_hz: 30.0}\n"
    )
    participant = "name: P01\nta_left:\n  u_thr_us: 150.0\n  u_max_us: 400.0\nta_right:\n" \
                  "  u_max_us: 350.0\n"
    meta = extract_metadata(scenario, participant)
    # YAML 1.1 reads `off` as False; the tag !SimulatedWalker is tolerated
    assert meta.condition == "off"
    assert (meta.speed_m_s, meta.slope_deg, meta.participant) == (0.7, -5.0, "P01")
    assert meta.u_max("ta_left") == 400.0 and meta.u_max("ta_right") == 350.0
    assert math.isnan(meta.u_max("gs_left"))  # not given -> NaN, not an error
    assert meta.frequency_hz == 30.0


def test_other_layouts() -> None:
    scenario = (
        "condition: 'FES OL+CL'\ntreadmill: {speed_m_s: 1.2, slope_deg: 5}\n"
        "participant: {name: P07, muscles: [{channel: ta_right, u_max_us: 310}]}\n"
    )
    meta = extract_metadata(scenario, "")
    assert meta.condition == "ol_cl" and meta.speed_m_s == 1.2 and meta.slope_deg == 5.0
    assert meta.participant == "P07" and meta.u_max("ta_right") == 310.0
    assert meta.frequency_hz == 25.0  # the paper's default
    resolved = (
        "condition: fd\nspeed_m_s: 1.2\nslope_deg: 0\nparticipant: P02\n"
        "participant_overrides: {name: P02, ta_left: {u_max_us: 380}}\n"
    )
    meta = extract_metadata(resolved, "not: a participant")
    assert meta.participant == "P02" and meta.u_max("ta_left") == 380.0


@pytest.mark.parametrize(
    "text, message",
    [
        ("speed_m_s: 1\nslope_deg: 0\n", "no 'condition'"),
        ("condition: walk\nspeed_m_s: 1\nslope_deg: 0\n", "condition: got 'walk'"),
        ("condition: fd\nslope_deg: 0\n", "no 'speed_m_s'"),
        ("condition: fd\nspeed_m_s: fast\nslope_deg: 0\n", "speed_m_s: got 'fast'"),
        ("condition: [", "not valid YAML"),
    ],
)
def test_errors_name_the_source_and_field(text: str, message: str) -> None:
    with pytest.raises(UserInputError, match=message) as info:
        extract_metadata(text, "", source="run7.npz")
    assert "run7.npz" in str(info.value)


def test_packaged_protocol_and_participant_files() -> None:
    from pathlib import Path

    root = Path(__file__).resolve().parents[2] / "scenarios"
    scenario = (root / "protocol" / "ol_cl_0.7ms_decline5.yaml").read_text()
    participant = (root / "participants" / "P01.yaml").read_text()
    meta = extract_metadata(scenario, participant)
    # the protocol file's own fields (its name says ol_cl, 0.7 m/s, -5 deg) ...
    assert (meta.condition, meta.speed_m_s, meta.slope_deg) == ("ol_cl", 0.7, -5.0)
    assert meta.participant == "P01"
    # ... and P01's u_max as the file states it (top-level <channel>.u_max_us)
    raw = yaml.safe_load(participant)
    for channel in ("ta_left", "ta_right", "gs_left", "gs_right"):
        assert meta.u_max(channel) == float(raw[channel]["u_max_us"])
