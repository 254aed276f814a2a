"""The IMU's compiled kernels (sensor model, clearance estimator) compute exactly what their
source computes as plain Python: the same walk runs compiled here and with
``NUMBA_DISABLE_JIT=1`` in a subprocess (``tests/interpreted.py``), bit for bit."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from systems.imu.sensor import simulate_imu
from systems.imu.spec import BMI270
from tests.interpreted import interpreted_results
from tests.systems.imu.synthetic import synthetic_walk


def imu_results() -> dict[str, np.ndarray]:
    """A 3.5 s walk at 200 Hz (stances, swings), a lost stretch and a saturated sample: the
    sensor's samples and the estimator's outputs, compiled or not."""
    spec = BMI270.with_rate(200.0)
    sw = synthetic_walk(spec, strides=3, seed=2)
    n = 700
    rows = sw.trajectory.port_rows()[:n].copy()
    rows[300:306] = np.nan  # the motion is unknown: lost samples
    samples = simulate_imu(rows, spec, sw.mount, 4)
    samples[420, 1] = spec.accel_range_m_s2 - spec.accel_lsb_m_s2  # a saturated reading
    estimate, status = sw.estimator().run(samples)
    return {"samples": samples, "estimate": estimate, "status": status}


def test_compiled_equals_interpreted(tmp_path: Path) -> None:
    compiled = imu_results()
    # the run went through stances, valid swings, both injected faults and the re-anchored
    # stride after them (invalid: 28 % of the ticks are valid, the first stride's)
    flags = compiled["status"][:, 3].astype(int)
    assert compiled["status"][:, 0].any() and compiled["estimate"][:, 1].mean() > 0.2
    assert np.any(flags & 16) and np.any(flags & 8) and np.any(flags & 32)
    interpreted = interpreted_results(f"{__name__}:imu_results", tmp_path)
    for key, value in compiled.items():
        np.testing.assert_array_equal(value, interpreted[key], err_msg=key)
