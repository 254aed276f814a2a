"""Shared fixtures: one synthetic protocol (18 scenarios x 2 participants) analysed once."""

from __future__ import annotations

from pathlib import Path

import pytest

from fesdiagram.analysis import AnalysisOptions, AnalysisResult, analyze
from tests.analysis import synthetic


@pytest.fixture(scope="session")
def protocol_dir(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    folder = tmp_path_factory.mktemp("protocol_logs")
    truths = synthetic.write_protocol(folder, seed=11)
    return folder, truths


@pytest.fixture(scope="session")
def protocol_result(protocol_dir: tuple[Path, dict]) -> AnalysisResult:
    folder, _ = protocol_dir
    # few permutations: the tests check the plumbing, test_permutation checks the statistics
    return analyze(folder, AnalysisOptions(n_permutations=200, seed=3))
