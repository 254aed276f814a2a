"""C3D export: re-read with ezc3d, the labels, units, rates, analogs and events are there."""

from __future__ import annotations

from pathlib import Path

import ezc3d
import numpy as np
import pytest

from fesdiagram import logs
from fesdiagram.errors import UserInputError
from fesdiagram.logs.c3d_export import export_c3d
from systems.markers import MARKER_LABELS, MARKER_PORT_SIZE, NUM_MARKERS, marker_slice

N = 250  # 2.5 s at 100 Hz
HEEL_STRIKES = {"left": [20, 130], "right": [75, 185]}
TOE_OFFS = {"left": [90, 200], "right": [35, 145]}


def _log(tmp_path: Path, *, with_truth: bool = True) -> Path:
    rng = np.random.default_rng(0)
    t = np.arange(N) * 0.01
    markers = rng.uniform(-1.0, 1.0, (N, MARKER_PORT_SIZE))
    markers[40:50, 0:3] = np.nan  # LMTP1 occluded for 0.1 s
    a: dict[str, np.ndarray] = {
        "t": t,
        "markers": markers,
        "marker_labels": np.asarray(MARKER_LABELS),
        "marker_age_s": np.zeros(N),
        "supervisor/fault": np.zeros(N, np.int32),
    }
    for leg in ("left", "right"):
        a[f"{leg}/clearance_m"] = np.linspace(0.0, 0.05, N)
        a[f"{leg}/clearance_valid"] = np.ones(N, np.int8)
        for key in ("phase", "toe_off", "heel_strike", "mid_stance", "stimulated_cycle"):
            a[f"{leg}/{key}"] = np.zeros(N, np.int8)
        a[f"{leg}/cycle_index"] = np.zeros(N, np.int32)
        a[f"{leg}/heel_strike"][HEEL_STRIKES[leg]] = 1
        a[f"{leg}/toe_off"][TOE_OFFS[leg]] = 1
        for key in ("clearance_true_m", "hip_deg", "knee_deg", "ankle_deg"):
            a[f"{leg}/{key}"] = np.zeros(N) if with_truth else np.full(N, np.nan)
        if with_truth:
            a[f"true/{leg}/heel_strike"] = np.zeros(N, np.int8)
            a[f"true/{leg}/toe_off"] = np.zeros(N, np.int8)
            a[f"true/{leg}/swing"] = np.zeros(N, np.int8)
            a[f"true/{leg}/heel_strike"][[h + 1 for h in HEEL_STRIKES[leg]]] = 1
    for i, ch in enumerate(("ta_left", "ta_right", "gs_left", "gs_right")):
        a[f"{ch}/pulse_width_us"] = np.full(N, 100.0 * (i + 1))
        a[f"{ch}/current_ma"] = np.full(N, 25.0)
        a[f"{ch}/charge_mc"] = np.linspace(0.0, 0.1 * (i + 1), N)
    return logs.save(tmp_path / "run.npz", a, scenario_yaml="name: run\n",
                     participant_yaml="name: P01\n")


def test_points_are_labelled_markers_in_mm(tmp_path: Path) -> None:
    path = export_c3d(_log(tmp_path), tmp_path / "run.c3d")
    c3d = ezc3d.c3d(str(path))
    source = logs.load(tmp_path / "run.npz")
    assert c3d["parameters"]["POINT"]["LABELS"]["value"] == list(MARKER_LABELS)
    assert c3d["parameters"]["POINT"]["UNITS"]["value"] == ["mm"]
    assert c3d["parameters"]["POINT"]["RATE"]["value"][0] == pytest.approx(100.0)
    points = c3d["data"]["points"]
    assert points.shape == (4, NUM_MARKERS, N)
    # metres -> millimetres, marker-major xyz (RASI is the 10th marker, columns 27..29; RANK,
    # the right lateral malleolus, the last one, columns 33..35).
    for label in ("RASI", "RANK"):
        expected = source.markers[:, marker_slice(label)].T * 1000.0
        assert np.allclose(points[:3, MARKER_LABELS.index(label), :], expected, atol=1e-3)
    # An occluded sample stays a gap.
    assert np.isnan(points[0, 0, 45]) and not np.isnan(points[0, 0, 39])


def test_analog_channels_and_rate(tmp_path: Path) -> None:
    c3d = ezc3d.c3d(str(export_c3d(_log(tmp_path), tmp_path / "run.c3d")))
    labels = c3d["parameters"]["ANALOG"]["LABELS"]["value"]
    units = dict(zip(labels, c3d["parameters"]["ANALOG"]["UNITS"]["value"], strict=True))
    # One analog sample per frame: the same 100 Hz.
    assert c3d["parameters"]["ANALOG"]["RATE"]["value"][0] == pytest.approx(100.0)
    for ch in ("ta_left", "ta_right", "gs_left", "gs_right"):
        assert units[f"{ch}_pw"] == "us" and units[f"{ch}_charge"] == "mC"
    assert units["right_clearance"] == "mm" and units["left_clearance_true"] == "mm"
    analogs = c3d["data"]["analogs"][0]
    # gs_left (third channel) was 300 us throughout; clearance in mm.
    assert np.allclose(analogs[labels.index("gs_left_pw")], 300.0)
    assert analogs[labels.index("left_clearance")][-1] == pytest.approx(50.0, abs=1e-3)


def test_events_are_foot_strike_and_foot_off_per_side(tmp_path: Path) -> None:
    c3d = ezc3d.c3d(str(export_c3d(_log(tmp_path), tmp_path / "run.c3d")))
    event = c3d["parameters"]["EVENT"]
    labels = event["LABELS"]["value"]
    contexts = event["CONTEXTS"]["value"]
    times = event["TIMES"]["value"][1]
    assert event["USED"]["value"][0] == 8  # 2 strikes + 2 offs per leg
    got = sorted(zip(contexts, labels, np.round(times, 6), strict=True))
    expected = sorted(
        [("Left", "Foot Strike", 0.2), ("Left", "Foot Strike", 1.3), ("Left", "Foot Off", 0.9),
         ("Left", "Foot Off", 2.0), ("Right", "Foot Strike", 0.75), ("Right", "Foot Strike", 1.85),
         ("Right", "Foot Off", 0.35), ("Right", "Foot Off", 1.45)]
    )
    assert got == expected


def test_true_events_option(tmp_path: Path) -> None:
    c3d = ezc3d.c3d(str(export_c3d(_log(tmp_path), tmp_path / "t.c3d", events="true")))
    times = sorted(np.round(c3d["parameters"]["EVENT"]["TIMES"]["value"][1], 6))
    # The true heel strikes are one sample after the detected ones in this log; no true toe-off.
    assert times == [0.21, 0.76, 1.31, 1.86]
    no_truth = _log(tmp_path / "x" if (tmp_path / "x").mkdir() is None else tmp_path,
                    with_truth=False)
    with pytest.raises(UserInputError, match="true/left/heel_strike"):
        export_c3d(no_truth, tmp_path / "u.c3d", events="true")
