"""sim-lab's ``fault`` console (``fesdiagram/lab/sim_lab_faults.py``) on the frames it publishes
and the stimulator it serves, without a run: each fault does to the stream exactly what it
says."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from fesdiagram.lab.sim_lab import standing_frame
from fesdiagram.lab.sim_lab_faults import LabFaults, belt_rotation, fault_command
from systems.hardware.fake_rehamove3 import FakeRehaMove3Core, FakeRehaMove3Params
from systems.markers import MARKER_LABELS, NUM_MARKERS
from systems.shoe import ShoeModel

SHOES = {leg: ShoeModel.default(leg) for leg in ("left", "right")}


class Stimulator:
    """The fake RehaMove3's core, as sim-lab hands it to the console (no pty)."""

    def __init__(self) -> None:
        self.core = FakeRehaMove3Core(FakeRehaMove3Params())
        self.replugged = 0

    def replug(self) -> str:
        self.replugged += 1
        self.core = FakeRehaMove3Core(FakeRehaMove3Params())
        return "/dev/pts/99"


@pytest.fixture()
def frame() -> np.ndarray:
    return standing_frame(SHOES, 1.75, 0.0, np.random.default_rng(0), 0.0)


def _say(faults: LabFaults, line: str, stimulator=None) -> str:
    return fault_command(faults, line.split(), slope_deg=0.0, stimulator=stimulator)


def _pts(frame: np.ndarray) -> np.ndarray:
    return frame.reshape(NUM_MARKERS, 3)


def test_the_belt_turned_under_the_walk(frame) -> None:
    faults = LabFaults()
    assert _say(faults, "slope 5") == ("ok fault slope +5 (the belt at +5 deg under a walk on "
                                       "+0 deg)")
    out = faults.apply(frame, SHOES, 0.0, time.monotonic())
    # the whole capture turned about the lab Y axis: as the belt of GroundPlane.from_slope(5)
    np.testing.assert_allclose(_pts(out), _pts(frame) @ belt_rotation(5.0).T)
    # on a walk already at +5 deg, a belt at +5 changes nothing
    np.testing.assert_allclose(faults.apply(out, SHOES, 5.0, time.monotonic()), out)


def test_labels_exchanged_and_a_marker_slipped_along_its_shoe(frame) -> None:
    faults = LabFaults()
    assert _say(faults, "swap left") == "ok fault swap LPP2<->LHEEL"
    out = _pts(faults.apply(frame, SHOES, 0.0, time.monotonic()))
    i, j = MARKER_LABELS.index("LPP2"), MARKER_LABELS.index("LHEEL")
    np.testing.assert_array_equal(out[i], _pts(frame)[j])
    faults.clear()
    assert _say(faults, "swap sides").startswith("ok fault swap LMTP1<->RMTP1, LMTP5<->RMTP5")
    faults.clear()
    assert _say(faults, "slip RHEEL -10") == "ok fault slip RHEEL -10 mm along its shoe"
    out = _pts(faults.apply(frame, SHOES, 0.0, time.monotonic()))
    k = MARKER_LABELS.index("RHEEL")
    # standing facing +X: 10 mm back along the shoe is 10 mm along -X
    np.testing.assert_allclose(out[k] - _pts(frame)[k], [-0.010, 0.0, 0.0], atol=1e-9)
    assert _say(faults, "slip LASI 5").startswith("error: fault slip: got 'LASI'")


def test_a_dropout_hides_markers_for_its_time_and_a_stall_publishes_nothing(frame) -> None:
    faults = LabFaults()
    now = time.monotonic()
    assert _say(faults, "dropout left 0.2") == "ok fault dropout LMTP1,LMTP5,LPP2,LHEEL for 0.2 s"
    out = _pts(faults.apply(frame, SHOES, 0.0, now))
    # the left shoe's four hidden, every other marker as it was (the standing frame has no
    # ankle markers: those stay NaN)
    assert np.isnan(out[:4]).all() and np.array_equal(out[4:], _pts(frame)[4:], equal_nan=True)
    assert np.isfinite(out[4:10]).all()
    over = faults.apply(frame, SHOES, 0.0, now + 0.3)
    assert np.array_equal(over, frame, equal_nan=True)  # over: the frame as it came
    assert _say(faults, "stall 150") == "ok fault stall 150 ms"
    assert faults.stalled(time.monotonic()) and not faults.stalled(time.monotonic() + 0.2)


def test_device_faults_reach_the_stimulator_and_clear_plugs_it_back_in() -> None:
    faults, stim = LabFaults(), Stimulator()
    assert _say(faults, "ack-late 300", stim) == "ok fault ack-late 300 ms"
    assert _say(faults, "garble", stim) == "ok fault garble"
    kinds = [f.kind for f in stim.core._faults]
    assert kinds == ["slow_ack", "corrupt"] and math.isclose(stim.core._faults[0].delay_s, 0.3)
    assert _say(faults, "unplug", stim) == "ok fault unplug"
    stim.core.poll(time.monotonic())  # the device's next poll cuts the link
    assert _say(faults, "", stim) == ("ok faults: answers 300 ms late, answers garbled, cable "
                                      "unplugged")
    assert _say(faults, "clear", stim) == "ok fault clear; port: /dev/pts/99 (plugged back in)"
    assert stim.replugged == 1 and faults.describe() == "none"


@pytest.mark.parametrize("line, text", [
    ("slope 40", "error: fault slope: slope: got '40', must be a number in [-15, 15]"),
    ("swap left right", "error: fault swap: got marker 'left'"),
    ("dropout LPP9 1", "error: fault dropout: got marker 'LPP9'"),
    ("stall 0", "error: fault stall: stall: got '0', must be a number in [1, 10000]"),
    ("jump", "error: fault: got 'jump'; allowed: fault slope DEG | swap left|right|sides|A B"),
])
def test_bad_fault_lines_say_what_is_allowed(line: str, text: str) -> None:
    assert _say(LabFaults(), line).startswith(text)
