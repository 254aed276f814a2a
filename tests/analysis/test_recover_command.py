"""`fesdiagram recover DIR` and `fesdiagram analyze` on a folder with a run cut short."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from fesdiagram import logs
from fesdiagram.cli import main
from fesdiagram.errors import UserInputError
from tests.analysis import synthetic


def _crashed_run(folder: Path, duration_s: float = 6.0) -> tuple[Path, dict[str, np.ndarray]]:
    """A 100 Hz run streamed through LogWriter that dies before close(): only chunks remain."""
    arrays, truth = synthetic.make_log("ol_cl", 1.2, 0.0, "p01", duration_s=duration_s, seed=3)
    n = len(arrays["t"])
    series = {k: v for k, v in arrays.items() if k != "t" and len(v) == n}
    path = folder / "p01_ol_cl_v1.2_s+0.npz"
    writer = logs.LogWriter(
        path,
        scenario_yaml=synthetic.scenario_yaml("ol_cl", 1.2, 0.0, "p01", 3),
        participant_yaml=synthetic.participant_yaml("p01"),
    )
    for i in range(n):
        writer.append(arrays["t"][i], {k: v[i] for k, v in series.items()})
    del writer  # killed: no close(), so no merged log
    return path, arrays


def test_analyze_names_unrecovered_chunks_and_recover_turns_them_into_a_log(
    tmp_path: Path, capsys
) -> None:
    session = tmp_path / "session"
    path, arrays = _crashed_run(session / "rec03")
    chunk_dir = logs.partial_dir_for(path)
    assert not path.exists() and chunk_dir.is_dir()
    assert logs.unrecovered_chunk_dirs(session) == [chunk_dir]

    # analyze: the chunks and meta.npz are not taken for logs; the error names the chunk folder
    # and the command that recovers it (exit 2: the user can fix it).
    assert main(["analyze", str(session), "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert "no .npz logs found" in err
    assert "1 unrecovered chunk folder" in err and str(chunk_dir) in err
    assert f"fesdiagram recover {session}" in err

    assert main(["recover", str(session)]) == 0
    out = capsys.readouterr().out
    assert f"recovered {path}" in out and "complete=False" in out
    log = logs.load(path)
    # Flagged unfinished, and at most the last 1 s chunk (100 samples at 10 ms) lost: the
    # samples kept are exactly the run's first ones.
    assert log.complete is False
    n = len(arrays["t"])
    assert 0 <= n - log.num_samples <= 100
    np.testing.assert_array_equal(log.t, arrays["t"][: log.num_samples])
    np.testing.assert_array_equal(
        log["left/clearance_m"], arrays["left/clearance_m"][: log.num_samples]
    )
    # Chunks kept by default; the folder no longer counts as unrecovered.
    assert chunk_dir.is_dir() and logs.unrecovered_chunk_dirs(session) == []

    # analyze now finds the (incomplete) log and no longer warns of chunks.
    assert main(["analyze", str(session), "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert "unrecovered chunk" not in err and "no usable gait cycles in 0 logs" in err
    assert "1 incomplete (recovered) logs skipped, --include-incomplete" in err

    # Nothing left to do: a second recover says so and succeeds.
    assert main(["recover", str(session)]) == 0
    assert "nothing to do" in capsys.readouterr().out


def test_recover_one_chunk_folder_and_remove_the_chunks(tmp_path: Path, capsys) -> None:
    path, _ = _crashed_run(tmp_path, duration_s=3.0)
    chunk_dir = logs.partial_dir_for(path)
    assert main(["recover", str(chunk_dir), "--remove-chunks"]) == 0
    assert f"removed {chunk_dir}" in capsys.readouterr().out
    # 3 s at 10 ms = 301 samples; the chunks on disk held at least 200 of them
    assert logs.load(path).num_samples >= 200
    assert not chunk_dir.exists()


def test_recover_bad_folder_exits_2(tmp_path: Path, capsys) -> None:
    assert main(["recover", str(tmp_path / "absent")]) == 2
    assert "absent: no such folder" in capsys.readouterr().err


def test_writer_names_the_recover_command(tmp_path: Path) -> None:
    _crashed_run(tmp_path, duration_s=1.5)
    with pytest.raises(UserInputError, match="fesdiagram recover"):
        logs.LogWriter(tmp_path / "p01_ol_cl_v1.2_s+0.npz", scenario_yaml="", participant_yaml="")
