"""Detected gait events against reference ones (recorded in a C3D, or a simulation's truth).

Needs numpy only. Used by ``fesdiagram replay`` (its event table, the log's ``events/`` keys and
``--events-csv``), by ``benchmarks/events.py`` and by the tests. Events are one-sample 0/1 flags
on a common time axis ``t`` (the log's convention); each reference event is matched to the
nearest detected one within :data:`EVENT_MATCH_S`.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

EVENT_MATCH_S: float = 0.15
"""A detected event within this of a recorded one [s] counts as its match."""

EVENT_KINDS: tuple[str, str] = ("heel_strike", "toe_off")
SHARE_WINDOWS_S: tuple[float, ...] = (0.010, 0.020, 0.030)
"""The windows of the accuracy table (issue 12: share of events within 10 / 20 / 30 ms)."""


@dataclass(frozen=True)
class EventMatch:
    """Recorded events of one kind and leg, matched to the nearest detected one.

    ``errors_s``: detected minus recorded time [s] of each matched recorded event (positive =
    detected late); ``unmatched_s``: recorded times with no detection within EVENT_MATCH_S
    (e.g. before the phase estimator's first heel strike); ``matched_s``: the recorded times of
    ``errors_s``, in order; ``extra_s``: detected times that no recorded event matched.
    """

    recorded: int
    detected: int
    errors_s: tuple[float, ...]
    unmatched_s: tuple[float, ...]
    matched_s: tuple[float, ...] = ()
    extra_s: tuple[float, ...] = ()

    @property
    def mean_abs_error_s(self) -> float:
        return float(np.mean(np.abs(self.errors_s))) if self.errors_s else math.nan


@dataclass(frozen=True)
class LegReport:
    """What a replay found for one leg."""

    leg: str
    clearance_possible: bool
    calibrated: bool
    reason: str
    valid_fraction: float
    minimum_swing_clearance_mm: tuple[float, ...]
    foot_flat_clearance_mm: float
    heel_strike: EventMatch
    toe_off: EventMatch
    max_pulse_width_us: dict[str, float] = field(default_factory=dict)


def match_times(detected_s: np.ndarray, recorded_s: np.ndarray) -> EventMatch:
    """Match each recorded time [s] to the nearest detected time within :data:`EVENT_MATCH_S`
    (a detection can match one recorded event only; the nearest recorded event claims it)."""
    det = np.sort(np.asarray(detected_s, dtype=float))
    rec = np.sort(np.asarray(recorded_s, dtype=float))
    used = np.zeros(len(det), dtype=bool)
    errors, matched, unmatched = [], [], []
    for r in rec:
        if len(det):
            k = int(np.argmin(np.abs(det - r)))
            if abs(det[k] - r) <= EVENT_MATCH_S + 1e-9 and not used[k]:
                used[k] = True
                errors.append(float(det[k] - r))
                matched.append(float(r))
                continue
        unmatched.append(float(r))
    extra = tuple(float(d) for d in det[~used])
    return EventMatch(len(rec), len(det), tuple(errors), tuple(unmatched), tuple(matched), extra)


def match_events(detected: np.ndarray, recorded: np.ndarray, t: np.ndarray) -> EventMatch:
    """Match each recorded flag (0/1 on ``t``) to the nearest detected flag within
    :data:`EVENT_MATCH_S`."""
    t = np.asarray(t, dtype=float)
    return match_times(t[np.asarray(detected) > 0], t[np.asarray(recorded) > 0])


@dataclass(frozen=True)
class Accuracy:
    """Summary of matched errors: count, share within each of :data:`SHARE_WINDOWS_S`, bias
    (mean error), worst absolute error [s], missed and extra events."""

    count: int
    within: tuple[float, ...]
    bias_s: float
    worst_s: float
    missed: int
    extra: int

    @property
    def share_within_20ms(self) -> float:
        return self.within[SHARE_WINDOWS_S.index(0.020)]


def accuracy(matches: Iterable[EventMatch], tolerance_s: float | None = None) -> Accuracy:
    """Pool ``matches``; ``within`` are the shares for :data:`SHARE_WINDOWS_S`, or, with
    ``tolerance_s``, those windows with 20 ms replaced by ``tolerance_s``."""
    matches = list(matches)
    errors = np.array([e for m in matches for e in m.errors_s], dtype=float)
    windows = list(SHARE_WINDOWS_S)
    if tolerance_s is not None:
        windows[SHARE_WINDOWS_S.index(0.020)] = tolerance_s
    within = tuple(
        float(np.mean(np.abs(errors) <= w + 1e-6)) if len(errors) else math.nan for w in windows
    )
    return Accuracy(
        count=len(errors),
        within=within,
        bias_s=float(errors.mean()) if len(errors) else math.nan,
        worst_s=float(np.abs(errors).max()) if len(errors) else math.nan,
        missed=sum(len(m.unmatched_s) for m in matches),
        extra=sum(len(m.extra_s) for m in matches),
    )


def evaluated(
    match: EventMatch, *, lock_on_s: float = 0.0, excluded_s: Iterable[float] = (),
    sparse: bool = False,
) -> EventMatch:
    """``match`` restricted to what an accuracy figure may count:

    - recorded events before ``lock_on_s`` (the detector's lock-on) are dropped, matched or not;
    - recorded events at ``excluded_s`` (within 1 ms; e.g. inside a marker gap, or an annotation
      shown wrong) are dropped;
    - an extra detection counts only inside the span of the remaining recorded events
      (+- :data:`EVENT_MATCH_S`): recordings annotate part of the walk only; with ``sparse``
      (references of some strides only, e.g. those made on a force plate) only within
      :data:`EVENT_MATCH_S` of one of them.
    """
    excluded = np.asarray(list(excluded_s), dtype=float)

    def keep(r: float) -> bool:
        return r >= lock_on_s - 1e-9 and not (len(excluded) and np.min(np.abs(excluded - r)) < 1e-3)

    idx = [i for i, r in enumerate(match.matched_s) if keep(r)]
    unmatched = tuple(u for u in match.unmatched_s if keep(u))
    recorded = [match.matched_s[i] for i in idx] + list(unmatched)
    if recorded and sparse:
        near = np.asarray(recorded, dtype=float)
        extra = tuple(d for d in match.extra_s if np.min(np.abs(near - d)) <= EVENT_MATCH_S)
    elif recorded:
        lo, hi = min(recorded) - EVENT_MATCH_S, max(recorded) + EVENT_MATCH_S
        extra = tuple(d for d in match.extra_s if lo <= d <= hi)
    else:
        extra = ()
    return EventMatch(
        recorded=len(recorded),
        detected=len(idx) + len(extra),
        errors_s=tuple(match.errors_s[i] for i in idx),
        unmatched_s=unmatched,
        matched_s=tuple(match.matched_s[i] for i in idx),
        extra_s=extra,
    )


def moving_forward_before(
    toe_rel_m: np.ndarray, times_s: Iterable[float], period_s: float, frames: int = 3
) -> tuple[float, ...]:
    """The ``times_s`` [s] before which the toe moved *forward* relative to the pelvis on each of
    the ``frames`` samples before the time's sample (``toe_rel_m``: (N,) toe minus pelvis along
    the walking direction [m], one sample per ``period_s``; sample ``k`` at ``k * period_s``).

    Evidence that a reference toe-off is late: a toe still on the floor moves back relative to
    the pelvis (at the walking speed; on a treadmill with the belt), so a toe that has moved
    forward for ``frames`` samples (30 ms at 100 Hz, three times in a row, above the noise) had
    already left it. Used on the simulated walker, whose true toe-off is the rigid toe clearing
    the belt plane (docs/blocks/gait_phase.md).
    """
    v = np.diff(np.asarray(toe_rel_m, dtype=float)) / period_s  # v[j - 1]: sample j-1 -> j
    out = []
    for time_s in times_s:
        k = int(round(time_s / period_s))  # the samples before k: j = k - frames .. k - 1
        if frames < k <= len(v) and bool(np.all(v[k - frames - 1 : k - 1] > 0.0)):
            out.append(float(time_s))
    return tuple(out)


# ------------------------------------------------------------------------------ log and CSV


def event_log_arrays(t: np.ndarray, matches: Mapping[str, EventMatch]) -> dict[str, np.ndarray]:
    """The log's ``events/`` keys (``docs/logs.md``) from ``{"<leg>/<kind>": EventMatch}``:

    - ``events/<leg>/<kind>/error_s`` (N,) s: detected minus recorded time at the sample of each
      matched recorded event, NaN elsewhere;
    - ``events/<leg>/<kind>/missed`` (N,) 0/1: at recorded events with no detection;
    - ``events/<leg>/<kind>/extra`` (N,) 0/1: at detections no recorded event matched.
    """
    t = np.asarray(t, dtype=float)
    out: dict[str, np.ndarray] = {}

    def sample(time: float) -> int:
        return int(np.argmin(np.abs(t - time)))

    for key, match in matches.items():
        error = np.full(len(t), np.nan)
        missed = np.zeros(len(t), dtype=np.int8)
        extra = np.zeros(len(t), dtype=np.int8)
        if len(t):
            for r, e in zip(match.matched_s, match.errors_s, strict=True):
                error[sample(r)] = e
            for u in match.unmatched_s:
                missed[sample(u)] = 1
            for d in match.extra_s:
                extra[sample(d)] = 1
        out[f"events/{key}/error_s"] = error
        out[f"events/{key}/missed"] = missed
        out[f"events/{key}/extra"] = extra
    return out


CSV_FIELDS: tuple[str, ...] = ("leg", "event", "recorded_s", "detected_s", "error_ms", "status")


def event_rows(matches: Mapping[str, EventMatch]) -> list[dict[str, str]]:
    """One row per recorded or extra detected event, in time order per leg and kind: status
    ``matched``, ``missed`` (recorded, not detected) or ``extra`` (detected, not recorded)."""
    rows: list[tuple[float, dict[str, str]]] = []
    for key, match in matches.items():
        leg, kind = key.split("/")
        for r, e in zip(match.matched_s, match.errors_s, strict=True):
            rows.append((r, dict(leg=leg, event=kind, recorded_s=f"{r:.4f}",
                                 detected_s=f"{r + e:.4f}", error_ms=f"{e * 1e3:+.1f}",
                                 status="matched")))
        for u in match.unmatched_s:
            rows.append((u, dict(leg=leg, event=kind, recorded_s=f"{u:.4f}", detected_s="",
                                 error_ms="", status="missed")))
        for d in match.extra_s:
            rows.append((d, dict(leg=leg, event=kind, recorded_s="", detected_s=f"{d:.4f}",
                                 error_ms="", status="extra")))
    order = {k: i for i, k in enumerate(matches)}
    rows.sort(key=lambda r: (order[f"{r[1]['leg']}/{r[1]['event']}"], r[0]))
    return [r for _, r in rows]


def write_events_csv(path: str | Path, matches: Mapping[str, EventMatch]) -> Path:
    """Write :func:`event_rows` to ``path`` (CSV with header :data:`CSV_FIELDS`)."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    with p.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=CSV_FIELDS)
        writer.writeheader()
        writer.writerows(event_rows(matches))
    return p


# ------------------------------------------------------------------------------ clearance


def minimum_swing_clearance(
    clearance: np.ndarray, toe_off: np.ndarray, heel_strike: np.ndarray
) -> tuple[float, ...]:
    """Minimum toe clearance [m] of each complete swing between a toe-off flag and the next
    heel-strike flag: the lowest value after the early-swing peak (toe lift), i.e. the mid-swing
    minimum (MTC), skipping swings with no valid clearance."""
    out = []
    tos = np.flatnonzero(np.asarray(toe_off) > 0)
    hss = np.flatnonzero(np.asarray(heel_strike) > 0)
    for i in tos:
        later = hss[hss > i]
        if not len(later):
            continue
        c = np.asarray(clearance[i : later[0] + 1], dtype=float)
        half = c[: max(1, len(c) // 2)]
        if not np.isfinite(half).any() or not np.isfinite(c).any():
            continue
        k = int(np.nanargmax(half))
        out.append(float(np.nanmin(c[k:])))
    return tuple(out)
