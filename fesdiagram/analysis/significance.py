"""Where in the cycle do the four conditions differ? Permutation tests per scenario and pair.

For one signal (e.g. ``clearance_m``) and every walking scenario (speed, slope), every pair of
the four conditions (OFF, FD, OL, CL) is tested at every cycle point:

- ``test="unpaired"``: cycles of the two conditions pooled over participants, labels permuted
  over cycles (what the paper's curves show);
- ``test="paired"``: one mean curve per participant and condition, signs flipped over the
  participants who walked both conditions (exact when ``2**n <= n_permutations``: with two
  participants only 4 flips exist and the smallest possible two-sided p is 0.5).

Each result carries pointwise and max-statistic (family-wise) p-values
(:mod:`fesdiagram.analysis.permutation`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from fesdiagram.analysis.cycles import CONDITIONS, CycleSet
from fesdiagram.analysis.permutation import (
    DEFAULT_PERMUTATIONS,
    PermutationResult,
    all_pairs,
    pairwise_tests,
)

TESTS: tuple[str, str] = ("unpaired", "paired")


@dataclass(frozen=True)
class Significance:
    """Permutation results of one signal: ``results[(speed, slope)][(group_a, group_b)]``."""

    signal: str
    test: str
    statistic: str
    n_permutations: int
    alpha: float
    results: dict[tuple[float, float], dict[tuple[str, str], PermutationResult]]

    def regions(
        self, scenario: tuple[float, float], fwer: bool = False
    ) -> dict[tuple[str, str], list[tuple[int, int]]]:
        """Significant point runs per pair in one scenario."""
        return {pair: r.regions(fwer) for pair, r in self.results.get(scenario, {}).items()}


def participant_means(
    cycles: CycleSet, signal: str, group: str, scenario: tuple[float, float]
) -> dict[str, np.ndarray]:
    """Mean curve per participant of one group in one scenario."""
    m = cycles.mask(group=group, speed_m_s=scenario[0], slope_deg=scenario[1])
    out: dict[str, np.ndarray] = {}
    for name in sorted(set(cycles.participant[m].tolist())):
        sel = m & (cycles.participant == name)
        out[name] = cycles.curves[signal][sel].mean(axis=0)
    return out


def compare_conditions(
    cycles: CycleSet,
    signal: str = "clearance_m",
    *,
    test: str = "unpaired",
    groups: Sequence[str] = CONDITIONS,
    n_permutations: int = DEFAULT_PERMUTATIONS,
    seed: int = 0,
    statistic: str = "welch_t",
    alpha: float = 0.05,
) -> Significance:
    """Pointwise permutation tests between every pair of ``groups`` in every scenario.

    Pairs where a group has too few cycles (or participants, for ``paired``) are left out.
    Cycles with NaN in ``signal`` (e.g. true clearance of a hardware log) are not used.
    """
    if test not in TESTS:
        raise ValueError(f"test: got {test!r}, allowed values are {TESTS}")
    data = cycles.curves[signal]
    finite = np.isfinite(data).all(axis=1)
    results: dict[tuple[float, float], dict[tuple[str, str], PermutationResult]] = {}
    for scenario in cycles.scenarios():
        scenario_seed = seed + 7919 * len(results)
        if test == "unpaired":
            per = {}
            for g in groups:
                m = cycles.mask(group=g, speed_m_s=scenario[0], slope_deg=scenario[1]) & finite
                per[g] = data[m]
            results[scenario] = pairwise_tests(
                per,
                n_permutations=n_permutations,
                seed=scenario_seed,
                statistic=statistic,
                alpha=alpha,
            )
            continue
        means = {
            g: participant_means(cycles.subset(finite), signal, g, scenario) for g in groups
        }
        out: dict[tuple[str, str], PermutationResult] = {}
        for ga, gb in all_pairs(list(groups)):
            both = sorted(set(means[ga]) & set(means[gb]))
            if not both:
                continue
            a = np.vstack([means[ga][p] for p in both])
            b = np.vstack([means[gb][p] for p in both])
            out.update(
                pairwise_tests(
                    {ga: a, gb: b},
                    paired=True,
                    n_permutations=n_permutations,
                    seed=scenario_seed,
                    statistic=statistic if len(both) > 1 else "mean_diff",
                    alpha=alpha,
                )
            )
        results[scenario] = out
    return Significance(
        signal=signal,
        test=test,
        statistic=statistic,
        n_permutations=n_permutations,
        alpha=alpha,
        results=results,
    )
