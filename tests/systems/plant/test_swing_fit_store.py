"""The on-disk store of swing fits (``systems/plant/swing_fit_store.py``): a stored fit reads
back bit for bit, any changed input or source misses, a torn entry refits, ``off`` writes
nothing, and a simulation with a warm store writes the log of one that fitted."""

from __future__ import annotations

import dataclasses
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from fesdiagram.runs.simulate import run_simulation
from fesdiagram.scenario.loading import load_scenario
from systems.plant import load_participant, swing_calibration, swing_fit_store
from systems.plant.leg_geometry import body_geometry, shoe_points
from systems.plant.swing_calibration import SwingTargets, fit_key, fit_swing
from systems.plant.walker import default_shoes

SPEED, SLOPE = 1.2, 0.0  # the fastest fit (about 0.75 s)


@dataclasses.dataclass(frozen=True)
class Inputs:
    body: object
    shoes: tuple
    targets: SwingTargets

    def fit(self, speed: float = SPEED) -> swing_calibration.SwingFit:
        return fit_swing(self.body, self.shoes, speed, SLOPE, self.targets)  # type: ignore[arg-type]

    def key(self, speed: float = SPEED) -> tuple:
        return fit_key(self.body, self.shoes, speed, SLOPE, self.targets)  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def inputs() -> Inputs:
    person = load_participant("P01")
    shoes = default_shoes(person)
    points = (shoe_points(shoes[0]), shoe_points(shoes[1]))
    targets = SwingTargets(person.target_mtc_m, person.swing.target_mx1_m, person.swing.max_mx2_m)
    return Inputs(body_geometry(person.height_m, shoes[1]), points, targets)


@pytest.fixture
def store(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """An empty store of this test, and an empty memory cache (so the store is looked at)."""
    monkeypatch.setenv(swing_fit_store.ENV_DIR, str(tmp_path / "cache"))
    monkeypatch.setattr(swing_calibration, "_CACHE", {})
    return tmp_path / "cache" / swing_fit_store.SUBDIR


@pytest.fixture(scope="module")
def fitted(inputs: Inputs, tmp_path_factory: pytest.TempPathFactory) -> swing_calibration.SwingFit:
    """One fit made afresh (the store off, the memory cache bypassed), shared by the tests."""
    mp = pytest.MonkeyPatch()
    mp.setenv(swing_fit_store.ENV_DIR, swing_fit_store.OFF)
    mp.setattr(swing_calibration, "_CACHE", {})
    try:
        return inputs.fit()
    finally:
        mp.undo()


def _count_fits(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    """Count ``least_squares`` calls (one per fit made) and still fit."""
    calls = [0]
    real = swing_calibration.least_squares

    def counting(*args, **kwargs):
        calls[0] += 1
        return real(*args, **kwargs)

    monkeypatch.setattr(swing_calibration, "least_squares", counting)
    return calls


def _forbid_fits(monkeypatch: pytest.MonkeyPatch) -> None:
    def refuse(*args, **kwargs):
        raise AssertionError("least_squares called: the fit was not read from the store")

    monkeypatch.setattr(swing_calibration, "least_squares", refuse)


def _assert_same_fit(a: swing_calibration.SwingFit, b: swing_calibration.SwingFit) -> None:
    for field in dataclasses.fields(a):
        x, y = getattr(a, field.name), getattr(b, field.name)
        if field.name == "adjust":
            assert x.dtype == y.dtype == np.float64 and x.shape == y.shape
            assert np.array_equal(x, y), field.name
        else:
            # A valid fit has all its features (MX1, MTC, MX2 exist): == is bit-exact here.
            assert type(x) is type(y) is float and math.isfinite(x), field.name
            assert x == y and x.hex() == y.hex(), field.name


def test_a_stored_fit_reads_back_bit_for_bit(
    inputs: Inputs, fitted, store: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    calls = _count_fits(monkeypatch)
    made = inputs.fit()
    assert calls[0] == 1  # an empty store: fitted once, then stored
    _assert_same_fit(made, fitted)  # deterministic: the same inputs give the same fit
    assert [p.suffix for p in store.iterdir()] == [".npz"]  # one entry, no temporary file left
    monkeypatch.setattr(swing_calibration, "_CACHE", {})  # a new process: only the disk knows
    _forbid_fits(monkeypatch)
    _assert_same_fit(inputs.fit(), fitted)


def test_a_changed_input_or_source_misses(
    inputs: Inputs, fitted, store: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    values = {f.name: getattr(fitted, f.name) for f in dataclasses.fields(fitted)}
    fields = swing_calibration._FIT_FIELDS
    assert swing_fit_store.store(inputs.key(), values) is not None
    assert swing_fit_store.load(inputs.key(), fields) is not None
    # Another speed (by one ulp), another target: another entry.
    assert swing_fit_store.load(inputs.key(math.nextafter(SPEED, 2.0)), fields) is None
    other = SwingTargets(inputs.targets.mtc_m + 0.001, inputs.targets.mx1_m,
                         inputs.targets.max_mx2_m)
    key = fit_key(inputs.body, inputs.shoes, SPEED, SLOPE, other)  # type: ignore[arg-type]
    assert swing_fit_store.load(key, fields) is None
    # The same inputs, one digit changed in the reference tables' source: a miss.
    copy = tmp_path / "systems"
    for _, path in swing_fit_store.source_modules():
        target = copy / path.relative_to(swing_fit_store._PACKAGE_DIR)
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(path, target)
    tables = copy / "plant" / "reference_data.py"
    text = tables.read_text()
    assert "24.61, 24.45" in text
    try:
        with monkeypatch.context() as m:
            m.setattr(swing_fit_store, "_PACKAGE_DIR", copy)
            swing_fit_store.source_modules.cache_clear()
            swing_fit_store.environment_digest.cache_clear()
            tables.write_text(text.replace("24.61, 24.45", "24.61, 24.46", 1))
            assert swing_fit_store.load(inputs.key(), fields) is None
            tables.write_text(text)
            swing_fit_store.environment_digest.cache_clear()
            assert swing_fit_store.load(inputs.key(), fields) is not None  # same text: a hit
    finally:
        swing_fit_store.source_modules.cache_clear()
        swing_fit_store.environment_digest.cache_clear()


def test_the_key_covers_every_module_the_fit_runs() -> None:
    names = {name for name, _ in swing_fit_store.source_modules()}
    # fit_swing calls the reference gait (and its tables), the leg geometry, the clearance
    # features and this store: a change in any of them must not serve an old fit.
    assert {
        "systems.plant.swing_calibration",
        "systems.plant.reference_gait",
        "systems.plant.reference_data",
        "systems.plant.leg_geometry",
        "systems.clearance_profile",
        "systems.plant.swing_fit_store",
    } <= names
    assert "systems.plant.walker" not in names  # the walker calls the fit, not the reverse


def test_a_torn_or_foreign_entry_is_a_miss_and_is_refitted(
    inputs: Inputs, fitted, store: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    values = {f.name: getattr(fitted, f.name) for f in dataclasses.fields(fitted)}
    entry = swing_fit_store.store(inputs.key(), values)
    assert entry is not None
    whole = entry.read_bytes()
    entry.write_bytes(whole[: len(whole) // 2])  # torn, as a writer killed mid-file would
    calls = _count_fits(monkeypatch)
    _assert_same_fit(inputs.fit(), fitted)
    assert calls[0] == 1  # refitted ...
    assert entry.read_bytes() == whole  # ... and the entry rewritten, whole
    # An entry copied under another key's name (its stored key differs) is a miss too.
    other = store / swing_fit_store.entry_name(inputs.key(2.0))  # type: ignore[operator]
    shutil.copyfile(entry, other)
    assert swing_fit_store.load(inputs.key(2.0), swing_calibration._FIT_FIELDS) is None


def test_off_writes_nothing_and_fits(
    inputs: Inputs, fitted, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv(swing_fit_store.ENV_DIR, "OFF")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    monkeypatch.setattr(swing_calibration, "_CACHE", {})
    assert swing_fit_store.cache_dir() is None
    calls = _count_fits(monkeypatch)
    _assert_same_fit(inputs.fit(), fitted)
    assert calls[0] == 1  # fitted, as without a store
    assert list(tmp_path.iterdir()) == []  # no folder made anywhere: not home, not XDG


def test_the_location_follows_the_environment(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delenv(swing_fit_store.ENV_DIR)
    monkeypatch.setenv("HOME", str(tmp_path))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert swing_fit_store.cache_dir() == tmp_path / "xdg" / "fesdiagram" / "swing_fits"
    monkeypatch.setenv("XDG_CACHE_HOME", "relative/xdg")  # not absolute: ignored (XDG spec)
    assert swing_fit_store.cache_dir() == tmp_path / ".cache" / "fesdiagram" / "swing_fits"
    monkeypatch.setenv(swing_fit_store.ENV_DIR, str(tmp_path / "mine"))
    assert swing_fit_store.cache_dir() == tmp_path / "mine" / "swing_fits"


def test_an_unwritable_location_fits_and_notes_it_once(
    inputs: Inputs, fitted, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys
) -> None:
    blocker = tmp_path / "a file"
    blocker.write_text("not a folder")  # even root cannot make a folder inside a file
    monkeypatch.setenv(swing_fit_store.ENV_DIR, str(blocker))
    monkeypatch.setattr(swing_fit_store, "_noted", False)
    monkeypatch.setattr(swing_calibration, "_CACHE", {})
    _assert_same_fit(inputs.fit(), fitted)
    values = {f.name: getattr(fitted, f.name) for f in dataclasses.fields(fitted)}
    assert swing_fit_store.store(inputs.key(), values) is None
    err = capsys.readouterr().err
    assert err.count("swing-fit cache skipped") == 1 and str(blocker) in err, err


def _arrays(path: Path) -> dict[str, np.ndarray]:
    with np.load(path, allow_pickle=False) as f:
        return {k: f[k] for k in f.files}


def test_a_warm_store_gives_the_log_of_a_run_that_fitted(
    store: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    scenario = tmp_path / "run.yaml"
    scenario.write_text("participant: P02\ncondition: ol_cl\nduration_s: 2\nseed: 3\n")
    calls = _count_fits(monkeypatch)
    cold = run_simulation(load_scenario(scenario), tmp_path / "cold.npz").log_path
    assert calls[0] >= 1 and len(list(store.glob("*.npz"))) == calls[0]  # each fit stored
    monkeypatch.setattr(swing_calibration, "_CACHE", {})  # as a new process would start
    _forbid_fits(monkeypatch)
    warm = run_simulation(load_scenario(scenario), tmp_path / "warm.npz").log_path
    a, b = _arrays(cold), _arrays(warm)
    assert set(a) == set(b)
    for key in a:
        # Bit for bit (assert_array_equal counts NaN equal to NaN), the scenario text too.
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)
