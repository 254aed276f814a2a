"""Tests of fesdiagram.logs: atomic save, chunked writer, recovery, completeness, typed load."""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np
import pytest

import fesdiagram
from fesdiagram import logs
from fesdiagram.errors import UserInputError
from fesdiagram.logs import write
from systems.markers import FIRST_LAYOUT_LABELS, MARKER_LABELS, MARKER_PORT_SIZE, marker_slice

SCENARIO = "condition: ol_cl\nspeed_m_s: 1.2\nslope_deg: 0.0\nparticipant: p01\n"
PARTICIPANT = "name: p01\nseed: 3\n"


def full_arrays(n: int = 50, seed: int = 0) -> dict[str, np.ndarray]:
    """Every documented key of docs/logs.md with n samples of recognisable values."""
    rng = np.random.default_rng(seed)
    a: dict[str, np.ndarray] = {
        "t": np.arange(n) * 0.01,
        "marker_labels": np.array(MARKER_LABELS),
        "markers": rng.normal(size=(n, MARKER_PORT_SIZE)),
        "marker_age_s": np.zeros(n),
        "supervisor/fault": np.zeros(n, dtype=np.int32),
    }
    for k, leg in enumerate(logs.LEGS):
        a[f"{leg}/clearance_m"] = rng.normal(0.02, 0.01, n)
        a[f"{leg}/clearance_true_m"] = a[f"{leg}/clearance_m"] + 0.001
        a[f"{leg}/clearance_valid"] = np.ones(n, dtype=np.int8)
        a[f"{leg}/phase"] = (np.arange(n) // 10 % 3).astype(np.int8)
        a[f"{leg}/cycle_index"] = (np.arange(n) // 30 + k).astype(np.int32)
        for ev in ("toe_off", "heel_strike", "mid_stance", "stimulated_cycle"):
            a[f"{leg}/{ev}"] = np.zeros(n, dtype=np.int8)
        for j in ("hip_deg", "knee_deg", "ankle_deg"):
            a[f"{leg}/{j}"] = rng.normal(size=n)
    for c in logs.CHANNELS:
        a[f"{c}/pulse_width_us"] = np.full(n, 200.0)
        a[f"{c}/current_ma"] = np.full(n, 25.0)
        a[f"{c}/charge_mc"] = np.cumsum(np.full(n, 0.0005))
    return a


def test_save_round_trip_with_numpy_alone(tmp_path: Path) -> None:
    arrays = full_arrays()
    path = logs.save(
        tmp_path / "run", arrays, scenario_yaml=SCENARIO, participant_yaml=PARTICIPANT
    )
    # ".npz" is appended to a bare name, and no temporary file is left behind.
    assert path == tmp_path / "run.npz"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.npz"]
    with np.load(path, allow_pickle=False) as f:  # numpy alone, no pickle
        # Every array comes back bit for bit.
        for key, value in arrays.items():
            np.testing.assert_array_equal(f[key], value)
        # save adds the documented scalar metadata.
        assert str(f["scenario_yaml"]) == SCENARIO
        assert str(f["participant_yaml"]) == PARTICIPANT
        assert str(f["fesdiagram_version"]) == fesdiagram.__version__
        assert bool(f["complete"]) is True
        # ... and the stack that wrote it: logs are bit-identical on one stack only.
        assert str(f["software_versions"]) == logs.software_versions()
    stack = logs.software_versions()
    # the running interpreter's numpy is the one named
    assert stack.startswith("python 3.") and f"numpy {np.__version__}" in stack
    assert logs.load(path).software_versions == stack


def test_save_rejects_values_that_need_pickle(tmp_path: Path) -> None:
    arrays = full_arrays()
    arrays["left/notes"] = np.array([{"a": 1}] * 50, dtype=object)
    # An object array could only be stored with pickle; the message names the key.
    with pytest.raises(ValueError, match="left/notes"):
        logs.save(tmp_path / "x.npz", arrays, scenario_yaml="", participant_yaml="")
    assert not (tmp_path / "x.npz").exists()


def test_save_rejects_a_time_series_of_the_wrong_length(tmp_path: Path) -> None:
    arrays = full_arrays(n=50)
    arrays["right/clearance_m"] = np.zeros(49)
    # All series share the time axis (docs/logs.md); 49 != 50 names the key and both lengths.
    with pytest.raises(ValueError, match=r"right/clearance_m.*49.*50"):
        logs.save(tmp_path / "x.npz", arrays, scenario_yaml="", participant_yaml="")


def test_save_rejects_reserved_keys(tmp_path: Path) -> None:
    arrays = full_arrays()
    arrays["complete"] = np.asarray(True)
    # `complete` is written by save itself, so a caller cannot fake a finished run.
    with pytest.raises(ValueError, match="complete"):
        logs.save(tmp_path / "x.npz", arrays, scenario_yaml="", participant_yaml="")


def test_a_crash_during_save_leaves_no_file_and_keeps_the_old_one(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = logs.save(tmp_path / "run.npz", full_arrays(seed=1), scenario_yaml="old",
                     participant_yaml="")
    before = path.read_bytes()

    def dying_savez(fh, **arrays):  # writes half a file, then the process "dies"
        fh.write(b"PK\x03\x04 half a zip")
        raise KeyboardInterrupt

    monkeypatch.setattr(np, "savez", dying_savez)
    with pytest.raises(KeyboardInterrupt):
        logs.save(path, full_arrays(seed=2), scenario_yaml="new", participant_yaml="")
    # The earlier complete log is untouched and the temporary file was removed.
    assert path.read_bytes() == before
    assert not path.with_name("run.npz.tmp").exists()
    assert logs.is_complete(path)


def test_extra_keys_are_stored(tmp_path: Path) -> None:
    path = logs.save(
        tmp_path / "r.npz",
        full_arrays(),
        scenario_yaml="",
        participant_yaml="",
        extra={"recording/label_map": "LTOE: LPP2\n"},
    )
    # extra is merged in as-is (a 0-d string here).
    assert str(logs.load(path)["recording/label_map"]) == "LTOE: LPP2\n"


def _stream(writer: logs.LogWriter, arrays: dict[str, np.ndarray], start: int, stop: int) -> None:
    """Feed samples start..stop-1 one at a time, as a 100 Hz control loop does."""
    for i in range(start, stop):
        writer.append(arrays["t"][i], {k: v[i] for k, v in arrays.items() if k in SERIES})


SERIES = ("left/clearance_m", "markers", "ta_right/pulse_width_us", "supervisor/fault")


def test_log_writer_writes_a_chunk_every_second_and_merges_on_close(tmp_path: Path) -> None:
    arrays = full_arrays(n=350)
    path = tmp_path / "hw.npz"
    writer = logs.LogWriter(
        path,
        scenario_yaml=SCENARIO,
        participant_yaml=PARTICIPANT,
        chunk_s=1.0,
        static={"marker_labels": arrays["marker_labels"]},
    )
    _stream(writer, arrays, 0, 350)
    # 3.5 s at 10 ms: a chunk as soon as the buffer spans 1 s (101 samples), so 3 chunks so far.
    assert writer.num_chunks == 3
    assert len(list(logs.partial_dir_for(path).glob("chunk_*.npz"))) == 3
    assert not path.exists()  # nothing that looks like a finished log yet
    out = writer.close(complete=True)
    assert out == path
    # The chunk folder is gone and the merged log holds every sample in order.
    assert not logs.partial_dir_for(path).exists()
    log = logs.load(path)
    np.testing.assert_array_equal(log.t, arrays["t"])
    for key in SERIES:
        np.testing.assert_array_equal(log[key], arrays[key])
    assert log.marker_labels == tuple(arrays["marker_labels"])
    assert log.complete and logs.is_complete(path)
    assert log.scenario_yaml == SCENARIO


def test_log_writer_flushes_on_wall_clock_time(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    clock = [100.0]
    monkeypatch.setattr(write.time, "monotonic", lambda: clock[0])
    writer = logs.LogWriter(tmp_path / "w.npz", scenario_yaml="", participant_yaml="")
    writer.append(0.0, {"x": 1.0})
    assert writer.num_chunks == 0  # 0 s of run time and 0 s of wall time
    clock[0] += 1.2
    writer.append(0.01, {"x": 2.0})
    # Only 10 ms of run time but 1.2 s of wall time (a paced run that stalls): chunk written.
    assert writer.num_chunks == 1
    writer.close()


def test_crash_loses_at_most_the_last_second_and_recover_marks_it_incomplete(
    tmp_path: Path,
) -> None:
    arrays = full_arrays(n=350)
    path = tmp_path / "hw.npz"
    writer = logs.LogWriter(path, scenario_yaml=SCENARIO, participant_yaml=PARTICIPANT)
    _stream(writer, arrays, 0, 350)
    del writer  # the process dies: no close()
    assert not logs.is_complete(path)
    out = logs.recover(logs.partial_dir_for(path))
    assert out == path
    log = logs.load(out)
    # Recovered, but flagged as an unfinished run.
    assert log.complete is False and not logs.is_complete(out)
    # At most the last second (100 samples) is lost, and what is kept is a prefix of the run.
    assert 350 - log.num_samples <= 100
    np.testing.assert_array_equal(log.t, arrays["t"][: log.num_samples])
    np.testing.assert_array_equal(log["markers"], arrays["markers"][: log.num_samples])
    assert log.scenario_yaml == SCENARIO
    # the recovered log names the stack the chunks were recorded with (from the chunk folder)
    assert log.software_versions == logs.software_versions()


def test_a_log_without_software_versions_still_loads(tmp_path: Path) -> None:
    # logs written before issue 15 lack the key: they load, with an empty string
    path = logs.save(tmp_path / "old", full_arrays(), scenario_yaml=SCENARIO,
                     participant_yaml=PARTICIPANT)
    with np.load(path) as f:
        kept = {k: f[k] for k in f.files if k != "software_versions"}
    np.savez(path, **kept)
    assert logs.load(path).software_versions == ""


def test_recover_skips_a_corrupt_chunk(tmp_path: Path) -> None:
    arrays = full_arrays(n=250)
    path = tmp_path / "hw.npz"
    writer = logs.LogWriter(path, scenario_yaml="", participant_yaml="")
    _stream(writer, arrays, 0, 250)
    folder = logs.partial_dir_for(path)
    (folder / logs.CHUNK_PATTERN.format(99)).write_bytes(b"PK\x03\x04 truncated")
    with pytest.warns(UserWarning, match="unreadable chunk"):
        log = logs.load(logs.recover(folder))
    # The two good chunks (2 x 101 samples) survive; the corrupt one is dropped.
    assert log.num_samples == 202


def test_writer_context_manager_marks_an_exception_incomplete(tmp_path: Path) -> None:
    path = tmp_path / "cm.npz"
    with pytest.raises(RuntimeError):
        with logs.LogWriter(path, scenario_yaml="", participant_yaml="") as writer:
            writer.append(np.arange(3) * 0.01, {"x": np.arange(3.0)})
            raise RuntimeError("stimulator disconnected")
    # The data are merged, but the run is not complete.
    log = logs.load(path)
    np.testing.assert_array_equal(log["x"], [0.0, 1.0, 2.0])
    assert log.complete is False


def test_writer_refuses_changing_keys_and_leftover_chunks(tmp_path: Path) -> None:
    path = tmp_path / "k.npz"
    writer = logs.LogWriter(path, scenario_yaml="", participant_yaml="")
    writer.append(0.0, {"x": 1.0})
    with pytest.raises(ValueError, match=r"missing \['x'\]"):
        writer.append(0.01, {"y": 1.0})
    # A second writer on the same name must not mix its chunks with the first run's.
    with pytest.raises(UserInputError, match="recover"):
        logs.LogWriter(path, scenario_yaml="", participant_yaml="")


def test_is_complete_false_for_missing_tmp_truncated_and_incomplete(tmp_path: Path) -> None:
    good = logs.save(tmp_path / "good.npz", full_arrays(), scenario_yaml="", participant_yaml="")
    assert logs.is_complete(good)
    assert not logs.is_complete(tmp_path / "missing.npz")
    tmp = tmp_path / "good.npz.tmp"
    tmp.write_bytes(good.read_bytes())
    assert not logs.is_complete(tmp)  # a .tmp is never a finished log, even if readable
    truncated = tmp_path / "trunc.npz"
    truncated.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    assert not logs.is_complete(truncated)
    corrupt = tmp_path / "corrupt.npz"
    data = bytearray(good.read_bytes())
    data[200] ^= 0xFF  # flip bits inside the first member's data: CRC mismatch
    corrupt.write_bytes(bytes(data))
    assert not logs.is_complete(corrupt)
    unfinished = logs.save(
        tmp_path / "unfinished.npz", full_arrays(), scenario_yaml="", participant_yaml="",
        complete=False,
    )
    assert not logs.is_complete(unfinished)


def test_load_typed_view(tmp_path: Path) -> None:
    arrays = full_arrays()
    arrays["true/right/heel_strike"] = np.zeros(50, dtype=np.int8)
    path = logs.save(tmp_path / "r.npz", arrays, scenario_yaml=SCENARIO,
                     participant_yaml=PARTICIPANT)
    log = logs.load(path)
    right = log.leg("right")
    np.testing.assert_array_equal(right.clearance_m, arrays["right/clearance_m"])
    np.testing.assert_array_equal(right.clearance_true_m, arrays["right/clearance_true_m"])
    np.testing.assert_array_equal(right.cycle_index, arrays["right/cycle_index"])
    assert right.true_heel_strike is not None and log.leg("left").true_heel_strike is None
    ch = log.channel("ta_right")
    np.testing.assert_array_equal(ch.charge_mc, arrays["ta_right/charge_mc"])
    assert ch.activation is None  # no plant/ta_right/activation in this log
    np.testing.assert_array_equal(log.fault, arrays["supervisor/fault"])
    assert log.version == fesdiagram.__version__ and log.complete
    assert "left/phase" in log.keys() and log.get("nope", 7) == 7


def test_load_fills_simulation_only_series_with_nan(tmp_path: Path) -> None:
    arrays = full_arrays()
    del arrays["left/clearance_true_m"], arrays["left/hip_deg"]
    log = logs.load(logs.save(tmp_path / "r.npz", arrays, scenario_yaml="", participant_yaml=""))
    # A hardware log has no truth: NaN, the same as docs/logs.md says a stored NaN means.
    assert np.isnan(log.leg("left").clearance_true_m).all()
    assert np.isnan(log.leg("left").hip_deg).all()


def test_load_errors_name_the_file_and_the_key(tmp_path: Path) -> None:
    arrays = full_arrays()
    del arrays["right/heel_strike"]
    path = logs.save(tmp_path / "bad.npz", arrays, scenario_yaml="", participant_yaml="")
    log = logs.load(path)
    with pytest.raises(UserInputError, match=r"bad\.npz.*'right/heel_strike'"):
        log.leg("right")
    with pytest.raises(UserInputError, match=r"bad\.npz.*'gs_left/current_ma'"):
        del_arrays = full_arrays()
        del del_arrays["gs_left/current_ma"]
        logs.load(
            logs.save(tmp_path / "bad.npz", del_arrays, scenario_yaml="", participant_yaml="")
        ).channel("gs_left")
    # A file without the required metadata is rejected at load.
    np.savez(tmp_path / "raw.npz", t=np.zeros(3))
    with pytest.raises(UserInputError, match=r"raw\.npz.*'scenario_yaml'"):
        logs.load(tmp_path / "raw.npz")
    (tmp_path / "text.npz").write_text("not a zip")
    with pytest.raises(UserInputError, match=r"text\.npz"):
        logs.load(tmp_path / "text.npz")
    with pytest.raises(UserInputError, match="no such log"):
        logs.load(tmp_path / "absent.npz")


def test_saved_file_is_a_plain_zip_of_npy(tmp_path: Path) -> None:
    path = logs.save(tmp_path / "z.npz", full_arrays(), scenario_yaml="", participant_yaml="")
    with zipfile.ZipFile(path) as zf:
        # Member names are the keys plus .npy, so any npy reader (MATLAB, Julia) finds them.
        assert "left/clearance_m.npy" in zf.namelist()


# ------------------------------------------------------------------------------ fault bits


def test_the_log_modules_fault_bits_are_the_enums() -> None:
    # fesdiagram.logs reads logs with numpy alone, so it states the bits it needs as ints.
    from systems.gait_codes import FAULT_LAYOUT, Fault

    assert logs.FAULT_LAYOUT == FAULT_LAYOUT
    assert logs.OPERATOR_STOP_BIT == Fault.OPERATOR_STOP
    assert logs.MARKERS_STALE_BIT == Fault.MARKERS_STALE
    # layout 1's two leg bits are layout 2's two clearance bits (same positions)
    assert logs.LAYOUT_1_LEG_BITS == Fault.CLEARANCE_INVALID_LEFT | Fault.CLEARANCE_INVALID_RIGHT


def test_the_log_modules_marker_layouts_are_the_systems() -> None:
    # ... and the marker layouts it reads logs into, as plain tuples
    from fesdiagram.logs.keys import FIRST_LAYOUT_MARKER_LABELS
    from fesdiagram.logs.keys import MARKER_LABELS as LOG_LABELS

    assert LOG_LABELS == MARKER_LABELS
    assert FIRST_LAYOUT_MARKER_LABELS == FIRST_LAYOUT_LABELS


def test_save_writes_the_layout_and_the_operator_stop_on_the_last_sample(tmp_path: Path) -> None:
    arrays = full_arrays(10)
    arrays["supervisor/fault"][4] = 16  # a left-foot dropout somewhere in the run
    path = logs.save(
        tmp_path / "run", arrays, scenario_yaml=SCENARIO, participant_yaml=PARTICIPANT,
        operator_stop=True,
    )  # fmt: skip
    with np.load(path) as f:
        fault = f["supervisor/fault"]
        assert int(f["supervisor/fault_layout"]) == 2
    # only the last sample gains OPERATOR_STOP (128); the caller's array is left alone
    assert fault.tolist() == [0, 0, 0, 0, 16, 0, 0, 0, 0, 128]
    assert arrays["supervisor/fault"][-1] == 0
    log = logs.load(path)
    assert log.fault_layout_read == 2 and log.fault.tolist() == fault.tolist()


def test_an_old_log_loads_with_its_fault_bits_mapped(real_data: Path) -> None:
    # Written at commit c92f12e (layout 1): 100 ms stream pause at 2.5 s, then latched
    # (tests/data/old-logs/PROVENANCE.md).
    path = real_data / "old-logs" / "realtime_fault_layout_1.npz"
    with np.load(path) as f:
        raw = f["supervisor/fault"].copy()
        age = f["marker_age_s"].copy()
        assert "supervisor/fault_layout" not in f.files
    log = logs.load(path)
    assert log.fault_layout_read == 1
    fault = log.fault
    first_stale = int(np.argmax(age > 0.05))  # the supervisor's default stale time
    assert first_stale == 256
    # from the first stale sample on (latched): the stream's bit, no foot blamed
    assert (fault[first_stale:] == logs.MARKERS_STALE_BIT).all()
    # before it: single-foot dropouts keep their bit (left 16, right 32), now the clearance bits
    assert (fault[:first_stale] == raw[:first_stale]).all()
    assert set(np.unique(raw[:first_stale]).tolist()) == {0, 16, 32, 48}
    # the 48s before the stale stream are both feet invalid at once (marker age still fresh)
    both_early = np.flatnonzero(raw[:first_stale] == 48)
    assert len(both_early) and (age[both_early] <= 0.05).all()
    # every sample kept (4 s at 100 Hz, both ends included)
    assert log.num_samples == 401 and len(fault) == 401


def test_an_old_log_with_thirty_marker_values_reads_into_todays_layout(real_data: Path) -> None:
    # The same old log holds the ten markers of the layout before the ankle markers (30 values
    # per sample): read, every marker in its slot of today's layout, the ankle markers it never
    # had NaN, as a marker set without them gives (docs/logs.md, "Old logs")
    path = real_data / "old-logs" / "realtime_fault_layout_1.npz"
    with np.load(path) as f:
        raw, labels = f["markers"].copy(), tuple(str(s) for s in f["marker_labels"])
    assert raw.shape == (401, 30) and labels == FIRST_LAYOUT_LABELS
    log = logs.load(path)
    assert log.marker_labels == MARKER_LABELS and log.markers.shape == (401, MARKER_PORT_SIZE)
    for i, label in enumerate(labels):
        got = log.markers[:, marker_slice(label)]
        np.testing.assert_array_equal(got, raw[:, 3 * i : 3 * i + 3])
    assert np.isnan(log.markers[:, marker_slice("LANK")]).all()
    assert np.isnan(log.markers[:, marker_slice("RANK")]).all()


def test_logged_markers_of_another_order_or_an_unknown_label(tmp_path: Path) -> None:
    arrays = full_arrays(n=5)
    arrays["marker_labels"] = np.array(["RASI", "LASI"])  # a log of two markers only
    arrays["markers"] = np.arange(30.0).reshape(5, 6)
    log = logs.load(logs.save(tmp_path / "two.npz", arrays, scenario_yaml=SCENARIO,
                              participant_yaml=PARTICIPANT))
    np.testing.assert_array_equal(log.markers[:, marker_slice("RASI")], arrays["markers"][:, :3])
    np.testing.assert_array_equal(log.markers[:, marker_slice("LASI")], arrays["markers"][:, 3:])
    assert np.isnan(np.delete(log.markers, np.r_[marker_slice("LASI"), marker_slice("RASI")],
                              axis=1)).all()
    arrays["marker_labels"] = np.array(["RASI", "LKNE"])
    path = logs.save(tmp_path / "knee.npz", arrays, scenario_yaml=SCENARIO,
                     participant_yaml=PARTICIPANT)
    with pytest.raises(UserInputError, match=r"knee\.npz: marker_labels: \['LKNE'\] are not"):
        logs.load(path)


def _layout_1_log(tmp_path: Path, scenario_yaml: str) -> Path:
    """A layout-1 log (no ``supervisor/fault_layout``): both foot bits set from sample 2 on,
    with the marker stream 0.1 s old from sample 2."""
    n = 6
    arrays = {
        "t": np.arange(n) * 0.01,
        "marker_age_s": np.array([0.0, 0.0, 0.1, 0.1, 0.1, 0.0]),
        "supervisor/fault": np.array([0, 0, 48, 48, 48, 0], dtype=np.int32),
    }
    path = logs.save(tmp_path / "old.npz", arrays, scenario_yaml=scenario_yaml,
                     participant_yaml=PARTICIPANT)
    with np.load(path) as f:  # written as layout 1: drop the layout key save() adds
        kept = {k: f[k] for k in f.files if k != "supervisor/fault_layout"}
    np.savez(path, **kept)
    return path


def test_an_old_log_maps_its_faults_with_its_tagged_scenarios_stale_time(tmp_path: Path) -> None:
    # A resolved scenario carries Drake's tags (station: !SimulatedWalker, ...): the old
    # reader (yaml.safe_load) failed on them and used the default 0.05 s, so these 0.1 s old
    # frames were taken for a stale stream. This run's supervisor allowed 0.2 s: both foot bits
    # are two invalid feet at once (CLEARANCE_INVALID_LEFT | _RIGHT = 16 | 32), not MARKERS_STALE.
    tagged = ("condition: ol_cl\nstation: !SimulatedWalker\n  marker_noise_m: 0.0005\n"
              "stimulator: !RecordingStimulator {}\nsupervisor:\n  stale_time_s: 0.2\n")
    assert logs.stale_time_s(tagged) == 0.2
    log = logs.load(_layout_1_log(tmp_path, tagged))
    assert log.fault_layout_read == 1
    assert log.fault.tolist() == [0, 0, 48, 48, 48, 0]
    # the same log with the default stale time (its scenario does not set one): stale stream
    log = logs.load(_layout_1_log(tmp_path, "station: !SimulatedWalker {}\n"))
    stale = logs.MARKERS_STALE_BIT
    assert log.fault.tolist() == [0, 0, stale, stale, stale, 0]


def test_an_old_logs_unreadable_stale_time_is_the_default_with_a_warning() -> None:
    # a scenario text that is not YAML, or a value that is not a number, cannot say which
    # stale time the run had: the supervisor's default, said, and the log still loads
    with pytest.warns(UserWarning, match="not valid YAML"):
        assert logs.stale_time_s("a: [1, 2", where="old.npz") == logs.DEFAULT_STALE_TIME_S
    with pytest.warns(UserWarning, match=r"old.npz: scenario_yaml: supervisor.stale_time_s"):
        value = logs.stale_time_s("supervisor: {stale_time_s: soon}", where="old.npz")
    assert value == logs.DEFAULT_STALE_TIME_S
    assert logs.stale_time_s("supervisor: {}") == logs.DEFAULT_STALE_TIME_S
