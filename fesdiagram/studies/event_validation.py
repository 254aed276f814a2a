"""The gait-event detector against every recording with annotated events, honestly: its accuracy
with the fitted parameters chosen on all the recordings ("all-in") beside the accuracy with them
chosen *without* the recording evaluated (leave-one-recording-out cross-validation). The gap is
what the fit learnt of that recording rather than of gait.

Used by ``benchmarks/events.py --cross-validate`` (the table of docs/blocks/gait_phase.md) and by
``tests/systems/test_gait_events.py`` (the target on every recording, with its cross-validated
parameters). Needs the recordings' folder (``tests/data`` in the repository).

Conventions (the same as ``fesdiagram replay``'s event table): detected time = the sample at
which the estimator's port shows the event; error = detected - annotated, + = late; a
recorded event is matched to the nearest detection within :data:`EVENT_MATCH_S`. Left out of
every figure: lock-on (annotations in the first :data:`LOCK_ON_S` or before the leg's first
detected heel strike, when no stimulation window can open yet), annotations inside a marker gap
(not observable), and the annotations of :attr:`AnnotatedRecording.wrong` (each shown wrong by
a force plate or the kinematics; docs/blocks/gait_phase.md gives the evidence, the tests assert
it).
"""

from __future__ import annotations

import itertools
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from fesdiagram.analysis.events import (
    EVENT_MATCH_S,
    Accuracy,
    EventMatch,
    accuracy,
    evaluated,
    match_times,
)
from systems.channels import CONTROL_PERIOD_S
from systems.gait_phase import GaitPhaseEstimator, GaitPhaseParams, detect_adaptive
from systems.markers import LEGS, leg_prefix, marker_slice

KINDS: tuple[tuple[str, int], ...] = (("heel_strike", 3), ("toe_off", 2))
"""Event kinds and their column in :meth:`GaitPhaseEstimator.detect`'s rows."""
LOCK_ON_S = 0.3
"""Annotations before this time [s] from the first frame, or before the leg's first detected
heel strike (minus the match window), are lock-on: the detector emits nothing before it."""
SHARE_WITH_HEEL = 0.95
"""The target's share of events within the window on a recording with heel markers."""
SHARE_WITHOUT_HEEL = 0.90
"""The same on a recording with only toe (and ankle) markers."""
BIAS_BOUND_S = 0.010
"""The target's bound on the mean error per event kind [s]."""


@dataclass(frozen=True)
class AnnotatedRecording:
    """A recording with reference gait events: ``folder/file`` under the data folder, and the
    annotations left out as wrong (``{"<leg>/<kind>": (time [s] from the first frame, ...)}``),
    each with its evidence in ``why``. ``events_from``: ``"annotations"`` (its EVENT group) or
    ``"force_plates"`` (a recording without annotations: its plates' events,
    :mod:`systems.mocap.force_plates`). ``group``: recordings of one subject and session share
    it and are held out together (default: the file alone)."""

    folder: str
    file: str
    wrong: Mapping[str, tuple[float, ...]] = field(default_factory=dict)
    why: str = ""
    events_from: str = "annotations"
    group: str = ""

    @property
    def name(self) -> str:
        return self.file

    def path(self, data_dir: Path) -> Path:
        return Path(data_dir) / self.folder / self.file


ANNOTATED_RECORDINGS: tuple[AnnotatedRecording, ...] = (
    AnnotatedRecording("c3d-qualisys-fm1fm5", "Qualisys.c3d"),
    AnnotatedRecording("c3d-gaitalytics-pig", "test_small.c3d"),
    AnnotatedRecording("c3d-ktk-cgm21-walk", "walk.c3d"),
    AnnotatedRecording(
        "c3d-c3dorg-gait",
        "PlugInC3D.c3d",
        {"right/toe_off": (1.9167,)},
        "R foot off 1.917 s: force plate 1 unloads 21 ms before it (1.896 s), and the toe marker "
        "is 38 mm above its stance minimum there, against 13-27 mm at the file's other marked "
        "foot offs",
    ),
    AnnotatedRecording("c3d-c3dorg-gait", "gait-pig.c3d"),
    AnnotatedRecording(
        "c3d-c3dorg-gait-more",
        "sub_labels.c3d",
        {"left/heel_strike": (1.0408,)},
        "L foot strike 1.041 s: the left toe moves forward at +0.7 v relative to the pelvis there "
        "(1.3 m/s in the lab; 0.07-1.4 v backward at every other observable marked strike of the "
        "nine files): the foot is still swinging. The mark sits on force plate 2's loading, and "
        "this file's plates lead its markers by 40-60 ms at all four plate events",
    ),
    AnnotatedRecording(
        "c3d-c3dorg-gait-more",
        "Vicon_analysis.c3d",
        {"right/heel_strike": (5.6,)},
        "R foot strike 5.600 s: the right toe moves forward at +2.6 v relative to the pelvis "
        "(mid-swing) and the right-leg markers end 40 ms later: the strike is not in the data",
    ),
    AnnotatedRecording("c3d-c3dorg-gait-more", "2198928.c3d"),
    AnnotatedRecording("c3d-c3dorg-gait-more", "gait-pig-nz.c3d"),
    AnnotatedRecording("c3d-c3dorg-gait", "Walking_Hybrid_1_1.c3d", events_from="force_plates"),
    AnnotatedRecording("c3d-opensim-walking", "walking2.c3d", events_from="force_plates",
                       group="opensim-walking"),
    AnnotatedRecording("c3d-opensim-walking", "walking5.c3d", events_from="force_plates",
                       group="opensim-walking"),
)
"""Every recording in ``tests/data`` with reference events (their PROVENANCE.md files): the
nine with annotated events, and the three without any, whose force plates give them (the two
OpenSim trials are one subject's session: held out together)."""


@lru_cache(maxsize=16)
def _read(path: str, events_from: str = "annotations") -> Any:
    from systems.mocap import C3dReadOptions, read_c3d

    return read_c3d(path, C3dReadOptions(events=events_from))


@dataclass(frozen=True)
class Walk:
    """One annotated recording, read and resampled to the control period (cached per process)."""

    spec: AnnotatedRecording
    rate_hz: float
    markers: np.ndarray  # (N, 3M) at CONTROL_PERIOD_S
    events: Mapping[str, Any]  # leg -> LegEvents
    heel: bool  # a heel marker seen on both legs
    references: Mapping[str, tuple[np.ndarray, tuple[float, ...]]]  # see reference()

    @property
    def window_s(self) -> float:
        return tolerance_s(self.rate_hz)

    @property
    def target_share(self) -> float:
        return SHARE_WITH_HEEL if self.heel else SHARE_WITHOUT_HEEL

    def reference(self, leg: str, kind: str) -> tuple[np.ndarray, tuple[float, ...]]:
        """The annotated times [s] of one leg and kind, and those of them left out (inside a
        marker gap, or shown wrong)."""
        return self.references[f"{leg}/{kind}"]


def load_walk(spec: AnnotatedRecording, data_dir: Path) -> Walk:
    """The recording of ``spec`` in ``data_dir``, resampled to the control period."""
    raw = _read(str(spec.path(data_dir)), spec.events_from)
    rec = raw.resampled(CONTROL_PERIOD_S)
    heel = all(raw.label_map[leg_prefix(leg) + "HEEL"]["kind"] != "missing" for leg in LEGS)
    references = {}
    for leg in LEGS:
        for kind, _ in KINDS:
            times = tuple(getattr(rec.events[leg], kind))
            wrong = tuple(spec.wrong.get(f"{leg}/{kind}", ()))
            skip = in_marker_gap(rec.markers, leg, times) + wrong
            references[f"{leg}/{kind}"] = (np.array(times), skip)
    return Walk(spec, float(raw.rate_hz), rec.markers, rec.events, heel, references)


def tolerance_s(rate_hz: float) -> float:
    """The target's window: 20 ms, or 1.5 frame periods where the capture rate is below 75 Hz."""
    return 0.020 if rate_hz >= 75.0 else 1.5 / rate_hz


def detected_times(markers: np.ndarray, leg: str, params: GaitPhaseParams) -> dict[str, np.ndarray]:
    """Times [s] at which the estimator's ports show each event, for frames at k * period."""
    if params.method == "adaptive_velocity":  # the same kernel, without building the block
        rows = detect_adaptive(params, leg, markers)
    else:
        rows = GaitPhaseEstimator(leg, params).detect(markers)
    shown = (np.arange(len(markers)) + 1) * params.period_s
    return {kind: shown[rows[:, col] > 0] for kind, col in KINDS}


def in_marker_gap(markers: np.ndarray, leg: str, times: Iterable[float]) -> tuple[float, ...]:
    """The ``times`` [s] at which the leg's PP2 or an ASIS marker is missing (NaN at the nearest
    sample or either neighbour): such an event cannot be observed, and the detector holds its
    phase through a gap by design."""
    cols = [marker_slice(n).start for n in (leg_prefix(leg) + "PP2", "LASI", "RASI")]
    missing = np.isnan(markers[:, cols]).any(axis=1)
    out = []
    for time_s in times:
        k = int(round(time_s / CONTROL_PERIOD_S))
        if 0 <= k < len(missing) and missing[max(k - 1, 0) : k + 2].any():
            out.append(float(time_s))
    return tuple(out)


def lock_on_s(detected_heel_strikes: np.ndarray) -> float:
    """Annotations before this time [s] are lock-on (see :data:`LOCK_ON_S`)."""
    if len(detected_heel_strikes) == 0:
        return LOCK_ON_S
    return max(LOCK_ON_S, float(detected_heel_strikes[0]) - EVENT_MATCH_S)


def walk_matches(
    walk: Walk, params: GaitPhaseParams, kinds: Iterable[str] = ("heel_strike", "toe_off")
) -> dict[str, EventMatch]:
    """``{"<leg>/<kind>": EventMatch}`` of the detector on ``walk`` for ``kinds``, lock-on,
    marker gaps and the annotations shown wrong left out."""
    out = {}
    kinds = tuple(kinds)
    for leg in LEGS:
        det = detected_times(walk.markers, leg, params)
        start = lock_on_s(det["heel_strike"])
        for kind in kinds:
            times, skip = walk.reference(leg, kind)
            m = match_times(det[kind], times)
            out[f"{leg}/{kind}"] = evaluated(m, lock_on_s=start, excluded_s=skip,
                                             sparse=walk.spec.events_from == "force_plates")
    return out


def walk_accuracy(
    walk: Walk, params: GaitPhaseParams, kinds: Iterable[str] = ("heel_strike", "toe_off")
) -> dict[str, Accuracy]:
    """Per event kind of ``kinds``, the accuracy on ``walk`` (both legs pooled, its window)."""
    kinds = tuple(kinds)
    matches = walk_matches(walk, params, kinds)
    return {
        kind: accuracy([m for k, m in matches.items() if k.endswith(kind)], walk.window_s)
        for kind in kinds
    }


def meets_target(a: Accuracy, share: float) -> bool:
    """The issue's target on one kind: ``share`` within the window, bias within
    :data:`BIAS_BOUND_S` (1 us slack: C3D event times are float32), nothing missed or extra."""
    return (
        a.count > 0
        and a.within[1] >= share - 1e-9
        and abs(a.bias_s) <= BIAS_BOUND_S + 1e-6
        and a.missed == 0
        and a.extra == 0
    )


# ------------------------------------------------------------------------------ the fit


@dataclass(frozen=True)
class FittedParameter:
    """A detector parameter chosen from data, the event kind whose accuracy decides it, and the
    values the fit may choose from."""

    name: str
    kind: str
    grid: tuple[float, ...]


FITTED: tuple[FittedParameter, ...] = (
    FittedParameter("heel_strike_fraction", "heel_strike", (-0.5, -0.4, -0.3, -0.2, -0.1, 0.0)),
    FittedParameter(
        "heel_strike_fraction_pp2", "heel_strike", (-0.5, -0.4, -0.3, -0.2, -0.1, 0.0, 0.1)
    ),
    FittedParameter(
        "toe_off_fraction", "toe_off", (-0.7, -0.6, -0.5, -0.4, -0.3, -0.25, -0.2, -0.1, 0.0)
    ),
    FittedParameter("push_off_peak_gain", "toe_off", (0.0, 0.5, 1.0, 1.5, 2.0)),
    FittedParameter("toe_off_lift_fraction", "toe_off", (0.0, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4)),
)
"""What the detector fits on the recordings, per event kind (each kind's parameters are chosen
on that kind's accuracy, heel strikes first): everything else is set from physics or sources
(docs/blocks/gait_phase.md, Parameters)."""


PRECISION_WEIGHT = 0.5
"""Weight of the RMS error (in windows) in :func:`loss`."""


def loss(matches: Sequence[EventMatch], window_s: float) -> float:
    """How far one kind on one recording (``matches``: both legs) is from the target, for the
    fit: the share of events outside the window, plus the bias beyond :data:`BIAS_BOUND_S` in
    units of that bound, plus one per missed or extra event (the target's terms), plus
    :data:`PRECISION_WEIGHT` times the RMS error in windows (so that, among fits that meet the
    target equally, the tighter one wins and the choice does not flip on a near-tie)."""
    a = accuracy(matches, window_s)
    if a.count == 0:
        return 1.0 + a.missed + a.extra
    outside = 1.0 - a.within[1]
    over = max(0.0, abs(a.bias_s) - BIAS_BOUND_S) / BIAS_BOUND_S
    errors = np.array([e for m in matches for e in m.errors_s])
    rms = float(np.sqrt(np.mean(errors**2)))
    return outside + over + a.missed + a.extra + PRECISION_WEIGHT * rms / window_s


def with_fitted(base: GaitPhaseParams, values: Mapping[str, float]) -> GaitPhaseParams:
    """``base`` with the fitted parameters of ``values`` ({name: value}) set."""
    kwargs = dict(values)
    if "toe_off_fraction" in kwargs:  # keep the floor below the threshold (its own check)
        kwargs["toe_off_min_fraction"] = min(base.toe_off_min_fraction, kwargs["toe_off_fraction"])
    return replace(base, **kwargs)


def _group(kind: str) -> tuple[FittedParameter, ...]:
    return tuple(p for p in FITTED if p.kind == kind)


@dataclass
class EventFit:
    """The fit of :data:`FITTED` on ``walks``: the losses of each kind's grid on every walk,
    computed on demand and kept (the folds share them): heel-strike combinations with the
    toe-off parameters of ``base``, toe-off combinations given a heel-strike choice."""

    walks: Sequence[Walk]
    base: GaitPhaseParams
    _cache: dict[tuple[str, tuple[tuple[str, float], ...]], np.ndarray] = field(
        default_factory=dict
    )

    def losses(self, kind: str, given: Mapping[str, float]) -> tuple[list[dict], np.ndarray]:
        group = _group(kind)
        combos = [dict(zip((p.name for p in group), c, strict=True))
                  for c in itertools.product(*(p.grid for p in group))]
        key = (kind, tuple(sorted(given.items())))
        if key not in self._cache:
            table = np.empty((len(combos), len(self.walks)))
            for i, combo in enumerate(combos):
                params = with_fitted(self.base, {**given, **combo})
                for j, walk in enumerate(self.walks):
                    matches = walk_matches(walk, params, (kind,))
                    table[i, j] = loss(list(matches.values()), walk.window_s)
            self._cache[key] = table
        return combos, self._cache[key]

    def best(self, keep: Sequence[bool]) -> dict[str, float]:
        """The fitted values with the least total loss over the walks where ``keep`` is true,
        heel strikes first; exact ties go to the combination nearest the grids' middles (in grid
        steps: a rule that knows nothing of any walk, so a fold cannot inherit a choice made
        with its held-out walk)."""
        chosen: dict[str, float] = {}
        for kind, _ in KINDS:
            combos, table = self.losses(kind, chosen)
            total = table[:, np.asarray(keep, dtype=bool)].sum(axis=1)
            tied = np.flatnonzero(total <= total.min() + 1e-9)
            steps = [self._steps(combos[i]) for i in tied]
            chosen.update(combos[int(tied[int(np.argmin(steps))])])
        return chosen

    def _steps(self, combo: Mapping[str, float]) -> int:
        return sum(abs(2 * p.grid.index(combo[p.name]) - (len(p.grid) - 1))
                   for p in FITTED if p.name in combo)


def event_fit(walks: Sequence[Walk], base: GaitPhaseParams = GaitPhaseParams()) -> EventFit:  # noqa: B008
    """The fit of the :data:`FITTED` parameters on ``walks`` (everything else as in ``base``);
    ``.best(keep)`` chooses on the walks where ``keep`` is true."""
    return EventFit(walks, base)


@dataclass(frozen=True)
class Validation:
    """One recording: its fitted values chosen on all recordings and without it, and the
    accuracy per event kind with each."""

    walk: Walk
    all_in: dict[str, float]
    held_out: dict[str, float]
    all_in_accuracy: dict[str, Accuracy]
    held_out_accuracy: dict[str, Accuracy]

    def meets_target(self) -> dict[str, bool]:
        """Per kind: the cross-validated accuracy meets the target."""
        share = self.walk.target_share
        return {k: meets_target(a, share) for k, a in self.held_out_accuracy.items()}

    def referenced(self) -> dict[str, bool]:
        """Per kind: the recording has reference events of it to score (a force-plate recording
        may have none of a kind: every plate's strike made off the plate)."""
        return {k: a.count + a.missed > 0 for k, a in self.held_out_accuracy.items()}


def cross_validate(
    data_dir: Path,
    recordings: Sequence[AnnotatedRecording] = ANNOTATED_RECORDINGS,
    base: GaitPhaseParams = GaitPhaseParams(),  # noqa: B008
) -> tuple[dict[str, float], list[Validation]]:
    """``(all-in fitted values, per recording Validation)``: leave-one-recording-out over
    ``recordings`` of the :data:`FITTED` parameters (a recording's whole ``group`` left out
    with it), everything else as in ``base``."""
    walks = [load_walk(spec, data_dir) for spec in recordings]
    fitter = event_fit(walks, base)
    all_in = fitter.best([True] * len(walks))
    groups = [spec.group or spec.file for spec in recordings]
    out = []
    for j, walk in enumerate(walks):
        held_out = fitter.best([g != groups[j] for g in groups])
        out.append(
            Validation(
                walk,
                all_in,
                held_out,
                walk_accuracy(walk, with_fitted(base, all_in)),
                walk_accuracy(walk, with_fitted(base, held_out)),
            )
        )
    return all_in, out


# ------------------------------------------------------------------------ against the plates


@dataclass(frozen=True)
class PlateCheck:
    """One recording against its force plates: the detector's accuracy per event kind with the
    recording's held-out fit, scored on the plates' events instead of its annotations, and per
    plate event the annotation nearest to it (``(leg, kind, plate time, annotated time or
    None)`` [s]; None: no annotation within :data:`EVENT_MATCH_S`). ``annotated``: whether
    the recording has annotations at all (else its plates are its only reference)."""

    walk: Walk
    accuracy: dict[str, Accuracy]
    agreement: tuple[tuple[str, str, float, float | None], ...]
    annotated: bool


def plate_checks(
    data_dir: Path, validations: Sequence[Validation]
) -> list[PlateCheck]:
    """:class:`PlateCheck` of every cross-validated recording that has force-plate events."""
    out = []
    for v in validations:
        spec = replace(v.walk.spec, events_from="force_plates", wrong={})
        try:
            walk = load_walk(spec, data_dir)
        except ValueError:  # no force plate in the file
            continue
        if not any(len(walk.reference(leg, kind)[0]) for leg in LEGS for kind, _ in KINDS):
            continue
        params = with_fitted(GaitPhaseParams(), v.held_out)
        out.append(PlateCheck(walk, walk_accuracy(walk, params), plate_agreement(walk, data_dir),
                              v.walk.spec.events_from == "annotations"))
    return out


def plate_agreement(
    plate_walk: Walk, data_dir: Path
) -> tuple[tuple[str, str, float, float | None], ...]:
    """Per plate event of ``plate_walk`` (a walk loaded with ``events_from="force_plates"``)
    the recording's annotation of that leg and kind nearest to it: ``(leg, kind, plate time,
    annotated time or None)`` [s], None where none lies within :data:`EVENT_MATCH_S`."""
    annotations = _read(str(plate_walk.spec.path(data_dir)), "annotations").events
    out = []
    for leg in LEGS:
        for kind, _ in KINDS:
            annotated = np.asarray(getattr(annotations[leg], kind), dtype=float)
            for t in plate_walk.reference(leg, kind)[0]:
                near = (float(annotated[np.argmin(np.abs(annotated - t))])
                        if len(annotated) else None)
                if near is not None and abs(near - t) > EVENT_MATCH_S:
                    near = None
                out.append((leg, kind, float(t), near))
    return tuple(out)
