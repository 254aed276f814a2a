"""Write ``walker_base.npz``: the walker's outputs before issue 23 (commit 9b87adb), the
reference of ``tests/systems/plant/test_response_ablation.py``.

Run it with the code of that commit (its own environment) with the one fix applied since: in
``systems/plant/walker_kernel.py`` ``_contact``, ``elif x[O_CLEAR + leg] >= 0.0:`` reads
``>= -1e-9`` (``ON_BELT_M``: a bent toe that rounds to -7e-18 m is on the belt), from any
folder::

    python tests/data/walker-base/make_walker_base.py OUT.npz

It steps :class:`systems.plant.walker_core.WalkerCore` (the tick the Drake system calls) with
no marker noise through three walks of 12 s: FES off; TA and GS stimulated at fixed pulse
widths (TA in swing, GS from 30 % of the cycle to heel strike, as the protocol's profiles at
their plateaus); GS alone on an incline. For each it stores the SHA-256 of every tick's whole
output vector (float64 bytes) and every 10th tick's outputs (for stacks other than the tested
one, where last bits differ).
"""

from __future__ import annotations

import hashlib
import sys

import numpy as np

from systems.plant import Treadmill, WalkerOptions, load_participant, make_walker_core
from systems.plant.walker_core import I_PHI, OUTPUT_SIZE

CASES = {
    # name: participant, speed, slope, TA pulse width (both legs) [us], GS pulse width [us]
    "off_p01_1.2_level": ("P01", 1.2, 0.0, 0.0, 0.0),
    "ta_gs_p01_1.2_level": ("P01", 1.2, 0.0, 250.0, 160.0),
    "gs_p03_0.7_incline5": ("P03", 0.7, 5.0, 0.0, 170.0),
}
SECONDS = 12.0
EVERY = 10


def walk_outputs(name: str, speed: float, slope: float, ta_us: float, gs_us: float) -> np.ndarray:
    core = make_walker_core(load_participant(name), Treadmill(speed, slope), seed=3,
                            options=WalkerOptions(marker_noise_m=0.0))
    x = core.initial_state()
    fo = core.ref.foot_off
    rows = []
    for _ in range(round(SECONDS / core.h)):
        phi = x[I_PHI]
        stim = np.array([0.0, 0.0, 0.0, 0.0, 25.0, 25.0, 25.0, 25.0])
        for leg, phase in enumerate(((phi + 0.5) % 1.0, phi)):
            if phase >= 0.3:
                stim[2 + leg] = gs_us
            if phase >= fo:
                stim[leg] = ta_us
        core.step(x, stim)
        rows.append(x[:OUTPUT_SIZE].copy())
    return np.array(rows)


def main(out: str) -> None:
    arrays = {}
    for case, args in CASES.items():
        outputs = walk_outputs(*args)
        arrays[f"{case}/sha256"] = np.array(hashlib.sha256(outputs.tobytes()).hexdigest())
        arrays[f"{case}/every_{EVERY}"] = outputs[EVERY - 1 :: EVERY]
    np.savez_compressed(out, **arrays)


if __name__ == "__main__":
    main(sys.argv[1])
