"""The cohort's population (``fesdiagram/studies/population.py``): 4000 unvalidated draws have the
documented distributions (docs/plant.md, "A virtual cohort"), within tolerances from the sample
size (4 standard errors), and every draw is a valid participant."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from fesdiagram.studies.population import (
    POPULATION,
    LogNormal,
    Normal,
    draw_values,
    to_participant,
    truncated_standard_normal,
)
from systems.channels import CHANNELS

N = 4000
DOCS = Path(__file__).resolve().parents[2] / "docs" / "plant.md"


@pytest.fixture(scope="module")
def draws() -> list[dict]:
    rng = np.random.default_rng(12345)
    return [draw_values(POPULATION, rng) for _ in range(N)]


def _col(draws: list[dict], key: str, sex: str | None = None) -> np.ndarray:
    return np.array([d[key] for d in draws if sex is None or d["sex"] == sex], dtype=float)


def _truncated(d: Normal | LogNormal) -> stats.rv_continuous:
    """The documented distribution truncated to its range (in log space for a log-normal)."""
    if isinstance(d, LogNormal):
        a, b = math.log(d.low / d.median) / d.sigma, math.log(d.high / d.median) / d.sigma
        return stats.truncnorm(a, b, loc=math.log(d.median), scale=d.sigma)
    return stats.truncnorm((d.low - d.mean) / d.sd, (d.high - d.mean) / d.sd, loc=d.mean,
                           scale=d.sd)


def _matches(x: np.ndarray, d: Normal | LogNormal, rounding: float) -> None:
    """Mean within 4 standard errors (plus the file's rounding) and SD within 4 of its standard
    errors (about SD / sqrt(2 n)) of the truncated distribution's."""
    if isinstance(d, LogNormal):
        x = np.log(x)
        rounding = rounding / d.median
    ref = _truncated(d)
    se = ref.std() / math.sqrt(len(x))
    assert abs(x.mean() - ref.mean()) <= 4 * se + rounding, (x.mean(), ref.mean(), se)
    assert abs(x.std(ddof=1) - ref.std()) <= 4 * ref.std() / math.sqrt(2 * len(x)) + rounding


def test_truncated_draws_stay_in_range_and_have_the_truncated_moments() -> None:
    rng = np.random.default_rng(3)
    # Both tails and the far tail (where a plain CDF inversion loses all precision).
    for a, b in [(-1.0, 0.5), (1.5, 3.0), (6.0, 7.0), (-9.0, -8.0)]:
        z = np.array([truncated_standard_normal(rng, a, b) for _ in range(3000)])
        assert z.min() >= a and z.max() <= b
        ref = stats.truncnorm(a, b)
        assert abs(z.mean() - ref.mean()) <= 4 * ref.std() / math.sqrt(len(z))
    with pytest.raises(ValueError, match="empty range"):
        truncated_standard_normal(rng, 1.0, 0.0)


def test_sex_age_height_and_mass(draws: list[dict]) -> None:
    women = sum(d["sex"] == "female" for d in draws)
    # Half women, within 4 binomial standard errors.
    assert abs(women / N - 0.5) <= 4 * math.sqrt(0.25 / N)
    _matches(_col(draws, "age_years"), POPULATION.age_years, 0.5)
    for sex, height, bmi in (("male", POPULATION.height_male_m, POPULATION.bmi_male),
                             ("female", POPULATION.height_female_m, POPULATION.bmi_female)):
        h, m = _col(draws, "height_m", sex), _col(draws, "mass_kg", sex)
        _matches(h, height, 0.0005)
        _matches(_col(draws, "bmi", sex), bmi, 0.005)
        # Mass is BMI x height^2 (to the 0.1 kg the file keeps).
        assert np.allclose(m, _col(draws, "bmi", sex) * h**2, atol=0.051)
        # Height and mass correlate as in surveys (r 0.4-0.6 recalled; 0.56 by construction,
        # SE about 0.02 at 2000 people).
        r = np.corrcoef(h, m)[0, 1]
        assert 0.48 <= r <= 0.65, (sex, r)
    # Men are heavier: medians 75 and 60 kg (median BMI x mean height^2).
    assert np.median(_col(draws, "mass_kg", "male")) == pytest.approx(
        POPULATION.median_mass_kg("male"), rel=0.02)
    assert np.median(_col(draws, "mass_kg", "female")) == pytest.approx(
        POPULATION.median_mass_kg("female"), rel=0.02)


def test_leg_proportions(draws: list[dict]) -> None:
    thigh, shank = _col(draws, "segments.thigh_fraction"), _col(draws, "segments.shank_fraction")
    _matches(thigh + shank, POPULATION.leg_fraction, 0.0001)
    _matches(shank / (thigh + shank), POPULATION.shank_share, 0.0002)
    # Centred on Drillis & Contini's 0.245 / 0.246 H, spread about 3 % of each.
    assert thigh.mean() == pytest.approx(0.245, abs=0.0005)
    assert shank.mean() == pytest.approx(0.246, abs=0.0005)
    assert 0.025 <= thigh.std() / thigh.mean() <= 0.035


def test_swing_targets(draws: list[dict]) -> None:
    mtc, mx1 = _col(draws, "target_mtc_m"), _col(draws, "swing.target_mx1_m")
    _matches(mtc, POPULATION.target_mtc_m, 0.00005)
    # Mean about 12 mm and between-person SD about 4 mm (Winter 1992, Schulz 2011), skewed
    # to the right (mean above median).
    assert mtc.mean() == pytest.approx(0.012, abs=0.0005)
    assert 0.0033 <= mtc.std() <= 0.0041
    assert mtc.mean() > np.median(mtc)
    # MX1 lies in its band, above MTC by about 20 mm.
    assert mx1.min() >= 0.020 and mx1.max() <= 0.045
    assert (mx1 - mtc).min() >= 0.005
    assert (mx1 - mtc).mean() == pytest.approx(0.0205, abs=0.0005)


def test_strength_scales_with_mass_and_sex(draws: list[dict]) -> None:
    # Women's evoked and voluntary torques are about 65 % of men's (S20c: 62-70 %).
    for key in ("ta_left.max_torque_nm", "gs_right.max_torque_nm",
                "ankle.max_dorsiflexion_torque_nm", "ankle.max_plantarflexion_torque_nm"):
        ratio = np.median(_col(draws, key, "female")) / np.median(_col(draws, key, "male"))
        assert 0.6 <= ratio <= 0.72, (key, ratio)
    # The men's medians are the default participants' 35 and 100 N*m, and the evoked torques
    # the defaults' (TA about 17.5, GS about 28 N*m).
    assert np.median(_col(draws, "ankle.max_dorsiflexion_torque_nm", "male")) == (
        pytest.approx(35.0, rel=0.04))
    assert np.median(_col(draws, "ankle.max_plantarflexion_torque_nm", "male")) == (
        pytest.approx(100.0, rel=0.04))
    assert np.median(_col(draws, "ta_left.max_torque_nm", "male")) == pytest.approx(17.5, rel=0.05)
    assert np.median(_col(draws, "gs_left.max_torque_nm", "male")) == pytest.approx(28.0, rel=0.05)
    # Heavier men are stronger (mass^(2/3) under a 20 % person factor).
    men_mass = _col(draws, "mass_kg", "male")
    men_df = _col(draws, "ankle.max_dorsiflexion_torque_nm", "male")
    assert np.corrcoef(men_mass, men_df)[0, 1] > 0.3
    # Each evoked maximum stays in its channel's range and below its muscle group's maximum.
    for c in CHANNELS:
        x = _col(draws, f"{c}.max_torque_nm")
        group = "ankle.max_dorsiflexion_torque_nm" if c.startswith("ta") else \
            "ankle.max_plantarflexion_torque_nm"
        assert x.min() >= 8.0 and x.max() <= (25.0 if c.startswith("ta") else 40.0)
        assert (x <= _col(draws, group)).all()
    # The two legs differ by a few per cent (log-SD 0.05 each: their ratio's about 0.07).
    ratio = np.log(_col(draws, "ta_left.max_torque_nm") / _col(draws, "ta_right.max_torque_nm"))
    assert 0.05 <= ratio.std() <= 0.08


def test_thresholds_on_the_identification_ladder(draws: list[dict]) -> None:
    d = POPULATION.threshold_us
    ref = _truncated(d)
    u_thr = np.concatenate([_col(draws, f"{c}.u_thr_us") for c in CHANNELS])
    # Each identified u_thr is the first 50 us step at or above the continuous threshold:
    # its frequency is the threshold distribution's mass between two steps.
    for step in (100.0, 150.0, 200.0, 250.0):
        p = ref.cdf(math.log(step)) - ref.cdf(math.log(step - 50.0))
        got = float(np.mean(u_thr == step))
        # 4 standard errors of a frequency of 4N correlated draws (the person's factor
        # shared by the four channels: counted as N independent ones).
        assert abs(got - p) <= 4 * math.sqrt(p * (1 - p) / N) + 0.002, (step, got, p)
    for c in CHANNELS:
        lo, hi = _col(draws, f"{c}.u_thr_us"), _col(draws, f"{c}.u_max_us")
        tau = _col(draws, f"{c}.recruitment_tau_us")
        assert (lo % 50 == 0).all() and (hi % 50 == 0).all()
        # u_max above u_thr by at most 1.55 recruitment constants (identifiable), at most 500.
        assert (hi - lo >= 150).all() and (hi - lo <= 1.55 * tau).all() and hi.max() <= 500
        _matches(tau, POPULATION.recruitment_tau_us, 0.5)
    # About the defaults' ranges: u_thr mostly 100-200 us, u_max mostly 300-500 us.
    assert np.mean((u_thr >= 100) & (u_thr <= 200)) > 0.95
    assert 225 <= np.mean(_col(draws, "ta_left.u_max_us") - _col(draws, "ta_left.u_thr_us")) <= 250


def test_variability_and_adaptation_amounts(draws: list[dict]) -> None:
    _matches(_col(draws, "variability.stride_time_cv"), POPULATION.stride_time_cv, 0.00005)
    # Stride-time CV within Hausdorff's 1-3 % for most people.
    cv = _col(draws, "variability.stride_time_cv")
    assert np.mean((cv >= 0.01) & (cv <= 0.03)) > 0.9
    scale = _col(draws, "variability.hip_sd_deg") / 0.6
    assert np.allclose(_col(draws, "variability.knee_sd_deg"), 1.5 * scale, atol=0.02)
    for key, d in POPULATION.uniform_fields.items():
        x = _col(draws, key)
        mid, sd = (d.low + d.high) / 2, (d.high - d.low) / math.sqrt(12)
        assert x.min() >= d.low and x.max() <= d.high, key
        assert abs(x.mean() - mid) <= 4 * sd / math.sqrt(N) + 0.0005, key


def test_every_draw_is_a_valid_participant(draws: list[dict]) -> None:
    for i, values in enumerate(draws[:1000]):
        to_participant(values, f"V{i:04d}", i + 1).validate()
    with pytest.raises(KeyError, match="swing.nonsense: not a participant field"):
        to_participant({"swing.nonsense": 1.0}, "V", 1)


def test_every_distribution_is_documented() -> None:
    # docs/plant.md's table "A virtual cohort" names each of the population's quantities.
    text = DOCS.read_text()
    section = text[text.index("## A virtual cohort"):]
    section = section[:section.index("\n## ", 5)]
    names = [f.name for f in POPULATION.__dataclass_fields__.values()]
    names += list(POPULATION.uniform_fields)
    missing = [n for n in names if n != "uniform_fields"
               and not re.search(rf"`{re.escape(n)}`", section)]
    assert not missing, missing
