"""Running a log's scenario_yaml again gives an identical log (issue 4, item 9)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fesdiagram.logs import load
from fesdiagram.runs.simulate import run_simulation
from fesdiagram.scenario.loading import load_scenario, load_scenario_text


def _arrays(path: Path) -> dict[str, np.ndarray]:
    with np.load(path, allow_pickle=False) as f:
        return {k: f[k] for k in f.files}


def test_rerunning_scenario_yaml_gives_an_identical_log(tmp_path: Path) -> None:
    source = tmp_path / "run.yaml"
    # Occlusions on, so every random stream (noise, dropouts, gates, gait variability) is used.
    source.write_text(
        "participant: P05\ncondition: ol_cl\nduration_s: 6\nseed: 11\n"
        "station: !SimulatedWalker {occlusion_rate_hz: 0.5}\n"
    )
    first = run_simulation(load_scenario(source), tmp_path / "first.npz").log_path
    again = load_scenario_text(load(first).scenario_yaml)
    second = run_simulation(again, tmp_path / "second.npz").log_path
    a, b = _arrays(first), _arrays(second)
    assert set(a) == set(b)
    for key in a:
        # Bit for bit, NaNs in the same places (equal_nan) and the same scenario text.
        assert np.array_equal(a[key], b[key], equal_nan=a[key].dtype.kind == "f"), key
    # The end of the run is the runner's stop: OPERATOR_STOP on the last sample only.
    from systems.gait_codes import Fault

    stops = np.flatnonzero(a["supervisor/fault"] & Fault.OPERATOR_STOP)
    assert stops.tolist() == [len(a["t"]) - 1]
    # The run is not trivially constant: the markers moved and some marker was occluded.
    assert np.nanstd(a["markers"][:, 0]) > 0.01
    assert np.isnan(a["markers"]).any()


def test_another_seed_gives_another_walk(tmp_path: Path) -> None:
    logs = []
    for seed in (1, 2):
        path = tmp_path / f"s{seed}.yaml"
        path.write_text(f"condition: fd\nduration_s: 3\nseed: {seed}\n")
        result = run_simulation(load_scenario(path), tmp_path / f"s{seed}.npz")
        logs.append(_arrays(result.log_path))
    # Different seeds: different marker noise, so the runs differ.
    assert not np.array_equal(logs[0]["markers"], logs[1]["markers"], equal_nan=True)


def test_protocol_pool_gives_logs_bit_identical_to_separate_runs(
    tmp_path: Path, monkeypatch
) -> None:
    """The protocol validates (and fits each participant's swing) in its worker processes and
    hands the fits with the runs to whichever worker runs them; each worker runs several
    recordings in a row, reusing what the build keeps per process (``systems/content_key.py``
    memos, the parsed shoe and participant files). Every log must equal, bit for bit, the same
    recording run alone here with swing fits and all of those made afresh in this process."""
    from fesdiagram.scenario.schema import PROTOCOL_DIR
    from fesdiagram.studies.protocol import run_protocol
    from systems import content_key
    from systems.plant import swing_calibration

    files = [PROTOCOL_DIR / "ol_cl_0.7ms_incline5.yaml", PROTOCOL_DIR / "fd_1.2ms_decline5.yaml"]
    people, scale = ["P02", "P03"], 0.01  # 4 recordings of 0.6-1.8 s
    result = run_protocol(tmp_path / "pool", people, jobs=2, duration_scale=scale,
                          scenarios=files, progress=False)
    assert result.count("done") == 4, [o.error for o in result.failed]
    monkeypatch.setattr(swing_calibration, "_CACHE", {})  # fit again here, not from a cache:
    monkeypatch.setenv("FESDIAGRAM_CACHE_DIR", "off")  # neither the memory nor the disk one
    for person in people:
        (tmp_path / "alone" / person).mkdir(parents=True)
        for file in files:
            # hulls, tables, bases and the parsed shoe and participant files: made again
            content_key.clear_memos()
            alone = run_simulation(
                load_scenario(file, participant=person, duration_scale=scale),
                tmp_path / "alone" / person / f"{file.stem}.npz",
            ).log_path
            a, b = _arrays(tmp_path / "pool" / person / f"{file.stem}.npz"), _arrays(alone)
            assert set(a) == set(b)
            for key in a:
                # bit-identical (assert_array_equal counts NaN equal to NaN)
                np.testing.assert_array_equal(a[key], b[key], err_msg=f"{person} {file} {key}")
