"""Reading every real C3D recording (tests/data) into the marker layout, gaps and events."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from systems.markers import MARKER_LABELS, NUM_MARKERS, marker_slice
from systems.mocap.c3d_recording import C3dReadOptions, read_c3d, unit_scale
from tests.systems.mocap.c3d_helpers import raw_points, write_c3d

# Per real recording: rate, frames, t0 (first_frame / rate), lab walking direction, the raw
# label read for each mapped layout marker ("*" = PP2 placed from MTP1/MTP5/HEEL), whether each
# leg can give a valid clearance (>= 3 recorded shoe markers), and the events listed in the
# folder's PROVENANCE.md (absolute s, leg, kind).
HS, TO = "heel_strike", "toe_off"
EXPECTED = {
    "c3d-c3dorg-gait/PlugInC3D.c3d": dict(
        rate=60.0, frames=281, t0=0.0, direction="+X", clearance=(False, False),
        raw={"LPP2": "LTOE", "LHEEL": "LHEE", "RPP2": "RTOE", "RHEEL": "RHEE",
             "LASI": "LASI", "RASI": "RASI", "LANK": "LANK", "RANK": "RANK"},
        events=[(1.117, "right", HS), (1.300, "left", TO), (1.800, "left", HS),
                (1.917, "right", TO), (2.317, "right", HS), (2.467, "left", TO),
                (3.017, "left", HS), (3.100, "right", TO)],
    ),
    "c3d-c3dorg-gait/gait-pig.c3d": dict(
        rate=50.0, frames=142, t0=0.0, direction="+X", clearance=(False, False),
        raw={"LPP2": "A22:LTOE", "RPP2": "A22:RTOE", "LASI": "A22:LASI", "RASI": "A22:RASI",
             "LANK": "A22:LANK", "RANK": "A22:RANK"},
        events=[(0.570, "left", HS), (1.036, "right", HS), (1.153, "left", TO),
                (1.520, "left", HS), (1.611, "right", TO), (2.000, "right", HS),
                (2.120, "left", TO), (2.480, "left", HS), (2.600, "right", TO)],
    ),
    "c3d-c3dorg-gait/Walking_Hybrid_1_1.c3d": dict(
        rate=240.0, frames=672, t0=289 / 240, direction="+X", clearance=(True, True),
        raw={"LMTP1": "L_MT_1", "LMTP5": "L_MT_5", "LPP2": "*", "LHEEL": "L_HEEL",
             "RMTP1": "R_MT_1", "RMTP5": "R_MT_5", "RPP2": "*", "RHEEL": "R_HEEL",
             "LASI": "L_ASIS", "RASI": "R_ASIS"},
        events=[],
    ),
    # c3d-c3dorg-gait-more: subject-prefixed labels whose heel trajectories are empty
    # (sub_labels), lower-case event labels (Vicon_analysis), no heel marker (the other three)
    "c3d-c3dorg-gait-more/sub_labels.c3d": dict(
        rate=60.0, frames=333, t0=0.0, direction="-X", clearance=(False, False),
        raw={"LPP2": "Matt:LTOE", "LHEEL": "Matt:LHEE", "RPP2": "Matt:RTOE",
             "RHEEL": "Matt:RHEE", "LASI": "Matt:LASI", "RASI": "Matt:RASI",
             "LANK": "Matt:LANK", "RANK": "Matt:RANK"},
        missing=("LHEEL", "RHEEL"),
        events=[(1.041, "left", HS), (1.433, "right", TO), (1.883, "right", HS),
                (2.067, "left", TO), (2.467, "left", HS), (2.733, "right", TO),
                (3.200, "right", HS), (3.267, "left", TO)],
    ),
    "c3d-c3dorg-gait-more/Vicon_analysis.c3d": dict(
        rate=120.0, frames=694, t0=0.0, direction="+X", clearance=(False, False),
        raw={"LPP2": "LTOE", "RPP2": "RTOE", "LASI": "LASI", "RASI": "RASI",
             "LANK": "LANK", "RANK": "RANK"},
        events=[(1.625, "right", HS), (1.758, "left", TO), (2.150, "left", HS),
                (2.275, "right", TO), (2.668, "right", HS), (2.775, "left", TO),
                (3.196, "left", HS), (3.296, "right", TO), (3.708, "right", HS),
                (3.830, "left", TO), (4.225, "left", HS), (4.325, "right", TO),
                (4.742, "right", HS), (4.850, "left", TO), (5.250, "left", HS),
                (5.375, "right", TO), (5.600, "right", HS)],
    ),
    "c3d-c3dorg-gait-more/2198928.c3d": dict(
        rate=60.0, frames=189, t0=0.0, direction="+X", clearance=(False, False),
        raw={"LPP2": "LTOE", "RPP2": "RTOE", "LASI": "LASI", "RASI": "RASI",
             "LANK": "LANK", "RANK": "RANK"},
        events=[(0.288, "left", HS), (0.333, "right", TO), (0.675, "right", HS),
                (0.732, "left", TO), (1.083, "left", HS), (1.133, "right", TO),
                (1.450, "right", HS), (1.517, "left", TO)],
    ),
    "c3d-c3dorg-gait-more/gait-pig-nz.c3d": dict(
        rate=120.0, frames=301, t0=299 / 120, direction="-X", clearance=(False, False),
        raw={"LPP2": "LTOE", "RPP2": "RTOE", "LASI": "LASI", "RASI": "RASI",
             "LANK": "LANK", "RANK": "RANK"},
        events=[(3.133, "right", HS), (3.258, "left", TO), (3.633, "left", HS),
                (3.808, "right", TO), (4.225, "right", HS), (4.342, "left", TO),
                (4.721, "left", HS)],
    ),
    "c3d-gaitalytics-pig/test_small.c3d": dict(
        rate=100.0, frames=337, t0=2.48, direction="+X", clearance=(False, False),
        raw={"LPP2": "LTOE", "LHEEL": "LHEE", "RPP2": "RTOE", "RHEEL": "RHEE",
             "LASI": "LASI", "RASI": "RASI", "LANK": "LANK", "RANK": "RANK"},
        events=[(2.500, "right", TO), (2.890, "right", HS), (3.030, "left", TO),
                (3.420, "left", HS), (3.540, "right", TO), (3.980, "right", HS),
                (4.090, "left", TO), (4.480, "left", HS), (4.600, "right", TO),
                (5.010, "right", HS), (5.140, "left", TO), (5.530, "left", HS),
                (5.670, "right", TO)],
    ),
    "c3d-ktk-cgm21-walk/walk.c3d": dict(
        rate=100.0, frames=221, t0=1.52, direction="+Y", clearance=(False, False),
        raw={"LPP2": "LTOE", "LHEEL": "LHEE", "RPP2": "RTOE", "RHEEL": "RHEE",
             "LASI": "LASI", "RASI": "RASI", "LANK": "LANK", "RANK": "RANK"},
        events=[(1.661, "right", HS), (1.810, "left", TO), (2.224, "left", HS),
                (2.364, "right", TO), (2.740, "right", HS), (2.892, "left", TO),
                (3.330, "left", HS), (3.500, "right", TO)],
    ),
    "c3d-opensim-walking/walking2.c3d": dict(
        rate=250.0, frames=1249, t0=0.0, direction="+X", clearance=(True, True),
        raw={"LMTP1": "LMT1", "LPP2": "LMT2", "LHEEL": "LCAL", "RMTP1": "RMT1",
             "RPP2": "RMT2", "RHEEL": "RCAL", "LASI": "LASI", "RASI": "RASI",
             "LANK": "LLMAL", "RANK": "RLMAL"},
        events=[],
    ),
    "c3d-opensim-walking/walking5.c3d": dict(
        rate=250.0, frames=1103, t0=0.0, direction="-X", clearance=(True, True),
        raw={"LMTP1": "LMT1", "LPP2": "LMT2", "LHEEL": "LCAL", "RMTP1": "RMT1",
             "RPP2": "RMT2", "RHEEL": "RCAL", "LASI": "LASI", "RASI": "RASI",
             "LANK": "LLMAL", "RANK": "RLMAL"},
        events=[],
    ),
    "c3d-qualisys-fm1fm5/Qualisys.c3d": dict(
        rate=200.0, frames=340, t0=3.52, direction="+X", clearance=(True, True),
        raw={"LMTP1": "L_FM1", "LMTP5": "L_FM5", "LPP2": "*", "LHEEL": "L_FCC",
             "RMTP1": "R_FM1", "RMTP5": "R_FM5", "RPP2": "*", "RHEEL": "R_FCC",
             "LASI": "L_IAS", "RASI": "R_IAS", "LANK": "L_FAL", "RANK": "R_FAL"},
        events=[(3.590, "left", HS), (3.685, "right", TO), (4.050, "right", HS),
                (4.160, "left", TO), (4.535, "left", HS), (4.650, "right", TO),
                (5.030, "right", HS)],
    ),
}  # fmt: skip


@pytest.fixture(scope="module")
def recordings(real_data):
    return {name: read_c3d(real_data / name) for name in EXPECTED}


def test_every_real_recording_is_described(real_data) -> None:
    # A new recording in tests/data must get an expectation here (so it is checked too).
    found = {str(p.relative_to(real_data)) for p in real_data.glob("c3d-*/*.c3d")}
    assert found == set(EXPECTED)


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_rate_frames_labels_and_clearance(recordings, name: str) -> None:
    rec, exp = recordings[name], EXPECTED[name]
    assert rec.rate_hz == exp["rate"]  # POINT:RATE, kept as recorded
    assert rec.num_frames == exp["frames"]
    assert rec.start_time_s == pytest.approx(exp["t0"])  # header first_frame / rate
    assert rec.t[1] - rec.t[0] == pytest.approx(1.0 / exp["rate"])
    got = {k: ("*" if v["kind"] == "derived" else v["raw"]) for k, v in rec.label_map.items()}
    expected = {label: exp["raw"].get(label, "") for label in MARKER_LABELS}
    assert got == expected
    # a layout marker with no counterpart, or whose recorded label is never seen, is NaN in
    # every frame and "missing" in the label map (what replay prints and logs)
    missing = {label for label, raw in expected.items() if not raw} | set(exp.get("missing", ()))
    for label in MARKER_LABELS:
        assert (rec.label_map[label]["kind"] == "missing") == (label in missing), label
        if label in missing:
            assert np.isnan(rec.markers[:, marker_slice(label)]).all(), label
    assert (rec.clearance_possible("left"), rec.clearance_possible("right")) == exp["clearance"]


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_units_axes_and_sides(recordings, name: str) -> None:
    rec, exp = recordings[name], EXPECTED[name]
    assert rec.progression.direction == exp["direction"]
    assert rec.progression.method == "pelvis"  # all shipped files are overground
    m = rec.markers
    pelvis = 0.5 * (m[:, marker_slice("LASI")] + m[:, marker_slice("RASI")])
    ok = np.flatnonzero(np.isfinite(pelvis).all(axis=1))
    travel = pelvis[ok[-1]] - pelvis[ok[0]]
    # after rotation the walker progresses along +X by metres (PROVENANCE: 2-4.2 m) ...
    assert 1.5 < travel[0] < 4.5
    assert abs(travel[1]) < 0.5
    # ... with the left ASIS to the left (+Y) of the right one, by about a pelvis width
    dy = np.nanmedian(m[:, marker_slice("LASI")][:, 1] - m[:, marker_slice("RASI")][:, 1])
    assert 0.15 < dy < 0.35
    # mm -> m: ASIS about 0.8-1.05 m above the floor (0.53 m in 2198928.c3d: a child, the
    # force plates read about 220 N), shoe markers within 0.3 m of it
    assert 0.45 < np.nanmedian(pelvis[:, 2]) < 1.1
    heel_or_toe = m[:, marker_slice("RPP2")][:, 2]
    assert np.nanmedian(heel_or_toe) < 0.3


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_events_match_provenance(recordings, name: str) -> None:
    rec, exp = recordings[name], EXPECTED[name]
    for leg in ("left", "right"):
        for kind in (HS, TO):
            want = sorted(t - exp["t0"] for t, lg, k in exp["events"] if lg == leg and k == kind)
            got = getattr(rec.events[leg], kind)
            # PROVENANCE lists times to 1 ms; files store float32 seconds
            assert got == pytest.approx(want, abs=1.5e-3), (leg, kind)
    assert sum(e.count for e in rec.events.values()) == len(exp["events"])


def test_walk_c3d_progresses_along_lab_y_and_is_rotated(real_data, recordings) -> None:
    labels, pts, _ = raw_points(real_data / "c3d-ktk-cgm21-walk/walk.c3d")
    lasi = pts[:, labels.index("LASI"), :].T / 1000.0
    rec = recordings["c3d-ktk-cgm21-walk/walk.c3d"]
    got = rec.markers[:, marker_slice("LASI")]
    # +Y -> +X: layout x = lab y, layout y = -lab x, z unchanged
    assert np.allclose(got[:, 0], lasi[:, 1])
    assert np.allclose(got[:, 1], -lasi[:, 0])
    assert np.allclose(got[:, 2], lasi[:, 2])


def test_walking5_walks_towards_minus_x(real_data, recordings) -> None:
    labels, pts, _ = raw_points(real_data / "c3d-opensim-walking/walking5.c3d")
    rasi = pts[:, labels.index("RASI"), :].T / 1000.0
    got = recordings["c3d-opensim-walking/walking5.c3d"].markers[:, marker_slice("RASI")]
    # -X -> +X is a half turn about Z: x and y change sign
    assert np.allclose(got, rasi * [-1.0, -1.0, 1.0], equal_nan=True)


def test_zero_samples_are_gaps(real_data, recordings) -> None:
    labels, pts, _ = raw_points(real_data / "c3d-c3dorg-gait/Walking_Hybrid_1_1.c3d")
    rec = recordings["c3d-c3dorg-gait/Walking_Hybrid_1_1.c3d"]
    for raw_label, label in (("R_ASIS", "RASI"), ("L_MT_1", "LMTP1"), ("R_MT_5", "RMTP5")):
        zero = (pts[:, labels.index(raw_label), :] == 0.0).all(axis=0)
        got = rec.markers[:, marker_slice(label)]
        assert zero.sum() >= 88  # PROVENANCE: 8-346 zero frames per marker
        # exactly the (0, 0, 0) frames became NaN, and no zero triple is left
        assert np.array_equal(np.isnan(got).all(axis=1), zero)
    assert not (rec.markers.reshape(-1, NUM_MARKERS, 3) == 0.0).all(axis=2).any()


def test_nan_gaps_stay_nan_and_resampling_never_bridges_them(recordings) -> None:
    rec = recordings["c3d-opensim-walking/walking2.c3d"]
    out = rec.resampled(0.01)
    assert out.rate_hz == 100.0
    u = out.t * rec.rate_hz  # source frame position of each output sample
    i0 = np.floor(u + 1e-9).astype(int)
    on_frame = np.abs(u - i0) < 1e-9
    for label in ("LASI", "RMTP1", "LHEEL", "RPP2"):
        valid = np.isfinite(rec.markers[:, marker_slice(label)]).all(axis=1)
        assert valid.mean() < 0.7  # PROVENANCE: NaN for 40-60 % of frames
        # walking2's gaps are long (no one-frame gaps), so nothing is bridged: an output is
        # valid exactly when the source frame(s) it uses are valid
        expected = valid[i0] & (on_frame | valid[np.minimum(i0 + 1, len(valid) - 1)])
        got = np.isfinite(out.markers[:, marker_slice(label)]).all(axis=1)
        assert np.array_equal(got, expected), label


def test_pp2_stand_in_can_be_switched_off(real_data) -> None:
    rec = read_c3d(
        real_data / "c3d-qualisys-fm1fm5/Qualisys.c3d", C3dReadOptions(pp2_stand_in="none")
    )
    assert np.isnan(rec.markers[:, marker_slice("RPP2")]).all()
    assert rec.label_map["RPP2"]["raw"] == ""


def test_derived_pp2_sits_at_the_forefoot(recordings) -> None:
    rec = recordings["c3d-qualisys-fm1fm5/Qualisys.c3d"]
    m = rec.markers
    pp2, mtp1, mtp5, heel = (m[:, marker_slice(x)] for x in ("RPP2", "RMTP1", "RMTP5", "RHEEL"))
    foot = np.linalg.norm(0.5 * (mtp1 + mtp5) - heel, axis=1)
    ahead = np.linalg.norm(pp2 - heel, axis=1)
    # PP2 (toe) is farther from the heel than the metatarsal heads, by 2-8 cm (default shoe:
    # 5 cm), and stays within 8 cm of MTP1 in every frame
    assert np.all((ahead - foot > 0.02) & (ahead - foot < 0.08))
    assert np.all(np.linalg.norm(pp2 - mtp1, axis=1) < 0.08)


def test_label_map_yaml_for_the_log(recordings) -> None:
    rec = recordings["c3d-opensim-walking/walking2.c3d"]
    doc = yaml.safe_load(rec.label_map_yaml())
    assert doc["markers"]["LPP2"]["raw"] == "LMT2"
    assert "2nd metatarsal head" in doc["markers"]["LPP2"]["note"]  # substitution recorded
    assert doc["markers"]["LPP2"]["kind"] == "substitute"
    assert doc["markers"]["LASI"]["kind"] == "recorded"
    assert doc["markers"]["LMTP5"]["raw"] == ""  # no counterpart, NaN
    assert doc["markers"]["LMTP5"]["kind"] == "missing"
    assert doc["progression"] == "+X"
    assert doc["clearance_possible"] == {"left": True, "right": True}


def test_event_flags_on_the_control_grid(recordings) -> None:
    rec = recordings["c3d-gaitalytics-pig/test_small.c3d"]
    out = rec.resampled(0.01)
    flags = rec.event_flags(out.t)
    # all 13 events lie inside the 3.36 s recording: one flag each
    assert sum(int(f.sum()) for f in flags.values()) == 13
    # right toe-off at 2.50 s absolute = 0.02 s after the first frame (t0 = 2.48 s)
    assert flags["right/toe_off"][2] == 1


# -- synthetic files derived from a real recording ------------------------------------------


@pytest.fixture(scope="module")
def qualisys_raw(real_data):
    return raw_points(real_data / "c3d-qualisys-fm1fm5/Qualisys.c3d")


def test_units_in_metres_and_minus_y_progression(tmp_path, qualisys_raw, recordings) -> None:
    labels, pts, rate = qualisys_raw
    # turn the lab by -90 deg about Z (walking +X becomes -Y) and store metres
    turned = np.stack([pts[1], -pts[0], pts[2]]) / 1000.0
    path = write_c3d(tmp_path / "turned.c3d", labels, turned, rate, units="m")
    rec = read_c3d(path)
    assert rec.progression.direction == "-Y"
    ref = recordings["c3d-qualisys-fm1fm5/Qualisys.c3d"].markers
    assert np.allclose(rec.markers, ref, atol=1e-6, equal_nan=True)  # float32 storage


def test_treadmill_falls_back_to_foot_swing(tmp_path, qualisys_raw) -> None:
    labels, pts, rate = qualisys_raw
    i, j = labels.index("L_IAS"), labels.index("R_IAS")
    pelvis_x = 0.5 * (pts[0, i] + pts[0, j])
    n = pts.shape[2]
    trend = np.polyval(np.polyfit(np.arange(n), pelvis_x, 1), np.arange(n))
    belt = pts.copy()
    belt[0] -= trend  # the treadmill carries the walker back: no net pelvis travel
    path = write_c3d(tmp_path / "treadmill.c3d", labels, belt, rate)
    rec = read_c3d(path)
    assert rec.progression.direction == "+X"
    assert rec.progression.method == "foot_swing"
    # an explicit option wins (here it contradicts the data, so the sides check fails)
    with pytest.raises(ValueError, match="RIGHT of RASI"):
        read_c3d(path, C3dReadOptions(progression="-X"))
    warned = read_c3d(path, C3dReadOptions(progression="-X", require_left_of_right=False))
    assert warned.progression.method == "given"
    assert any(n.startswith("WARNING") for n in warned.notes)


def test_swapped_side_labels_are_refused(tmp_path, qualisys_raw) -> None:
    labels, pts, rate = qualisys_raw
    swapped = [{"L_IAS": "R_IAS", "R_IAS": "L_IAS"}.get(label, label) for label in labels]
    path = write_c3d(tmp_path / "swapped.c3d", swapped, pts, rate)
    with pytest.raises(ValueError, match="swapped L/R labels"):
        read_c3d(path)


def test_label_coded_and_context_events(tmp_path, qualisys_raw) -> None:
    labels, pts, rate = qualisys_raw
    events = [(0.10, "", "RTO"), (0.20, "Left", "foot strike"), (0.30, "General", "Foot Off"),
              (0.40, "RIGHT", "Foot Off"), (0.50, "", "Other")]  # fmt: skip
    path = write_c3d(tmp_path / "events.c3d", labels, pts, rate, events=events)
    rec = read_c3d(path)
    assert rec.events["right"].toe_off == pytest.approx((0.10, 0.40))
    assert rec.events["left"].heel_strike == pytest.approx((0.20,))
    # "General" context and unknown labels are not gait events of a leg
    assert any("2 event(s)" in n for n in rec.notes)


def test_unknown_units_and_bad_options_raise() -> None:
    with pytest.raises(ValueError, match="POINT:UNITS"):
        unit_scale("inch")
    assert unit_scale("MM") == 1e-3
    with pytest.raises(ValueError, match="progression"):
        C3dReadOptions(progression="Z")
    with pytest.raises(ValueError, match="pp2_stand_in"):
        C3dReadOptions(pp2_stand_in="mtp1")
