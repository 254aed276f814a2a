"""Write ``walker_markers.npz``: the simulated walker's markers with noise and occlusions as the
code before the ankle markers (commit ce55308, the ten-marker layout) wrote them, the reference
of ``tests/systems/plant/test_walker_markers.py``.

Run it with the code of that commit (its own checkout and environment) with the one fix
applied since: in ``systems/plant/walker_kernel.py`` ``_contact``, both ``x[O_CLEAR + leg] >=
0.0`` tests read ``>= -1e-9`` (``ON_BELT_M``), from any folder::

    PYTHONPATH=<checkout of ce55308> python tests/data/walker-markers/make_walker_markers.py OUT.npz

It steps :class:`systems.plant.walker_core.WalkerCore` with the default marker noise (0.5 mm)
and occlusions (0.5 bursts per marker per second) through two stimulated walks of 8 s and
stores, per walk, the SHA-256 of every tick's first ``3 * 10`` marker values (float64 bytes,
NaN included) and every 10th tick's markers (for stacks where last bits differ).
"""

from __future__ import annotations

import hashlib
import sys

import numpy as np

from systems.plant import Treadmill, WalkerOptions, load_participant, make_walker_core
from systems.plant.walker_core import O_MARKERS

CASES = {
    # name: participant, speed, slope, TA pulse width (both legs) [us], GS pulse width [us]
    "ta_gs_p01_1.2_level": ("P01", 1.2, 0.0, 250.0, 160.0),
    "gs_p03_0.7_incline5": ("P03", 0.7, 5.0, 0.0, 170.0),
}
SECONDS = 8.0
EVERY = 10
FIRST_LAYOUT_VALUES = 30
"""Marker values per tick of the ten-marker layout (LMTP1 ... RASI)."""


def walk_markers(name: str, speed: float, slope: float, ta_us: float, gs_us: float) -> np.ndarray:
    """(ticks, 30) markers of the first layout after each tick [m], NaN where occluded."""
    core = make_walker_core(
        load_participant(name), Treadmill(speed, slope), seed=3,
        options=WalkerOptions(marker_noise_m=0.0005, occlusion_rate_hz=0.5),
    )
    x = core.initial_state()
    rows = []
    for k in range(round(SECONDS / core.h)):
        stim = np.array([ta_us, ta_us, gs_us if k % 100 > 30 else 0.0, 0.0,
                         25.0, 25.0, 25.0, 25.0])
        core.step(x, stim)
        rows.append(np.array(x[O_MARKERS : O_MARKERS + FIRST_LAYOUT_VALUES], dtype=float))
    return np.array(rows)


def main(out: str) -> None:
    arrays = {}
    for case, args in CASES.items():
        markers = walk_markers(*args)
        arrays[f"{case}/sha256"] = np.array(hashlib.sha256(markers.tobytes()).hexdigest())
        arrays[f"{case}/every_{EVERY}"] = markers[EVERY - 1 :: EVERY]
    np.savez_compressed(out, **arrays)


if __name__ == "__main__":
    main(sys.argv[1])
