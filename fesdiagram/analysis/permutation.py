"""Pointwise permutation tests between two sets of curves, vectorised in numpy.

Two designs, both over every point of a time-normalised cycle (e.g. 101 points, 0-100 %):

- **unpaired** (:func:`permutation_test_unpaired`): two independent groups of cycles; the null
  distribution comes from permuting the group labels over cycles;
- **paired** (:func:`permutation_test_paired`): one curve per participant and condition (the
  participant's mean); the null comes from flipping the sign of each participant's difference.
  With n participants only ``2**n`` distinct sign flips exist: when ``2**n <= n_permutations``
  all of them are enumerated (an exact test), otherwise ``n_permutations`` random flips are drawn.
  The unpaired test likewise enumerates every relabelling when there are no more than asked.

Statistic (``statistic=``): ``"welch_t"`` (default; Welch's t for unpaired, the one-sample t of
the differences for paired) or ``"mean_diff"`` (difference of means). Welch's t scales each point
by its own spread, so the max-statistic variant is not dominated by the most variable part of the
cycle.

p-values (two-sided), following ``scipy.stats.permutation_test`` so the two agree:

- pointwise ``p``: twice the smaller one-sided p, clipped to 1; with random permutations the
  observed labelling is counted in the null (``(count + 1) / (P + 1)``), with exact enumeration it
  is already one of the ``P`` labellings (``count / P``); values within 100 machine epsilons of
  the observed statistic count as equal;
- family-wise ``p_fwer`` (max statistic): the share of permutations whose largest ``|statistic|``
  over all points reaches ``|observed|`` at the point. It controls the family-wise error rate over
  the whole cycle (the pointwise p does not: at alpha 0.05 about 5 % of points of two identical
  distributions are "significant").

Memory is bounded: permutations are processed in blocks of label matrices ``(B, n)`` multiplied
by the data ``(n, T)``.
"""

from __future__ import annotations

import itertools
import math
import zlib
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

STATISTICS: tuple[str, str] = ("welch_t", "mean_diff")
DEFAULT_PERMUTATIONS = 10_000
_EPS_FACTOR = 100.0  # scipy.stats.permutation_test: eps = finfo(float).eps * 100
_BLOCK_BUDGET = 4_000_000  # floats per label block (32 MB in float64)


@dataclass(frozen=True)
class PermutationResult:
    """Result of one pointwise permutation test between curves ``a`` and ``b``.

    ``statistic`` (T,) is ``a`` minus ``b`` (mean difference or t), ``p`` (T,) the pointwise
    two-sided p-value, ``p_fwer`` (T,) the max-statistic (family-wise) p-value.
    """

    statistic: np.ndarray
    p: np.ndarray
    p_fwer: np.ndarray
    n_permutations: int
    """Number of labellings in the null distribution (including the observed one when exact)."""
    exact: bool
    """True when every distinct labelling was enumerated."""
    test: str
    """``"unpaired"`` or ``"paired"``."""
    statistic_name: str
    n_a: int
    n_b: int
    alpha: float = 0.05
    names: tuple[str, str] = field(default=("a", "b"))

    @property
    def significant(self) -> np.ndarray:
        """Pointwise ``p < alpha`` (bool, (T,))."""
        return self.p < self.alpha

    @property
    def significant_fwer(self) -> np.ndarray:
        """Family-wise ``p_fwer < alpha`` (bool, (T,))."""
        return self.p_fwer < self.alpha

    def regions(self, fwer: bool = False) -> list[tuple[int, int]]:
        """Contiguous significant runs as ``(first, last)`` point indices, inclusive."""
        return contiguous_regions(self.significant_fwer if fwer else self.significant)


def contiguous_regions(mask: np.ndarray) -> list[tuple[int, int]]:
    """``[(first, last), ...]`` of the runs of True in a 1-D boolean mask (inclusive)."""
    m = np.asarray(mask, dtype=bool).astype(np.int8)
    if m.size == 0:
        return []
    edges = np.diff(np.concatenate(([0], m, [0])))
    starts = np.flatnonzero(edges == 1)
    stops = np.flatnonzero(edges == -1) - 1
    return [(int(s), int(e)) for s, e in zip(starts, stops, strict=True)]


def _check_curves(a: np.ndarray, b: np.ndarray, *, paired: bool) -> tuple[np.ndarray, np.ndarray]:
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    if a.ndim == 1:
        a = a[:, None]
    if b.ndim == 1:
        b = b[:, None]
    if a.ndim != 2 or b.ndim != 2 or a.shape[1] != b.shape[1]:
        raise ValueError(
            f"curves: got shapes {a.shape} and {b.shape}, must be (n_a, T) and (n_b, T)"
        )
    if paired and a.shape[0] != b.shape[0]:
        raise ValueError(
            f"paired curves: got {a.shape[0]} and {b.shape[0]} rows, must be equal (one per "
            "participant)"
        )
    if not np.isfinite(a).all() or not np.isfinite(b).all():
        raise ValueError("curves: contain NaN or inf; drop or fill those cycles first")
    return a, b


def _check_options(statistic: str, n_permutations: int, alpha: float) -> None:
    if statistic not in STATISTICS:
        raise ValueError(f"statistic: got {statistic!r}, allowed values are {STATISTICS}")
    if int(n_permutations) < 1:
        raise ValueError(f"n_permutations: got {n_permutations}, must be >= 1")
    if not 0.0 < alpha < 1.0:
        raise ValueError(f"alpha: got {alpha}, must be in (0, 1)")


_ZERO_SPREAD = 1e-9
"""A spread (or difference) below this fraction of a point's data range counts as zero: curves
that are identical up to rounding (e.g. a pulse width that is 0 in every stance) must give a
statistic of 0, not the ratio of two rounding errors."""


def _snap_zero(diff: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """Differences within rounding of zero (relative to ``scale``) set to exactly 0."""
    return np.where(np.abs(diff) <= _ZERO_SPREAD * scale, 0.0, diff)


def _safe_ratio(num: np.ndarray, den: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """num / den, with den ~ 0 (relative to ``scale``): 0 if num ~ 0 too, else +-inf."""
    tiny = _ZERO_SPREAD * scale
    zero_den = den <= tiny
    with np.errstate(divide="ignore", invalid="ignore"):
        out = num / np.where(zero_den, 1.0, den)
    inf = np.where(num > 0, np.inf, -np.inf)
    out = np.where(zero_den, np.where(np.abs(num) <= tiny, 0.0, inf), out)
    return out


class _Tally:
    """Accumulates the comparisons of each null block with the observed statistic."""

    def __init__(self, observed: np.ndarray) -> None:
        self.observed = observed
        eps = np.finfo(float).eps * _EPS_FACTOR
        finite = np.isfinite(observed)
        # tolerance for ties; 0 where the statistic is +-inf (no spread, a difference)
        self.gamma = np.where(finite, np.abs(eps * np.where(finite, observed, 0.0)), 0.0)
        self.abs_obs = np.abs(observed)
        self.gamma_abs = self.gamma
        self.less = np.zeros(observed.shape, dtype=np.int64)
        self.greater = np.zeros(observed.shape, dtype=np.int64)
        self.max_null: list[np.ndarray] = []
        self.count = 0

    def add(self, null: np.ndarray) -> None:
        self.less += np.count_nonzero(null <= self.observed + self.gamma, axis=0)
        self.greater += np.count_nonzero(null >= self.observed - self.gamma, axis=0)
        self.max_null.append(np.abs(null).max(axis=1))
        self.count += null.shape[0]

    def p_values(self, exact: bool) -> tuple[np.ndarray, np.ndarray]:
        adj = 0 if exact else 1
        denom = self.count + adj
        p_less = (self.less + adj) / denom
        p_greater = (self.greater + adj) / denom
        p = np.clip(2.0 * np.minimum(p_less, p_greater), 0.0, 1.0)
        max_null = np.sort(np.concatenate(self.max_null))
        # number of permutations whose max |stat| >= |observed| (with scipy's tolerance)
        ge = self.count - np.searchsorted(max_null, self.abs_obs - self.gamma_abs, side="left")
        p_fwer = np.clip((ge + adj) / denom, 0.0, 1.0)
        return p, p_fwer


def _block_rows(n: int, t: int, total: int) -> int:
    return int(max(16, min(total, _BLOCK_BUDGET // max(1, n + 4 * t))))


def random_group_labels(rng: np.random.Generator, rows: int, n: int, n1: int) -> np.ndarray:
    """``rows`` uniformly random 0/1 label vectors of length ``n`` with exactly ``n1`` ones.

    Floyd's algorithm picks a uniformly random subset of size ``k = min(n1, n - n1)`` per row,
    vectorised over the rows (k steps of length-``rows`` operations), which is several times
    faster than shuffling every row. Returns float64 (rows, n), ready for a matrix product.
    """
    k = min(n1, n - n1)
    chosen = np.zeros((rows, n), dtype=bool)
    index = np.arange(rows)
    for j in range(n - k, n):
        r = rng.integers(0, j + 1, size=rows)
        pick = np.where(chosen[index, r], j, r)
        chosen[index, pick] = True
    labels = chosen.astype(np.float64)
    return labels if k == n1 else 1.0 - labels


def permutation_test_unpaired(
    a: np.ndarray,
    b: np.ndarray,
    *,
    n_permutations: int = DEFAULT_PERMUTATIONS,
    seed: int = 0,
    statistic: str = "welch_t",
    alpha: float = 0.05,
    names: tuple[str, str] = ("a", "b"),
) -> PermutationResult:
    """Label-permutation test between independent cycles ``a`` (n_a, T) and ``b`` (n_b, T).

    The statistic is ``a`` minus ``b`` at every point. Exact (every relabelling enumerated) when
    ``comb(n_a + n_b, n_a) <= n_permutations``; otherwise ``n_permutations`` random relabellings
    from ``numpy.random.default_rng(seed)``.
    """
    _check_options(statistic, n_permutations, alpha)
    a, b = _check_curves(a, b, paired=False)
    n1, n2 = a.shape[0], b.shape[0]
    if n1 < 2 or n2 < 2:
        raise ValueError(f"unpaired test: got {n1} and {n2} cycles, each group needs >= 2")
    x = np.concatenate([a, b], axis=0)
    scale = np.abs(x).max(axis=0)  # magnitude of the data at each point
    x = x - x.mean(axis=0)  # shift-invariant statistics; centring avoids cancellation
    t_points = x.shape[1]
    welch = statistic == "welch_t"
    # one matrix product gives the group sums of x and (for Welch) of x**2
    data = np.concatenate([x, x * x], axis=1) if welch else x
    n = n1 + n2
    totals = data.sum(axis=0)
    total_sum = totals[:t_points]
    total_sq = totals[t_points:]

    def stat(labels: np.ndarray) -> np.ndarray:
        sums = labels @ data
        sa = sums[:, :t_points]
        ma = sa / n1
        mb = (total_sum - sa) / n2
        if not welch:
            return _snap_zero(ma - mb, scale)
        qa = sums[:, t_points:]
        va = np.maximum(qa - n1 * ma * ma, 0.0) / (n1 - 1)
        vb = np.maximum(total_sq - qa - n2 * mb * mb, 0.0) / (n2 - 1)
        return _safe_ratio(ma - mb, np.sqrt(va / n1 + vb / n2), scale)

    observed_labels = np.zeros((1, n))
    observed_labels[0, :n1] = 1.0
    observed = stat(observed_labels)[0]
    tally = _Tally(observed)
    exact = _tally_relabellings(tally, stat, n, n1, data.shape[1], n_permutations, seed)
    p, p_fwer = tally.p_values(exact)
    return PermutationResult(
        statistic=observed,
        p=p,
        p_fwer=p_fwer,
        n_permutations=tally.count,
        exact=exact,
        test="unpaired",
        statistic_name=statistic,
        n_a=n1,
        n_b=n2,
        alpha=alpha,
        names=names,
    )


def _tally_relabellings(
    tally: _Tally,
    stat: Callable[[np.ndarray], np.ndarray],
    n: int,
    n1: int,
    width: int,
    n_permutations: int,
    seed: int,
) -> bool:
    """Add the statistic of every relabelling of ``n`` cycles into groups of ``n1`` and
    ``n - n1`` to ``tally`` (exact, when there are at most ``n_permutations``), else of
    ``n_permutations`` random ones from ``numpy.random.default_rng(seed)``; in blocks of rows
    (``width``: columns of the data). Returns whether the test is exact."""
    n_distinct = math.comb(n, n1)
    exact = n_distinct <= int(n_permutations)
    if exact:
        combos = itertools.combinations(range(n), n1)
        rows = _block_rows(n, width, n_distinct)
        while True:
            chunk = list(itertools.islice(combos, rows))
            if not chunk:
                break
            labels = np.zeros((len(chunk), n))
            labels[np.arange(len(chunk))[:, None], np.asarray(chunk)] = 1.0
            tally.add(stat(labels))
    else:
        rng = np.random.default_rng(seed)
        total = int(n_permutations)
        rows = _block_rows(n, width, total)
        done = 0
        while done < total:
            k = min(rows, total - done)
            tally.add(stat(random_group_labels(rng, k, n, n1)))
            done += k
    return exact


def _all_sign_flips(n: int, start: int, stop: int) -> np.ndarray:
    """Rows start..stop-1 of the 2**n sign vectors (+1/-1), row 0 = all +1 (the observed)."""
    codes = np.arange(start, stop, dtype=np.int64)[:, None]
    bits = (codes >> np.arange(n, dtype=np.int64)[None, :]) & 1
    return 1.0 - 2.0 * bits


def permutation_test_paired(
    a: np.ndarray,
    b: np.ndarray,
    *,
    n_permutations: int = DEFAULT_PERMUTATIONS,
    seed: int = 0,
    statistic: str = "welch_t",
    alpha: float = 0.05,
    names: tuple[str, str] = ("a", "b"),
) -> PermutationResult:
    """Sign-flip test on paired curves ``a`` and ``b`` (n, T), one row per participant.

    The statistic is computed on the differences ``a - b``: their mean (``"mean_diff"``) or their
    one-sample t (``"welch_t"``). All ``2**n`` sign flips are enumerated when
    ``2**n <= n_permutations`` (exact); otherwise random flips from ``default_rng(seed)``.
    """
    _check_options(statistic, n_permutations, alpha)
    a, b = _check_curves(a, b, paired=True)
    n = a.shape[0]
    if n < 1:
        raise ValueError("paired test: needs at least one participant")
    d = a - b
    sum_sq = (d * d).sum(axis=0)
    scale = np.maximum(np.abs(a).max(axis=0), np.abs(b).max(axis=0))
    use_t = statistic == "welch_t"
    if use_t and n < 2:
        raise ValueError("paired t: needs at least 2 participants (use statistic='mean_diff')")

    def stat(signs: np.ndarray) -> np.ndarray:
        m = (signs @ d) / n
        if not use_t:
            return _snap_zero(m, scale)
        var = np.maximum(sum_sq - n * m * m, 0.0) / (n - 1)
        return _safe_ratio(m, np.sqrt(var / n), scale)

    observed = stat(np.ones((1, n)))[0]
    tally = _Tally(observed)
    exact = n < 62 and (1 << n) <= int(n_permutations)
    if exact:
        total = 1 << n
        rows = _block_rows(n, d.shape[1], total)
        for start in range(0, total, rows):
            tally.add(stat(_all_sign_flips(n, start, min(total, start + rows))))
    else:
        rng = np.random.default_rng(seed)
        total = int(n_permutations)
        rows = _block_rows(n, d.shape[1], total)
        done = 0
        while done < total:
            k = min(rows, total - done)
            signs = 1.0 - 2.0 * rng.integers(0, 2, size=(k, n))
            tally.add(stat(signs))
            done += k
    p, p_fwer = tally.p_values(exact)
    return PermutationResult(
        statistic=observed,
        p=p,
        p_fwer=p_fwer,
        n_permutations=tally.count,
        exact=exact,
        test="paired",
        statistic_name=statistic,
        n_a=n,
        n_b=n,
        alpha=alpha,
        names=names,
    )


def pair_seed(seed: int, a: str, b: str) -> int:
    """A reproducible per-pair seed from the run seed and the two group names."""
    ss = np.random.SeedSequence([int(seed), zlib.crc32(f"{a}|{b}".encode())])
    return int(ss.generate_state(1)[0])


def all_pairs(names: Sequence[str]) -> list[tuple[str, str]]:
    """Every unordered pair, in the order of ``names`` (4 conditions -> 6 pairs)."""
    return list(itertools.combinations(names, 2))


def pairwise_tests(
    groups: Mapping[str, np.ndarray],
    *,
    pairs: Iterable[tuple[str, str]] | None = None,
    paired: bool = False,
    n_permutations: int = DEFAULT_PERMUTATIONS,
    seed: int = 0,
    statistic: str = "welch_t",
    alpha: float = 0.05,
) -> dict[tuple[str, str], PermutationResult]:
    """Run the test between every pair of groups (name -> (n, T) curves).

    Each pair gets its own seed from :func:`pair_seed`, so results do not change when other
    groups are added. Pairs whose groups are too small for the test are left out.
    """
    names = list(groups)
    todo = list(pairs) if pairs is not None else all_pairs(names)
    test = permutation_test_paired if paired else permutation_test_unpaired
    out: dict[tuple[str, str], PermutationResult] = {}
    for ga, gb in todo:
        xa, xb = groups[ga], groups[gb]
        minimum = 2 if (not paired or statistic == "welch_t") else 1
        if len(xa) < minimum or len(xb) < minimum:
            continue
        out[(ga, gb)] = test(
            xa,
            xb,
            n_permutations=n_permutations,
            seed=pair_seed(seed, ga, gb),
            statistic=statistic,
            alpha=alpha,
            names=(ga, gb),
        )
    return out
