"""How ``realtime_fault_layout_1.npz`` was made: run against a checkout of commit c92f12e.

``PYTHONPATH=CHECKOUT python make_realtime_fault_layout_1.py CHECKOUT OUT.npz`` runs the
hardware test's runner for 4 s (a 100 ms stream pause at 2.5 s, ``on_fault: continue``) and
writes the log; the file in this folder is that log re-packed with ``numpy.savez_compressed``.
Not a test (pytest does not collect it).
"""

import sys
from pathlib import Path

import numpy as np


def main(checkout: Path, out: Path) -> None:
    sys.path.insert(0, str(checkout))
    import tests.test_hardware_run as h

    from systems.hardware.fake_rehamove3 import FakeRehaMove3, FakeRehaMove3Params

    c3d = checkout / "tests/data/c3d-opensim-walking/walking2.c3d"
    raw = out.with_name(out.stem + "_raw.npz")
    with FakeRehaMove3(FakeRehaMove3Params()) as fake:
        h._run(
            fake, c3d, raw, 4.0,
            wrap=lambda c: h.PausingClient(c, after_s=2.5, pause_s=0.1), on_fault="continue",
        )  # fmt: skip
    with np.load(raw, allow_pickle=False) as f:
        np.savez_compressed(out, **{k: f[k] for k in f.files})


if __name__ == "__main__":
    main(Path(sys.argv[1]), Path(sys.argv[2]))
