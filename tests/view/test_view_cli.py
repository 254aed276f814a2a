"""``fesdiagram view`` and ``fesdiagram simulate --meshcat`` end to end; the page in Chromium."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from fesdiagram.cli import main
from fesdiagram.logs import load
from tests.view.meshcat_page import page_commands


@pytest.fixture(scope="module")
def walk_html(sloped_log: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("page") / "walk.html"
    assert main(["view", str(sloped_log), "--out", str(out), "--fps", "10"]) == 0
    return out


def test_view_writes_one_self_contained_page(walk_html: Path, capsys) -> None:
    html = walk_html.read_text(encoding="utf-8")
    # Self-contained: every script is inline (none fetched from http(s)), and the scene and
    # its animation are in the page (base64 data, not a server to connect to).
    # (The inlined three.js names https pages in strings, e.g. its VR button's link: text.)
    assert not re.search(r"<script[^>]*\bsrc=", html)
    assert not re.search(r"""<(link|img|iframe)[^>]*(src|href)=["']https?://""", html)
    assert not re.search(r"""fetch\(\s*["']https?://""", html)
    commands = page_commands(html)
    kinds = {c["type"] for c in commands}
    assert {"set_object", "set_transform", "set_animation"} <= kinds
    # 2.2 MB of viewer plus 37 frames: well under 4 MB.
    assert 2.0e6 < walk_html.stat().st_size < 4.0e6


def test_view_default_out_and_window(sloped_log: Path, tmp_path: Path, capsys) -> None:
    log = tmp_path / "run.npz"
    shutil.copy(sloped_log, log)
    assert main(["view", str(log), "--start", "1", "--end", "2", "--fps", "5"]) == 0
    out = capsys.readouterr().out
    # The page is named after the log; 1-2 s at 5 fps: 6 frames (1.0, 1.2, ..., 2.0 s).
    assert (tmp_path / "run.html").is_file()
    assert "6 frames at 5 fps, 1-2 s" in out


def test_view_errors_name_the_file(tmp_path: Path, sloped_log: Path, capsys) -> None:
    missing = tmp_path / "nope.npz"
    assert main(["view", str(missing)]) == 2
    assert f"{missing}: no such log file" in capsys.readouterr().err
    garbage = tmp_path / "garbage.npz"
    garbage.write_text("not a log")
    assert main(["view", str(garbage)]) == 2
    assert f"{garbage}: not a readable fesdiagram log" in capsys.readouterr().err
    arrays = dict(np.load(sloped_log, allow_pickle=False))
    del arrays["markers"]
    no_markers = tmp_path / "no_markers.npz"
    np.savez(no_markers, **arrays)
    assert main(["view", str(no_markers)]) == 2
    err = capsys.readouterr().err
    assert f"{no_markers}: log has no key 'markers'" in err
    assert not (tmp_path / "no_markers.html").exists()
    assert main(["view", str(sloped_log), "--fps", "0"]) == 2
    assert "--fps: got 0, must be in (0, 100]" in capsys.readouterr().err
    assert main(["view", str(sloped_log), "--start", "9"]) == 2
    assert "--start: got 9 s, must be in [0, 3.6) s" in capsys.readouterr().err


def _chromium() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser")


CHROMIUM_FLAGS = [
    "--headless", "--no-sandbox", "--enable-unsafe-swiftshader", "--use-angle=swiftshader",
    "--virtual-time-budget=8000",
]


@pytest.mark.skipif(_chromium() is None, reason="no chromium on PATH (Debian: apt install "
                    "chromium) to open the page headless")
def test_the_page_loads_in_headless_chromium(walk_html: Path, tmp_path: Path) -> None:
    import matplotlib.image

    from fesdiagram.view.scene import LEG_COLOURS

    browser = _chromium()
    dom = subprocess.run(
        [browser, *CHROMIUM_FLAGS, "--dump-dom", walk_html.as_uri()],
        capture_output=True, text=True, timeout=120, check=True,
    ).stdout
    # The viewer built its WebGL canvas and the animation controls (the time slider).
    assert 'data-engine="three.js' in dom
    assert "Animations" in dom
    shot = tmp_path / "walk.png"
    subprocess.run(
        [browser, *CHROMIUM_FLAGS, "--window-size=1000,700", f"--screenshot={shot}",
         walk_html.as_uri()],
        capture_output=True, timeout=120, check=True,
    )
    rgb = matplotlib.image.imread(shot)[:, :, :3]
    # Not blank: both legs' colours (left red-orange, right blue) cover visible areas.
    for leg in ("left", "right"):
        target = np.array(LEG_COLOURS[leg][:3])
        close = np.linalg.norm(rgb - target, axis=2) < 0.2
        assert close.sum() > 300, leg


@pytest.mark.skipif(_chromium() is None, reason="no chromium on PATH (Debian: apt install "
                    "chromium) to open the page headless")
def test_the_page_plays_in_headless_chromium(sloped_log: Path, walk_html: Path,
                                            tmp_path: Path) -> None:
    import matplotlib.image

    playing = tmp_path / "play.html"
    assert main(["view", str(sloped_log), "--out", str(playing), "--fps", "10", "--play"]) == 0

    def moved_pixels(page: Path) -> int:
        shots = []
        for budget_ms in (500, 2500):  # the browser's virtual clock after loading
            shot = tmp_path / f"{page.stem}_{budget_ms}.png"
            flags = [f for f in CHROMIUM_FLAGS if not f.startswith("--virtual-time-budget")]
            subprocess.run(
                [_chromium(), *flags, f"--virtual-time-budget={budget_ms}",
                 "--window-size=800,600", f"--screenshot={shot}", page.as_uri()],
                capture_output=True, timeout=120, check=True,
            )
            shots.append(matplotlib.image.imread(shot)[:, :, :3])
        return int((np.abs(shots[0] - shots[1]).sum(axis=2) > 0.1).sum())

    # The animation plays: two seconds of walking later the legs are elsewhere on the screen;
    # the paused page (the default) shows its first frame all along.
    assert moved_pixels(playing) > 1000
    assert moved_pixels(walk_html) < 50


def test_simulate_meshcat_draws_the_walk_live(tmp_path: Path) -> None:
    import msgpack
    from pydrake.geometry import Meshcat, MeshcatParams

    from fesdiagram.runs.core import run_to_end
    from fesdiagram.scenario.loading import load_scenario
    from fesdiagram.view.poses import walk_poses
    from fesdiagram.view.setup import setup_from_texts
    from tests.view.conftest import INCLINE

    scenario = load_scenario(INCLINE, duration_scale=0.5 / 180.0)  # 0.5 s
    meshcat = Meshcat(MeshcatParams(host="localhost"))
    arrays, _ = run_to_end(scenario, meshcat=meshcat)
    # The view drew every 40 ms: its last frame is t = 0.48 s, sample 48 of the log.
    packed = msgpack.unpackb(meshcat._GetPackedTransform("/walk/right/shoe"), raw=False)
    m = np.array(packed["matrix"]).reshape(4, 4).T
    from fesdiagram.runs.core import log_metadata

    meta = log_metadata(scenario)
    setup = setup_from_texts(meta["scenario_yaml"], meta["participant_yaml"])
    pose = walk_poses(arrays["markers"][48:49], setup)["right"]
    np.testing.assert_allclose(m[:3, 3], pose.translation[0], atol=1e-9)
    np.testing.assert_allclose(m[:3, :3], pose.rotation[0], atol=1e-9)


def test_simulate_meshcat_cli_prints_the_url(tmp_path: Path, capsys) -> None:
    code = main(["simulate", "--meshcat", "--duration-scale", "0.01", "--out", str(tmp_path),
                 "--quiet", "--no-plot"])
    assert code == 0
    out = capsys.readouterr().out
    assert re.search(r"meshcat: http://localhost:\d+ ", out)
    assert load(tmp_path / "default.npz").t[-1] == pytest.approx(0.6)  # 60 s x 0.01


def test_view_of_a_real_time_run_of_a_recording(real_data: Path, tmp_path: Path, capsys) -> None:
    # A real-time run (the hardware runner, a fake RehaMove3) streaming a real overground
    # recording: no joint angles, the session calibration's floor and shoes, markers often
    # occluded (tests/data/old-logs/PROVENANCE.md).
    log = real_data / "old-logs" / "realtime_fault_layout_1.npz"
    out = tmp_path / "realtime.html"
    assert main(["view", str(log), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    # 4 s at 20 fps: 81 frames; the shoes are drawn only where >= 3 shoe markers are seen, and
    # the command says how often.
    assert "81 frames at 20 fps, 0-4 s" in printed
    assert re.search(r"note: left shoe drawn in \d+ % of the frames", printed)
    commands = page_commands(out.read_text(encoding="utf-8"))
    (belt,) = [c for c in commands if c["type"] == "set_transform" and c["path"] == "/walk/belt"]
    # The floor is the session calibration's: level, its top at z = floor point (the log's
    # recording/calibration), so the slab's centre is half its 2 cm thickness below.
    import yaml

    floor = yaml.safe_load(str(load(log)["recording/calibration"]))["floor"]
    m = np.array(belt["matrix"]).reshape(4, 4).T
    np.testing.assert_allclose(m[:3, 2], floor["normal"], atol=1e-9)
    assert m[2, 3] == pytest.approx(floor["point_m"][2] - 0.01, abs=1e-9)


def test_view_of_a_log_whose_markers_are_all_occluded(sloped_log: Path, tmp_path: Path,
                                                      capsys) -> None:
    arrays = dict(np.load(sloped_log, allow_pickle=False))
    arrays["markers"] = np.full_like(arrays["markers"], np.nan)
    blind = tmp_path / "blind.npz"
    np.savez(blind, **arrays)
    assert main(["view", str(blind)]) == 2
    assert f"{blind}: key 'markers': no finite marker position in 361 samples" in (
        capsys.readouterr().err
    )
