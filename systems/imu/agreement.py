"""How well one toe-clearance signal agrees with a reference over the swings of a walk: per-swing
minimum toe clearance (MTC) pairs, their bias and 95 % limits of agreement (Bland and Altman
1986), the swing-clearance RMSE and the valid share. Numpy only; the benchmark
(``benchmarks/imu_clearance.py``) and the tests read the IMU estimator with it.

Definitions (``docs/imu.md``, "Accuracy"):

* a **swing** runs from a toe-off to the next heel strike (at most ``max_swing_s`` later);
* **MTC** of a signal in a swing: :func:`systems.clearance_profile.swing_profile_features`
  (the lowest distinct local minimum in 20-80 % of swing), on the ticks where the signal is
  valid; a swing counts for MTC when both signals have one;
* **bias** = mean(estimate - reference) over the MTC pairs; **limits of agreement** = bias
  +- 1.96 SD (sample SD, ``ddof=1``);
* **swing RMSE**: over every swing tick where both are valid;
* **valid share**: of all ticks (or swing ticks) where the reference is valid, the share where
  the estimate is valid too.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from systems.clearance_profile import swing_profile_features


def swings(toe_off_s: Sequence[float], heel_strike_s: Sequence[float], max_swing_s: float = 1.0
           ) -> list[tuple[float, float]]:
    """(toe-off, heel strike) pairs: each toe-off with the first heel strike after it, when
    that comes within ``max_swing_s`` [s] and before the next toe-off."""
    toe_off = np.sort(np.asarray(toe_off_s, dtype=float))
    heel = np.sort(np.asarray(heel_strike_s, dtype=float))
    out = []
    for i, to in enumerate(toe_off):
        later = heel[heel > to]
        if not len(later):
            continue
        hs = float(later[0])
        nxt = toe_off[i + 1] if i + 1 < len(toe_off) else np.inf
        if hs - to <= max_swing_s and hs < nxt:
            out.append((float(to), hs))
    return out


@dataclass(frozen=True)
class Agreement:
    """Agreement of an estimate with a reference (module docstring); lengths in metres.

    Attributes:
        mtc_reference_m, mtc_estimate_m: (S,) per swing with both MTCs.
        swings: swings in the walk; swings_without_mtc: of them, without an MTC pair.
        swing_sq_err_sum_m2, swing_ticks: sum of squared swing errors and their count (to
            pool RMSE over walks).
        valid_ticks, reference_ticks: ticks where both / the reference are valid.
    """

    mtc_reference_m: np.ndarray
    mtc_estimate_m: np.ndarray
    swings: int
    swings_without_mtc: int
    swing_sq_err_sum_m2: float
    swing_ticks: int
    valid_ticks: int
    reference_ticks: int

    @property
    def differences_m(self) -> np.ndarray:
        """Estimate minus reference MTC per swing [m]."""
        return self.mtc_estimate_m - self.mtc_reference_m

    @property
    def bias_m(self) -> float:
        d = self.differences_m
        return float(np.mean(d)) if len(d) else float("nan")

    @property
    def sd_m(self) -> float:
        d = self.differences_m
        return float(np.std(d, ddof=1)) if len(d) > 1 else float("nan")

    @property
    def limits_m(self) -> tuple[float, float]:
        """The 95 % limits of agreement (bias -+ 1.96 SD) [m]."""
        return self.bias_m - 1.96 * self.sd_m, self.bias_m + 1.96 * self.sd_m

    @property
    def swing_rmse_m(self) -> float:
        if not self.swing_ticks:
            return float("nan")
        return float(np.sqrt(self.swing_sq_err_sum_m2 / self.swing_ticks))

    @property
    def valid_share(self) -> float:
        return self.valid_ticks / self.reference_ticks if self.reference_ticks else float("nan")


def agreement(
    t: np.ndarray,
    estimate: np.ndarray,
    reference: np.ndarray,
    swing_intervals: Sequence[tuple[float, float]],
    *,
    window: tuple[float, float] = (-np.inf, np.inf),
) -> Agreement:
    """The agreement (module docstring) of ``estimate`` with ``reference`` (both (T,) [m] at
    ticks ``t``, NaN where invalid) over ``swing_intervals``; only ticks and swings inside
    ``window`` [s] count."""
    t = np.asarray(t, dtype=float)
    est = np.asarray(estimate, dtype=float)
    ref = np.asarray(reference, dtype=float)
    inside = (t >= window[0]) & (t <= window[1])
    ref_ok = np.isfinite(ref) & inside
    both = ref_ok & np.isfinite(est)
    mtc_r, mtc_e = [], []
    count = 0
    sq, ticks = 0.0, 0
    for to, hs in swing_intervals:
        if to < window[0] or hs > window[1]:
            continue
        count += 1
        sel = (t >= to) & (t <= hs)
        s = (t[sel] - to) / (hs - to)
        a = swing_profile_features(s, np.where(ref_ok[sel], ref[sel], np.nan))
        b = swing_profile_features(s, np.where(both[sel], est[sel], np.nan))
        if a.has_mtc and b.has_mtc:
            mtc_r.append(a.mtc_m)
            mtc_e.append(b.mtc_m)
        k = sel & both
        sq += float(np.sum((est[k] - ref[k]) ** 2))
        ticks += int(k.sum())
    return Agreement(np.array(mtc_r), np.array(mtc_e), count, count - len(mtc_r), sq, ticks,
                     int(both.sum()), int(ref_ok.sum()))


def pooled(parts: Sequence[Agreement]) -> Agreement:
    """Several walks' agreements as one (MTC pairs concatenated, counts summed)."""
    return Agreement(
        np.concatenate([p.mtc_reference_m for p in parts]) if parts else np.array([]),
        np.concatenate([p.mtc_estimate_m for p in parts]) if parts else np.array([]),
        sum(p.swings for p in parts),
        sum(p.swings_without_mtc for p in parts),
        sum(p.swing_sq_err_sum_m2 for p in parts),
        sum(p.swing_ticks for p in parts),
        sum(p.valid_ticks for p in parts),
        sum(p.reference_ticks for p in parts),
    )
