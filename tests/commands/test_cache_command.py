"""``fesdiagram cache info|clear`` end to end: a simulation stores its swing fits, ``info``
counts them, ``clear`` deletes them, and ``off`` says so."""

from __future__ import annotations

from pathlib import Path

import pytest

from fesdiagram.cli import main
from systems.plant import swing_calibration, swing_fit_store


def test_simulate_fills_the_cache_and_clear_empties_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    cache = tmp_path / "cache"
    monkeypatch.setenv("FESDIAGRAM_CACHE_DIR", str(cache))
    monkeypatch.setattr(swing_calibration, "_CACHE", {})  # fit here, as a fresh process would
    assert main(["cache", "info"]) == 0
    assert "0 fits, 0.0 kB" in capsys.readouterr().out  # nothing stored yet

    scenario = tmp_path / "walk.yaml"
    # A +5 deg walk: the level fit and the slope fit, two entries.
    scenario.write_text("participant: P03\ncondition: fd\nduration_s: 1\nslope_deg: 5\n")
    assert main(["simulate", str(scenario), "--out", str(tmp_path / "out"), "--quiet",
                 "--no-plot"]) == 0
    capsys.readouterr()
    assert main(["cache", "info"]) == 0
    out = capsys.readouterr().out
    folder = cache / "swing_fits"
    assert f"swing-fit cache: {folder} (from FESDIAGRAM_CACHE_DIR)" in out, out
    size = sum(p.stat().st_size for p in folder.iterdir())
    assert f"2 fits, {size / 1000:.1f} kB" in out, out

    assert main(["cache", "clear"]) == 0
    assert f"deleted 2 fits from {folder}" in capsys.readouterr().out
    assert list(folder.iterdir()) == []
    assert main(["cache", "info"]) == 0
    assert "0 fits" in capsys.readouterr().out


def test_off_is_reported_and_nothing_is_touched(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setenv("FESDIAGRAM_CACHE_DIR", "off")
    monkeypatch.setenv("HOME", str(tmp_path))
    for action in ("info", "clear"):
        assert main(["cache", action]) == 0
        assert "swing-fit cache: off (FESDIAGRAM_CACHE_DIR=off)" in capsys.readouterr().out
    assert swing_fit_store.cache_dir() is None
    assert list(tmp_path.iterdir()) == []  # no folder made in the (test's) home
