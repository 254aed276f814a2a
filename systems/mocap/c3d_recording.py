"""Read a C3D motion-capture recording into the marker layout: :class:`MarkerRecording`.

What differs between real recordings, and what the reader does about it:

- **labels**: mapped with :func:`systems.markers.map_labels` (Plug-in Gait, OpenSim, Qualisys,
  c3d.org names, subject prefixes such as ``"A22:"``); a layout marker with no counterpart is
  NaN, except PP2, which is placed from MTP1/MTP5/HEEL by the shoe geometry when those three
  exist (``pp2_stand_in``, see :mod:`systems.mocap.stand_ins`). Every choice is in
  ``label_map`` for the log (``recording/label_map``).
- **units**: ``POINT:UNITS`` (mm, cm or m) -> metres.
- **gaps**: NaN or exactly (0, 0, 0) -> NaN.
- **rate**: kept as recorded (``rate_hz``); :meth:`MarkerRecording.resampled` brings it to the
  control period.
- **axes**: Z must be up; the walking direction (X or Y, either sign) is detected from the
  pelvis travel (overground) or the foot swing (treadmill), or given, and the markers are
  rotated so walking is +X and the walker's left is +Y (checked with LASI/RASI).
- **events**: Vicon ``EVENT:CONTEXTS`` Left/Right with ``LABELS`` "Foot Strike"/"Foot Off"
  (any case) and Qualisys label-coded ``LHS/RHS/LTO/RTO``; times are converted from the capture
  clock (``EVENT:TIMES`` minutes and seconds) to seconds from the first frame; or, with
  ``events="force_plates"``, the force plates' loading (a strike: one foot's heel end on the
  plate) and unloading (a foot off: its toe end on it), :mod:`systems.mocap.force_plates`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import yaml

from systems.channels import CONTROL_PERIOD_S
from systems.markers import (
    LEGS,
    MARKER_LABELS,
    MARKER_PORT_SIZE,
    NUM_MARKERS,
    foot_marker_labels,
    leg_prefix,
    map_labels,
    marker_index,
)
from systems.mocap.label_map import (
    MIN_CLEARANCE_MARKERS,
    clearance_markers,
    derived_pp2_entry,
    label_map_from,
    legs_needing_pp2,
    never_seen_entry,
)
from systems.mocap.progression import (
    DIRECTIONS,
    Progression,
    check_left_of_right,
    detect_progression,
)
from systems.mocap.resample import mark_gaps, resample
from systems.mocap.stand_ins import default_shoe_markers, pp2_from_shoe

UNIT_SCALES: dict[str, float] = {"mm": 1e-3, "cm": 1e-2, "m": 1.0}
PP2_STAND_INS: tuple[str, ...] = ("shoe_geometry", "none")
EVENT_SOURCES: tuple[str, ...] = ("annotations", "force_plates")

_QUALISYS_EVENTS = {"HS": "heel_strike", "FS": "heel_strike", "TO": "toe_off", "FO": "toe_off"}
_VICON_EVENTS = {
    "foot strike": "heel_strike",
    "heel strike": "heel_strike",
    "foot off": "toe_off",
    "toe off": "toe_off",
}


@dataclass(frozen=True)
class C3dReadOptions:
    """How :func:`read_c3d` interprets a recording.

    progression: lab walking direction, one of ``"+X" "-X" "+Y" "-Y"``, or None to detect it.
    min_travel_m: pelvis travel above which detection trusts the pelvis (overground) [m];
        below it (treadmill) the foot swing direction decides. Default 0.5 m.
    pp2_stand_in: ``"shoe_geometry"`` places a missing PP2 from MTP1, MTP5 and HEEL with the
        default shoe's marker geometry; ``"none"`` leaves it NaN (no gait phase for that leg).
    require_left_of_right: raise if, after rotation, LASI is not to the left of RASI (swapped
        labels or a mirrored lab frame would stimulate the wrong leg). Default True.
    events: where the recording's gait events come from: ``"annotations"`` (the EVENT group,
        default) or ``"force_plates"`` (the plates' threshold crossings, each given to the one
        foot on the plate: :mod:`systems.mocap.force_plates`; every contact is described in
        ``notes``).
    """

    progression: str | None = None
    min_travel_m: float = 0.5
    pp2_stand_in: str = "shoe_geometry"
    require_left_of_right: bool = True
    events: str = "annotations"

    def __post_init__(self) -> None:
        if self.events not in EVENT_SOURCES:
            raise ValueError(f"events: got {self.events!r}, allowed values are {EVENT_SOURCES}")
        if self.progression is not None and self.progression not in DIRECTIONS:
            raise ValueError(
                f"progression: got {self.progression!r}, allowed values are {DIRECTIONS} or None"
            )
        if not (math.isfinite(self.min_travel_m) and 0.0 < self.min_travel_m <= 10.0):
            raise ValueError(f"min_travel_m: got {self.min_travel_m}, must be in (0, 10] m")
        if self.pp2_stand_in not in PP2_STAND_INS:
            raise ValueError(
                f"pp2_stand_in: got {self.pp2_stand_in!r}, allowed values are {PP2_STAND_INS}"
            )


@dataclass(frozen=True)
class LegEvents:
    """Gait events of one leg stored in a recording: times [s] from the first frame, sorted."""

    heel_strike: tuple[float, ...] = ()
    toe_off: tuple[float, ...] = ()

    @property
    def count(self) -> int:
        return len(self.heel_strike) + len(self.toe_off)


@dataclass(frozen=True, eq=False)
class MarkerRecording:
    """A marker recording in the layout (lab frame: X walking, Y left, Z up; metres).

    t: (N,) sample times [s] from the first frame. markers: (N, 3M) marker-major xyz, NaN gaps.
    rate_hz: sample rate of ``t``. label_map: layout label -> ``{"raw", "kind", "note"}`` for
    every layout marker (see :mod:`systems.mocap.label_map`). events: ``{"left": LegEvents,
    "right": LegEvents}``. source: the file read. progression: the lab walking direction and
    how it was found. start_time_s: capture-clock time of the first frame (C3D first_frame /
    rate). notes: general remarks for the log (units, stand-ins, clearance validity).
    """

    t: np.ndarray
    markers: np.ndarray
    rate_hz: float
    label_map: dict[str, dict[str, str]]
    events: dict[str, LegEvents]
    source: str
    progression: Progression
    start_time_s: float = 0.0
    notes: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        if self.markers.ndim != 2 or self.markers.shape[1] != MARKER_PORT_SIZE:
            raise ValueError(
                f"markers: got shape {self.markers.shape}, must be (N, {MARKER_PORT_SIZE})"
            )
        if self.t.shape != (len(self.markers),):
            raise ValueError(f"t: got shape {self.t.shape}, must be ({len(self.markers)},)")
        if not (self.rate_hz > 0.0 and math.isfinite(self.rate_hz)):
            raise ValueError(f"rate_hz: got {self.rate_hz}, must be > 0")

    @property
    def num_frames(self) -> int:
        return len(self.t)

    @property
    def duration_s(self) -> float:
        return float(self.t[-1]) if len(self.t) else 0.0

    def clearance_markers(self, leg: str) -> tuple[str, ...]:
        """Layout shoe markers of ``leg`` that come from recorded markers (not derived)."""
        return clearance_markers(self.label_map, leg)

    def clearance_possible(self, leg: str) -> bool:
        """True if ``leg`` has >= 3 recorded shoe markers (needed for a valid clearance)."""
        return len(self.clearance_markers(leg)) >= MIN_CLEARANCE_MARKERS

    def resampled(
        self, period_s: float = CONTROL_PERIOD_S, *, max_gap_fill_frames: int = 1
    ) -> MarkerRecording:
        """This recording on times ``k * period_s`` (see :func:`systems.mocap.resample.resample`).

        ``max_gap_fill_frames``: longest gap [source frames] bridged linearly (default 1).
        """
        t, m = resample(
            self.markers.reshape(self.num_frames, NUM_MARKERS, 3),
            self.rate_hz,
            period_s,
            max_gap_fill_frames=max_gap_fill_frames,
        )
        note = (
            f"resampled {self.rate_hz:g} Hz -> {1.0 / period_s:g} Hz (linear, valid neighbours "
            f"only, gaps <= {max_gap_fill_frames} frame(s) bridged)"
        )
        return replace(
            self,
            t=t,
            markers=m.reshape(len(t), MARKER_PORT_SIZE),
            rate_hz=1.0 / period_s,
            notes=self.notes + (note,),
        )

    def event_flags(self, t: np.ndarray) -> dict[str, np.ndarray]:
        """One-sample 0/1 flags on ``t`` for each stored event (log keys without ``recording/``).

        Keys ``"<leg>/heel_strike"`` and ``"<leg>/toe_off"``; each event sets the sample
        nearest to its time (events outside ``t`` are dropped).
        """
        t = np.asarray(t, dtype=float)
        flags: dict[str, np.ndarray] = {}
        for leg in LEGS:
            for kind in ("heel_strike", "toe_off"):
                f = np.zeros(len(t), dtype=np.int8)
                if len(t):
                    dt = (t[-1] - t[0]) / max(len(t) - 1, 1)
                    for time in getattr(self.events[leg], kind):
                        if t[0] - 0.5 * dt <= time <= t[-1] + 0.5 * dt:
                            f[int(np.argmin(np.abs(t - time)))] = 1
                flags[f"{leg}/{kind}"] = f
        return flags

    def label_map_yaml(self) -> str:
        """The label map, progression and notes as YAML (for the log's ``recording/label_map``)."""
        doc = {
            "source": self.source,
            "rate_hz": float(self.rate_hz),
            "progression": self.progression.direction,
            "progression_method": self.progression.method,
            "markers": {label: dict(self.label_map[label]) for label in MARKER_LABELS},
            "clearance_possible": {leg: self.clearance_possible(leg) for leg in LEGS},
            "notes": list(self.notes),
        }
        return yaml.safe_dump(doc, sort_keys=False)


def _param(params: dict, group: str, name: str, default=None):
    try:
        return params[group][name]["value"]
    except KeyError:
        return default


def point_labels(params: dict) -> list[str]:
    """All POINT labels of a C3D (``LABELS``, then ``LABELS2``, ... for > 255 points)."""
    labels = list(_param(params, "POINT", "LABELS", []))
    k = 2
    while (more := _param(params, "POINT", f"LABELS{k}")) is not None:
        labels += list(more)
        k += 1
    return [str(label).strip() for label in labels]


def unit_scale(units: str | None) -> float:
    """Metres per recorded unit for a POINT:UNITS string; ``ValueError`` for unknown units."""
    key = (units or "mm").strip().lower()
    if key not in UNIT_SCALES:
        raise ValueError(f"POINT:UNITS: got {units!r}, supported units are {tuple(UNIT_SCALES)}")
    return UNIT_SCALES[key]


def parse_events(params: dict, start_time_s: float) -> tuple[dict[str, LegEvents], int]:
    """Heel strikes and toe-offs per leg from the EVENT group; also the number ignored.

    Vicon: CONTEXTS "Left"/"Right" and LABELS "Foot Strike"/"Foot Off" (any case). Qualisys:
    LABELS "LHS"/"RHS"/"LTO"/"RTO" (no CONTEXTS). TIMES rows are minutes and seconds on the
    capture clock; returned times are seconds from the first frame.
    """
    labels = [str(s).strip() for s in _param(params, "EVENT", "LABELS", [])]
    contexts = [str(s).strip() for s in _param(params, "EVENT", "CONTEXTS", [])]
    times = np.asarray(_param(params, "EVENT", "TIMES", np.zeros((2, 0))), dtype=float)
    used = int(np.asarray(_param(params, "EVENT", "USED", [len(labels)])).ravel()[0])
    n = min(used, len(labels), times.shape[-1] if times.ndim == 2 else 0)
    found: dict[str, dict[str, list[float]]] = {
        leg: {"heel_strike": [], "toe_off": []} for leg in LEGS
    }
    ignored = 0
    for i in range(n):
        time = 60.0 * float(times[0, i]) + float(times[1, i]) - start_time_s
        label = labels[i]
        context = contexts[i].lower() if i < len(contexts) else ""
        kind, leg = _VICON_EVENTS.get(label.lower()), None
        if kind is not None and context in ("left", "right"):
            leg = context
        elif len(label) == 3 and label[0].upper() in "LR" and label[1:].upper() in _QUALISYS_EVENTS:
            kind = _QUALISYS_EVENTS[label[1:].upper()]
            leg = "left" if label[0].upper() == "L" else "right"
        if leg is None or kind is None:
            ignored += 1
            continue
        found[leg][kind].append(time)
    events = {
        leg: LegEvents(tuple(sorted(d["heel_strike"])), tuple(sorted(d["toe_off"])))
        for leg, d in found.items()
    }
    return events, ignored


def _readable_without_plates(path: Path) -> bool:
    """Whether ezc3d reads ``path`` when its force plates are not extracted."""
    import ezc3d

    try:
        ezc3d.c3d(str(path))
    except (OSError, RuntimeError, ValueError):
        return False
    return True


def _plate_events(
    path: Path, c3d: dict, markers: np.ndarray, rate_hz: float, rotation: np.ndarray,
    metres_per_unit: float, notes: list[str],
) -> dict[str, LegEvents]:
    """The events of the force plates (``options.events == "force_plates"``), each contact
    described in ``notes``; ``ValueError`` naming the file if it has no force plate."""
    from systems.mocap.force_plates import contact_events, plate_contacts, read_plate_forces

    plates = read_plate_forces(c3d, rotation, metres_per_unit)
    if not plates:
        raise ValueError(
            f"{path.name}: events from force plates asked for, but the file has no force "
            "plate (FORCE_PLATFORM:USED is 0); read its annotated events instead"
        )
    contacts = plate_contacts(plates, markers, rate_hz)
    used = sum(c.used for c in contacts)
    notes.append(f"events from {len(plates)} force plate(s): {used} of {len(contacts)} "
                 "contact(s) give events")
    notes.extend(c.note for c in contacts)
    return {leg: LegEvents(*times) for leg, times in contact_events(contacts).items()}


def read_c3d(path: str | Path, options: C3dReadOptions = C3dReadOptions()) -> MarkerRecording:
    """Read a C3D file into a :class:`MarkerRecording` at its own rate (see the module doc).

    Raises ``ValueError`` with the file name when the file is not a readable C3D file, when it
    holds fewer frames than its header announces (cut short: expected and present frames
    named, :mod:`systems.mocap.c3d_header`), or when the recording cannot be mapped safely (no
    layout marker, unknown units, Z not up, left/right inconsistent).

    Long: the reading steps of the module docstring in their order (points, units, labels, layout,
    progression, stand-ins, events), each a few lines on the arrays the next one needs.
    """
    import ezc3d  # heavy import kept local

    path = Path(path)
    plates = options.events == "force_plates"
    try:
        c3d = ezc3d.c3d(str(path), extract_forceplat_data=plates)
    except (OSError, RuntimeError, ValueError) as exc:  # ezc3d: "The format is not standard"
        if plates and _readable_without_plates(path):  # e.g. a plate type ezc3d does not know
            raise ValueError(f"{path.name}: events from force plates asked for, but its force "
                             f"plates cannot be read: {exc}") from None
        raise ValueError(f"{path.name}: not a readable C3D file: {exc}") from None
    params = c3d["parameters"]
    labels = point_labels(params)
    points = np.asarray(c3d["data"]["points"], dtype=float)[:3]  # (3, P, N)
    _check_complete(path, points.shape[2], float(c3d["header"]["points"]["frame_rate"]))
    if len(labels) < points.shape[1]:
        raise ValueError(
            f"{path.name}: {points.shape[1]} points but only {len(labels)} POINT labels"
        )
    header_rate = [c3d["header"]["points"]["frame_rate"]]
    rate = float(np.asarray(_param(params, "POINT", "RATE", header_rate)).ravel()[0])
    units = _param(params, "POINT", "UNITS", None)
    units_str = str(units[0]) if units is not None and len(units) else None
    scale = unit_scale(units_str)
    first_frame = int(c3d["header"]["points"]["first_frame"])
    start_time_s = first_frame / rate
    n = points.shape[2]

    mapping = map_labels(labels[: points.shape[1]])
    if not mapping:
        raise ValueError(f"{path.name}: no POINT label maps onto the marker layout")
    raw = np.full((n, NUM_MARKERS, 3), np.nan)
    label_map = label_map_from(mapping, "recording")
    for canonical, m in mapping.items():
        i = labels.index(m.raw)
        raw[:, marker_index(canonical)] = points[:, i, :].T * scale
    raw = mark_gaps(raw)
    for canonical, m in mapping.items():  # a labelled trajectory that is empty is missing
        if np.isnan(raw[:, marker_index(canonical)]).all():
            label_map[canonical] = never_seen_entry(m.raw)
    notes = [f"POINT:UNITS {units_str} -> m" if units_str else "POINT:UNITS missing: assumed mm"]

    if options.pp2_stand_in == "shoe_geometry":
        for leg in legs_needing_pp2(label_map):
            p = leg_prefix(leg)
            raw[:, marker_index(p + "PP2")] = pp2_from_shoe(
                raw[:, marker_index(p + "MTP1")],
                raw[:, marker_index(p + "MTP5")],
                raw[:, marker_index(p + "HEEL")],
                default_shoe_markers(leg),
            )
            label_map[p + "PP2"] = derived_pp2_entry(label_map, leg)

    vertical_gap = _pelvis_above_feet(raw)
    if vertical_gap is not None and vertical_gap < 0.3:
        raise ValueError(
            f"{path.name}: the pelvis is not above the feet along +Z ({vertical_gap:.2f} m); "
            "the reader needs a Z-up lab frame"
        )

    flat = raw.reshape(n, MARKER_PORT_SIZE)
    progression = detect_progression(
        flat, rate, given=options.progression, min_travel_m=options.min_travel_m
    )
    rotated = np.einsum("ij,nmj->nmi", progression.rotation, raw).reshape(n, MARKER_PORT_SIZE)
    notes.append(progression.describe())
    side = check_left_of_right(rotated)
    if side is None:
        notes.append("left/right not checked (LASI and RASI never visible together)")
    elif side <= 0.0:
        message = (
            f"{path.name}: after rotating to {progression.direction} -> +X, LASI is "
            f"{-side:.3f} m to the RIGHT of RASI: swapped L/R labels, a mirrored lab frame or "
            "a wrong progression option"
        )
        if options.require_left_of_right:
            raise ValueError(message)
        notes.append("WARNING: " + message)

    if options.events == "force_plates":
        events = _plate_events(path, c3d, rotated, rate, progression.rotation, scale, notes)
    else:
        events, ignored = parse_events(params, start_time_s)
        if ignored:
            notes.append(f"{ignored} event(s) that are not foot strike/off were ignored")

    recording = MarkerRecording(
        t=np.arange(n) / rate,
        markers=rotated,
        rate_hz=rate,
        label_map=label_map,
        events=events,
        source=str(path),
        progression=progression,
        start_time_s=start_time_s,
        notes=tuple(notes),
    )
    for leg in LEGS:
        have = recording.clearance_markers(leg)
        verdict = "can be valid" if recording.clearance_possible(leg) else "is invalid (NaN)"
        notes.append(
            f"{leg} clearance {verdict}: {len(have)} recorded shoe marker(s) "
            f"({', '.join(have) or 'none'}); it needs {MIN_CLEARANCE_MARKERS}"
        )
    return replace(recording, notes=tuple(notes))


def _check_complete(path: Path, present: int, rate_hz: float) -> None:
    """``ValueError`` when the file holds fewer frames than its header announces."""
    from systems.mocap.c3d_header import announced_frames

    expected = announced_frames(path)
    if expected is not None and present < expected:
        rate = rate_hz if rate_hz > 0 else math.nan
        raise ValueError(
            f"{path.name}: cut short: its header announces {expected} frames "
            f"({expected / rate:.2f} s at {rate:g} Hz), the data part holds {present} "
            f"({present / rate:.2f} s); an interrupted copy or export? (not read as a "
            "shorter recording)"
        )


def _pelvis_above_feet(raw: np.ndarray) -> float | None:
    """Median pelvis height minus median shoe-marker height [m] (None if either is missing)."""
    pelvis = raw[:, [marker_index("LASI"), marker_index("RASI")], 2]
    feet = raw[:, [marker_index(x) for leg in LEGS for x in foot_marker_labels(leg)], 2]
    if not np.isfinite(pelvis).any() or not np.isfinite(feet).any():
        return None
    return float(np.nanmedian(pelvis) - np.nanmedian(feet))
