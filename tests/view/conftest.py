"""A short simulated log on a 5 degree incline, shared by the view tests."""

from __future__ import annotations

from pathlib import Path

import pytest

from fesdiagram.scenario.schema import PROTOCOL_DIR

INCLINE = PROTOCOL_DIR / "fd_0.7ms_incline5.yaml"
"""A protocol scenario at 5 degrees uphill, 0.7 m/s, both TA channels closed loop."""


@pytest.fixture(scope="session")
def sloped_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``fd_0.7ms_incline5`` cut to 180 s x 0.02 = 3.6 s (about 3 strides)."""
    from fesdiagram.runs.simulate import run_simulation
    from fesdiagram.scenario.loading import load_scenario

    scenario = load_scenario(INCLINE, duration_scale=0.02)
    out = tmp_path_factory.mktemp("view") / "incline.npz"
    return run_simulation(scenario, out).log_path
