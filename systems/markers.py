"""The marker layout every block, station and log shares: one definition, used everywhere.

Lab frame (all stations, simulated or recorded): X is the walking direction (anterior, the way
the person faces), Y points to the person's left, Z is up; metres. On a treadmill the person
stays in place and the belt carries the stance foot backwards (-X).

The ``markers`` port is a vector of ``3 * NUM_MARKERS`` values, marker-major:
``[m0.x, m0.y, m0.z, m1.x, ...]`` in the order of :data:`MARKER_LABELS`. An occluded marker is
NaN in all three coordinates.

Per leg the shoe carries MTP1 (above the first metatarsophalangeal joint), MTP5 (above the
fifth), PP2 (above the second proximal phalanx) and HEEL; the pelvis carries LASI and RASI
(anterior superior iliac spines). See ``docs/method.md`` ("Markers"). Per leg the shank carries
ANK, on the lateral malleolus (Plug-in Gait / CGM ``LANK``/``RANK``; issue 25): optional like
every marker (NaN when the marker set has none), read by the gait-event detector, not by the
clearance (it is not on the shoe). The ankle markers come after the first layout's ten
(:data:`FIRST_LAYOUT_LABELS`), so every index of those is unchanged (``docs/markers.md``).
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

LEGS: tuple[str, str] = ("left", "right")
FOOT_MARKERS: tuple[str, ...] = ("MTP1", "MTP5", "PP2", "HEEL")
PELVIS_MARKERS: tuple[str, str] = ("LASI", "RASI")
SHANK_MARKERS: tuple[str, ...] = ("ANK",)
"""Per leg the shank's markers: ANK, the lateral malleolus (not on the shoe: no clearance)."""

MARKER_LABELS: tuple[str, ...] = (
    "LMTP1",
    "LMTP5",
    "LPP2",
    "LHEEL",
    "RMTP1",
    "RMTP5",
    "RPP2",
    "RHEEL",
    "LASI",
    "RASI",
    "LANK",
    "RANK",
)
NUM_MARKERS: int = len(MARKER_LABELS)
MARKER_PORT_SIZE: int = 3 * NUM_MARKERS
FIRST_LAYOUT_LABELS: tuple[str, ...] = MARKER_LABELS[:10]
"""The layout before the ankle markers (issue 2 to issue 25): logs written with it hold
``3 * len(FIRST_LAYOUT_LABELS)`` marker values per sample (``fesdiagram/logs/layouts.py`` reads
them into this layout)."""

_INDEX = {label: i for i, label in enumerate(MARKER_LABELS)}


def check_leg(leg: str) -> str:
    """Return ``leg`` if it is ``"left"`` or ``"right"``, else raise ``ValueError``."""
    if leg not in LEGS:
        raise ValueError(f"leg: got {leg!r}, allowed values are {LEGS}")
    return leg


def leg_prefix(leg: str) -> str:
    """``"L"`` for the left leg, ``"R"`` for the right leg."""
    return "L" if check_leg(leg) == "left" else "R"


def marker_index(label: str) -> int:
    """Index of a canonical marker label in :data:`MARKER_LABELS`."""
    try:
        return _INDEX[label]
    except KeyError:
        raise ValueError(
            f"marker label: got {label!r}, allowed labels are {MARKER_LABELS}"
        ) from None


def marker_slice(label: str) -> slice:
    """Slice of the ``markers`` vector holding the xyz of ``label``."""
    i = marker_index(label)
    return slice(3 * i, 3 * i + 3)


def foot_marker_labels(leg: str) -> tuple[str, ...]:
    """The canonical shoe-marker labels of one leg, in :data:`FOOT_MARKERS` order."""
    p = leg_prefix(leg)
    return tuple(p + name for name in FOOT_MARKERS)


def foot_marker_indices(leg: str) -> tuple[int, ...]:
    """Marker indices of one leg's shoe markers, in :data:`FOOT_MARKERS` order."""
    return tuple(marker_index(label) for label in foot_marker_labels(leg))


def ankle_marker_label(leg: str) -> str:
    """The canonical label of one leg's lateral-malleolus marker (``"LANK"`` / ``"RANK"``)."""
    return leg_prefix(leg) + "ANK"


ANKLE_MARKER_LABELS: tuple[str, ...] = tuple(ankle_marker_label(leg) for leg in LEGS)
"""Both legs' lateral-malleolus markers: optional (a marker set without them loses nothing but
the detector's ankle cue, ``docs/blocks/gait_phase.md``), so a check that every layout marker is
seen leaves them out."""


def as_matrix(markers: np.ndarray | Sequence[float]) -> np.ndarray:
    """View a ``markers`` vector (3M,) or a log array (N, 3M) as (M, 3) or (N, M, 3)."""
    a = np.asarray(markers, dtype=float)
    return a.reshape(a.shape[:-1] + (NUM_MARKERS, 3))


def as_vector(matrix: np.ndarray) -> np.ndarray:
    """Inverse of :func:`as_matrix`."""
    a = np.asarray(matrix, dtype=float)
    return a.reshape(a.shape[:-2] + (MARKER_PORT_SIZE,))


@dataclass(frozen=True)
class LabelMapping:
    """How one recorded label maps onto the layout.

    ``substitute`` is a human-readable note when the recorded marker is not the one the layout
    names but the nearest one standing in for it (e.g. the 2nd metatarsal head for PP2); it is
    empty for an exact match. Runs record these notes in their log.
    """

    raw: str
    canonical: str
    substitute: str = ""


# Per-side aliases: recorded name (without side, upper case) -> (layout name, substitution note).
# Plug-in Gait / CGM (LTOE, LHEE, LFMH, LVMH, LANK), OpenSim FULLBODY (LMT1, LMT2, LCAL, LLMAL),
# Qualisys/CAST (L_FM1, L_FM5, L_FCC, L_FAL, L_IAS), c3d.org Qualisys (L_MT_1, L_MT_5, L_HEEL,
# L_ASIS), IOR / Leardini (LLM). Medial malleolus markers (OpenSim LMMAL, CAST L_TAM, the KAD
# protocol's LMAL) are not the lateral one and are not mapped.
_LEG_ALIASES: dict[str, tuple[str, str]] = {
    "MTP1": ("MTP1", ""),
    "MTP5": ("MTP5", ""),
    "PP2": ("PP2", ""),
    "HEEL": ("HEEL", ""),
    "HEE": ("HEEL", ""),
    "CAL": ("HEEL", "calcaneus marker used as HEEL"),
    "FCC": ("HEEL", "calcaneus marker used as HEEL"),
    "FMH": ("MTP1", "1st metatarsal head marker used as MTP1"),
    "FM1": ("MTP1", "1st metatarsal head marker used as MTP1"),
    "MT1": ("MTP1", "1st metatarsal head marker used as MTP1"),
    "MT_1": ("MTP1", "1st metatarsal head marker used as MTP1"),
    "VMH": ("MTP5", "5th metatarsal head marker used as MTP5"),
    "FM5": ("MTP5", "5th metatarsal head marker used as MTP5"),
    "MT5": ("MTP5", "5th metatarsal head marker used as MTP5"),
    "MT_5": ("MTP5", "5th metatarsal head marker used as MTP5"),
    "MT2": ("PP2", "2nd metatarsal head marker stands in for PP2 (2nd proximal phalanx)"),
    "FM2": ("PP2", "2nd metatarsal head marker stands in for PP2 (2nd proximal phalanx)"),
    "TOE": ("PP2", "toe marker (2nd metatarsal head) stands in for PP2 (2nd proximal phalanx)"),
    "ANK": ("ANK", ""),
    "ANKLE": ("ANK", ""),
    "LMAL": ("ANK", ""),
    "LM": ("ANK", ""),
    "FAL": ("ANK", ""),
    "LAT_MALLEOLUS": ("ANK", ""),
    "LATERAL_MALLEOLUS": ("ANK", ""),
    "MALLEOLUS_LATERALIS": ("ANK", ""),
}
_PELVIS_ALIASES = {"ASI", "ASIS", "IAS"}

_SIDE_RE = re.compile(r"^(?P<side>[LR])[_.]?(?P<name>.+)$")


def canonical_label(raw: str) -> LabelMapping:
    """Map a recorded marker label onto the layout.

    Accepts the layout's own labels and Plug-in-Gait / Vicon / Qualisys style names in any case,
    with an optional subject prefix (``"A22:LTOE"``) and an optional underscore or dot after the
    side letter (``"L_FM1"``, ``"L.Ankle"``). Raises ``ValueError`` naming the label and the
    accepted forms when the label is not a marker of the layout.
    """
    name = raw.split(":")[-1].strip().upper()
    if name in _INDEX:
        return LabelMapping(raw, name)
    m = _SIDE_RE.match(name)
    if m:
        side, rest = m.group("side"), m.group("name")
        if rest in _PELVIS_ALIASES:
            return LabelMapping(raw, side + "ASI")
        if rest in _LEG_ALIASES:
            foot, note = _LEG_ALIASES[rest]
            return LabelMapping(raw, side + foot, note)
    raise ValueError(
        f"marker label: got {raw!r}; allowed are the layout labels {MARKER_LABELS} or "
        f"side-prefixed aliases L/R + one of {sorted(set(_LEG_ALIASES) | _PELVIS_ALIASES)}"
    )


def map_labels(raw_labels: Iterable[str]) -> dict[str, LabelMapping]:
    """Map recorded labels onto the layout, ignoring labels that are not layout markers.

    When several recorded labels map onto one layout marker, the exact match wins, then the
    first one seen. Returns ``{canonical label: LabelMapping}`` (possibly incomplete: the caller
    decides whether a missing marker is an error).
    """
    result: dict[str, LabelMapping] = {}
    for raw in raw_labels:
        try:
            mapping = canonical_label(raw)
        except ValueError:
            continue
        old = result.get(mapping.canonical)
        if old is None or (old.substitute and not mapping.substitute):
            result[mapping.canonical] = mapping
    return result
