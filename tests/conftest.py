"""Test-wide settings: headless matplotlib, a CI hypothesis profile, the real-data folder."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

os.environ.setdefault("MPLBACKEND", "Agg")

settings.register_profile(
    "default", deadline=None, max_examples=100, suppress_health_check=[HealthCheck.too_slow]
)
settings.register_profile(
    "ci", deadline=None, max_examples=60, suppress_health_check=[HealthCheck.too_slow]
)
settings.load_profile("ci" if os.environ.get("CI") else "default")

REPO = Path(__file__).resolve().parents[1]


DATA = REPO / "tests" / "data"


@pytest.fixture(scope="session")
def real_data() -> Path:
    """The real recordings and normative tables the tests read, shipped in ``tests/data``.

    Each folder keeps its PROVENANCE.md (source, licence); ``tests/data/README.md`` indexes them.
    Nothing in the suite reads ``../shared``: a fresh clone carries what its tests need.
    """
    assert DATA.is_dir(), f"test data folder not found at {DATA}"
    return DATA
