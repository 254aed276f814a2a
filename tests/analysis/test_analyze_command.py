"""`fesdiagram analyze` end to end on a synthetic protocol (18 scenarios x 2 participants)."""

from __future__ import annotations

import struct
from pathlib import Path

import pytest

from fesdiagram.cli import main
from fesdiagram.logs import save

EXPECTED_FIGURES = ("clearance", "clearance_true", "ankle", "knee", "hip", "mtc", "ta_profiles",
                    "charge")


def _png_size(path: Path) -> tuple[int, int]:
    head = path.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n", f"{path} is not a PNG"
    return struct.unpack(">II", head[16:24])


@pytest.fixture(scope="module")
def report(protocol_dir, tmp_path_factory) -> tuple[Path, int, str]:
    folder, _ = protocol_dir
    out = tmp_path_factory.mktemp("report")
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = main(["analyze", str(folder), "--out", str(out), "--permutations", "200"])
    return out, code, buf.getvalue()


def test_exit_code_and_message(report) -> None:
    out, code, text = report
    assert code == 0
    assert "analysed 36 logs" in text and str(out / "index.html") in text


def test_every_figure_as_png_and_svg(report) -> None:
    out, _, _ = report
    for name in EXPECTED_FIGURES:
        png, svg = out / "figures" / f"{name}.png", out / "figures" / f"{name}.svg"
        # 13 x 8 in at 120 dpi, as figures.FIGSIZE and DPI say
        assert _png_size(png) == (1560, 960), name
        assert png.stat().st_size > 20_000, name  # a blank 1560x960 PNG is ~10 kB
        text = svg.read_text()
        assert text.lstrip().startswith("<?xml") and "<svg" in text
        # the SVG carries the panels' axis labels as text
        assert "Gait cycle" in text or "MTC" in text or "Time since start" in text, name


def test_tables_and_summary(report) -> None:
    out, _, _ = report
    for name in ("variability.md", "variability.csv", "conditions.csv", "cycles.csv",
                 "charge.csv", "charge_reduction.csv", "significance.csv", "dropped.csv"):
        assert (out / name).stat().st_size > 100, name
    var_csv = (out / "variability.csv").read_text().splitlines()
    # header + 6 scenarios x 7 groups (4 conditions + 3 catch groups)
    assert len(var_csv) == 1 + 6 * 7
    summary = (out / "summary.md").read_text()
    for needle in ("reduction of CL against OL", "Minimum toe clearance", "OFF vs FD",
                   "family-wise", "Estimator check"):
        assert needle in summary, needle


def test_index_html_opens_from_disk(report) -> None:
    out, _, _ = report
    html = (out / "index.html").read_text()
    assert html.startswith("<!DOCTYPE html>")
    # every figure is shown, by a relative path that exists
    for name in EXPECTED_FIGURES:
        assert f'src="figures/{name}.png"' in html
        assert f'href="figures/{name}.svg"' in html
    # nothing needs a server or the network
    assert "http://" not in html and "https://" not in html and "<script" not in html


def test_bad_inputs_exit_with_code_2(tmp_path: Path, capsys) -> None:
    assert main(["analyze", str(tmp_path / "absent"), "--out", str(tmp_path / "r")]) == 2
    assert "no such folder" in capsys.readouterr().err
    save(tmp_path / "logs" / "bad.npz", {"t": [0.0, 0.01]}, scenario_yaml="speed_m_s: 1\n",
         participant_yaml="")
    assert main(["analyze", str(tmp_path / "logs"), "--out", str(tmp_path / "r")]) == 2
    assert "bad.npz" in capsys.readouterr().err  # names the log with the missing condition


def test_hardware_like_logs_without_truth_or_angles(tmp_path: Path) -> None:
    from fesdiagram.analysis import AnalysisOptions, analyze, write_report
    from tests.analysis import synthetic

    folder = tmp_path / "hw"
    for i, (cond, p) in enumerate([("off", "p01"), ("fd", "p01"), ("ol_cl", "p01"),
                                   ("ol_cl", "p02")]):
        arrays, truth = synthetic.make_log(cond, 1.2, 0.0, p, duration_s=20.0, seed=i)
        for key in list(arrays):  # a hardware log: no ground truth, no joint angles
            if key.startswith("true/") or key.endswith(("_true_m", "_deg")):
                del arrays[key]
        synthetic.write_log(folder, arrays, truth, i)
    result = analyze(folder, AnalysisOptions(n_permutations=100))
    assert not result.has_true_clearance
    files = write_report(result, tmp_path / "report", formats=("png",))
    # figures that need simulation truth or joint angles are left out, the rest are written
    assert set(files.figures) == {"clearance", "mtc", "ta_profiles", "charge"}
    summary = files.summary.read_text()
    assert "Estimator check" not in summary  # no truth: no estimator error to show
    assert "reduction of CL against OL" in summary
