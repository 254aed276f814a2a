"""The label map a marker source records in its log: where each layout marker came from.

``{layout label: {"raw": recorded label(s) or "", "kind": ..., "note": ...}}`` for every
layout marker, ``kind`` one of :data:`KINDS`:

- ``recorded``: the layout's own marker (exact name or a same-place alias such as ``LHEE``);
- ``substitute``: the nearest recorded marker stands in (e.g. the 2nd metatarsal head for PP2);
- ``derived``: placed from other markers (PP2 from MTP1, MTP5 and HEEL, see ``stand_ins``);
- ``missing``: no counterpart, or a recorded label that is never seen (``raw`` then names it);
  NaN throughout.
"""

from __future__ import annotations

from collections.abc import Mapping

from systems.markers import LEGS, MARKER_LABELS, LabelMapping, foot_marker_labels, leg_prefix

KINDS: tuple[str, ...] = ("recorded", "substitute", "derived", "missing")
MIN_CLEARANCE_MARKERS: int = 3
"""Shoe markers the clearance estimator needs for a rigid registration (of the 4)."""


def label_map_from(mapping: Mapping[str, LabelMapping], where: str) -> dict[str, dict[str, str]]:
    """Label map for the result of :func:`systems.markers.map_labels`; ``where``: "recording"."""
    out: dict[str, dict[str, str]] = {}
    for label in MARKER_LABELS:
        m = mapping.get(label)
        if m is None:
            out[label] = {"raw": "", "kind": "missing", "note": f"no counterpart in the {where}"}
        else:
            kind = "substitute" if m.substitute else "recorded"
            out[label] = {"raw": m.raw, "kind": kind, "note": m.substitute}
    return out


def never_seen_entry(raw: str) -> dict[str, str]:
    """Label-map entry for a layout marker whose recorded label has no valid sample at all (a
    labelled but empty trajectory, e.g. ``Matt:LHEE`` NaN in every frame): treated as missing."""
    return {
        "raw": raw,
        "kind": "missing",
        "note": f"recorded label {raw!r} has no valid sample (NaN or (0, 0, 0) throughout)",
    }


def legs_needing_pp2(label_map: Mapping[str, Mapping[str, str]]) -> tuple[str, ...]:
    """Legs with no PP2 counterpart but MTP1, MTP5 and HEEL all mapped."""
    legs = []
    for leg in LEGS:
        p = leg_prefix(leg)
        others = [label_map[p + n]["kind"] != "missing" for n in ("MTP1", "MTP5", "HEEL")]
        if label_map[p + "PP2"]["kind"] == "missing" and all(others):
            legs.append(leg)
    return tuple(legs)


def derived_pp2_entry(label_map: Mapping[str, Mapping[str, str]], leg: str) -> dict[str, str]:
    """Label-map entry for a PP2 placed from the leg's MTP1, MTP5 and HEEL."""
    p = leg_prefix(leg)
    raws = ", ".join(label_map[p + n]["raw"] for n in ("MTP1", "MTP5", "HEEL"))
    return {
        "raw": f"({raws})",
        "kind": "derived",
        "note": "no PP2 marker: placed from MTP1, MTP5 and HEEL by a rigid fit of the default "
        "shoe's marker geometry (for the gait phase)",
    }


def clearance_markers(label_map: Mapping[str, Mapping[str, str]], leg: str) -> tuple[str, ...]:
    """Shoe markers of ``leg`` that come from recorded markers (recorded or substitute)."""
    return tuple(
        label
        for label in foot_marker_labels(leg)
        if label_map[label]["kind"] in ("recorded", "substitute")
    )
