"""What the toe-off lead does to the closed loop (CL, right leg): MTC and TA charge in simulation.

Run: ``.venv/bin/python benchmarks/toe_off_lead.py [--seconds 60]``. For belt speeds 0.7 and
1.2 m/s (level) and ``gait_phase.toe_off_lead_s`` 0, 0.05 and 0.1 s, simulates the default
scenario (OL left, CL right) with every cycle stimulated (``delivery_probability: 1``) and
prints (with the paper's ``pp2_velocity`` detector as the "before" row), for the CL leg's
cycles cut at the walker's true events: the detected toe-off minus the true one (mean), the
true MTC (mean, SD, share of cycles below 10 mm) and the TA charge per cycle. The question it
answers (issue 12, item 3): is the closed loop limited by the muscle (75-150 ms to half force)
or by the detector?
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fesdiagram.analysis.cycles import CycleOptions, load_runs, segment_runs  # noqa: E402
from fesdiagram.analysis.events import match_events  # noqa: E402
from fesdiagram.analysis.metrics import cycle_metrics  # noqa: E402
from fesdiagram.logs import load  # noqa: E402
from fesdiagram.runs.simulate import run_simulation  # noqa: E402
from fesdiagram.scenario.loading import load_scenario  # noqa: E402

LEADS_S = (0.0, 0.05, 0.1)
SPEEDS = (0.7, 1.2)


def one_run(
    speed: float, lead: float, seconds: float, folder: Path, seed: int,
    method: str = "adaptive_velocity",
) -> dict[str, float]:
    """Figures of the CL leg of one simulated run."""
    scenario = load_scenario(
        text=(
            f"name: lead_{speed}_{lead}_{method}\nspeed_m_s: {speed}\nduration_s: {seconds}\n"
            f"delivery_probability: 1.0\nseed: {seed}\n"
            f"gait_phase: {{method: {method}, toe_off_lead_s: {lead}}}\n"
        )
    )
    result = run_simulation(scenario, folder / f"{scenario.name}.npz")
    log = load(result.log_path)
    match = match_events(log["right/toe_off"], log["true/right/toe_off"], log.t)
    errors = np.array([e for e, r in zip(match.errors_s, match.matched_s, strict=True) if r > 5])
    runs, _ = load_runs([result.log_path])
    cycles = segment_runs(runs, CycleOptions(events="true"))
    right = cycles.subset(cycles.mask(leg="right") & cycles.stimulated)
    metrics = cycle_metrics(right)
    keep = right.start_s > 5.0  # after the assist-as-needed controller's first cycles
    mtc = metrics.mtc_true_m[keep]
    mtc = mtc[np.isfinite(mtc)]
    return {
        "to_error_ms": float(errors.mean() * 1e3) if len(errors) else np.nan,
        "mtc_mm": float(mtc.mean() * 1e3),
        "mtc_sd_mm": float(mtc.std() * 1e3),
        "below_10mm": float(np.mean(mtc < 0.010)),
        "ta_mc": float(np.mean(right.ta_charge_mc[keep])),
        "cycles": int(keep.sum()),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="seconds per run (60)")
    parser.add_argument("--seed", type=int, default=0, help="scenario seed (0)")
    args = parser.parse_args()
    print(
        "CL leg (right), every cycle stimulated, level, cycles after 5 s cut at the true events"
    )
    print(
        f"  {'method':<17} {'speed':>5} {'lead':>5}  {'TO err':>7}  {'MTC mean':>8} {'SD':>5} "
        f"{'<10mm':>6}  "
        f"{'TA charge/cycle':>15} {'cycles':>6}"
    )
    with tempfile.TemporaryDirectory() as tmp:
        for speed in SPEEDS:
            cases = [("pp2_velocity", 0.0)] + [("adaptive_velocity", lead) for lead in LEADS_S]
            for method, lead in cases:
                r = one_run(speed, lead, args.seconds, Path(tmp), args.seed, method)
                print(
                    f"  {method:<17} {speed:>5} {lead * 1e3:>3.0f}ms  {r['to_error_ms']:>+5.0f}ms  "
                    f"{r['mtc_mm']:>6.1f}mm {r['mtc_sd_mm']:>5.1f} {r['below_10mm']:>6.0%}  "
                    f"{r['ta_mc']:>12.2f} mC {r['cycles']:>6}"
                )
    print("TO err: detected (shown) minus true toe-off, mean over the run's cycles after 5 s")


if __name__ == "__main__":
    main()
