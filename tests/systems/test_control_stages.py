"""ControlStages: the stage offsets, their validation, and the blocks' ``offset_s``."""

from __future__ import annotations

import pytest

from systems.assist_as_needed import AssistAsNeededController
from systems.control_stages import HARDWARE_SPACING_S, STAGES, ControlStages
from systems.gait_phase import GaitPhaseParams
from systems.mocap.live_marker_source import LiveMarkerSourceParams
from systems.safety_supervisor import SafetySupervisorParams
from systems.stimulation_gate import StimulationGateParams
from systems.stimulator_sink import StimulatorSinkParams
from systems.trapezoid import TrapezoidParams


def test_staged_offsets_end_with_the_delivery_at_the_period_start() -> None:
    stages = ControlStages(spacing_s=0.00025)
    # 10 ms period: latch and phase 0.5 ms before the delivery (the unrestricted latch runs
    # first at that instant), then control 0.25 ms later
    assert stages.offset_s("markers") == pytest.approx(0.0095)
    assert stages.offset_s("phase") == pytest.approx(0.0095)
    assert stages.offset_s("control") == pytest.approx(0.00975)
    assert stages.offset_s("delivery") == 0.0
    # the stages run in their listed order inside one period ending at the delivery
    offsets = [stages.offset_s(s) for s in STAGES[:-1]]
    assert offsets == sorted(offsets)
    assert stages.staged
    # AdvanceTo(k T + step_end) runs step k whole: past the delivery, before the next latch
    assert 0.0 < stages.step_end_s < stages.period_s - stages.offset_s("control") + 1e-12


def test_zero_spacing_puts_every_stage_at_the_period_start() -> None:
    stages = ControlStages()
    assert not stages.staged
    assert all(stages.offset_s(s) == 0.0 for s in STAGES)


@pytest.mark.parametrize("spacing", [-1e-4, 0.0011, float("nan"), float("inf")])
def test_bad_spacing_names_the_field_and_range(spacing: float) -> None:
    with pytest.raises(ValueError, match=r"stage_spacing_s: got .*must be in \[0, 0.001\] s"):
        ControlStages(spacing_s=spacing)


def test_unknown_stage_is_rejected() -> None:
    with pytest.raises(ValueError, match="stage: got 'plant'"):
        ControlStages().offset_s("plant")


def test_the_hardware_spacing_is_valid_and_short_against_the_deadline() -> None:
    stages = ControlStages(spacing_s=HARDWARE_SPACING_S)
    # the whole step (latch to delivery) spans 2 spacings: under a tenth of the period
    assert stages.period_s - stages.offset_s("markers") < 0.1 * stages.period_s


@pytest.mark.parametrize(
    "make",
    [
        lambda o: GaitPhaseParams(offset_s=o),
        lambda o: TrapezoidParams(u_thr_us=100.0, u_max_us=300.0, offset_s=o),
        lambda o: AssistAsNeededController(u_thr_us=100.0, u_max_us=300.0, offset_s=o),
        lambda o: StimulationGateParams(offset_s=o),
        lambda o: SafetySupervisorParams(offset_s=o),
        lambda o: StimulatorSinkParams(offset_s=o),
        lambda o: LiveMarkerSourceParams(offset_s=o),
    ],
)
def test_every_staged_block_validates_its_offset(make) -> None:
    made = make(0.005)
    # a parameter dataclass holds its offset; a block taking it as an argument schedules it
    offset = getattr(made, "offset_s", None)
    if offset is None:
        offset = made.GetUniquePeriodicDiscreteUpdateAttribute().offset_sec()
    assert offset == 0.005
    # an offset of a whole period or more, or negative, is no place in the period
    for bad in (0.01, -0.001, float("nan")):
        with pytest.raises(ValueError, match="offset_s: got"):
            make(bad)
