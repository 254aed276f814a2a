"""The walker's ankle markers (issue 25): added without changing any marker it had.

``tests/data/walker-markers/walker_markers.npz`` holds the first layout's ten markers of two
noisy, occluded, stimulated walks as the code before the ankle markers (commit ce55308, with
the toe's on-belt rounding fix since applied to it, ``walker_kernel.ON_BELT_M``) wrote them
(``make_walker_markers.py`` beside it). The same walks today must give those values bit
for bit on the tested stack (within 1e-9 elsewhere), NaN included: the ankle markers' noise
and occlusions come from a stream of their own.
"""

from __future__ import annotations

import hashlib
import importlib.util
from pathlib import Path

import numpy as np
import pytest

from systems.markers import MARKER_PORT_SIZE, marker_slice
from systems.plant import Treadmill, WalkerOptions, load_participant, make_walker_core
from systems.plant.leg_geometry import ANKLE_MARKER_LATERAL_M
from systems.plant.walker_core import O_MARKERS

DATA = Path(__file__).resolve().parents[2] / "data" / "walker-markers"


def _maker():
    spec = importlib.util.spec_from_file_location("make_walker_markers",
                                                  DATA / "make_walker_markers.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _tested_stack() -> bool:
    from importlib.metadata import version

    return version("drake") == "1.51.1" and version("numpy").startswith("2.4")


@pytest.mark.parametrize("case", ["ta_gs_p01_1.2_level", "gs_p03_0.7_incline5"])
def test_the_first_layouts_markers_are_as_before_the_ankle_markers(case):
    maker = _maker()
    base = np.load(DATA / "walker_markers.npz")
    markers = maker.walk_markers(*maker.CASES[case])
    assert markers.shape[1] == 30 and np.isnan(markers).any()  # occlusions are in the test
    if _tested_stack():
        assert hashlib.sha256(markers.tobytes()).hexdigest() == str(base[f"{case}/sha256"])
    np.testing.assert_allclose(
        markers[maker.EVERY - 1 :: maker.EVERY], base[f"{case}/every_{maker.EVERY}"],
        rtol=0.0, atol=1e-9,
    )


def _walk(noise_m: float, occlusion_rate_hz: float, seconds: float = 6.0) -> np.ndarray:
    core = make_walker_core(
        load_participant("P01"), Treadmill(1.2, 0.0), seed=3,
        options=WalkerOptions(marker_noise_m=noise_m, occlusion_rate_hz=occlusion_rate_hz),
    )
    x = core.initial_state()
    rows = []
    stim = np.array([0.0, 0.0, 0.0, 0.0, 25.0, 25.0, 25.0, 25.0])
    for _ in range(round(seconds / core.h)):
        core.step(x, stim)
        rows.append(np.array(x[O_MARKERS : O_MARKERS + MARKER_PORT_SIZE]))
    return np.array(rows)


def test_ankle_markers_are_measured_like_the_others():
    clean, noisy, occluded = _walk(0.0, 0.0), _walk(0.0005, 0.0), _walk(0.0005, 0.5, 40.0)
    for leg, label in (("left", "LANK"), ("right", "RANK")):
        s = marker_slice(label)
        # noise-free: the ankle joint centre, laterally half the malleolar width plus the
        # marker radius out from the hip centre's line (the walker's legs are in the
        # sagittal planes of the hip centres)
        lateral = np.abs(clean[:, s][:, 1])
        heel_y = clean[:, marker_slice(label[0] + "HEEL")][:, 1]
        assert np.ptp(lateral) == 0.0
        assert lateral[0] - np.abs(heel_y[0]) == pytest.approx(ANKLE_MARKER_LATERAL_M, abs=1e-3)
        # the ankle rises and moves with the foot: 6-9 cm above the belt in foot flat, higher
        # in swing (as the lateral-malleolus markers of the recordings, 79-87 mm in stance)
        z = clean[:, s][:, 2]
        assert 0.05 < np.percentile(z, 5) < 0.10 and np.ptp(z) > 0.05, leg
        # 0.5 mm noise per coordinate, as every marker (SD of the difference to the clean walk)
        assert np.std(noisy[:, s] - clean[:, s]) == pytest.approx(0.0005, rel=0.1)
        # occluded in bursts like the others (0.5 per second of 50 ms: about 2.5 % of ticks;
        # 20 bursts expected in the 40 s)
        gone = np.isnan(occluded[:, s]).all(axis=1)
        assert 0.01 < gone.mean() < 0.05, (leg, gone.mean())
        assert (np.isnan(occluded[:, s]).any(axis=1) == gone).all()  # all three coordinates
