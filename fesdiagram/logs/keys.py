"""The log format's names: keys, fault bits and layouts every log module shares (``docs/logs.md``).

Plain values only (numpy for the dtypes): a log is readable with numpy alone, and the writers,
the reader and the builders that produce the logged signals take their names from here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

LEGS: tuple[str, str] = ("left", "right")
"""Leg names as they appear in log keys (same as ``systems.markers.LEGS``)."""
CHANNELS: tuple[str, ...] = ("ta_left", "ta_right", "gs_left", "gs_right")
"""Channel names as they appear in log keys (same as ``systems.channels.CHANNELS``)."""
MARKER_LABELS: tuple[str, ...] = (
    "LMTP1", "LMTP5", "LPP2", "LHEEL", "RMTP1", "RMTP5", "RPP2", "RHEEL", "LASI", "RASI",
    "LANK", "RANK",
)
"""The marker layout a log's ``markers`` columns are read into (same as
``systems.markers.MARKER_LABELS``; tests/logs/test_logs.py checks it)."""
FIRST_LAYOUT_MARKER_LABELS: tuple[str, ...] = MARKER_LABELS[:10]
"""The layout logs were written in before issue 25 (``systems.markers.FIRST_LAYOUT_LABELS``)."""
MARKERS_KEY = "markers"
MARKER_LABELS_KEY = "marker_labels"

META_KEYS: tuple[str, ...] = ("scenario_yaml", "participant_yaml", "fesdiagram_version", "complete")
"""Scalar keys every log carries (``docs/logs.md``)."""
FAULT_KEY = "supervisor/fault"
FAULT_LAYOUT_KEY = "supervisor/fault_layout"
"""() int: the bit layout of ``supervisor/fault`` (``docs/logs.md``, "Fault bits"); written with
every log that has the fault series. Logs without it were written with layout 1."""
SOFTWARE_KEY = "software_versions"
"""() str: the interpreter and the numeric libraries that wrote the log (``docs/logs.md``);
written with every log since issue 15, optional on reading (older logs lack it)."""
IMU_PRELUDE_KEY = "run/imu_prelude"
"""A live run's IMU estimators' start (2, S, 6): its static pose, then the unseen step."""
STATIC_KEYS: frozenset[str] = frozenset(
    {"marker_labels", "recording/label_map", FAULT_LAYOUT_KEY, SOFTWARE_KEY, IMU_PRELUDE_KEY,
     *META_KEYS}
)
"""Keys that are not time series (no leading time axis)."""

# The bits of ``systems.gait_codes.Fault`` this module needs, as plain ints (logs are readable
# with numpy alone; tests/logs/test_logs.py checks they agree with the enum).
FAULT_LAYOUT = 2
"""The layout written now (``systems.gait_codes.FAULT_LAYOUT``)."""
OPERATOR_STOP_BIT = 1 << 7
"""``Fault.OPERATOR_STOP``: the runner stopped stimulation (set on a log's last sample)."""
MARKERS_STALE_BIT = 1 << 8
"""``Fault.MARKERS_STALE`` (layout 2): the marker stream was stale."""
LAYOUT_1_LEG_BITS = (1 << 4) | (1 << 5)
"""Layout 1's ``MARKERS_STALE_LEFT | MARKERS_STALE_RIGHT``: bits 4 and 5 were set both by one
foot's invalid clearance and (on both legs) by a stale stream. Layout 2 keeps bits 4 and 5 for
the feet (``CLEARANCE_INVALID_LEFT`` / ``_RIGHT``) and gives the stream bit 8."""
DEFAULT_STALE_TIME_S = 0.05
"""The supervisor's default ``stale_time_s``, used when an old log's scenario does not say."""

@dataclass(frozen=True)
class LegSignal:
    """One per-leg signal of the controller and its log key: the controller's output port
    ``<leg>.<port>`` is logged as ``<leg>/<key>`` with dtype ``dtype``."""

    port: str
    key: str
    dtype: type


LEG_SIGNALS: tuple[LegSignal, ...] = (
    LegSignal("clearance", "clearance_m", np.float64),
    LegSignal("clearance_valid", "clearance_valid", np.int8),
    LegSignal("phase", "phase", np.int8),
    LegSignal("cycle_index", "cycle_index", np.int32),
    LegSignal("toe_off", "toe_off", np.int8),
    LegSignal("heel_strike", "heel_strike", np.int8),
    LegSignal("mid_stance", "mid_stance", np.int8),
    LegSignal("stimulated_cycle", "stimulated_cycle", np.int8),
)
"""The one list of per-leg signals: the controller exports each as ``<leg>.<port>``
(``fesdiagram/builders/controller.py``), the top diagram logs it (``builders/diagram.py``) and
:class:`~fesdiagram.logs.read.RunLog` reads it back."""
CHECK_SIGNALS: tuple[LegSignal, ...] = (
    LegSignal("ground_slope_error_deg", "ground_slope_error_deg", np.float64),
    LegSignal("marker_check", "marker_check", np.int16),
    LegSignal("shoe_fit_residual_m", "shoe_fit_residual_m", np.float64),
)
"""The set-up checks' signals: the controller's output ``<port>`` (2: left, right) is logged as
``<leg>/<key>`` (``docs/logs.md``; logs before issue 26 lack them)."""
IMU_SIGNALS: tuple[LegSignal, ...] = (
    LegSignal("imu_clearance", "imu_clearance_m", np.float64),
    LegSignal("imu_clearance_valid", "imu_clearance_valid", np.int8),
    LegSignal("imu_stance", "imu_stance", np.int8),
    LegSignal("imu_clearance_sd_m", "imu_clearance_sd_m", np.float64),
    LegSignal("imu_unaided_s", "imu_unaided_s", np.float64),
    LegSignal("imu_flags", "imu_flags", np.int8),
    LegSignal("marker_clearance", "marker_clearance_m", np.float64),
    LegSignal("marker_clearance_valid", "marker_clearance_valid", np.int8),
)
"""The foot-worn IMU's per-leg signals, exported by a controller whose scenario has an ``imu``
section as ``<leg>.<port>`` and logged as ``<leg>/<key>`` (``docs/logs.md``): the IMU
estimator's clearance, validity and status (``systems.imu.STATUS_FIELDS``) and, beside them,
the marker estimator's clearance (``<leg>/clearance_m`` is whichever ``clearance_source``
the controller used). Logs of scenarios without an ``imu`` section lack them."""
LEG_JOINTS: tuple[str, ...] = ("hip_deg", "knee_deg", "ankle_deg")
"""Per-leg joint angle keys, in the order of the station's ``joint_angles_deg`` per leg."""
LEG_SIMULATION_FIELDS: frozenset[str] = frozenset({"clearance_true_m", *LEG_JOINTS})
"""Per-leg keys that only simulation fills; read as all-NaN when a log lacks them."""
LEG_FIELDS: tuple[str, ...] = (*(s.key for s in LEG_SIGNALS), "clearance_true_m", *LEG_JOINTS)
"""Per-leg keys ``<leg>/<field>`` (``docs/logs.md``)."""
CHANNEL_FIELDS: tuple[str, ...] = ("pulse_width_us", "current_ma", "charge_mc")
"""Per-channel keys ``<channel>/<field>`` (``docs/logs.md``)."""
