"""The whole analysis in one call: logs -> cycles -> metrics -> statistics (no plotting here)."""

from __future__ import annotations

import os
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

from fesdiagram.analysis.cycles import (
    CONDITIONS,
    CycleOptions,
    CycleSet,
    Run,
    load_runs,
    segment_runs,
)
from fesdiagram.analysis.metrics import (
    ChargeRecord,
    ChargeReduction,
    ConditionSummary,
    CurveSummary,
    CycleMetrics,
    MetricOptions,
    charge_records,
    charge_reductions,
    cycle_metrics,
    summarize_conditions,
    summarize_curves,
)
from fesdiagram.analysis.permutation import DEFAULT_PERMUTATIONS, STATISTICS
from fesdiagram.analysis.significance import TESTS, Significance, compare_conditions

CURVE_SIGNALS: tuple[str, ...] = ("clearance_m", "ankle_deg", "knee_deg", "hip_deg")
"""Signals drawn over the cycle and tested point by point (the paper's figures)."""


@dataclass(frozen=True)
class AnalysisOptions:
    """Everything the analysis can be told; defaults are the paper's where it gives them."""

    cycles: CycleOptions = field(default_factory=CycleOptions)
    metrics: MetricOptions = field(default_factory=MetricOptions)
    n_permutations: int = DEFAULT_PERMUTATIONS
    """Permutations per test (the paper: 10 000)."""
    seed: int = 0
    """Seed of the permutation tests (results are reproducible)."""
    statistic: str = "welch_t"
    """``welch_t`` or ``mean_diff``."""
    test: str = "unpaired"
    """Test behind the significance bars of the figures: ``unpaired`` (cycles) or ``paired``
    (participant means). Both are computed for the toe clearance and reported."""
    fwer: bool = False
    """Bars show family-wise (max-statistic) instead of pointwise significance."""
    alpha: float = 0.05
    include_incomplete: bool = False
    """Also analyse logs whose run did not finish (``complete=False``)."""
    signals: tuple[str, ...] = CURVE_SIGNALS

    def __post_init__(self) -> None:
        if self.statistic not in STATISTICS:
            raise ValueError(f"statistic: got {self.statistic!r}, allowed values are {STATISTICS}")
        if self.test not in TESTS:
            raise ValueError(f"test: got {self.test!r}, allowed values are {TESTS}")
        if self.n_permutations < 1:
            raise ValueError(f"n_permutations: got {self.n_permutations}, must be >= 1")


@dataclass(frozen=True)
class AnalysisResult:
    """What :func:`analyze` found; every figure and table is made from this."""

    options: AnalysisOptions
    runs: list[Run]
    skipped_incomplete: list[Path]
    cycles: CycleSet
    cycle_metrics: CycleMetrics
    conditions: list[ConditionSummary]
    curves: dict[str, CurveSummary]
    """Mean ± SD curves per signal (``options.signals`` plus ``clearance_true_m``)."""
    ta_profiles: CurveSummary
    """``ta_norm`` of OL and CL with every cycle kept (for the profile figure)."""
    significance: dict[str, Significance]
    """Per signal, the test of ``options.test``."""
    clearance_tests: dict[str, Significance]
    """Toe clearance with both tests: ``{"unpaired": ..., "paired": ...}``."""
    charge: list[ChargeRecord]
    charge_reduction: list[ChargeReduction]

    @property
    def has_true_clearance(self) -> bool:
        """True when some cycles carry a true clearance (simulation)."""
        import numpy as np

        return bool(np.isfinite(self.cycles.curves["clearance_true_m"]).all(axis=1).any())


def analyze_runs(
    runs: list[Run],
    options: AnalysisOptions = AnalysisOptions(),
    *,
    skipped_incomplete: Iterable[Path] = (),
) -> AnalysisResult:
    """Analyse already-loaded runs (see :func:`analyze` for a folder)."""
    cycles = segment_runs(runs, options.cycles)
    per_cycle = cycle_metrics(cycles, options.metrics)
    conditions = summarize_conditions(cycles, per_cycle)
    signals = list(dict.fromkeys([*options.signals, "clearance_true_m"]))
    curves = {s: summarize_curves(cycles, s) for s in signals}
    ta = summarize_curves(cycles, "ta_norm", groups=("OL", "CL"), keep_curves=True)
    kwargs = dict(
        n_permutations=options.n_permutations,
        seed=options.seed,
        statistic=options.statistic,
        alpha=options.alpha,
        groups=CONDITIONS,
    )
    significance = {s: compare_conditions(cycles, s, test=options.test, **kwargs)
                    for s in options.signals}
    clearance_tests = {}
    for test in TESTS:
        if test == options.test and "clearance_m" in significance:
            clearance_tests[test] = significance["clearance_m"]
        else:
            clearance_tests[test] = compare_conditions(cycles, "clearance_m", test=test, **kwargs)
    records = charge_records(runs, cycles)
    return AnalysisResult(
        options=options,
        runs=runs,
        skipped_incomplete=list(skipped_incomplete),
        cycles=cycles,
        cycle_metrics=per_cycle,
        conditions=conditions,
        curves=curves,
        ta_profiles=ta,
        significance=significance,
        clearance_tests=clearance_tests,
        charge=records,
        charge_reduction=charge_reductions(records),
    )


def analyze(
    source: str | os.PathLike[str] | Iterable[str | os.PathLike[str]],
    options: AnalysisOptions = AnalysisOptions(),
) -> AnalysisResult:
    """Load every log of a folder (or the given files) and analyse them."""
    runs, skipped = load_runs(source, include_incomplete=options.include_incomplete)
    return analyze_runs(runs, options, skipped_incomplete=skipped)
