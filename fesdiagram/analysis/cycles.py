"""Gait cycles from logs: heel strike to heel strike, every signal resampled to 0-100 %.

A cycle of a leg runs from one logged heel strike to the next. Each one is checked and either
kept or dropped with a reason (the counts are reported):

- ``incomplete``: the part before the first and after the last heel strike of the log;
- ``too_short`` / ``too_long``: duration outside ``[min_duration_s, max_duration_s]``;
- ``irregular``: duration more than ``max_duration_deviation`` (fraction) from the median of
  that leg in that run (a missed or a spurious heel strike);
- ``toe_off``: not exactly one toe-off, or toe-off outside ``toe_off_pct_range`` % of the cycle;
- ``invalid_clearance``: more than ``max_invalid_fraction`` of the samples had no valid
  clearance (occluded markers);
- ``fault``: the safety supervisor reported a fault during the cycle (stimulation was cut).

Kept cycles are resampled to ``num_points`` (101) points, 0-100 % of the cycle, by linear
interpolation; short gaps of invalid clearance are bridged linearly first.

Each kept cycle gets a **group**: the condition the analysis compares (see ``docs/analysis.md``):
``off`` runs -> ``OFF`` (both legs); ``fd`` runs -> ``FD`` (cycles drawn for stimulation);
``ol_cl`` runs -> ``OL`` for the left leg and ``CL`` for the right (stimulated cycles). The
unstimulated ("catch") cycles of ``fd`` / ``ol_cl`` runs go to ``FD-catch``, ``OL-catch`` and
``CL-catch``, kept apart and counted.
"""

from __future__ import annotations

import os
import warnings
from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from fesdiagram import logs
from fesdiagram.analysis.metadata import RunMetadata, extract_metadata
from fesdiagram.errors import UserInputError

CONDITIONS: tuple[str, str, str, str] = ("OFF", "FD", "OL", "CL")
"""The four compared conditions, in the paper's order."""
CATCH_GROUPS: tuple[str, str, str] = ("FD-catch", "OL-catch", "CL-catch")
"""Unstimulated cycles of stimulated runs (the gate drew "no stimulation")."""
DROP_REASONS: tuple[str, ...] = (
    "incomplete",
    "too_short",
    "too_long",
    "irregular",
    "toe_off",
    "invalid_clearance",
    "fault",
)
EVENT_SOURCES: tuple[str, str, str] = ("detected", "true", "recording")
SIGNALS: tuple[str, ...] = (
    "clearance_m",
    "clearance_true_m",
    "hip_deg",
    "knee_deg",
    "ankle_deg",
    "ta_pulse_width_us",
    "ta_norm",
    "gs_pulse_width_us",
)
"""Resampled curves of every cycle. ``ta_norm`` is the TA pulse width divided by the
participant's u_max of that channel (0..1); the TA and GS channels are those of the cycle's leg."""


def leg_group(condition: str, leg: str, stimulated: bool) -> str:
    """The analysis group of a cycle from the run's condition, the leg and the gate's draw."""
    if condition == "off":
        return "OFF"
    if condition == "fd":
        return "FD" if stimulated else "FD-catch"
    if condition == "ol_cl":
        name = "OL" if leg == "left" else "CL"
        return name if stimulated else f"{name}-catch"
    raise ValueError(f"condition: got {condition!r}, allowed values are ('off', 'fd', 'ol_cl')")


@dataclass(frozen=True)
class CycleOptions:
    """How cycles are cut and which are kept (defaults suit treadmill walking at 0.7-1.2 m/s)."""

    events: str = "detected"
    """Heel strikes and toe-offs from ``detected`` (the estimator's, ``<leg>/heel_strike``),
    ``true`` (simulation ground truth, ``true/<leg>/...``) or ``recording`` (C3D events)."""
    num_points: int = 101
    """Points per normalised cycle (0, 1, ..., 100 %)."""
    min_duration_s: float = 0.5
    """Shortest plausible cycle [s]."""
    max_duration_s: float = 2.5
    """Longest plausible cycle [s]."""
    max_duration_deviation: float = 0.4
    """Largest relative deviation from the leg's median cycle duration in the run."""
    toe_off_pct_range: tuple[float, float] = (40.0, 85.0)
    """Plausible toe-off instant [% of cycle] (about 60 % in healthy walking)."""
    max_invalid_fraction: float = 0.2
    """Largest share of samples without a valid clearance in a kept cycle."""
    drop_fault_cycles: bool = True
    """Drop cycles during which the safety supervisor reported a fault."""

    def __post_init__(self) -> None:
        if self.events not in EVENT_SOURCES:
            raise ValueError(f"events: got {self.events!r}, allowed values are {EVENT_SOURCES}")
        if self.num_points < 3:
            raise ValueError(f"num_points: got {self.num_points}, must be >= 3")
        if not 0.0 < self.min_duration_s < self.max_duration_s:
            raise ValueError(
                f"min_duration_s, max_duration_s: got {self.min_duration_s}, "
                f"{self.max_duration_s}; must satisfy 0 < min < max"
            )
        if not self.max_duration_deviation > 0.0:
            raise ValueError(
                f"max_duration_deviation: got {self.max_duration_deviation}, must be > 0"
            )
        lo, hi = self.toe_off_pct_range
        if not 0.0 <= lo < hi <= 100.0:
            raise ValueError(
                f"toe_off_pct_range: got {self.toe_off_pct_range}, must be 0 <= lo < hi <= 100"
            )
        if not 0.0 <= self.max_invalid_fraction <= 1.0:
            raise ValueError(
                f"max_invalid_fraction: got {self.max_invalid_fraction}, must be in [0, 1]"
            )


@dataclass(frozen=True)
class Run:
    """One log with the metadata the analysis groups it by."""

    path: Path
    log: logs.RunLog
    meta: RunMetadata


def load_run(path: str | os.PathLike[str]) -> Run:
    """Load one log and extract its metadata (``metadata.extract_metadata``)."""
    log = logs.load(path)
    meta = extract_metadata(log.scenario_yaml, log.participant_yaml, source=str(path))
    return Run(path=Path(path), log=log, meta=meta)


def find_logs(folder: str | os.PathLike[str]) -> list[Path]:
    """Every ``*.npz`` log under ``folder`` (recursively), sorted; the chunks and metadata
    inside a ``<run>.partial/`` folder (a run not yet recovered) are not logs and are left out."""
    root = Path(folder)
    if not root.is_dir():
        raise UserInputError(f"{root}: no such folder of logs")
    def in_chunk_folder(p: Path) -> bool:
        return any(q.name.endswith(logs.PARTIAL_SUFFIX) for q in p.relative_to(root).parents)

    return sorted(p for p in root.rglob("*.npz") if p.is_file() and not in_chunk_folder(p))


def load_runs(
    source: str | os.PathLike[str] | Iterable[str | os.PathLike[str]],
    *,
    include_incomplete: bool = False,
) -> tuple[list[Run], list[Path]]:
    """Load every log of a folder (or a list of files): ``(runs, skipped_incomplete)``.

    Logs whose ``complete`` flag is False (a recovered, unfinished run) are skipped unless
    ``include_incomplete``; their paths are returned so a report can name them.
    """
    if isinstance(source, str | os.PathLike):
        paths = find_logs(source)
    else:
        paths = [Path(p) for p in source]
    if not paths:
        raise UserInputError(f"{source}: no .npz logs found")
    runs: list[Run] = []
    skipped: list[Path] = []
    for path in paths:
        run = load_run(path)
        if not run.log.complete and not include_incomplete:
            skipped.append(path)
            continue
        runs.append(run)
    return runs, skipped


@dataclass(frozen=True)
class CycleSet:
    """Every kept cycle of a set of runs: one row per cycle, curves (n, num_points).

    Per-cycle columns are arrays of length n; ``curves[name]`` holds the resampled signals of
    :data:`SIGNALS`. Use :meth:`mask` / :meth:`subset` to select.
    """

    curves: dict[str, np.ndarray]
    run_index: np.ndarray
    path: np.ndarray
    participant: np.ndarray
    run_condition: np.ndarray
    group: np.ndarray
    leg: np.ndarray
    speed_m_s: np.ndarray
    slope_deg: np.ndarray
    stimulated: np.ndarray
    """Gate's draw for the cycle (stimulated_cycle at the cycle's middle sample)."""
    start_s: np.ndarray
    duration_s: np.ndarray
    toe_off_pct: np.ndarray
    """Toe-off instant [% of cycle]; swing runs from here to 100 %."""
    ta_charge_mc: np.ndarray
    """Charge delivered on the leg's TA channel during the cycle [mC] (pulse width x current x
    pulses)."""
    gs_charge_mc: np.ndarray
    """Same for the leg's GS channel [mC]."""
    toe_contact: np.ndarray
    """The toe touched the belt in the cycle's swing (``<leg>/toe_contact``, simulation; False
    where the log has no such key): a scuff, the first thing clinicians ask about."""
    dropped: dict[tuple[str, str], dict[str, int]] = field(default_factory=dict)
    """Per (log path, leg): number of dropped cycles by reason."""

    @property
    def num_cycles(self) -> int:
        return int(self.group.shape[0])

    @property
    def percent(self) -> np.ndarray:
        """The cycle axis [%], (num_points,)."""
        return np.linspace(0.0, 100.0, next(iter(self.curves.values())).shape[1])

    def dropped_total(self) -> dict[str, int]:
        """Dropped cycles by reason, summed over runs and legs."""
        total: Counter[str] = Counter()
        for counts in self.dropped.values():
            total.update(counts)
        return {reason: int(total.get(reason, 0)) for reason in DROP_REASONS}

    def counts(self) -> dict[str, int]:
        """Kept cycles per group."""
        c = Counter(self.group.tolist())
        return {g: int(c.get(g, 0)) for g in (*CONDITIONS, *CATCH_GROUPS)}

    def scenarios(self) -> list[tuple[float, float]]:
        """Distinct ``(speed_m_s, slope_deg)`` present, sorted by speed then slope."""
        pairs = {(float(s), float(a)) for s, a in zip(self.speed_m_s, self.slope_deg, strict=True)}
        return sorted(pairs)

    def mask(
        self,
        *,
        group: str | Sequence[str] | None = None,
        speed_m_s: float | None = None,
        slope_deg: float | None = None,
        participant: str | None = None,
        leg: str | None = None,
    ) -> np.ndarray:
        """Boolean selection of the cycles matching every given criterion."""
        m = np.ones(self.num_cycles, dtype=bool)
        if group is not None:
            m &= np.isin(self.group, [group] if isinstance(group, str) else list(group))
        if speed_m_s is not None:
            m &= np.isclose(self.speed_m_s, speed_m_s)
        if slope_deg is not None:
            m &= np.isclose(self.slope_deg, slope_deg)
        if participant is not None:
            m &= self.participant == participant
        if leg is not None:
            m &= self.leg == leg
        return m

    def subset(self, mask: np.ndarray) -> CycleSet:
        """The cycles where ``mask`` is True (drop counts are kept whole)."""
        values = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name == "curves":
                values[f.name] = {k: c[mask] for k, c in v.items()}
            elif f.name == "dropped":
                values[f.name] = v
            else:
                values[f.name] = v[mask]
        return CycleSet(**values)


def _fill_gaps(x: np.ndarray) -> np.ndarray:
    """Linear interpolation over NaN samples (edges held); all-NaN stays NaN."""
    ok = np.isfinite(x)
    if ok.all() or not ok.any():
        return x
    idx = np.arange(x.shape[0])
    return np.interp(idx, idx[ok], x[ok])


def _events(log: logs.RunLog, leg: str, source: str) -> tuple[np.ndarray, np.ndarray]:
    """(heel-strike indices, toe-off flags) of one leg from the chosen event source."""
    if source == "detected":
        view = log.leg(leg)
        hs, to = view.heel_strike, view.toe_off
    else:
        hs_key, to_key = f"{source}/{leg}/heel_strike", f"{source}/{leg}/toe_off"
        hs, to = log[hs_key], log[to_key]
    return np.flatnonzero(np.asarray(hs) > 0.5), np.asarray(to) > 0.5


def charge_per_sample_mc(
    pw_us: np.ndarray, ma: np.ndarray, freq_hz: float, dt: float
) -> np.ndarray:
    """Charge [mC] per control sample: pulse width [µs] x current [mA] x pulses in the sample.

    One pulse carries ``pw_us * ma`` nC = ``pw_us * ma * 1e-6`` mC; a sample of ``dt`` seconds
    at ``freq_hz`` holds ``freq_hz * dt`` pulses (0.25 at 25 Hz and 10 ms).
    """
    pw = np.nan_to_num(np.asarray(pw_us, dtype=float))
    cur = np.nan_to_num(np.asarray(ma, dtype=float))
    return pw * cur * 1e-6 * freq_hz * dt


CYCLE_COLUMNS: tuple[str, ...] = (
    "run_index", "path", "participant", "run_condition", "group", "leg", "speed_m_s",
    "slope_deg", "stimulated", "start_s", "duration_s", "toe_off_pct", "ta_charge_mc",
    "gs_charge_mc", "toe_contact",
)
"""The per-cycle columns :func:`segment_run` returns, in order."""


def segment_run(
    run: Run, options: CycleOptions = CycleOptions(), *, run_index: int = 0
) -> tuple[dict[str, np.ndarray], dict[str, list], dict[tuple[str, str], dict[str, int]]]:
    """Cycles of both legs of one run: (curves, per-cycle columns, drop counts)."""
    log = run.log
    t = np.asarray(log.t, dtype=float)
    n_samples = t.shape[0]
    fault = np.asarray(log.get("supervisor/fault", np.zeros(n_samples)))
    fault_cum = np.concatenate(([0], np.cumsum(fault != 0)))
    curves_out: dict[str, list[np.ndarray]] = {k: [] for k in SIGNALS}
    cols: dict[str, list] = {k: [] for k in CYCLE_COLUMNS}
    dropped: dict[tuple[str, str], dict[str, int]] = {}
    for leg in logs.LEGS:
        counts: Counter[str] = Counter()
        view = log.leg(leg)
        hs_idx, to_flag = _events(log, leg, options.events)
        valid = (np.asarray(view.clearance_valid) > 0.5) & np.isfinite(view.clearance_m)
        # leading and trailing partial cycles
        if hs_idx.size == 0:
            counts["incomplete"] += 1 if n_samples else 0
            dropped[(str(run.path), leg)] = {r: int(counts.get(r, 0)) for r in DROP_REASONS}
            continue
        counts["incomplete"] += int(hs_idx[0] > 0) + int(hs_idx[-1] < n_samples - 1)
        starts, stops = hs_idx[:-1], hs_idx[1:]
        keep, toe_pct = _kept_cycles(t, starts, stops, to_flag, valid, fault_cum, options,
                                     counts)
        dropped[(str(run.path), leg)] = {r: int(counts.get(r, 0)) for r in DROP_REASONS}
        if not keep.any():
            continue
        s0, s1 = starts[keep], stops[keep]
        for name, values in zip(SIGNALS, _cycle_curves(run, leg, valid, s0, s1, options),
                                strict=True):
            curves_out[name].append(values)
        _add_columns(cols, run, leg, s0, s1, toe_pct[keep], run_index)
    curves = {
        k: (np.concatenate(v, axis=0) if v else np.zeros((0, options.num_points)))
        for k, v in curves_out.items()
    }
    return curves, cols, dropped


def _kept_cycles(
    t: np.ndarray,
    starts: np.ndarray,
    stops: np.ndarray,
    to_flag: np.ndarray,
    valid: np.ndarray,
    fault_cum: np.ndarray,
    options: CycleOptions,
    counts: Counter[str],
) -> tuple[np.ndarray, np.ndarray]:
    """Which heel-strike-to-heel-strike cycles are kept (bool per cycle) and each kept one's
    toe-off [% of the cycle]; every dropped cycle is counted in ``counts`` by its reason."""
    lo_pct, hi_pct = options.toe_off_pct_range
    to_cum = np.concatenate(([0], np.cumsum(to_flag)))
    invalid_cum = np.concatenate(([0], np.cumsum(~valid)))
    durations = t[stops] - t[starts]
    median = float(np.median(durations)) if durations.size else 0.0
    keep = np.zeros(starts.shape[0], dtype=bool)
    toe_pct = np.full(starts.shape[0], np.nan)
    for k, (i0, i1) in enumerate(zip(starts, stops, strict=True)):
        dur = durations[k]
        n_to = to_cum[i1] - to_cum[i0 + 1]  # toe-offs strictly inside (i0, i1)
        if dur < options.min_duration_s:
            counts["too_short"] += 1
        elif dur > options.max_duration_s:
            counts["too_long"] += 1
        elif abs(dur - median) > options.max_duration_deviation * median:
            counts["irregular"] += 1
        elif n_to != 1:
            counts["toe_off"] += 1
        else:
            i_to = i0 + 1 + int(np.flatnonzero(to_flag[i0 + 1 : i1])[0])
            pct = 100.0 * (i_to - i0) / (i1 - i0)
            if not lo_pct <= pct <= hi_pct:
                counts["toe_off"] += 1
            elif (invalid_cum[i1] - invalid_cum[i0]) > options.max_invalid_fraction * (i1 - i0):
                counts["invalid_clearance"] += 1
            elif options.drop_fault_cycles and fault_cum[i1] - fault_cum[i0] > 0:
                counts["fault"] += 1
            else:
                keep[k] = True
                toe_pct[k] = pct
    return keep, toe_pct


def _cycle_curves(run: Run, leg: str, valid: np.ndarray, s0: np.ndarray, s1: np.ndarray,
                  options: CycleOptions) -> np.ndarray:
    """The kept cycles' :data:`SIGNALS` resampled to ``options.num_points`` (S, K, P)."""
    log = run.log
    view = log.leg(leg)
    n_samples = log.t.shape[0]
    ta, gs = log.channel(f"ta_{leg}"), log.channel(f"gs_{leg}")
    clearance = np.where(valid, view.clearance_m, np.nan)
    u_max = run.meta.u_max(f"ta_{leg}")
    ta_pw = np.asarray(ta.pulse_width_us, dtype=float)
    signals = np.vstack(
        [
            _fill_gaps(np.asarray(clearance, dtype=float)),
            _fill_gaps(np.asarray(view.clearance_true_m, dtype=float)),
            _fill_gaps(np.asarray(view.hip_deg, dtype=float)),
            _fill_gaps(np.asarray(view.knee_deg, dtype=float)),
            _fill_gaps(np.asarray(view.ankle_deg, dtype=float)),
            ta_pw,
            ta_pw / u_max,
            np.asarray(gs.pulse_width_us, dtype=float),
        ]
    )
    frac = np.linspace(0.0, 1.0, options.num_points)
    pos = s0[:, None] + (s1 - s0)[:, None] * frac[None, :]
    lo = np.minimum(np.floor(pos).astype(np.int64), n_samples - 2)
    w = pos - lo
    return signals[:, lo] * (1.0 - w) + signals[:, lo + 1] * w


def _add_columns(cols: dict[str, list], run: Run, leg: str, s0: np.ndarray, s1: np.ndarray,
                 toe_pct: np.ndarray, run_index: int) -> None:
    """Append the kept cycles' per-cycle columns (:data:`CYCLE_COLUMNS`)."""
    log = run.log
    t = np.asarray(log.t, dtype=float)
    n_samples = t.shape[0]
    dt = float(np.median(np.diff(t))) if n_samples > 1 else 0.01
    view = log.leg(leg)
    ta, gs = log.channel(f"ta_{leg}"), log.channel(f"gs_{leg}")
    stim_flag = np.asarray(view.stimulated_cycle)[(s0 + s1) // 2] > 0.5
    q_ta = np.concatenate(
        ([0.0], np.cumsum(charge_per_sample_mc(ta.pulse_width_us, ta.current_ma,
                                                run.meta.frequency_hz, dt)))
    )
    q_gs = np.concatenate(
        ([0.0], np.cumsum(charge_per_sample_mc(gs.pulse_width_us, gs.current_ma,
                                                run.meta.frequency_hz, dt)))
    )
    k_kept = len(s0)
    cols["run_index"] += [run_index] * k_kept
    cols["path"] += [str(run.path)] * k_kept
    cols["participant"] += [run.meta.participant] * k_kept
    cols["run_condition"] += [run.meta.condition] * k_kept
    cols["group"] += [leg_group(run.meta.condition, leg, bool(s)) for s in stim_flag]
    cols["leg"] += [leg] * k_kept
    cols["speed_m_s"] += [run.meta.speed_m_s] * k_kept
    cols["slope_deg"] += [run.meta.slope_deg] * k_kept
    cols["stimulated"] += stim_flag.tolist()
    cols["start_s"] += t[s0].tolist()
    cols["duration_s"] += (t[s1] - t[s0]).tolist()
    cols["toe_off_pct"] += toe_pct.tolist()
    cols["ta_charge_mc"] += (q_ta[s1] - q_ta[s0]).tolist()
    cols["gs_charge_mc"] += (q_gs[s1] - q_gs[s0]).tolist()
    contact = np.asarray(log.get(f"{leg}/toe_contact", np.zeros(n_samples))) > 0
    contact_cum = np.concatenate(([0], np.cumsum(contact)))
    cols["toe_contact"] += (contact_cum[s1] - contact_cum[s0] > 0).tolist()


_DTYPES = {
    "run_index": np.int64,
    "path": str,
    "participant": str,
    "run_condition": str,
    "group": str,
    "leg": str,
    "speed_m_s": float,
    "slope_deg": float,
    "stimulated": bool,
    "start_s": float,
    "duration_s": float,
    "toe_off_pct": float,
    "ta_charge_mc": float,
    "gs_charge_mc": float,
    "toe_contact": bool,
}


def segment_runs(runs: Sequence[Run], options: CycleOptions = CycleOptions()) -> CycleSet:
    """Cut every run into cycles and stack them into one :class:`CycleSet`."""
    all_curves: dict[str, list[np.ndarray]] = {k: [] for k in SIGNALS}
    all_cols: dict[str, list] = {k: [] for k in _DTYPES}
    dropped: dict[tuple[str, str], dict[str, int]] = {}
    for i, run in enumerate(runs):
        curves, cols, drops = segment_run(run, options, run_index=i)
        for k in SIGNALS:
            all_curves[k].append(curves[k])
        for k in _DTYPES:
            all_cols[k] += cols[k]
        dropped.update(drops)
        missing_u_max = [
            ch for ch in ("ta_left", "ta_right") if np.isnan(run.meta.u_max(ch))
        ]
        if missing_u_max and run.meta.condition == "ol_cl":
            warnings.warn(
                f"{run.path}: participant has no u_max_us for {missing_u_max}; the normalised "
                "TA profile is NaN for those channels",
                stacklevel=2,
            )
    curves = {
        k: (np.concatenate(v, axis=0) if v else np.zeros((0, options.num_points)))
        for k, v in all_curves.items()
    }
    columns = {
        k: np.asarray(v, dtype=_DTYPES[k]) if v else np.zeros(0, dtype=_DTYPES[k])
        for k, v in all_cols.items()
    }
    return CycleSet(curves=curves, dropped=dropped, **columns)
