"""Old logs in today's layouts: a fault layout 1 log mapped on reading (``docs/logs.md``).

:func:`upgrade` runs on every log :func:`fesdiagram.logs.load` reads; a log written in the
current layout passes unchanged.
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
    LAYOUT_1_LEG_BITS,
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


def upgrade(arrays: dict[str, np.ndarray], *, where: str = "log") -> int | None:
    """Bring an old log's arrays to the current layouts in place; the layout it had, or None
    (``where``: the file, for messages)."""
    if FAULT_KEY not in arrays or FAULT_LAYOUT_KEY in arrays:
        return None
    scenario_yaml = str(arrays["scenario_yaml"]) if "scenario_yaml" in arrays else ""
    arrays[FAULT_KEY] = fault_from_layout_1(
        arrays[FAULT_KEY], arrays.get("marker_age_s"), stale_time_s(scenario_yaml, where=where)
    )
    arrays[FAULT_LAYOUT_KEY] = np.asarray(FAULT_LAYOUT)
    return 1
