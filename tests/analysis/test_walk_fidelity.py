"""Swing-profile features (MX1, MTC, MX2), walk features of a log, and the validation bands."""

from __future__ import annotations

import numpy as np
import pytest

from fesdiagram.analysis.fidelity_bands import BANDS
from fesdiagram.analysis.walk_fidelity import WalkFeatures, walk_features
from fesdiagram.studies.validation import Row, ValidationResult, evaluate
from systems.clearance_profile import MIN_PROMINENCE_M, swing_profile_features
from systems.markers import MARKER_PORT_SIZE

S = np.linspace(0.0, 1.0, 41)


def bumpy(mx1: float = 0.03, mtc: float = 0.013, mx2: float = 0.055) -> np.ndarray:
    """A clearance over swing with MX1 at 20 %, MTC at 50 %, MX2 at 90 % (piecewise cosine)."""
    return np.interp(S, [0.0, 0.2, 0.5, 0.9, 1.0], [0.0, mx1, mtc, mx2, 0.04])


def test_features_of_a_healthy_shaped_swing():
    f = swing_profile_features(S, bumpy())
    assert f.has_mtc
    assert f.mtc_m == pytest.approx(0.013) and f.mtc_at == pytest.approx(0.5)
    assert f.mx1_m == pytest.approx(0.03) and f.mx1_at == pytest.approx(0.2)
    assert f.mx2_m == pytest.approx(0.055) and f.mx2_at == pytest.approx(0.9)


def test_a_rising_swing_has_no_mtc():
    # Clearance that only rises through mid-swing (today's walker at 0.7 m/s) has no MTC, and
    # then no MX1 or MX2 either.
    f = swing_profile_features(S, np.linspace(0.0, 0.06, len(S)))
    assert not f.has_mtc and np.isnan(f.mx1_m) and np.isnan(f.mx2_m)


def test_a_ripple_below_the_prominence_is_not_an_mtc():
    c = np.linspace(0.0, 0.06, len(S))
    c[20] -= 0.6 * MIN_PROMINENCE_M + (c[20] - c[19])  # a dip shallower than the prominence
    assert not swing_profile_features(S, c).has_mtc
    c[20] = c[19] - 2 * MIN_PROMINENCE_M  # deeper: a distinct minimum
    assert swing_profile_features(S, c).has_mtc


def test_minimum_outside_mid_swing_is_not_an_mtc():
    # A minimum at 10 % of swing (the toe still leaving the belt) is not the MTC (20-80 %).
    c = np.interp(S, [0.0, 0.05, 0.1, 1.0], [0.0, 0.02, 0.01, 0.06])
    assert not swing_profile_features(S, c).has_mtc


def synthetic_log(cycles: int = 8, n_cycle: int = 110, to: int = 66) -> dict[str, np.ndarray]:
    """A two-leg log of identical cycles: heel strike every ``n_cycle`` samples, toe-off at
    ``to``; the swing clearance is :func:`bumpy`, stance 0."""
    n = cycles * n_cycle + 1
    t = np.arange(n) * 0.01
    out: dict[str, np.ndarray] = {"t": t, "markers": np.zeros((n, MARKER_PORT_SIZE))}
    for leg in ("left", "right"):
        c = np.zeros(n)
        hs = np.zeros(n)
        tof = np.zeros(n)
        for k in range(cycles):
            a = k * n_cycle
            hs[a] = 1
            tof[a + to] = 1
            c[a + to : a + n_cycle + 1] = np.interp(
                np.linspace(0, 1, n_cycle - to + 1), S, bumpy()
            )
        hs[-1] = 1
        out[f"{leg}/clearance_true_m"] = c
        out[f"{leg}/clearance_m"] = c
        out[f"{leg}/clearance_valid"] = np.ones(n)
        out[f"true/{leg}/heel_strike"] = hs
        out[f"true/{leg}/toe_off"] = tof
        out[f"{leg}/hip_deg"] = np.full(n, 10.0)
    return out


def test_walk_features_of_a_synthetic_log():
    f = walk_features(synthetic_log(), "syn", kind="walker")
    # 8 cycles per leg, the first one skipped (the walker's feed-forward starts at rest).
    assert f.swings == 2 * 7
    assert f.share_with_mtc == 1.0
    np.testing.assert_allclose(f.mtc_m, 0.013, atol=2e-4)
    # Toe-off at sample 66 of 110: 60 % of the cycle.
    np.testing.assert_allclose(f.toe_off_pct, 60.0)
    assert f.worst_true_clearance_m == 0.0
    # Identical strides: CV 0.
    np.testing.assert_allclose(f.stride_cv, 0.0, atol=1e-12)


def test_recording_swings_without_clearance_are_not_counted():
    log = synthetic_log()
    for leg in ("left", "right"):
        log[f"{leg}/clearance_valid"] = np.zeros_like(log["t"])
        log[f"recording/{leg}/heel_strike"] = log[f"true/{leg}/heel_strike"]
        log[f"recording/{leg}/toe_off"] = log[f"true/{leg}/toe_off"]
    f = walk_features(log, "rec", kind="recording")
    # No shoe-fit clearance: no swing counts for the shoe-fit features, but the toe marker
    # (all zero here, so flat) still yields its swings.
    assert f.swings == 0 and np.isnan(f.share_with_mtc)
    assert len(f.toe_marker_profiles) == 2 * 8


def walker(condition: str, speed: float, slope: float, mtc: float, **kw) -> WalkFeatures:
    w = WalkFeatures("w", "walker", speed, slope, condition, "P")
    n = 40
    w.mtc_m = [mtc] * n
    w.mtc_at = [0.5] * n
    w.mx1_m = [0.03] * n
    w.mx1_at = [0.2] * n
    w.mx2_m = [0.055] * n
    w.mx2_at = [0.9] * n
    w.mtc_sd_per_leg_m = [0.003, 0.003]
    w.swing_profiles = [np.interp(np.linspace(0, 1, 51), S, bumpy(mtc=mtc))]
    w.toe_off_pct = [61.5 if speed < 1.0 else 60.5] * n
    w.stride_cv = [0.02, 0.02]
    w.worst_true_clearance_m = kw.get("worst", 0.0)
    w.estimate_cycles = [np.full(101, -0.01)]  # a rigid-shoe dip of 10 mm at push-off
    w.swings = n
    w.swing_mean_deg = {"hip": [25.0 + kw.get("flex", 0.0)], "knee": [35.0 + kw.get("flex", 0.0)]}
    # the stance on the belt (issue 23): the heel within 10 mm/s of the belt in foot-flat, no
    # dragged toe-off, the pelvis moving 4 mm per stride
    w.flat_heel_speed_m_s = list(kw.get("heel", np.linspace(-0.01, 0.01, 200)))
    w.toe_offs, w.dragged_toe_offs = n, kw.get("dragged", 0)
    w.pelvis_excursion_m = [0.004] * n
    return w


def cohort(worst: float = 0.0) -> list[WalkFeatures]:
    out = []
    for speed in (0.7, 1.2):
        for slope, mtc in ((-5.0, 0.02), (0.0, 0.014), (5.0, 0.01)):
            out.append(walker("fes_off", speed, slope, mtc))
            out.append(walker("fd", speed, slope, mtc - 0.006, flex=2.0, worst=worst))
    return out


def test_evaluate_passes_a_walker_inside_every_band():
    rows = evaluate(cohort(), [])
    assert rows and all(r.passed for r in rows), [r for r in rows if not r.passed]
    # One row per band and group it applies to, plus the cross-group checks.
    assert {r.metric for r in rows} >= {b.metric for b in BANDS}


def test_evaluate_fails_a_stance_foot_off_the_belt_or_a_dragged_toe_off():
    # the walker before issue 23: its stance heel moved relative to the belt by -0.15 to
    # +0.40 m/s in foot-flat, and 3-5 % of its toe-offs dragged
    slipping = [walker(w.condition, w.speed_m_s, w.slope_deg, w.mtc_m[0],
                       flex=2.0 if w.condition == "fd" else 0.0,
                       heel=np.linspace(-0.15, 0.40, 200), dragged=2) for w in cohort()]
    failed = {r.metric.split(",")[0] for r in evaluate(slipping, []) if not r.passed}
    assert failed == {"stance heel speed relative to the belt in foot-flat",
                      "dragged toe-offs (toe moving forward relative to the pelvis before the "
                      "toe-off)"}


def test_evaluate_fails_a_foot_through_the_belt():
    rows = evaluate(cohort(worst=-0.01), [])
    bad = [r for r in rows if not r.passed]
    # -10 mm is below the -2 mm band in every FD group (6), and nothing else fails.
    assert len(bad) == 6, [(r.metric, r.group) for r in bad]
    assert {r.metric for r in bad} == {"worst true clearance, any sample"}
    result = ValidationResult(rows, cohort(), [], [])
    assert not result.passed
    assert ValidationResult([Row("m", "g", "b", "s", 1.0, True)], [], [], []).passed
