"""``fesdiagram sweep``: the sweep file's checks, planning, the pool and Ray giving the same
results.csv, resuming, kept (compressed) logs read by every command, and the CLI end to end."""

from __future__ import annotations

import csv
import importlib.util
from pathlib import Path

import pytest

from fesdiagram.cli import main
from fesdiagram.errors import UserInputError
from fesdiagram.logs import is_complete, load
from fesdiagram.scenario.schema import SCENARIOS_DIR
from fesdiagram.studies.sweep import load_sweep, plan_sweep
from fesdiagram.studies.sweep_run import run_points

SWEEP_2X2 = """
name: two_by_two
scenario: protocol/ol_cl_1.2ms_level.yaml
participants: [P01, P02]
set: {duration_s: 5.0, delivery_probability: 1.0}
grid:
  controllers.right.ta: [assist_as_needed, ilc]
"""


def _write(tmp_path: Path, text: str, name: str = "sweep.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _rows(path: Path) -> list[dict[str, str]]:
    with open(path) as f:
        return list(csv.DictReader(f))


def test_grid_plan_is_every_combination_times_the_cohort(tmp_path: Path) -> None:
    spec = load_sweep(_write(tmp_path, SWEEP_2X2 + "  speed_m_s: [0.7, 1.2]\n"))
    points = plan_sweep(spec, duration_scale=2.0)
    # 2 controllers x 2 speeds x 2 participants.
    assert len(points) == 8
    assert [p.participant for p in points[:2]] == ["P01", "P02"]
    assert points[0].params == {"controllers.right.ta": "assist_as_needed", "speed_m_s": 0.7}
    assert points[-1].controller == "ilc"
    # The point's scenario carries the change, the fixed fields and the duration scale.
    assert "speed_m_s: 1.2" in points[-1].scenario_yaml
    assert "duration_s: 10.0" in points[0].scenario_yaml
    assert len({p.run_id for p in points}) == 8


def test_random_sample_is_seeded_and_within_its_range(tmp_path: Path) -> None:
    text = """
participants: [P01]
random:
  samples: 5
  seed: 7
  fields:
    assist_as_needed.kp_us_per_mm: {uniform: [10, 40]}
    participant.ta_right.max_torque_nm: {log_uniform: [8, 20]}
"""
    first = plan_sweep(load_sweep(_write(tmp_path, text)))
    again = plan_sweep(load_sweep(_write(tmp_path, text)))
    assert [p.params for p in first] == [p.params for p in again]  # same seed, same sample
    kp = [p.params["assist_as_needed.kp_us_per_mm"] for p in first]
    assert all(10 <= k <= 40 for k in kp) and len(set(kp)) == 5
    torque = first[0].params["participant.ta_right.max_torque_nm"]
    # A participant field reaches the run's participant.
    assert f"max_torque_nm: {torque!r}" in first[0].scenario_yaml


@pytest.mark.parametrize(
    ("extra", "match"),
    [
        ("  speed_m_s: [0.7, 2.0]\n",
         r"field 'speed_m_s': got 2.0, allowed \[0.4, 1.6\]"),
        ("  assist_as_needed.kp_gain: [1]\n",
         r"field 'grid.assist_as_needed.kp_gain': unknown field 'kp_gain', allowed here: "
         r"c_min_mm"),
        ("  slope_deg: [fast]\n", r"field 'grid.slope_deg': got 'fast', must be a number"),
        ("  controllers.left.ta: [pid]\n", r"field 'controllers.left.ta': got 'pid', allowed "
         r"one of none, trapezoid, assist_as_needed, ilc"),
        ("  ilc.num_bins: [1]\n", r"field 'ilc.num_bins': got 1, must be an integer in \[2, 200\]"),
        ("  speed_m_s: []\n", r"field 'grid.speed_m_s': got \[\], must be a non-empty list"),
    ],
)
def test_bad_values_name_file_field_value_and_range(tmp_path: Path, extra: str,
                                                    match: str) -> None:
    path = _write(tmp_path, SWEEP_2X2 + extra)
    with pytest.raises(UserInputError, match=match) as info:
        plan_sweep(load_sweep(path))
    assert str(path) in str(info.value)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("grid: {seed: [1]}\nparticipants: [P99]\n", r"field 'participants': got 'P99'"),
        ("grid: {seed: [1]}\nleg: middle\n", r"field 'leg': got 'middle', allowed left, right"),
        ("participants: [P01]\n", "nothing to sweep"),
        ("grid: {seed: [1]}\nscenario: nope.yaml\n", r"field 'scenario': got 'nope.yaml'"),
        ("grids: {seed: [1]}\n", r"field 'grids': unknown key"),
        ("random: {samples: 0, fields: {seed: {integers: [0, 9]}}}\n",
         r"field 'random.samples': got 0"),
        ("random: {samples: 2, fields: {seed: {normal: [0, 1]}}}\n",
         r"field 'random.fields.seed': got \{'normal'"),
        ("grid: {participant: [P01]}\n", r"field 'participant': the cohort is the "
         r"'participants' key"),
    ],
)
def test_bad_sweep_files_are_explained(tmp_path: Path, text: str, match: str) -> None:
    with pytest.raises(UserInputError, match=match):
        plan_sweep(load_sweep(_write(tmp_path, text)))


def test_bad_sweep_file_exits_2(tmp_path: Path, capsys) -> None:
    path = _write(tmp_path, SWEEP_2X2 + "  speed_m_s: [9]\n")
    assert main(["sweep", str(path), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert str(path) in err and "speed_m_s" in err and "[0.4, 1.6]" in err
    assert not (tmp_path / "out").exists()  # nothing ran


def test_cli_sweep_end_to_end_resumes_and_keeps_compressed_logs(tmp_path: Path,
                                                                  capsys) -> None:
    path = _write(tmp_path, SWEEP_2X2)
    out = tmp_path / "out"
    args = ["sweep", str(path), "--out", str(out), "--jobs", "2", "--quiet", "--keep-logs"]
    assert main(args) == 0
    rows = _rows(out / "results.csv")
    # 2 controllers x 2 participants, one row each, in plan order.
    assert [(r["participant"], r["controller"]) for r in rows] == [
        ("P01", "assist_as_needed"), ("P02", "assist_as_needed"), ("P01", "ilc"), ("P02", "ilc")]
    for r in rows:
        assert r["status"] == "done" and r["duration_s"] == "5.0"
        assert float(r["ta_charge_mc"]) > 0.0  # every cycle stimulated: the right TA got charge
        assert 0.9 < float(r["ta_fitness_end"]) <= 1.0  # 5 s: barely fatigued
    assert (out / "summary.md").read_text().count("| assist_as_needed |") == 1
    for figure in ("tradeoff.png", "effects.png", "timeline.png"):
        assert (out / figure).stat().st_size > 10_000
    # Kept logs are compressed (zip deflate) and read by logs.load and by the other commands.
    logs = sorted((out / "logs").glob("*.npz"))
    assert len(logs) == 4 and all(is_complete(p) for p in logs)
    import zipfile

    with zipfile.ZipFile(logs[0]) as z:
        assert {i.compress_type for i in z.infolist()} == {zipfile.ZIP_DEFLATED}
    assert load(logs[0]).num_samples == 501  # 5 s at 10 ms, both ends
    assert main(["plot", str(logs[0]), "--out", str(tmp_path / "p.png")]) == 0
    assert main(["analyze", str(out / "logs"), "--out", str(tmp_path / "analysis"),
                 "--permutations", "100"]) == 0
    capsys.readouterr()
    # Resume: remove one run's result; only that one runs again, the table is the same.
    before = (out / "results.csv").read_text()
    next(iter(sorted((out / "runs").glob("*.json")))).unlink()
    assert main(args) == 0
    assert "1 run, 3 skipped" in capsys.readouterr().out
    assert (out / "results.csv").read_text() == before


def test_a_failed_run_is_reported_and_the_others_kept(tmp_path: Path) -> None:
    from dataclasses import replace

    points = plan_sweep(load_sweep(_write(tmp_path, SWEEP_2X2)))
    broken = replace(points[1], scenario_yaml="not: [a, scenario")
    result = run_points([points[0], broken], tmp_path / "out", jobs=1, progress=False)
    assert [r.status for r in result.results] == ["done", "failed"]
    assert "sweep run" in result.results[1].error


@pytest.mark.skipif(importlib.util.find_spec("ray") is None,
                    reason="ray is not installed (the optional extra: "
                           "pip install 'fesdiagram[cluster]')")
def test_pool_and_local_ray_give_identical_results(tmp_path: Path) -> None:
    from fesdiagram.studies.sweep_report import results_table

    spec = load_sweep(_write(tmp_path, SWEEP_2X2))
    points = plan_sweep(spec)
    pool = run_points(points, tmp_path / "pool", jobs=2, progress=False)
    ray = run_points(points, tmp_path / "ray", jobs=2, ray_address="local", progress=False)
    assert [r.status for r in ray.results] == ["done"] * 4
    pool_rows, ray_rows = results_table(spec, pool.results), results_table(spec, ray.results)
    assert len(pool_rows.splitlines()) == 5  # header + 2 x 2 runs
    assert ray_rows == pool_rows


def test_shipped_studies_plan() -> None:
    # Each shipped study is runnable as is: it parses and every point validates.
    sizes = {}
    for path in sorted((SCENARIOS_DIR / "sweeps").glob("*.yaml")):
        sizes[path.stem] = len(plan_sweep(load_sweep(path)))
    # 3 x 2 x 2 gains x 6; 3 controllers x 2 speeds x 3 slopes x 6; 3 controllers x 6.
    assert sizes == {"cl_gains": 72, "controllers": 108, "fatigue_30min": 18}
