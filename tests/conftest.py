"""Test-wide settings: headless matplotlib, a CI hypothesis profile, the real-data folder, a
session swing-fit cache."""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

os.environ.setdefault("MPLBACKEND", "Agg")

_SESSION_CACHE = Path(tempfile.mkdtemp(prefix="fesdiagram-test-cache-"))
# The suite never writes to the user's own cache (~/.cache/fesdiagram): the swing fits it makes
# go to a folder of this session, deleted at its end. Set here, at conftest import, so it is
# there before any test module is imported; the protocol's worker processes inherit it.
os.environ["FESDIAGRAM_CACHE_DIR"] = str(_SESSION_CACHE)


def pytest_unconfigure(config: pytest.Config) -> None:
    """Delete the session's swing-fit cache."""
    shutil.rmtree(_SESSION_CACHE, ignore_errors=True)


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
