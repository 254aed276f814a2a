"""Session calibration (systems/shoe_calibration.py): synthetic walks of a known shoe, and the
Qualisys recording in tests/data."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from systems.clearance_estimator import ClearanceEstimator
from systems.ground_plane import GroundPlane
from systems.markers import MARKER_LABELS, MARKER_PORT_SIZE, foot_marker_indices, map_labels
from systems.mocap.c3d_recording import LegEvents, MarkerRecording
from systems.mocap.label_map import label_map_from
from systems.mocap.progression import Progression
from systems.shoe import ShoeModel
from systems.shoe_calibration import (
    SessionCalibrationParams,
    calibrate_session,
    calibrate_shoe,
    estimate_floor,
    foot_flat_frames,
)

RATE = 100.0
DEFAULT_HEEL_HEIGHT_M = 0.045157  # systems/data/default_shoe.yaml: HEEL z, the lowest marker


def _ry(theta: float) -> np.ndarray:
    """Rotation about the shoe's y axis; theta > 0 pitches the toe down."""
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _smooth(u: float) -> float:
    u = min(max(u, 0.0), 1.0)
    return 0.5 - 0.5 * math.cos(math.pi * u)


def _right_poses(n: int, toe_x: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """Shoe poses (R, t) of a stylised step: flat 0-0.5 s at x = 0, heel rise about the
    toe tip 0.5-0.7 s, swing 0.7-1.2 s (1.3 m forward, 5 cm lift, toe up at the end), heel
    rocker 1.2-1.35 s, flat from 1.35 s at x = 1.3 m. The sole's flat part is on z = 0 when
    the shoe is flat."""
    poses = []
    # the rigid shoe rolls over its toe tip ``toe_x`` (a real foot rolls over the MTP joints
    # and bends the toes; a rigid shoe rolling over the MTP would push the toe markers below
    # their stance height, which no real recording shows)
    contact = np.array([toe_x, 0.0, 0.0])
    for k in range(n):
        t = k / RATE
        if t < 0.5:
            r, p = np.eye(3), np.zeros(3)
        elif t < 0.7:
            r = _ry(0.6 * _smooth((t - 0.5) / 0.2))
            p = contact - r @ contact
        elif t < 1.2:
            u = (t - 0.7) / 0.5
            theta = 0.6 + (-0.3 - 0.6) * _smooth(u)
            r = _ry(theta)
            start = contact - _ry(0.6) @ contact
            p = start + np.array([1.3 * _smooth(u), 0.0, 0.05 * math.sin(math.pi * u)])
            p[2] += (0.0 - start[2]) * _smooth(u)
        elif t < 1.35:
            r = _ry(-0.3 * (1.0 - _smooth((t - 1.2) / 0.15)))
            p = np.array([1.3, 0.0, 0.0])
        else:
            r, p = np.eye(3), np.array([1.3, 0.0, 0.0])
        poses.append((r, p))
    return poses


def synthetic_walk(
    right_markers: np.ndarray | None = None, *, missing: tuple[str, ...] = (), n: int = 201
) -> MarkerRecording:
    """A recording of the default right shoe (or ``right_markers``, (4, 3) shoe frame) walking
    one step over the floor z = 0, the left default shoe standing flat beside it."""
    right = ShoeModel.default("right").marker_positions if right_markers is None else right_markers
    left = ShoeModel.default("left").marker_positions + np.array([0.6, 0.25, 0.0])
    markers = np.full((n, MARKER_PORT_SIZE), np.nan)
    ri, li = foot_marker_indices("right"), foot_marker_indices("left")
    toe_x = max(0.29, float(right[:, 0].max()) + 0.05)
    for k, (r, p) in enumerate(_right_poses(n, toe_x)):
        lab = right @ r.T + p
        for j, i in enumerate(ri):
            markers[k, 3 * i : 3 * i + 3] = lab[j]
        for j, i in enumerate(li):
            markers[k, 3 * i : 3 * i + 3] = left[j]
    label_map = label_map_from(map_labels(MARKER_LABELS), "recording")
    for label in missing:
        label_map[label] = {"raw": "", "kind": "missing", "note": "test"}
        i = MARKER_LABELS.index(label)
        markers[:, 3 * i : 3 * i + 3] = np.nan
    return MarkerRecording(
        t=np.arange(n) / RATE,
        markers=markers,
        rate_hz=RATE,
        label_map=label_map,
        events={"left": LegEvents(), "right": LegEvents()},
        source="synthetic",
        progression=Progression("+X", "given"),
    )


EXACT = SessionCalibrationParams(marker_height_m=DEFAULT_HEEL_HEIGHT_M)


def test_foot_flat_frames_are_the_flat_intervals() -> None:
    flat = foot_flat_frames(synthetic_walk(), "right")
    t = np.arange(len(flat)) / RATE
    # flat standing at 0-0.5 s and from 1.35 s; heel rise and swing (0.55-1.3 s) are not flat
    assert flat[(t > 0.05) & (t < 0.45)].all()
    assert flat[t > 1.45].all()
    assert not flat[(t > 0.55) & (t < 1.3)].any()


def test_floor_is_found_at_the_true_height() -> None:
    floor = estimate_floor(synthetic_walk(), EXACT)
    # the walk's floor is z = 0 and the lowest marker (HEEL) is 45.157 mm above the sole
    assert floor.plane.offset_m == pytest.approx(0.0, abs=1e-9)
    np.testing.assert_allclose(floor.plane.normal, [0.0, 0.0, 1.0])
    # both stances are at z = 0: the fitted slope along X is 0
    assert floor.fitted_tilt_deg == pytest.approx(0.0, abs=1e-6)


def test_template_recovers_the_walking_shoe() -> None:
    cal = calibrate_shoe(synthetic_walk(), "right", params=EXACT)
    default = ShoeModel.default("right")
    # a rigid shoe: every frame fits the template exactly
    assert np.nanmax(cal.residual_m) < 1e-9
    # the session frame is the default's up to its HEEL->PP2 axis (0.115 mm off its x axis over
    # 240 mm: 0.03 deg), so the markers agree to a fraction of a millimetre
    np.testing.assert_allclose(cal.shoe.marker_positions, default.marker_positions, atol=5e-4)
    # same HEEL->MTP distance: no stretch
    assert cal.length_scale == pytest.approx(1.0, abs=1e-3)
    assert cal.shoe.length_m == pytest.approx(default.length_m, abs=1e-3)


def test_session_clearance_equals_the_true_clearance() -> None:
    recording = synthetic_walk()
    calibration = calibrate_session(recording, EXACT)
    truth = ClearanceEstimator(ShoeModel.default("right"), GroundPlane.from_slope(0.0), "right")
    session = ClearanceEstimator(calibration.shoe("right"), calibration.floor.plane, "right")
    true_c = np.array([truth.estimate(m) for m in recording.markers])
    est_c = np.array([session.estimate(m) for m in recording.markers])
    # both valid everywhere (rigid markers), and the same sole over the same floor to < 1 mm
    assert (est_c[:, 1] == 1.0).all() and (true_c[:, 1] == 1.0).all()
    np.testing.assert_allclose(est_c[:, 0], true_c[:, 0], atol=1e-3)
    # the swing lifts the toe: the clearance is well above zero mid-swing (t = 0.95 s)
    assert est_c[95, 0] > 0.02


@pytest.mark.parametrize("height_m", [0.0, 0.01, 0.03])
def test_foot_flat_clearance_is_zero_for_any_marker_height(height_m: float) -> None:
    recording = synthetic_walk()
    calibration = calibrate_session(recording, SessionCalibrationParams(marker_height_m=height_m))
    est = ClearanceEstimator(calibration.shoe("right"), calibration.floor.plane, "right")
    flat = calibration.floor.flat_frames["right"]
    c = np.array([est.estimate(m)[0] for m in recording.markers[flat]])
    # the sole is put on the floor in foot-flat frames, whatever the assumed marker height
    np.testing.assert_allclose(c, 0.0, atol=1e-6)


def test_shorter_foot_stretches_the_mesh() -> None:
    default = ShoeModel.default("right")
    heel_x = default.marker_positions[3, 0]
    short = default.marker_positions.copy()
    short[:, 0] = heel_x + 0.9 * (short[:, 0] - heel_x)  # 10 % shorter HEEL -> forefoot
    cal = calibrate_shoe(synthetic_walk(short), "right", params=EXACT)
    # HEEL -> MTP midpoint 10 % shorter than the default shoe's: the mesh is stretched by 0.9
    assert cal.length_scale == pytest.approx(0.9, abs=1e-3)
    assert cal.shoe.length_m == pytest.approx(0.9 * default.length_m, abs=1e-3)


def test_implausible_foot_length_is_refused() -> None:
    default = ShoeModel.default("right")
    heel_x = default.marker_positions[3, 0]
    long = default.marker_positions.copy()
    long[:, 0] = heel_x + 1.5 * (long[:, 0] - heel_x)
    # 1.5 times the default HEEL -> MTP distance is beyond the allowed 1 +- 0.25
    with pytest.raises(ValueError, match="length"):
        calibrate_shoe(synthetic_walk(long), "right", params=EXACT)


def test_two_shoe_markers_give_no_session_shoe() -> None:
    recording = synthetic_walk(missing=("RMTP1", "RMTP5"))  # Plug-in Gait: TOE + HEE only
    with pytest.raises(ValueError, match="needs 3"):
        calibrate_shoe(recording, "right")
    calibration = calibrate_session(recording)
    # the right leg cannot be calibrated and says why; the left one (4 markers) can
    assert calibration.shoes["right"] is None
    assert "2 recorded shoe marker" in calibration.reasons["right"]
    assert calibration.shoes["left"] is not None


@settings(max_examples=30)
@given(st.sets(st.sampled_from(["RMTP1", "RMTP5", "RPP2", "RHEEL", "LMTP1", "LMTP5", "LPP2"])))
def test_a_leg_gets_a_shoe_only_with_three_markers_and_a_heel(missing: set[str]) -> None:
    calibration = calibrate_session(synthetic_walk(missing=tuple(sorted(missing))))
    for leg, prefix in (("left", "L"), ("right", "R")):
        have = {f"{prefix}{n}" for n in ("MTP1", "MTP5", "PP2", "HEEL")} - missing
        possible = len(have) >= 3 and f"{prefix}HEEL" in have
        # never an exception: a leg that cannot be calibrated has no shoe and a reason, so its
        # clearance stays invalid (the supervisor then keeps its stimulation at zero)
        assert (calibration.shoes[leg] is not None) == possible, (leg, sorted(have))
        assert (leg in calibration.reasons) == (not possible)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("marker_height_m", -0.01),
        ("flat_band_m", 0.0),
        ("flat_vertical_speed_m_s", 2.0),
        ("low_percentile", 60.0),
        ("max_length_change", 1.0),
        ("iterations", 0),
        ("min_flat_frames", 0),
    ],
)
def test_bad_parameters_are_refused(field: str, value: float) -> None:
    # each parameter is range-checked and the message names it
    with pytest.raises(ValueError, match=field):
        SessionCalibrationParams(**{field: value})


# ------------------------------------------------------------------------------ real data


@pytest.fixture(scope="module")
def qualisys(real_data):
    from systems.mocap import read_c3d

    return read_c3d(real_data / "c3d-qualisys-fm1fm5" / "Qualisys.c3d").resampled()


def _default_residuals(recording: MarkerRecording, leg: str) -> np.ndarray:
    shoe = ShoeModel.default(leg)
    idx = list(foot_marker_indices(leg))
    out = []
    for row in recording.markers.reshape(recording.num_frames, -1, 3)[:, idx]:
        if np.isfinite(row).all():
            out.append(shoe.register(row).residual_m)
    return np.array(out)


def test_qualisys_session_shoes_fit_where_the_default_does_not(qualisys) -> None:
    calibration = calibrate_session(qualisys)
    for leg in ("left", "right"):
        cal = calibration.shoes[leg]
        assert cal is not None
        # the session template fits >= 90 % of frames within the estimator's 5 mm (measured
        # 95 % left, 97 % right); the default shoe's median residual is above 5 mm (~15 mm)
        assert cal.fraction_within(0.005) >= 0.9
        assert np.median(_default_residuals(qualisys, leg)) > 0.005


def test_qualisys_swing_clearance_moves_little_with_marker_height(qualisys) -> None:
    def min_swing(height_m: float) -> float:
        cal = calibrate_session(qualisys, SessionCalibrationParams(marker_height_m=height_m))
        est = ClearanceEstimator(cal.shoe("left"), cal.floor.plane, "left")
        c = np.array([est.estimate(m) for m in qualisys.markers])
        c = np.where(c[:, 1] > 0, c[:, 0], np.nan)
        # left swing: recorded toe-off 0.64 s -> heel strike 1.015 s; MTC after the toe lift
        swing = c[64:102]
        k = int(np.nanargmax(swing[: len(swing) // 2]))
        return float(np.nanmin(swing[k:]))

    low, high = min_swing(0.01), min_swing(0.03)
    # floor and sole move together with the assumed marker height: only the lever arm of the
    # foot's rotation remains, well under a quarter of the 20 mm change (measured ~1.7 mm)
    assert abs(high - low) < 0.005
