"""Test-wide settings: headless matplotlib, a CI hypothesis profile, the shared data folder."""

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


def shared_data_dir() -> Path:
    """``../shared/data`` beside the clone (CI lays a copy there), or $FESDIAGRAM_SHARED_DATA."""
    env = os.environ.get("FESDIAGRAM_SHARED_DATA")
    return Path(env) if env else REPO.parent / "shared" / "data"


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """The shared real-data folder; tests that need it fail loudly if it is missing."""
    path = shared_data_dir()
    assert path.is_dir(), f"shared data folder not found at {path} (set FESDIAGRAM_SHARED_DATA)"
    return path
