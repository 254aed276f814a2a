"""Run logs: one ``.npz`` file per run, written atomically, readable with numpy alone.

The format (keys, shapes, units) is fixed by ``docs/logs.md``. The modules:

- ``keys.py``: the format's names (keys, per-leg and per-channel fields, fault bits, layouts);
- ``write.py``: :func:`save`, :class:`LogWriter`, :func:`recover`, :func:`is_complete`;
- ``read.py``: :func:`load` and the typed view :class:`RunLog`;
- ``layouts.py``: old logs mapped to today's layouts on reading;
- ``recording.py``: the replay's ``recording/calibration`` key, typed;
- ``plot.py`` (the run figure) and ``c3d_export.py`` (a log as a C3D file).

This package imports only the base modules (``errors``, ``yaml_reading``) and numpy, so every
layer above can write and read logs; the names below are its API (``from fesdiagram import
logs``; ``logs.load(path)``).
"""

from fesdiagram.logs.keys import (
    CHANNEL_FIELDS,
    CHANNELS,
    CHECK_SIGNALS,
    DEFAULT_STALE_TIME_S,
    FAULT_KEY,
    FAULT_LAYOUT,
    FAULT_LAYOUT_KEY,
    LAYOUT_1_LEG_BITS,
    LEG_FIELDS,
    LEG_JOINTS,
    LEG_SIGNALS,
    LEG_SIMULATION_FIELDS,
    LEGS,
    MARKERS_STALE_BIT,
    META_KEYS,
    OPERATOR_STOP_BIT,
    SOFTWARE_KEY,
    STATIC_KEYS,
    LegSignal,
)
from fesdiagram.logs.layouts import fault_from_layout_1, stale_time_s, upgrade
from fesdiagram.logs.read import ChannelLog, LegLog, RunLog, load
from fesdiagram.logs.write import (
    CHUNK_PATTERN,
    META_FILE,
    PARTIAL_SUFFIX,
    SOFTWARE_PACKAGES,
    LogWriter,
    is_complete,
    log_path,
    partial_dir_for,
    recover,
    save,
    software_versions,
    unrecovered_chunk_dirs,
)

__all__ = [
    "CHANNELS", "CHANNEL_FIELDS", "CHECK_SIGNALS", "CHUNK_PATTERN", "DEFAULT_STALE_TIME_S",
    "FAULT_KEY",
    "FAULT_LAYOUT", "FAULT_LAYOUT_KEY", "LAYOUT_1_LEG_BITS", "LEGS", "LEG_FIELDS",
    "LEG_JOINTS", "LEG_SIGNALS", "LEG_SIMULATION_FIELDS", "MARKERS_STALE_BIT", "META_FILE",
    "META_KEYS", "OPERATOR_STOP_BIT", "PARTIAL_SUFFIX", "SOFTWARE_KEY", "SOFTWARE_PACKAGES",
    "STATIC_KEYS", "ChannelLog", "LegLog", "LegSignal", "LogWriter", "RunLog",
    "fault_from_layout_1", "is_complete", "load", "log_path", "partial_dir_for", "recover",
    "save", "software_versions", "stale_time_s", "unrecovered_chunk_dirs", "upgrade",
]
