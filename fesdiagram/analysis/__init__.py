"""Analysis of run logs: gait cycles, toe clearance, stimulation charge, permutation tests,
the paper's figures and a report folder. Reads logs only (simulated, replayed or recorded).

A notebook does the same as ``fesdiagram analyze`` in a few calls::

    from fesdiagram import analysis as fa

    result = fa.analyze("logs/", fa.AnalysisOptions(n_permutations=10_000, seed=0))
    fa.write_report(result, "report/")                      # everything, as the CLI does
    fig = fa.plot_condition_curves(result.curves["clearance_m"],
                                   result.significance["clearance_m"])

or step by step::

    runs, skipped = fa.load_runs("logs/")
    cycles = fa.segment_runs(runs, fa.CycleOptions())
    per_cycle = fa.cycle_metrics(cycles)
    curves = fa.summarize_curves(cycles, "clearance_m")
    sig = fa.compare_conditions(cycles, "clearance_m", n_permutations=10_000, seed=0)
    fig = fa.plot_condition_curves(curves, sig)

Figure functions take metrics (summaries, distributions, charge records), never file paths;
matplotlib is imported only when a figure or report function is first used.
"""

from __future__ import annotations

from typing import Any

from fesdiagram.analysis.cycles import (
    CATCH_GROUPS,
    CONDITIONS,
    DROP_REASONS,
    SIGNALS,
    CycleOptions,
    CycleSet,
    Run,
    leg_group,
    load_run,
    load_runs,
    segment_run,
    segment_runs,
)
from fesdiagram.analysis.metadata import RunMetadata, extract_metadata
from fesdiagram.analysis.metrics import (
    ChargeRecord,
    ChargeReduction,
    ConditionSummary,
    CurveGroup,
    CurveSummary,
    CycleMetrics,
    MetricOptions,
    MtcDistribution,
    charge_records,
    charge_reductions,
    cycle_metrics,
    minimum_toe_clearance,
    mtc_by_condition,
    per_cycle_swing_sd,
    percentage_reduction,
    pointwise_swing_sd,
    summarize_conditions,
    summarize_curves,
)
from fesdiagram.analysis.permutation import (
    PermutationResult,
    pairwise_tests,
    permutation_test_paired,
    permutation_test_unpaired,
)
from fesdiagram.analysis.pipeline import AnalysisOptions, AnalysisResult, analyze, analyze_runs
from fesdiagram.analysis.significance import Significance, compare_conditions

_LAZY = {
    # figures and report import matplotlib: loaded on first use
    "plot_condition_curves": "fesdiagram.analysis.figures",
    "plot_mtc_distributions": "fesdiagram.analysis.figures",
    "plot_ta_profiles": "fesdiagram.analysis.figures",
    "plot_cumulative_charge": "fesdiagram.analysis.figures",
    "save_figure": "fesdiagram.analysis.figures",
    "COLORS": "fesdiagram.analysis.figures",
    "write_report": "fesdiagram.analysis.report",
    "make_figures": "fesdiagram.analysis.report",
    "build_summary": "fesdiagram.analysis.report",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'fesdiagram.analysis' has no attribute {name!r}")


__all__ = [
    "CATCH_GROUPS",
    "CONDITIONS",
    "DROP_REASONS",
    "SIGNALS",
    "AnalysisOptions",
    "AnalysisResult",
    "ChargeRecord",
    "ChargeReduction",
    "ConditionSummary",
    "CurveGroup",
    "CurveSummary",
    "CycleMetrics",
    "CycleOptions",
    "CycleSet",
    "MetricOptions",
    "MtcDistribution",
    "PermutationResult",
    "Run",
    "RunMetadata",
    "Significance",
    "analyze",
    "analyze_runs",
    "charge_records",
    "charge_reductions",
    "compare_conditions",
    "cycle_metrics",
    "extract_metadata",
    "leg_group",
    "load_run",
    "load_runs",
    "minimum_toe_clearance",
    "mtc_by_condition",
    "pairwise_tests",
    "per_cycle_swing_sd",
    "percentage_reduction",
    "permutation_test_paired",
    "permutation_test_unpaired",
    "pointwise_swing_sd",
    "segment_run",
    "segment_runs",
    "summarize_conditions",
    "summarize_curves",
    *_LAZY,
]
