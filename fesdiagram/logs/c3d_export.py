"""Export a log to C3D (ezc3d), so Mokka, Vicon Nexus or OpenSim can open a simulated session.

What goes where:

- **points**: every marker of the layout (``systems/markers.py``), in millimetres, labelled
  ``LMTP1 ... RASI``, at the log's rate (100 Hz). Occluded samples (NaN) stay NaN, which
  ezc3d writes as invalid points: readers show a gap.
- **analog channels**, one sample per frame (same rate as the points): ``<channel>_pw`` pulse
  width [us] of ``ta_left ta_right gs_left gs_right``, ``<leg>_clearance`` estimated toe
  clearance [mm], ``<leg>_clearance_true`` (simulation) [mm], ``<channel>_charge`` cumulative
  charge [mC]. C3D analogs cannot be NaN in most readers: an invalid clearance is written as 0
  (``<leg>_clearance_valid`` [0/1] says which samples to ignore).
- **events**: ``Foot Strike`` and ``Foot Off`` with contexts ``Left`` and ``Right`` (the names
  Vicon Nexus and Mokka use), from the detected gait events (``--events detected``, default:
  what the controller saw) or the simulator's true events (``--events true``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from fesdiagram.errors import UserInputError
from fesdiagram.logs.keys import CHANNELS, LEGS
from fesdiagram.logs.read import RunLog, load

EVENT_SOURCES: tuple[str, ...] = ("detected", "true")
EVENT_NAMES: dict[str, str] = {"heel_strike": "Foot Strike", "toe_off": "Foot Off"}


def _rate(t: np.ndarray, source: Path) -> float:
    if t.shape[0] < 2:
        raise UserInputError(f"{source}: log has {t.shape[0]} samples, need at least 2 for C3D")
    dt = float(np.median(np.diff(t)))
    if not dt > 0:
        raise UserInputError(f"{source}: sample times do not increase")
    return round(1.0 / dt, 6)


def _events(log: object, leg: str, kind: str, source: str) -> np.ndarray | None:
    key = f"{leg}/{kind}" if source == "detected" else f"true/{leg}/{kind}"
    return log.get(key)  # type: ignore[attr-defined]


def export_c3d(log_path: str | Path, out: str | Path, *, events: str = "detected") -> Path:
    """Write the C3D file of a log; return its path."""
    import ezc3d

    if events not in EVENT_SOURCES:
        raise UserInputError(f"--events: got {events!r}, allowed: {', '.join(EVENT_SOURCES)}")
    log = load(log_path)
    rate = _rate(log.t, log.path)
    c3d = ezc3d.c3d()
    _add_points(c3d, log, rate)
    _add_analogs(c3d, log, rate)
    _add_events(c3d, log, events)
    out_path = Path(out)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    tmp = out_path.with_name(out_path.stem + ".tmp.c3d")  # ezc3d wants the .c3d suffix
    c3d.write(str(tmp))
    tmp.replace(out_path)
    return out_path


def _add_points(c3d: Any, log: RunLog, rate: float) -> None:
    """The markers as labelled points [mm]."""
    n = log.t.shape[0]
    labels = list(log.marker_labels)
    markers_mm = log.markers.reshape(n, len(labels), 3) * 1000.0  # (N, M, 3)
    points = np.ones((4, len(labels), n))
    points[:3] = markers_mm.transpose(2, 1, 0)
    c3d["parameters"]["POINT"]["RATE"]["value"] = [rate]
    c3d["parameters"]["POINT"]["LABELS"]["value"] = labels
    c3d["parameters"]["POINT"]["DESCRIPTIONS"]["value"] = ["fesdiagram marker"] * len(labels)
    c3d.add_parameter("POINT", "UNITS", ["mm"])
    c3d["data"]["points"] = points


def _add_analogs(c3d: Any, log: RunLog, rate: float) -> None:
    """Pulse widths [us], clearance [mm] (and its validity, and the truth in a simulation),
    charge [mC] as analog channels (NaN written as 0)."""
    analog_labels: list[str] = []
    analog_units: list[str] = []
    rows: list[np.ndarray] = []
    for ch in CHANNELS:
        analog_labels.append(f"{ch}_pw")
        analog_units.append("us")
        rows.append(log[f"{ch}/pulse_width_us"])
    for leg in LEGS:
        data = log.leg(leg)
        analog_labels += [f"{leg}_clearance", f"{leg}_clearance_valid"]
        analog_units += ["mm", "1"]
        rows += [data.clearance_m * 1000.0, data.clearance_valid.astype(float)]
        if np.isfinite(data.clearance_true_m).any():
            analog_labels.append(f"{leg}_clearance_true")
            analog_units.append("mm")
            rows.append(data.clearance_true_m * 1000.0)
    for ch in CHANNELS:
        analog_labels.append(f"{ch}_charge")
        analog_units.append("mC")
        rows.append(log[f"{ch}/charge_mc"])
    analogs = np.nan_to_num(np.vstack([np.asarray(r, dtype=float) for r in rows]), nan=0.0)
    c3d["parameters"]["ANALOG"]["RATE"]["value"] = [rate]
    c3d["parameters"]["ANALOG"]["LABELS"]["value"] = analog_labels
    c3d["parameters"]["ANALOG"]["UNITS"]["value"] = analog_units
    c3d["data"]["analogs"] = analogs[np.newaxis, :, :]


def _add_events(c3d: Any, log: RunLog, events: str) -> None:
    """The gait events (``events``: detected, true or recording) as ``Foot Strike`` /
    ``Foot Off`` with context ``Left`` / ``Right``, in time order."""
    t = log.t
    times: list[float] = []
    contexts: list[str] = []
    names: list[str] = []
    for leg in LEGS:
        for kind, name in EVENT_NAMES.items():
            flags = _events(log, leg, kind, events)
            if flags is None:
                if events == "true":
                    raise UserInputError(
                        f"{log.path}: --events true needs true/{leg}/{kind} (a simulated log "
                        "written with log.true_events: true)"
                    )
                continue
            for i in np.flatnonzero(np.asarray(flags) > 0):
                times.append(float(t[i] - t[0]))
                contexts.append(leg.capitalize())
                names.append(name)
    if not times:
        return
    order = np.argsort(times, kind="stable")
    times = [times[i] for i in order]
    contexts = [contexts[i] for i in order]
    names = [names[i] for i in order]
    count = len(times)
    c3d.add_parameter("EVENT", "USED", count)
    c3d.add_parameter("EVENT", "TIMES", np.array([[0.0] * count, times]))
    c3d.add_parameter("EVENT", "CONTEXTS", contexts)
    c3d.add_parameter("EVENT", "LABELS", names)
    c3d.add_parameter("EVENT", "DESCRIPTIONS", [f"{events} gait event"] * count)
    c3d.add_parameter("EVENT", "SUBJECTS", [""] * count)
    c3d.add_parameter("EVENT", "ICON_IDS", [1 if nm == "Foot Strike" else 2 for nm in names])
    c3d.add_parameter("EVENT", "GENERIC_FLAGS", [0] * count)
