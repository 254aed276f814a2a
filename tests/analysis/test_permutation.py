"""Permutation tests: agreement with scipy, false-positive rate, power where a shift was put."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest
from scipy import stats

from fesdiagram.analysis.permutation import (
    contiguous_regions,
    pairwise_tests,
    permutation_test_paired,
    permutation_test_unpaired,
    random_group_labels,
)


def _welch(x, y, axis=-1):
    return stats.ttest_ind(x, y, equal_var=False, axis=axis).statistic


def _mean_diff(x, y, axis=-1):
    return np.mean(x, axis=axis) - np.mean(y, axis=axis)


@pytest.mark.parametrize("statistic, scipy_stat", [("mean_diff", _mean_diff), ("welch_t", _welch)])
def test_unpaired_exact_matches_scipy(statistic: str, scipy_stat) -> None:
    rng = np.random.default_rng(5)
    a = rng.normal(0.0, 1.0, (4, 7))
    b = rng.normal(0.8, 1.5, (5, 7))
    ours = permutation_test_unpaired(a, b, n_permutations=1000, statistic=statistic)
    # comb(9, 4) = 126 <= 1000 relabellings: both enumerate them all, so p agrees exactly.
    assert ours.exact and ours.n_permutations == 126
    ref = stats.permutation_test(
        (a, b), scipy_stat, permutation_type="independent", vectorized=True,
        n_resamples=np.inf, axis=0,
    )
    np.testing.assert_allclose(ours.statistic, ref.statistic, rtol=1e-10)
    np.testing.assert_allclose(ours.p, ref.pvalue, rtol=1e-12)


@pytest.mark.parametrize("statistic", ["mean_diff", "welch_t"])
def test_paired_exact_matches_scipy(statistic: str) -> None:
    rng = np.random.default_rng(6)
    a = rng.normal(0.0, 1.0, (6, 9))
    b = a + rng.normal(0.5, 1.0, (6, 9))

    def stat(x, y, axis=-1):
        d = x - y
        if statistic == "mean_diff":
            return d.mean(axis=axis)
        return stats.ttest_1samp(d, 0.0, axis=axis).statistic

    ours = permutation_test_paired(a, b, n_permutations=1000, statistic=statistic)
    # 2**6 = 64 sign flips <= 1000: enumerated exactly (scipy swaps each pair: the same flips).
    assert ours.exact and ours.n_permutations == 64
    ref = stats.permutation_test(
        (a, b), stat, permutation_type="samples", vectorized=True, n_resamples=np.inf, axis=0
    )
    np.testing.assert_allclose(ours.statistic, ref.statistic, rtol=1e-10)
    np.testing.assert_allclose(ours.p, ref.pvalue, rtol=1e-12)


def test_random_permutations_agree_with_scipy_within_monte_carlo_error() -> None:
    rng = np.random.default_rng(7)
    a = rng.normal(0.0, 1.0, (15, 5))
    b = rng.normal(np.array([0.0, 0.3, 0.6, 0.9, 1.2]), 1.0, (18, 5))
    ours = permutation_test_unpaired(a, b, n_permutations=4000, seed=1)
    assert not ours.exact  # comb(33, 15) is far above 4000
    ref = stats.permutation_test(
        (a, b), _welch, permutation_type="independent", vectorized=True, n_resamples=4000,
        axis=0, rng=np.random.default_rng(2),
    )
    # Two independent Monte Carlo estimates of the same p: SE <= sqrt(.25/4000) = 0.008 each,
    # so 0.04 is 3.5 combined standard errors.
    np.testing.assert_allclose(ours.p, ref.pvalue, atol=0.04)


def test_identical_distributions_give_the_expected_false_positive_rate() -> None:
    rng = np.random.default_rng(8)
    t_points = 1000
    a = rng.normal(size=(25, t_points))
    b = rng.normal(size=(25, t_points))
    r = permutation_test_unpaired(a, b, n_permutations=999, seed=4)
    # Pointwise: about alpha = 5 % of 1000 independent points (binomial SD 0.7 %): 2.5-8 %.
    assert 0.025 < r.significant.mean() < 0.08
    # Family-wise: the max statistic controls the error over the whole curve: none here.
    assert not r.significant_fwer.any()
    # p-values of a null are roughly uniform: mean 0.5 (SE 0.009).
    assert abs(r.p.mean() - 0.5) < 0.05


def test_a_shifted_region_is_found_where_it_was_shifted() -> None:
    rng = np.random.default_rng(9)
    a = rng.normal(size=(40, 101))
    b = rng.normal(size=(40, 101))
    b[:, 40:61] += 1.5  # 1.5 SD shift at cycle points 40..60
    for paired, n in ((False, 40), (True, 40)):
        test = permutation_test_paired if paired else permutation_test_unpaired
        r = test(a[:n], b[:n], n_permutations=2000, seed=2)
        found = np.flatnonzero(r.significant_fwer)
        # every family-wise significant point lies in the shifted region ...
        assert set(found) <= set(range(40, 61)), found
        # ... and the region is found almost entirely (t about 6.7 there).
        assert len(found) >= 19
        assert np.all(r.statistic[40:61] < 0)  # a - b is negative where b was raised


def test_exact_sign_flips_with_few_participants() -> None:
    rng = np.random.default_rng(10)
    a = rng.normal(size=(3, 11)) + 5.0
    b = rng.normal(size=(3, 11))
    r = permutation_test_paired(a, b, n_permutations=10_000, statistic="mean_diff")
    # 3 participants: only 2**3 = 8 distinct flips; all enumerated, no +1 correction.
    assert r.exact and r.n_permutations == 8
    # The largest possible evidence: the observed is the most extreme of 8 -> two-sided 2/8.
    np.testing.assert_allclose(r.p, 0.25)
    r2 = permutation_test_paired(a[:2], b[:2], n_permutations=3, statistic="mean_diff")
    # 2**2 = 4 > 3 asked: random flips, and p includes the observed: (count + 1) / (3 + 1).
    assert not r2.exact and r2.n_permutations == 3


def test_seeded_and_reproducible() -> None:
    rng = np.random.default_rng(11)
    a, b = rng.normal(size=(30, 20)), rng.normal(0.2, 1, size=(30, 20))
    r1 = permutation_test_unpaired(a, b, n_permutations=300, seed=5)
    r2 = permutation_test_unpaired(a, b, n_permutations=300, seed=5)
    r3 = permutation_test_unpaired(a, b, n_permutations=300, seed=6)
    np.testing.assert_array_equal(r1.p, r2.p)  # same seed, same null
    assert not np.array_equal(r1.p, r3.p)  # another seed, another null


def test_constant_identical_curves_are_not_significant() -> None:
    # TA pulse width is 0 in stance for every cycle of both groups: t is 0/0 there.
    a = np.zeros((10, 5)) + np.array([0, 0, 1e-3, 0, 0]) * np.arange(10)[:, None]
    b = np.zeros((12, 5))
    r = permutation_test_unpaired(a, b, n_permutations=500, seed=0)
    assert np.all(r.p[[0, 1, 3, 4]] == 1.0)  # no difference at all -> p = 1
    assert np.all(r.statistic[[0, 1, 3, 4]] == 0.0)


def test_pairwise_tests_cover_every_pair_of_four_conditions() -> None:
    rng = np.random.default_rng(12)
    groups = {g: rng.normal(size=(8, 4)) for g in ("OFF", "FD", "OL", "CL")}
    res = pairwise_tests(groups, n_permutations=100, seed=0)
    # 4 conditions -> 6 unordered pairs, in the paper's order
    assert list(res) == [("OFF", "FD"), ("OFF", "OL"), ("OFF", "CL"), ("FD", "OL"),
                         ("FD", "CL"), ("OL", "CL")]
    # a pair's seed depends on its names only: adding a group leaves the others unchanged
    res2 = pairwise_tests({**groups, "X": rng.normal(size=(8, 4))}, n_permutations=100, seed=0)
    np.testing.assert_array_equal(res[("OL", "CL")].p, res2[("OL", "CL")].p)


def test_random_group_labels_are_uniform_subsets() -> None:
    labels = random_group_labels(np.random.default_rng(0), 60_000, 5, 3)
    # exactly n1 = 3 ones per row
    assert np.all(labels.sum(axis=1) == 3)
    counts = Counter(map(tuple, labels.astype(int)))
    # all comb(5, 3) = 10 subsets, each about 6000 times (SD 73): within 5 SD
    assert len(counts) == 10
    assert all(abs(c - 6000) < 400 for c in counts.values())


def test_contiguous_regions() -> None:
    mask = np.array([0, 1, 1, 0, 0, 1, 0, 1, 1, 1], dtype=bool)
    assert contiguous_regions(mask) == [(1, 2), (5, 5), (7, 9)]


def test_bad_input_is_rejected_with_the_parameter_named() -> None:
    with pytest.raises(ValueError, match="statistic"):
        permutation_test_unpaired(np.zeros((3, 2)), np.zeros((3, 2)), statistic="median")
    with pytest.raises(ValueError, match="NaN"):
        permutation_test_unpaired(np.full((3, 2), np.nan), np.zeros((3, 2)))
    with pytest.raises(ValueError, match="paired curves"):
        permutation_test_paired(np.zeros((3, 2)), np.zeros((4, 2)))
