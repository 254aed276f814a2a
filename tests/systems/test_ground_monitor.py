"""GroundMonitor alone: the belt's slope from the feet's foot-flat path against the ground plane,
on a synthetic treadmill walk whose belt is known (``tests/systems/treadmill_walk.py``)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from systems.gait_codes import Phase
from systems.ground_monitor import GroundMonitor, GroundMonitorConfig, GroundMonitorParams
from systems.ground_plane import GroundPlane
from systems.shoe import ShoeModel
from tests.systems.treadmill_walk import treadmill_walk

SHOES = {leg: ShoeModel.default(leg) for leg in ("left", "right")}


def _run(belt: float, plane: float, **walk: float):
    w = treadmill_walk(belt, **walk)
    return GroundMonitor(SHOES, GroundPlane.from_slope(plane)).run(w.frames, w.gait)


@pytest.mark.parametrize("slope", [-5.0, 0.0, 5.0])
def test_the_right_plane_reads_the_belt_within_its_noise(slope: float) -> None:
    found = _run(slope, slope, noise_m=0.0005, seed=3)
    # 6 s at a 1.2 s stride: both feet's stances decided; under 0.5 mm capture noise the
    # foot-flat slope error of a flat foot is a few tenths of a degree
    assert len(found.decided) >= 8
    assert max(abs(e) for _, _, e in found.decided) < 0.5
    assert not found.mismatch
    assert found.belt_slope_deg() == pytest.approx(slope, abs=0.3)


@pytest.mark.parametrize("belt, plane", [(0.0, 5.0), (5.0, 0.0), (-5.0, 5.0), (0.0, -5.0)])
def test_a_belt_at_another_slope_latches_on_the_second_stance(belt: float, plane: float) -> None:
    found = _run(belt, plane, noise_m=0.0005, seed=4)
    errors = [e for _, _, e in found.decided]
    # each stance reads the difference (belt - plane), and the second decided stance (the other
    # foot, one step later) latches: confirm_stances = 2
    assert all(e == pytest.approx(belt - plane, abs=0.5) for e in errors)
    assert found.mismatch
    assert found.belt_slope_deg() == pytest.approx(belt, abs=0.3)
    text = found.text()
    shown = float(text.split("show the belt at ")[1].split(" deg")[0])
    assert shown == pytest.approx(belt, abs=0.3) and f"plane is at {plane:+.1f} deg" in text


def test_the_mismatch_latches_at_the_second_wrong_stance_and_stays() -> None:
    w = treadmill_walk(0.0, noise_m=0.0005, seconds=6.0)
    gm = GroundMonitor(SHOES, GroundPlane.from_slope(5.0))
    found = gm.run(w.frames, w.gait)
    first, second = found.decided[0][0], found.decided[1][0]
    x = np.array(gm.CreateDefaultContext().get_discrete_state(0).value())
    flags = []
    for k in range(len(w.frames)):
        gm.step(x, w.frames[k], w.gait[k])
        flags.append(x[0])
    assert flags[second - 1] == 0.0 and flags[second] == 1.0  # at the second decision
    assert all(flags[second:])  # latched for the rest of the walk
    assert first < second


def test_one_odd_stance_does_not_stop_the_run() -> None:
    # the belt is right, but one stance (the left foot's third) is seen on a 10 deg belt
    good = treadmill_walk(0.0, noise_m=0.0005, seed=5)
    odd = treadmill_walk(10.0, noise_m=0.0005, seed=5)
    frames = good.frames.copy()
    gm = GroundMonitor(SHOES, GroundPlane.from_slope(0.0))
    stances = [k for k, leg, _ in gm.run(good.frames, good.gait).decided if leg == "left"]
    lo, hi = stances[1] + 1, stances[2] + 1  # the left foot's third stance and swing
    left = slice(0, 12)
    frames[lo:hi, left] = odd.frames[lo:hi, left]
    found = gm.run(frames, good.gait)
    errors = [e for _, _, e in found.decided]
    assert sum(abs(e) > 3.0 for e in errors) == 1  # that stance reads about +10 deg
    assert not found.mismatch  # the next one (the right foot's) is right: no two in a row


def test_overground_and_rotating_feet_decide_nothing() -> None:
    # overground the stance foot stands still: no travel, no slope, and nothing claimed
    assert not _run(0.0, 5.0, speed_m_s=0.0, noise_m=0.0005).decided
    # a foot that rolls 30 deg over every stance has no foot-flat window (spread > 1.5 deg)
    assert not _run(0.0, 5.0, rock_deg=15.0).decided


def test_invalid_frames_break_the_window_and_the_phase_gates_the_stance() -> None:
    w = treadmill_walk(0.0, noise_m=0.0005)
    frames = w.frames.copy()
    frames[::5, :12] = np.nan  # a left-shoe frame lost every 5 steps: no 10-frame window
    found = GroundMonitor(SHOES, GroundPlane.from_slope(5.0)).run(frames, w.gait)
    assert all(leg == "right" for _, leg, _ in found.decided)
    # before the gait phase is synchronised (cycle count 0) nothing is a stance
    gait = w.gait.copy()
    gait[:, 2:] = 0.0
    assert not GroundMonitor(SHOES, GroundPlane.from_slope(5.0)).run(w.frames, gait).decided


def test_in_a_diagram_the_outputs_follow_the_kernel() -> None:
    w = treadmill_walk(0.0, noise_m=0.0005)
    gm = GroundMonitor(SHOES, GroundPlane.from_slope(5.0))
    expected = gm.run(w.frames, w.gait)
    sim = Simulator(gm)
    ctx = sim.get_mutable_context()
    mismatch, errors = [], []
    for k in range(len(w.frames)):
        gm.GetInputPort("markers").FixValue(ctx, w.frames[k])
        gm.GetInputPort("gait").FixValue(ctx, w.gait[k])
        sim.AdvanceTo(k * 0.01 + 1e-9)  # the update at t = k * 10 ms reads frame k
        mismatch.append(gm.GetOutputPort("ground_mismatch").Eval(ctx)[0])
        errors.append(np.array(gm.GetOutputPort("slope_error_deg").Eval(ctx)))
    # the state-backed outputs show each decision from its step on, as run() found them
    k0 = expected.decided[0][0]
    assert math.isnan(errors[k0 - 1][0]) and math.isnan(errors[k0 - 1][1])
    assert mismatch[-1] == 1.0 and gm.mismatch(ctx).mismatch
    last = {leg: e for _, leg, e in expected.decided}
    np.testing.assert_allclose(errors[-1], [last["left"], last["right"]])


def test_config_checks_name_the_field() -> None:
    assert GroundMonitorConfig().params().window_frames == 10
    for field, value in (("window_s", 0.01), ("flat_spread_deg", 0.0),
                         ("min_travel_m", -1.0), ("max_slope_error_deg", 60.0),
                         ("confirm_stances", 0)):
        with pytest.raises(ValueError, match=f"^{field}: got"):
            GroundMonitorConfig(**{field: value}).validate()
    with pytest.raises(ValueError, match="offset_s"):
        GroundMonitorParams(offset_s=0.02)
    assert Phase.SWING == 2  # the kernel's swing code comes from the enum (config array)
