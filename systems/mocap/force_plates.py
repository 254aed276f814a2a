"""Gait events from a C3D file's force plates: a foot strike where a plate's vertical force
rises through :data:`PLATE_THRESHOLD_N`, a foot off where it falls back through it, each
contact given to the leg whose foot stands on the plate.

Why: force plates are the reference gait events are checked against (an annotation is often
the plates' own threshold crossing, set by the capture software, or a person's mark checked
against them). Recordings without annotated events (c3d.org's Walking_Hybrid, OpenSim's walking
trials) still have their plates, and a lab checking a new marker set needs no hand-marked
events: ``fesdiagram replay FILE --events-from force-plates`` (``docs/blocks/gait_phase.md``,
"Cross-validated accuracy").

An event is given to the foot whose contact end is over the plate around the crossing
(:data:`EVENT_WINDOW_S`): its rearmost marker (heel, or ankle without one) at a strike, where
the sole touches down first, its foremost (toe, PP2, metatarsal) at a foot off, where it leaves
last, while no marker of the other foot is clearly on the plate. At a strike the other foot
stands behind, at a foot off it stands ahead, each on the floor or another plate, and a swing
foot passes over the plate only in mid-stance. So a heel landing behind a plate, which loads it
with the forefoot tens of ms after the real strike, gives no strike but its foot off; and a
plate that a second foot steps onto before the first leaves still gives the first foot's
strike and the second's foot off. Where no foot or both qualify, the event is left out; a
contact already loaded at the first sample has no strike, one still loaded at the last no foot
off. Every contact is described in :attr:`PlateContact.note` (the reader puts them in the
recording's notes, so a replay prints why a plate's event was left out).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from systems.markers import FOOT_MARKERS, LEGS, SHANK_MARKERS, leg_prefix, marker_index

PLATE_THRESHOLD_N = 20.0
"""Vertical force [N] above the plate's unloaded reading (:func:`unloaded_level`) at which it
counts as loaded: 6 times the largest noise SD of the quiet unloaded plates of the shipped
files (0.2-3.4 N), 2-10 % of their stance peaks (206 N, a child, to 1029 N). At loading the
force rises through it at a median 11.5 kN/s (0.4-58 kN/s over the 29 loadings of the shipped
files), so the crossing comes a median 1.7 ms after the first touch (0.3 ms to, at the slowest
loading, 53 ms)."""
MIN_CONTACT_S = 0.1
"""Shortest loading [s] that is a foot contact (a stance lasts 0.4-0.9 s; shorter loadings are
noise or a foot grazing the plate's edge)."""
EVENT_WINDOW_S = 0.03
"""Half-width [s] of the frames around a crossing on which the event's foot must be the only
one over the plate: three frames at 100 Hz, and within double support (0.1-0.15 s each)."""
PLATE_MARGIN_M = 0.03
"""How far outside the plate's corners a marker still counts as over it [m]: markers sit on the
shoe's surface, a heel marker on the back of the heel counter 1-3 cm behind the sole's edge
(where the sole touches down first), a toe marker on the upper above the sole."""
PLACING_MARKERS: tuple[str, ...] = FOOT_MARKERS + SHANK_MARKERS
"""Layout markers (without the leg prefix) that place a foot on a plate: the shoe's and the
lateral malleolus (the toe-only marker sets' rearmost marker)."""


@dataclass(frozen=True)
class PlateForce:
    """One plate: its vertical force [N] (loading positive) sampled at ``rate_hz`` from the
    recording's first frame, and its four corners (4, 3) in the layout's lab frame [m]."""

    number: int  # 1-based, as capture software names plates
    fz_n: np.ndarray
    rate_hz: float
    corners_m: np.ndarray


@dataclass(frozen=True)
class PlateContact:
    """One loading of one plate: ``on_s``/``off_s`` the threshold crossings [s] from the first
    frame (None: already loaded at the first sample / still loaded at the last), its peak force
    [N], the leg whose strike the loading is and whose foot off the unloading is (None: not
    used) and what was decided, in words."""

    plate: int
    on_s: float | None
    off_s: float | None
    peak_n: float
    strike_leg: str | None
    off_leg: str | None
    note: str

    @property
    def used(self) -> bool:
        return self.strike_leg is not None or self.off_leg is not None


def read_plate_forces(
    c3d: dict, rotation: np.ndarray, metres_per_unit: float
) -> list[PlateForce]:
    """The plates of an ``ezc3d.c3d(..., extract_forceplat_data=True)`` object, with their
    corners rotated by ``rotation`` (3, 3; the reader's lab-to-layout rotation) and scaled by
    ``metres_per_unit`` (the file's POINT:UNITS, which the plates' corners are given in)."""
    plates = c3d["data"].get("platform", [])
    rate = float(c3d["header"]["analogs"]["frame_rate"])
    out = []
    for i, plate in enumerate(plates):
        fz = np.asarray(plate["force"], dtype=float)[2]
        if len(fz) and abs(np.nanmin(fz)) > abs(np.nanmax(fz)):  # plates reporting load < 0
            fz = -fz
        fz = fz - unloaded_level(fz, rate)
        corners = (rotation @ (np.asarray(plate["corners"], dtype=float) * metres_per_unit)).T
        out.append(PlateForce(i + 1, fz, rate, corners))
    return out


UNLOADED_S = 0.1
"""Length [s] of the trial's first and last stretch from which a plate's unloaded reading is
taken (:func:`unloaded_level`)."""
QUIET_N = 5.0
"""Largest spread [N] (SD within each stretch, and between the two) of a quiet unloaded plate:
the unloaded plates of these files read within 0.2-3.4 N SD."""


def unloaded_level(fz: np.ndarray, rate_hz: float) -> float:
    """A plate's reading with nothing on it [N], subtracted before the threshold: the mean of
    its median over the trial's first and last :data:`UNLOADED_S`, where both stretches are
    quiet and agree (:data:`QUIET_N`); else 0 (a foot on the plate at an end, a drifting
    plate: the reading is taken as zeroed). Plates not zeroed before a trial read an offset
    (OpenSim's walking trials -14 to -20 N, one of gaitalytics' +32 N)."""
    k = max(int(UNLOADED_S * rate_hz), 10)
    if len(fz) < 2 * k or not np.isfinite(fz).all():
        return 0.0
    head, tail = fz[:k], fz[-k:]
    a, b = float(np.median(head)), float(np.median(tail))
    if max(np.std(head), np.std(tail), abs(a - b)) > QUIET_N:
        return 0.0
    return 0.5 * (a + b)


def plate_contacts(
    plates: Sequence[PlateForce], markers: np.ndarray, marker_rate_hz: float
) -> tuple[PlateContact, ...]:
    """Every contact of ``plates``, each given to a leg or left out with the reason.

    ``markers``: (N, 3M) in the layout's lab frame [m], NaN gaps, sample ``k`` at
    ``k / marker_rate_hz`` (the plates' clock)."""
    frames = markers.reshape(len(markers), -1, 3)
    out: list[PlateContact] = []
    for plate in plates:
        for start, end in _loadings(plate):
            out.append(_contact(plate, start, end, frames, marker_rate_hz))
    return tuple(sorted(out, key=lambda c: (c.on_s if c.on_s is not None else -1.0, c.plate)))


def _loadings(plate: PlateForce) -> list[tuple[int, int]]:
    """Index ranges [start, end] (inclusive) of the samples above the threshold that last at
    least :data:`MIN_CONTACT_S`."""
    loaded = np.nan_to_num(plate.fz_n, nan=0.0) > PLATE_THRESHOLD_N
    if not loaded.any():
        return []
    edges = np.flatnonzero(np.diff(loaded.astype(np.int8)))
    starts = [0] if loaded[0] else []
    ends: list[int] = []
    for e in edges:
        if loaded[e + 1]:
            starts.append(int(e + 1))
        else:
            ends.append(int(e))
    if loaded[-1]:
        ends.append(len(loaded) - 1)
    min_samples = MIN_CONTACT_S * plate.rate_hz
    return [(s, e) for s, e in zip(starts, ends, strict=True) if e - s + 1 >= min_samples]


def _crossing_s(fz: np.ndarray, i: int, j: int, rate_hz: float) -> float:
    """Time [s] where the force between samples ``i`` and ``j`` (= i + 1) crosses the
    threshold, linearly interpolated."""
    a, b = fz[i], fz[j]
    if not (np.isfinite(a) and np.isfinite(b)) or b == a:  # a gap in the analog data
        return (i + 0.5) / rate_hz
    return (i + (PLATE_THRESHOLD_N - a) / (b - a)) / rate_hz


def _contact(
    plate: PlateForce, start: int, end: int, frames: np.ndarray, marker_rate_hz: float
) -> PlateContact:
    fz, rate = plate.fz_n, plate.rate_hz
    on_s = _crossing_s(fz, start - 1, start, rate) if start > 0 else None
    off_s = _crossing_s(fz, end, end + 1, rate) if end + 1 < len(fz) else None
    peak = float(np.nanmax(fz[start : end + 1]))
    strike_leg, strike_why = _foot_at(on_s, frames, marker_rate_hz, plate.corners_m, "strike")
    off_leg, off_why = _foot_at(off_s, frames, marker_rate_hz, plate.corners_m, "off")
    note = (f"force plate {plate.number}: {_time(on_s, 'start')}-{_time(off_s, 'end')} s, "
            f"peak {peak:.0f} N; strike: {strike_why}; foot off: {off_why}")
    if on_s is None and off_s is None:
        note = (f"force plate {plate.number}: loaded throughout (peak {peak:.0f} N): a plate "
                "not zeroed, or a foot on it from start to end; no event")
    return PlateContact(plate.number, on_s, off_s, peak, strike_leg, off_leg, note)


def _foot_at(
    time_s: float | None, frames: np.ndarray, marker_rate_hz: float, corners: np.ndarray,
    event: str,
) -> tuple[str | None, str]:
    """The leg whose foot makes the plate's ``event`` (``"strike"`` or ``"off"``) at
    ``time_s``, and the decision in words. The foot's contact end (its rearmost marker along
    the walking direction +X at a strike, its foremost at a foot off) is over the plate on every
    frame of the :data:`EVENT_WINDOW_S` the foot is on the floor (after a strike, before a foot
    off), and no marker of the other foot is clearly on the plate (inside it by
    :data:`PLATE_MARGIN_M`) within the window either side."""
    if time_s is None:
        return None, "none (loaded at the recording's edge)"

    def frame(t: float) -> int:
        return min(max(int(round(t * marker_rate_hz)), 0), len(frames) - 1)

    k = frame(time_s)
    lo, hi = frame(time_s - EVENT_WINDOW_S), frame(time_s + EVENT_WINDOW_S)
    grounded = frames[k : hi + 1] if event == "strike" else frames[lo : k + 1]
    end = "heel end" if event == "strike" else "toe end"
    ends, on = [], []
    for leg in LEGS:
        end_over = _end_over(grounded, leg, corners, rearmost=event == "strike")
        if end_over is None:
            return None, f"not used ({leg} foot unseen)"
        if end_over:
            ends.append(leg)
        if _any_on(frames[lo : hi + 1], leg, corners):
            on.append(leg)
    if len(on) > 1 or (len(ends) == 1 and on and on != ends):
        return None, "not used (both feet on the plate)"
    if len(ends) == 1:
        return ends[0], f"{ends[0]} (its {end} over the plate, the other foot off it)"
    if len(ends) > 1:
        return None, "not used (both feet's ends over the plate)"
    if on:
        return None, f"not used (the {on[0]} foot's {end} is off the plate)"
    return None, f"not used (no foot's {end} over the plate)"


def _time(t: float | None, edge: str) -> str:
    return edge if t is None else f"{t:.3f}"


def _foot_xy(frames: np.ndarray, leg: str) -> tuple[np.ndarray, np.ndarray]:
    """Horizontal positions (K, F, 2) of ``leg``'s :data:`PLACING_MARKERS` and where seen."""
    p = leg_prefix(leg)
    xy = frames[:, [marker_index(p + name) for name in PLACING_MARKERS], :2]
    return xy, np.isfinite(xy).all(axis=2)


def _end_over(
    frames: np.ndarray, leg: str, corners: np.ndarray, *, rearmost: bool
) -> bool | None:
    """Whether ``leg``'s rearmost (``rearmost``) or foremost seen marker along +X is over the
    plate (inside its corners, :data:`PLATE_MARGIN_M` beside them counting) on every frame of
    ``frames`` (K, M, 3) where any of the foot's markers is seen; None if none ever is."""
    xy, seen = _foot_xy(frames, leg)
    rows = np.flatnonzero(seen.any(axis=1))
    if len(rows) == 0:
        return None
    inside = _inside(xy, corners[:, :2], PLATE_MARGIN_M) & seen
    x = np.where(seen, xy[..., 0], np.inf if rearmost else -np.inf)
    pick = np.argmin(x, axis=1) if rearmost else np.argmax(x, axis=1)
    return bool(inside[rows, pick[rows]].all())


def _any_on(frames: np.ndarray, leg: str, corners: np.ndarray) -> bool:
    """Whether any seen marker of ``leg``'s foot is clearly on the plate (inside it by
    :data:`PLATE_MARGIN_M`) on any frame of ``frames``."""
    xy, seen = _foot_xy(frames, leg)
    return bool((_inside(xy, corners[:, :2], -PLATE_MARGIN_M) & seen).any())


def _inside(xy: np.ndarray, quad: np.ndarray, margin: float) -> np.ndarray:
    """Whether points ``xy`` (..., 2) lie inside the convex quadrilateral ``quad`` (4, 2)
    grown by ``margin`` [m] beyond each edge (shrunk where negative)."""
    centre = quad.mean(axis=0)
    ok = np.ones(xy.shape[:-1], dtype=bool)
    for a, b in zip(quad, np.roll(quad, -1, axis=0), strict=True):
        edge = b - a
        length = float(np.hypot(*edge))
        if length == 0.0:
            continue
        normal = np.array([edge[1], -edge[0]]) / length
        if np.dot(centre - a, normal) > 0.0:  # point the normal outwards
            normal = -normal
        with np.errstate(invalid="ignore"):
            ok &= ((xy - a) @ normal) <= margin
    return ok


def contact_events(contacts: Sequence[PlateContact]) -> dict[str, tuple[tuple[float, ...],
                                                                          tuple[float, ...]]]:
    """Per leg ``(heel strikes, toe-offs)`` [s], sorted, from the used contacts."""
    out = {}
    for leg in LEGS:
        strikes = tuple(sorted(c.on_s for c in contacts
                               if c.strike_leg == leg and c.on_s is not None))
        offs = tuple(sorted(c.off_s for c in contacts
                            if c.off_leg == leg and c.off_s is not None))
        out[leg] = (strikes, offs)
    return out
