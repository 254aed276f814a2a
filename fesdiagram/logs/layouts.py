"""Old logs in today's layouts: a fault layout 1 log, and markers written in an older marker
layout (the ten markers before the ankle markers), mapped on reading (``docs/logs.md``).

:func:`upgrade` runs on every log :func:`fesdiagram.logs.load` reads; a log written in the
current layouts passes unchanged.
"""

from __future__ import annotations

import warnings

import numpy as np

from fesdiagram.errors import UserInputError
from fesdiagram.logs.keys import (
    DEFAULT_STALE_TIME_S,
    FAULT_KEY,
    FAULT_LAYOUT,
    FAULT_LAYOUT_KEY,
    FIRST_LAYOUT_MARKER_LABELS,
    LAYOUT_1_LEG_BITS,
    MARKER_LABELS,
    MARKER_LABELS_KEY,
    MARKERS_KEY,
    MARKERS_STALE_BIT,
)
from fesdiagram.yaml_reading import parse_yaml


def fault_from_layout_1(
    fault: np.ndarray, marker_age_s: np.ndarray | None, stale_time_s: float
) -> np.ndarray:
    """``supervisor/fault`` of a layout-1 log (no ``supervisor/fault_layout`` key) in layout 2.

    Layout 1 set bits 4 and 5 (``MARKERS_STALE_LEFT`` / ``_RIGHT``) for one foot's invalid
    clearance and, on both legs, for a stale stream. The mapping (``docs/logs.md``): a sample
    where both bits are set and ``marker_age_s > stale_time_s`` is a stale stream, and so is
    every following sample while both bits stay set (the latch); those samples get
    ``MARKERS_STALE`` (bit 8) instead of bits 4 and 5. Every other bit 4 or 5 is one foot's
    invalid clearance (``CLEARANCE_INVALID_LEFT`` / ``_RIGHT``, the same bits). Other bits are
    unchanged. A log without ``marker_age_s`` (none was ever written) keeps bits 4 and 5.
    """
    fault = np.asarray(fault).copy()
    if marker_age_s is None or not len(fault):
        return fault
    age = np.asarray(marker_age_s, dtype=float)
    both = (fault & LAYOUT_1_LEG_BITS) == LAYOUT_1_LEG_BITS
    stale_now = both & ~(age <= stale_time_s)  # NaN age counts as stale, as in the supervisor
    stream = np.zeros(len(fault), dtype=bool)
    # runs of consecutive samples with both bits set; from the first stale sample to the end
    edges = np.flatnonzero(np.diff(np.concatenate(([0], both.astype(np.int8), [0]))))
    for start, stop in zip(edges[::2], edges[1::2], strict=True):
        hits = np.flatnonzero(stale_now[start:stop])
        if len(hits):
            stream[start + hits[0] : stop] = True
    fault[stream] = (fault[stream] & ~LAYOUT_1_LEG_BITS) | MARKERS_STALE_BIT
    return fault


def stale_time_s(scenario_yaml: str, *, where: str = "log") -> float:
    """``supervisor.stale_time_s`` of a log's scenario [s], read with the project's YAML reader
    (``fesdiagram/yaml_reading.py``: a scenario's ``!Tags`` are read as the mappings they tag).

    A scenario that does not set it: the supervisor's default (:data:`DEFAULT_STALE_TIME_S`).
    A scenario text that is not YAML, or a value that is not a number, cannot say which stale
    time the run had: the default, with a warning naming ``where`` (the log stays readable).
    """
    try:
        doc = parse_yaml(scenario_yaml, what=f"{where}: scenario_yaml")
    except UserInputError as exc:
        warnings.warn(f"{exc}; fault layout 1 mapped with the default stale time "
                      f"{DEFAULT_STALE_TIME_S} s", stacklevel=3)
        return DEFAULT_STALE_TIME_S
    supervisor = doc.get("supervisor") if isinstance(doc, dict) else None
    value = supervisor.get("stale_time_s") if isinstance(supervisor, dict) else None
    if value is None:
        return DEFAULT_STALE_TIME_S
    try:
        return float(value)
    except (TypeError, ValueError):
        warnings.warn(f"{where}: scenario_yaml: supervisor.stale_time_s: got {value!r}, not a "
                      f"number; fault layout 1 mapped with the default stale time "
                      f"{DEFAULT_STALE_TIME_S} s", stacklevel=3)
        return DEFAULT_STALE_TIME_S


def markers_in_layout(
    markers: np.ndarray, labels: tuple[str, ...] | None, *, where: str = "log"
) -> np.ndarray:
    """``markers`` (N, 3 len(labels)), columns in the order of ``labels``, in today's layout
    (N, 3 x today's marker count): each labelled marker in its column, the markers the old
    layout did not have NaN (absent, as a marker set without them gives). ``labels`` None (a
    log without ``marker_labels``): today's layout or the first one
    (``FIRST_LAYOUT_MARKER_LABELS``), whichever has the width of ``markers``. Raises
    ``UserInputError`` naming ``where`` for a label the layout does not have or a width that
    does not match the labels."""
    markers = np.asarray(markers, dtype=float)
    if labels is None:
        width = markers.shape[-1] if markers.ndim else 0
        first = FIRST_LAYOUT_MARKER_LABELS
        labels = first if width == 3 * len(first) else MARKER_LABELS
    if markers.ndim != 2 or markers.shape[1] != 3 * len(labels):
        raise UserInputError(
            f"{where}: {MARKERS_KEY}: got shape {markers.shape}, need (N, {3 * len(labels)}) "
            f"for the {len(labels)} labels of {MARKER_LABELS_KEY}"
        )
    unknown = [label for label in labels if label not in MARKER_LABELS]
    if unknown:
        raise UserInputError(
            f"{where}: {MARKER_LABELS_KEY}: {unknown} are not markers of the layout "
            f"{MARKER_LABELS}"
        )
    out = np.full((len(markers), 3 * len(MARKER_LABELS)), np.nan)
    for i, label in enumerate(labels):
        j = 3 * MARKER_LABELS.index(label)
        out[:, j : j + 3] = markers[:, 3 * i : 3 * i + 3]
    return out


def _upgrade_markers(arrays: dict[str, np.ndarray], where: str) -> None:
    """Markers of an older marker layout in today's, in place (see :func:`markers_in_layout`)."""
    if MARKERS_KEY not in arrays:
        return
    labels = arrays.get(MARKER_LABELS_KEY)
    old = None if labels is None else tuple(str(s) for s in np.asarray(labels).ravel())
    if old == MARKER_LABELS:
        return
    arrays[MARKERS_KEY] = markers_in_layout(arrays[MARKERS_KEY], old, where=where)
    arrays[MARKER_LABELS_KEY] = np.asarray(MARKER_LABELS)


def upgrade(arrays: dict[str, np.ndarray], *, where: str = "log") -> int | None:
    """Bring an old log's arrays to the current layouts in place; the fault layout it had, or
    None when it was written in the current one (``where``: the file, for messages). Markers
    of an older marker layout are mapped into today's (:func:`markers_in_layout`)."""
    _upgrade_markers(arrays, where)
    if FAULT_KEY not in arrays or FAULT_LAYOUT_KEY in arrays:
        return None
    scenario_yaml = str(arrays["scenario_yaml"]) if "scenario_yaml" in arrays else ""
    arrays[FAULT_KEY] = fault_from_layout_1(
        arrays[FAULT_KEY], arrays.get("marker_age_s"), stale_time_s(scenario_yaml, where=where)
    )
    arrays[FAULT_LAYOUT_KEY] = np.asarray(FAULT_LAYOUT)
    return 1
