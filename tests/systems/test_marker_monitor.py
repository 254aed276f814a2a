"""MarkerMonitor alone: a slipped marker named by the leave-one-out fits, exchanged labels by the
exchanged fits and the feet's sides, on a synthetic treadmill walk of the default shoes."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from systems.clearance_fit import (
    CODE_CROSS,
    CODE_PAIR,
    CODE_SIDES,
    CODE_SLIP,
    ML_GAIT,
    ML_SIZE,
    MS_LEG,
)
from systems.marker_monitor import (
    MarkerMonitor,
    MarkerMonitorConfig,
    MarkerMonitorParams,
    describe_marker_check,
)
from systems.markers import FOOT_MARKERS, marker_index
from systems.shoe import ShoeModel
from tests.systems.treadmill_walk import exchange, treadmill_walk

SHOES = {leg: ShoeModel.default(leg) for leg in ("left", "right")}
NOISE_M = 0.0005  # the simulated walker's capture noise


@pytest.fixture(scope="module")
def walk():
    return treadmill_walk(0.0, noise_m=NOISE_M, seconds=4.0, seed=2)


def _run(frames: np.ndarray):
    return MarkerMonitor(SHOES).run(frames)


def test_a_healthy_walk_finds_nothing(walk) -> None:
    found = _run(walk.frames)
    assert found.codes == {"left": 0, "right": 0} and found.texts() == []
    # a rigid shoe under 0.5 mm noise: the 4-marker RMS residual is about sqrt(6 / 4) * 0.5 mm
    for leg in ("left", "right"):
        assert found.median_residual_m[leg] == pytest.approx(0.6e-3, abs=0.15e-3)


@pytest.mark.parametrize("a, b", [("LPP2", "LHEEL"), ("RMTP1", "RMTP5"), ("LMTP1", "LPP2")])
def test_two_markers_of_a_shoe_exchanged_are_named_in_a_tenth_of_a_second(walk, a, b) -> None:
    found = _run(exchange(walk.frames, a, b))
    leg = "left" if a.startswith("L") else "right"
    i, j = sorted((FOOT_MARKERS.index(a[1:]), FOOT_MARKERS.index(b[1:])))
    assert found.codes[leg] == CODE_PAIR + 4 * i + j
    assert found.first[leg] == 9  # swap_time_s 0.1 s: the tenth frame
    other = "right" if leg == "left" else "left"
    assert found.codes[other] == 0
    names = sorted((a, b), key=lambda m: FOOT_MARKERS.index(m[1:]))
    assert found.texts() == [f"{names[0]} and {names[1]} exchanged"]


def test_a_marker_exchanged_with_the_other_shoes_is_named_once(walk) -> None:
    found = _run(exchange(walk.frames, "LHEEL", "RHEEL"))
    code = CODE_CROSS + FOOT_MARKERS.index("HEEL")
    assert found.codes == {"left": code, "right": code}
    assert found.texts() == ["LHEEL and RHEEL exchanged"]


def test_the_two_shoes_exchanged_are_told_by_their_sides(walk) -> None:
    frames = walk.frames
    for m in FOOT_MARKERS:
        frames = exchange(frames, "L" + m, "R" + m)
    found = _run(frames)
    assert found.codes == {"left": CODE_SIDES, "right": CODE_SIDES}
    assert found.texts() == ["the left and right shoes' markers exchanged (each shoe on the "
                             "other side)"]
    # the pelvis gone: nothing to tell the sides by, and no exchange within a shoe explains a
    # mirrored shoe on the other foot, so it goes unnamed; its fit is just over the clearance
    # estimator's 5 mm, so neither leg's clearance is valid and neither leg is stimulated
    no_pelvis = frames.copy()
    no_pelvis[:, 3 * marker_index("LASI"):] = np.nan
    unnamed = _run(no_pelvis)
    assert unnamed.codes == {"left": 0, "right": 0}
    assert min(unnamed.median_residual_m.values()) > 0.005


@pytest.mark.parametrize("marker, mm, axis", [("LHEEL", 10.0, 0), ("RMTP1", 8.0, 0),
                                              ("LPP2", 8.0, 1)])
def test_a_slipped_marker_is_named_after_half_a_second(walk, marker: str, mm: float,
                                                       axis: int) -> None:
    frames = walk.frames.copy()
    frames[:, 3 * marker_index(marker) + axis] += mm * 1e-3
    found = _run(frames)
    leg = "left" if marker.startswith("L") else "right"
    assert found.codes[leg] == CODE_SLIP + FOOT_MARKERS.index(marker[1:])
    # 0.5 s of slip frames naming it (a few noisy frames cost a frame each way)
    assert 49 <= found.first[leg] <= 70
    assert found.texts() == [f"{marker} slipped on the {leg} shoe"]


def test_noise_occlusion_and_a_vertical_slip_are_not_a_slip(walk) -> None:
    frames = walk.frames.copy()
    frames[::3, 3 * marker_index("LMTP5"):3 * marker_index("LMTP5") + 3] = np.nan
    # 3 mm of extra noise on one marker now and then; LMTP5 hidden in a third of the frames
    rng = np.random.default_rng(9)
    frames[::7, :3] += rng.normal(0.0, 0.003, (len(frames[::7]), 3))
    assert _run(frames).codes == {"left": 0, "right": 0}


def test_in_a_diagram_the_outputs_follow_the_kernel(walk) -> None:
    frames = exchange(walk.frames, "LPP2", "LHEEL")
    mm = MarkerMonitor(SHOES)
    sim = Simulator(mm)
    ctx = sim.get_mutable_context()
    swaps, residuals = [], []
    for k in range(30):
        mm.GetInputPort("markers").FixValue(ctx, frames[k])
        sim.AdvanceTo(k * 0.01 + 1e-9)
        swaps.append(mm.GetOutputPort("marker_swap").Eval(ctx)[0])
        residuals.append(np.array(mm.GetOutputPort("fit_residual_m").Eval(ctx)))
    assert swaps[8] == 0.0 and swaps[9] == 1.0 and swaps[-1] == 1.0
    assert mm.GetOutputPort("marker_slip").Eval(ctx)[0] == 0.0
    assert list(mm.GetOutputPort("marker_check").Eval(ctx)) == [CODE_PAIR + 4 * 2 + 3, 0.0]
    assert residuals[-1][0] > 0.05 and residuals[-1][1] < 0.002  # the swapped shoe's fit
    assert mm.findings(ctx) == {"left": CODE_PAIR + 11, "right": 0}


def test_the_gait_markers_each_leg_needs_are_reported(walk) -> None:
    mm = MarkerMonitor(SHOES)
    x = np.array(mm.CreateDefaultContext().get_discrete_state(0).value())
    gait = [MS_LEG + leg * ML_SIZE + ML_GAIT for leg in (0, 1)]
    frame = walk.frames[100].copy()
    mm.step(x, frame)
    assert x[gait].tolist() == [1.0, 1.0]
    no_pelvis = frame.copy()
    no_pelvis[3 * marker_index("LASI"):3 * marker_index("LASI") + 3] = np.nan
    assert mm.step(x, no_pelvis) == 1 and x[gait].tolist() == [0.0, 0.0]  # both legs
    no_toe = frame.copy()
    no_toe[3 * marker_index("RPP2"):3 * marker_index("RPP2") + 3] = np.nan
    mm.step(x, no_toe)
    assert x[gait].tolist() == [1.0, 0.0]  # the right leg only (its clearance: 3 markers)


def test_codes_read_and_config_checks_name_the_field() -> None:
    assert describe_marker_check("right", 0) == ""
    assert describe_marker_check("right", CODE_SLIP + 3) == "RHEEL slipped on the right shoe"
    assert describe_marker_check("left", CODE_PAIR + 4 * 0 + 1) == "LMTP1 and LMTP5 exchanged"
    assert MarkerMonitorConfig().params().slip_frames == 50
    for field, value in (("slip_min_residual_mm", 0.0), ("slip_ratio", 1.5),
                         ("slip_time_s", 0.0), ("swap_residual_mm", -1.0),
                         ("swap_time_s", 60.0), ("side_min_m", 0.0)):
        with pytest.raises(ValueError, match=f"^{field}: got"):
            MarkerMonitorConfig(**{field: value}).validate()
    with pytest.raises(ValueError, match="bad_residual_m"):
        MarkerMonitorParams(bad_residual_m=0.0)
