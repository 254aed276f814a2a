"""Bad inputs give exit 2 and nothing half-done (issue 26): a C3D cut short or corrupt anywhere
(replay, run, session, calibrate), a run that never started, the flags' own messages."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from fesdiagram.cli import main

REPO = Path(__file__).resolve().parents[2]
QUALISYS = ("c3d-qualisys-fm1fm5", "Qualisys.c3d")  # 340 frames at 200 Hz: 1.70 s


@pytest.fixture(scope="module")
def bad_c3d(tmp_path_factory: pytest.TempPathFactory, real_data: Path) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("bad_c3d")
    data = real_data.joinpath(*QUALISYS).read_bytes()
    cut = folder / "cut.c3d"
    cut.write_bytes(data[:626176])  # the issue's `head -c 626176 Qualisys.c3d`
    corrupt = folder / "corrupt.c3d"
    corrupt.write_bytes(b"not a c3d file at all " * 40)
    header_only = folder / "header_only.c3d"
    header_only.write_bytes(data[:1000])
    return {"cut": cut, "corrupt": corrupt, "header_only": header_only}


CUT = ("cut.c3d: cut short: its header announces 340 frames (1.70 s at 200 Hz), the data part "
       "holds 168 (0.84 s)")


def test_replay_refuses_a_cut_short_or_corrupt_c3d(bad_c3d, tmp_path: Path, capsys) -> None:
    assert main(["replay", str(bad_c3d["cut"]), "--out", str(tmp_path)]) == 2
    assert CUT in capsys.readouterr().err  # expected vs present frames, not a shorter walk
    for name in ("corrupt", "header_only"):
        assert main(["replay", str(bad_c3d[name]), "--out", str(tmp_path)]) == 2
        assert f"{name}.c3d: not a readable C3D file: " in capsys.readouterr().err
    assert not list(tmp_path.iterdir())  # nothing written


def test_run_and_calibrate_refuse_them_too(bad_c3d, tmp_path: Path, capsys) -> None:
    for name, text in (("cut", CUT), ("corrupt", "corrupt.c3d: not a readable C3D file")):
        out = tmp_path / name
        assert main(["run", "--hardware", "--port", "/dev/null", "--markers",
                     f"c3d:{bad_c3d[name]}", "--yes", "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert f"fesdiagram run: error: markers: c3d:{bad_c3d[name]}: {text}" in err
        assert "Traceback" not in err and not out.exists()
    session = tmp_path / "P01.yaml"
    assert main(["calibrate", "ground", "--markers", f"c3d:{bad_c3d['cut']}", "--markers",
                 f"c3d:{bad_c3d['cut']}", "--session", str(session)]) == 2
    assert CUT in capsys.readouterr().err and not session.exists()


def test_session_marks_a_recording_that_never_started_failed(bad_c3d, tmp_path: Path,
                                                             capsys) -> None:
    out = tmp_path / "P01"
    assert main(["session", "--participant", "P01", "--hardware", "--port", "/dev/null",
                 "--markers", f"c3d:{bad_c3d['corrupt']}", "--out", str(out), "--only",
                 "off_1.2ms_level", "--yes", "--no-analyze"]) == 2
    assert "recording off_1.2ms_level failed: markers: c3d:" in capsys.readouterr().err
    (rec,) = yaml.safe_load((out / "session.yaml").read_text())["recordings"]
    # not left 'running' (which a resumed session would take for a crash): failed, and why
    assert rec["status"] == "failed"
    assert "corrupt.c3d: not a readable C3D file" in rec["end_reason"]
    assert sorted(p.name for p in out.iterdir()) == ["session.yaml"]  # no log, no chunks


def test_a_run_that_never_started_leaves_no_log(real_data: Path, tmp_path: Path,
                                                capsys) -> None:
    # --force-start past the pre-flight's stimulator FAIL: the run itself cannot open the port
    out = tmp_path / "out"
    c3d = real_data / "c3d-opensim-walking" / "walking2.c3d"
    assert main(["run", "--hardware", "--port", str(tmp_path / "ttyNONE"), "--markers",
                 f"c3d:{c3d}", "--yes", "--force-start", "--duration-s", "1", "--preflight-s",
                 "0.3", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "FAIL  stimulator" in err and "fesdiagram run: error: stimulator: cannot open" in err
    assert not out.exists()  # no 0-sample log for `analyze` to count, no chunk folder


def test_flags_are_blamed_for_what_they_gave(tmp_path: Path, capsys) -> None:
    assert main(["simulate", "--participant", "P99", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "error: --participant: got 'P99', no such participant file" in err
    assert "default.yaml: field 'participant'" not in err
    # --ray local runs on a private Ray instance of --jobs CPUs (docs/studies.md); a cluster
    # has CPUs of its own
    assert main(["sweep", str(tmp_path / "none.yaml"), "--out", str(tmp_path / "s"),
                 "--ray", "auto", "--jobs", "2"]) == 2
    assert "--jobs: got 2 with --ray auto" in capsys.readouterr().err
    assert main(["sweep", str(tmp_path / "none.yaml"), "--out", str(tmp_path / "s"),
                 "--ray", "local", "--jobs", "2"]) == 2  # accepted: the missing file is next
    assert "none.yaml" in capsys.readouterr().err
    # the help lists both calibrations
    help_text = subprocess.run([sys.executable, "-m", "fesdiagram.cli", "--help"], cwd=REPO,
                               capture_output=True, text=True).stdout
    assert "ground (belt" in help_text and "shoe (3D scan)" in help_text


def test_liblsl_keeps_a_labs_own_configuration() -> None:
    from systems.mocap.lsl_library import config_content

    assert config_content() == "[log]\nlevel = -2\n"  # errors only
    lab = "[multicast]\nResolveScope = link\n"
    assert config_content(lab) == lab + "\n[log]\nlevel = -2\n"  # its settings kept
    own = "[log]\nlevel = 3\n"
    assert config_content(own) == own  # a [log] section of its own: left as it is
    assert config_content("", "/tmp/lsl.log") == "[log]\nlevel = 0\nfile = /tmp/lsl.log\n"


def test_liblsl_logs_nothing_on_the_terminal(tmp_path: Path) -> None:
    """An LSL outlet made through systems.mocap.lsl_library: no 'INFO| Loaded default config' on
    stderr; with FESDIAGRAM_LSL_LOG the INFO lines go to that file."""
    script = ("from systems.mocap.lsl_library import pylsl\n"
              "lsl = pylsl()\n"
              "info = lsl.StreamInfo('quiet-test', 'Mocap', 1, 100.0, lsl.cf_float32, 'q')\n"
              "outlet = lsl.StreamOutlet(info)\n"
              "print('ok')\n")
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    env.pop("FESDIAGRAM_LSL_LOG", None)
    quiet = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, env=env,
                           capture_output=True, text=True, timeout=60)
    assert quiet.stdout.strip() == "ok" and "INFO|" not in quiet.stderr, quiet.stderr
    log = tmp_path / "lsl.log"
    routed = subprocess.run([sys.executable, "-c", script], cwd=tmp_path,
                            env={**env, "FESDIAGRAM_LSL_LOG": str(log)}, capture_output=True,
                            text=True, timeout=60)
    assert routed.stdout.strip() == "ok"
    assert "INFO| Configuration loaded from content" in log.read_text()
