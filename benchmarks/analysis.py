"""Benchmark of the pointwise permutation tests: 6 pairs x 101 points x 10 000 permutations.

Four conditions of 500 cycles each (101-point curves); every pair of conditions tested with
the unpaired label-permutation test (Welch t and difference of means), plus the paired
sign-flip test over 12 participant means (exact: 2**12 = 4096 <= 10 000 flips). Target: the
6 unpaired pairs in under 5 s on the project machine. Prints the times.

    .venv/bin/python benchmarks/analysis.py [--permutations 10000] [--cycles 500]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from fesdiagram.analysis.permutation import pairwise_tests


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--permutations", type=int, default=10_000)
    parser.add_argument("--cycles", type=int, default=500, help="cycles per condition")
    parser.add_argument("--points", type=int, default=101)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    pct = np.linspace(0, 100, args.points)
    base = 0.02 * np.exp(-(((pct - 80) / 8) ** 2))  # a swing-like bump [m]
    shape = (args.cycles, args.points)
    groups = {
        g: base + shift * np.exp(-(((pct - 80) / 5) ** 2)) + rng.normal(0, 0.004, shape)
        for g, shift in (("OFF", 0.0), ("FD", -0.01), ("OL", 0.006), ("CL", 0.002))
    }
    print(
        f"{len(groups)} conditions x {args.cycles} cycles x {args.points} points, "
        f"{args.permutations} permutations per pair"
    )
    for statistic in ("welch_t", "mean_diff"):
        t0 = time.perf_counter()
        res = pairwise_tests(groups, n_permutations=args.permutations, seed=args.seed,
                             statistic=statistic)
        dt = time.perf_counter() - t0
        sig = ", ".join(f"{a}-{b} {r.significant_fwer.sum()}" for (a, b), r in res.items())
        print(f"unpaired {statistic:9s}: {len(res)} pairs in {dt:.2f} s "
              f"({dt / len(res):.2f} s per pair); FWER-significant points: {sig}")
    means = {g: x[:12] for g, x in groups.items()}  # stand-in participant means
    t0 = time.perf_counter()
    res = pairwise_tests(means, paired=True, n_permutations=args.permutations, seed=args.seed)
    dt = time.perf_counter() - t0
    exact = all(r.exact for r in res.values())
    print(f"paired   welch_t  : {len(res)} pairs of 12 participants in {dt:.3f} s "
          f"(exact enumeration: {exact})")


if __name__ == "__main__":
    main()
