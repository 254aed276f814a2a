"""The command line end to end, in a temporary folder: simulate, protocol, plot, export, diagram."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import ezc3d
import numpy as np
import pytest

from fesdiagram.cli import main
from fesdiagram.logs import is_complete, load
from fesdiagram.scenario.schema import PROTOCOL_DIR


@pytest.fixture(scope="module")
def default_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """`fesdiagram simulate` with no scenario, run in an empty folder (the README's main job)."""
    folder = tmp_path_factory.mktemp("default")
    import os

    cwd = os.getcwd()
    os.chdir(folder)
    try:
        assert main(["simulate", "--quiet"]) == 0
    finally:
        os.chdir(cwd)
    return folder


def test_simulate_default_writes_log_and_plot(default_run: Path, capsys) -> None:
    out = default_run / "fesdiagram-out"
    log_path = out / "default.npz"
    # The built-in default goes to ./fesdiagram-out/<name>.npz and .png.
    assert is_complete(log_path)
    assert (out / "default.png").stat().st_size > 10_000
    log = load(log_path)
    # 60 s at 10 ms, both ends included.
    assert log.num_samples == 6001
    assert "condition: ol_cl" in log.scenario_yaml


def test_simulate_a_file_with_participant(tmp_path: Path, capsys) -> None:
    scenario = PROTOCOL_DIR / "fd_0.7ms_incline5.yaml"
    code = main(["simulate", str(scenario), "--out", str(tmp_path), "--participant", "P03",
                 "--duration-scale", "0.05", "--quiet", "--no-plot"])
    assert code == 0
    printed = capsys.readouterr().out
    log_path = tmp_path / "P03_fd_0.7ms_incline5.npz"
    # The command prints where the log is.
    assert str(log_path) in printed
    log = load(log_path)
    assert "participant: P03" in log.scenario_yaml
    # 180 s x 0.05 = 9 s.
    assert log.t[-1] == pytest.approx(9.0)


def test_protocol_two_participants_resumes(tmp_path: Path, capsys) -> None:
    args = ["protocol", "--participants", "P01", "P02", "--duration-scale", "0.05",
            "--jobs", "2", "--out", str(tmp_path), "--quiet"]
    assert main(args) == 0
    logs = sorted(tmp_path.glob("*/*.npz"))
    # 2 participants x 18 recordings, in <out>/<participant>/<scenario>.npz.
    assert len(logs) == 36
    assert all(is_complete(p) for p in logs)
    assert {p.parent.name for p in logs} == {"P01", "P02"}
    capsys.readouterr()
    # Remove one log: a second call reruns only that one.
    (tmp_path / "P02" / "off_1.2ms_level.npz").unlink()
    assert main(args) == 0
    summary = capsys.readouterr().out
    assert "1 run, 35 skipped" in summary
    assert is_complete(tmp_path / "P02" / "off_1.2ms_level.npz")


def test_protocol_batch_gives_the_logs_of_batch_1(tmp_path: Path, capsys) -> None:
    # --batch 1 runs each recording alone (the unbatched protocol); --batch 4 simulates the
    # 6 recordings of each condition in 2 diagrams of 3: every log must be identical
    common = ["protocol", "--participants", "P01", "--duration-scale", "0.01", "--jobs", "2",
              "--quiet"]
    assert main([*common, "--batch", "1", "--out", str(tmp_path / "alone")]) == 0
    assert main([*common, "--batch", "4", "--out", str(tmp_path / "batched")]) == 0
    assert "18 run, 0 skipped" in capsys.readouterr().out
    names = sorted(p.name for p in (tmp_path / "alone" / "P01").glob("*.npz"))
    assert len(names) == 18
    for name in names:
        a, b = (np.load(tmp_path / kind / "P01" / name) for kind in ("alone", "batched"))
        assert set(a.files) == set(b.files)
        for key in a.files:
            if key != "software_versions":
                np.testing.assert_array_equal(a[key], b[key], err_msg=f"{name} {key}")
    assert main([*common, "--batch", "0", "--out", str(tmp_path / "none")]) == 2
    assert "--batch: got 0" in capsys.readouterr().err


def test_protocol_reports_a_failed_run_and_keeps_the_others(tmp_path: Path) -> None:
    from fesdiagram.studies.protocol import RunSpec, run_one

    good = RunSpec("P01", PROTOCOL_DIR / "off_0.7ms_level.yaml", tmp_path / "good.npz", 0.02)
    bad = RunSpec("P01", tmp_path / "missing.yaml", tmp_path / "bad.npz", 0.02)
    # A failing run returns its error instead of raising, so the pool keeps going.
    outcome = run_one(bad)
    assert outcome.status == "failed" and "missing.yaml" in outcome.error
    assert run_one(good).status == "done"
    assert is_complete(tmp_path / "good.npz")


def test_plot_and_export(default_run: Path, tmp_path: Path) -> None:
    log_path = default_run / "fesdiagram-out" / "default.npz"
    png = tmp_path / "figure.png"
    assert main(["plot", str(log_path), "--out", str(png)]) == 0
    assert png.stat().st_size > 10_000
    c3d_path = tmp_path / "session.c3d"
    assert main(["export", str(log_path), "--c3d", str(c3d_path)]) == 0
    c3d = ezc3d.c3d(str(c3d_path))
    log = load(log_path)
    # Markers as points with the layout's labels, at the log's 100 Hz.
    assert c3d["parameters"]["POINT"]["LABELS"]["value"] == list(log.marker_labels)
    assert c3d["parameters"]["POINT"]["RATE"]["value"][0] == pytest.approx(100.0)
    assert c3d["data"]["points"].shape[2] == log.num_samples
    # One C3D event per detected heel strike and toe-off of each leg.
    n_events = sum(int(log[f"{leg}/{k}"].sum()) for leg in ("left", "right")
                   for k in ("heel_strike", "toe_off"))
    assert c3d["parameters"]["EVENT"]["USED"]["value"][0] == n_events
    assert set(c3d["parameters"]["EVENT"]["LABELS"]["value"]) == {"Foot Strike", "Foot Off"}


def test_diagram_svg_and_dot(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    svg = tmp_path / "d.svg"
    assert main(["diagram", "--out", str(svg)]) == 0
    err = capsys.readouterr().err
    if shutil.which("dot") is not None:
        # Rendered by Graphviz; names of the blocks appear in it.
        text = svg.read_text()
        assert "<svg" in text and "supervisor" in text and "gate_left" in text
    else:
        # Without Graphviz the command still succeeds: it writes the .dot beside the asked
        # .svg and says how to render it (a missing system package is not a failure).
        fallback = svg.with_suffix(".dot")
        assert not svg.exists()
        assert fallback.read_text().startswith("digraph")
        assert "supervisor" in fallback.read_text()
        assert f"dot -Tsvg {fallback} -o {svg}" in err and "apt-get install graphviz" in err
    dot = tmp_path / "d.dot"
    assert main(["diagram", str(PROTOCOL_DIR / "off_0.7ms_level.yaml"), "--out", str(dot)]) == 0
    assert dot.read_text().startswith("digraph")


def test_diagram_without_graphviz_writes_dot_and_hint(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    # The fallback path runs on every machine, Graphviz or not: hide 'dot' from the command.
    import fesdiagram.commands.diagram as diagram_command

    monkeypatch.setattr(diagram_command.shutil, "which", lambda _name: None)
    svg = tmp_path / "d.svg"
    assert main(["diagram", "--out", str(svg)]) == 0
    fallback = svg.with_suffix(".dot")
    assert not svg.exists() and fallback.read_text().startswith("digraph")
    assert "apt-get install graphviz" in capsys.readouterr().err


def test_bad_scenario_exit_code_2_without_traceback(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("condition: ol_cl\nspeed_m_s: 2.5\n")
    proc = subprocess.run(
        [sys.executable, "-m", "fesdiagram.cli", "simulate", str(bad), "--out", str(tmp_path)],
        capture_output=True, text=True, timeout=120,
    )
    # Exit code 2 (a user error), one message naming file, field, value and allowed range.
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    for part in (str(bad), "'speed_m_s'", "2.5", "[0.4, 1.6]"):
        assert part in proc.stderr, proc.stderr
    # Nothing ran, nothing was written.
    assert not list(tmp_path.glob("*.npz"))


def test_simulate_output_values_are_sane(default_run: Path) -> None:
    log = load(default_run / "fesdiagram-out" / "default.npz")
    right = log.leg("right")
    valid = right.clearance_valid.astype(bool)
    # The estimator tracks the simulated truth (same shoe, same plane) to within a few mm.
    err = np.abs(right.clearance_m[valid] - right.clearance_true_m[valid])
    assert np.median(err) < 0.003
