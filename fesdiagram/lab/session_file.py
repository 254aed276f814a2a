"""The participant's session file: a small YAML that the calibrations of one lab session fill.

Format (``docs/hardware.md``, "The session file")::

    fesdiagram_session: 1          # format version
    participant: P01               # name or participant file (informative)
    ground:                        # written by 'fesdiagram calibrate ground'
      calibrated_utc: '2026-12-18T08:30:00Z'
      shoe: default                # the shoe model the poses were fitted with
      tilted_deg: 10.0
      angle_between_poses_deg: 10.01
      poses:
        level:  {slope_deg: 0.0, source: 'lsl:...', frames: 200, plane_fit_residual_mm: 0.03,
                 shoe_residual_mm: {left: 0.2, right: 0.2}, max_marker_motion_mm: 0.4}
        tilted: {...}
      tilt_axis: {point_m: [x, y, z], direction: [x, y, z]}
      planes:                      # one belt plane per protocol slope
        - {slope_deg: -5.0, point_m: [x, y, z], normal: [x, y, z]}

    shoe:                          # written by 'fesdiagram calibrate shoe'
      calibrated_utc: '...'
      mesh: /abs/path/scan.ply     # the scan (with its marker balls)
      markers: /abs/path/scan.markers.yaml   # its sidecar (systems/shoe.py), frame: scan
      side: right                  # the scanned shoe; the other is its mirror image
      centres_from: spheres (14 mm)   # or: csv FILE
      pose_check: {source: 'lsl:...', residual_mm: 0.4}   # or null

    imu_mount:                     # written by 'fesdiagram session --imu lsl:NAME' (once)
      calibrated_utc: '...'
      source: 'lsl:...'
      how: static pose 3 s + 15 s of walking at 100 Hz (calibrate_mount)
      left:  {position_m: [x, y, z], rotation: [9 numbers: sensor -> shoe, row-major],
              gyro_bias_rad_s: [...], static_tilt_sd_deg: 0.02, planarity: 0.95, steps: 12}
      right: {...}

Other top-level sections (the muscles, the recordings) are kept as they are when a
calibration rewrites its own section; the file is written atomically (``.tmp`` + rename).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import yaml

from fesdiagram.errors import UserInputError
from fesdiagram.scenario.participants import SessionMuscles
from fesdiagram.yaml_reading import read_yaml_file

FORMAT_KEY = "fesdiagram_session"
FORMAT_VERSION = 1
SLOPE_MATCH_DEG = 1e-6
"""A stored plane serves a scenario slope equal to its own within this [deg]."""


def read_session(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The session file as a mapping; ``UserInputError`` naming the file for a bad one."""
    p = Path(path)
    if not p.is_file():
        raise UserInputError(f"{p}: no such session file")
    doc = read_yaml_file(p)
    if not isinstance(doc, dict) or doc.get(FORMAT_KEY) != FORMAT_VERSION:
        raise UserInputError(
            f"{p}: {FORMAT_KEY}: got {None if not isinstance(doc, dict) else doc.get(FORMAT_KEY)!r}"
            f", must be {FORMAT_VERSION} (a file written by 'fesdiagram calibrate')"
        )
    return doc


def write_section(
    path: str | os.PathLike[str], section: str, value: Any, *, participant: str | None = None
) -> Path:
    """Set one top-level ``section`` of the session file (created if missing), atomically."""
    p = Path(path)
    doc = read_session(p) if p.exists() else {FORMAT_KEY: FORMAT_VERSION}
    if participant:
        doc["participant"] = participant
    doc[section] = value
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_name(p.name + ".tmp")
    tmp.write_text(yaml.safe_dump(doc, sort_keys=False, default_flow_style=None))
    os.replace(tmp, p)
    return p


def ground_section(cal: Any, *, shoe: str, calibrated_utc: str) -> dict[str, Any]:
    """The ``ground`` section of a :class:`~fesdiagram.lab.ground_calibration.GroundCalibration`."""

    def vec(a: Any, digits: int) -> list[float]:
        return [round(float(x), digits) for x in a]

    def pose(p: Any) -> dict[str, Any]:
        return {
            "slope_deg": float(p.slope_deg),
            "source": p.source,
            "frames": int(p.num_frames),
            "plane_fit_residual_mm": round(p.plane_fit_residual_m * 1e3, 4),
            "shoe_residual_mm": {k: round(v * 1e3, 4) for k, v in p.shoe_residual_m.items()},
            "max_marker_motion_mm": round(p.max_motion_m * 1e3, 4),
        }

    return {
        "calibrated_utc": calibrated_utc,
        "shoe": shoe,
        "tilted_deg": float(cal.tilted.slope_deg),
        "angle_between_poses_deg": round(float(cal.angle_between_poses_deg), 4),
        "poses": {"level": pose(cal.level), "tilted": pose(cal.tilted)},
        "tilt_axis": {
            "point_m": vec(cal.axis_point_m, 7),
            "direction": vec(cal.axis_direction, 9),
        },
        "planes": [
            {"slope_deg": float(s), "point_m": vec(pl.point, 7), "normal": vec(pl.normal, 9)}
            for s, pl in cal.planes.items()
        ],
    }


def ground_slopes(doc: dict[str, Any]) -> list[float]:
    """The slopes [deg] the session's ground calibration has a plane for (empty: none)."""
    ground = doc.get("ground") or {}
    return [float(p["slope_deg"]) for p in ground.get("planes", [])]


def ground_plane(doc: dict[str, Any], slope_deg: float, *, where: str = "session") -> Any:
    """The calibrated belt plane at ``slope_deg`` (a :class:`GroundPlane`); ``UserInputError``
    naming the calibrated slopes when the session has none for it."""
    from systems.ground_plane import GroundPlane

    ground = doc.get("ground")
    if not ground:
        raise UserInputError(
            f"{where}: no ground calibration; run 'fesdiagram calibrate ground' first"
        )
    for entry in ground.get("planes", []):
        if abs(float(entry["slope_deg"]) - float(slope_deg)) <= SLOPE_MATCH_DEG:
            n = [float(x) for x in entry["normal"]]
            norm = sum(x * x for x in n) ** 0.5
            return GroundPlane(entry["point_m"], [x / norm for x in n])
    have = ", ".join(f"{s:+g}" for s in ground_slopes(doc)) or "none"
    raise UserInputError(
        f"{where}: no ground plane for slope {slope_deg:+g} deg (calibrated: {have} deg); run "
        f"'fesdiagram calibrate ground --slopes ... {slope_deg:g}'"
    )


def session_shoes(doc: dict[str, Any] | None, *, where: str = "session") -> dict[str, Any] | None:
    """``{"left": ShoeModel, "right": ShoeModel}`` of the session's ``shoe`` section (the
    scanned shoe and its mirror image), or None when the session has none."""
    from systems.shoe import ShoeModel

    shoe = (doc or {}).get("shoe")
    if not shoe:
        return None
    try:
        scanned = ShoeModel.load(shoe["mesh"], shoe["markers"])
    except (KeyError, ValueError) as exc:
        raise UserInputError(f"{where}: shoe: {exc}") from None
    other = scanned.mirrored()
    return {scanned.leg: scanned, other.leg: other}


def session_muscles(doc: dict[str, Any] | None, *, where: str = "session") -> SessionMuscles | None:
    """The session's identified ``u_thr_us``/``u_max_us`` per channel (section ``muscles``,
    written by ``fesdiagram identify --hardware``) and the date they were identified, for
    :func:`fesdiagram.scenario.loading.load_scenario` (``muscles=``); None when the session has
    no identification. A channel identified with no response keeps the participant file's
    values. ``UserInputError`` (file, field) when a value is not a number; whether the values
    make a valid muscle is checked where they are applied (:meth:`SessionMuscles.apply`)."""
    from systems.channels import CHANNELS

    muscles = (doc or {}).get("muscles")
    if not muscles:
        return None
    values: dict[str, tuple[float, float]] = {}
    for channel in CHANNELS:
        entry = muscles.get(channel) or {}
        u_thr, u_max = entry.get("u_thr_us"), entry.get("u_max_us")
        if u_thr is None or u_max is None:
            continue
        try:
            values[channel] = (float(u_thr), float(u_max))
        except (TypeError, ValueError) as exc:
            raise UserInputError(f"{where}: muscles: {channel}: {exc}") from None
    return SessionMuscles(values, str(muscles.get("identified_utc", "an unknown date")), where)


IMU_MOUNT_SECTION = "imu_mount"
ROTATION_TOLERANCE = 1e-6
"""How far a stored mount rotation may be from orthonormal (rounding of the YAML's digits)."""


def session_imu_mounts(doc: dict[str, Any] | None, *, where: str = "session"
                       ) -> tuple[dict[str, Any], str] | None:
    """Each shoe's calibrated foot-worn IMU mount (``{"left": SensorMount, "right":
    SensorMount}``, section ``imu_mount``, written by ``fesdiagram session --imu``) and a line
    saying when and how it was taken; None when the session has none. ``UserInputError``
    naming the file and the field for a bad entry (a missing shoe, a rotation that is not
    nine numbers of a rotation, a position out of the shoe's range)."""
    import math

    import numpy as np

    from systems.imu.spec import SensorMount
    from systems.markers import LEGS

    section = (doc or {}).get(IMU_MOUNT_SECTION)
    if not section:
        return None
    if not isinstance(section, dict):
        raise UserInputError(f"{where}: {IMU_MOUNT_SECTION}: got {section!r}, must be a mapping "
                             "(written by 'fesdiagram session --imu')")
    mounts: dict[str, Any] = {}
    for leg in LEGS:
        field = f"{IMU_MOUNT_SECTION}.{leg}"
        entry = section.get(leg)
        if not isinstance(entry, dict):
            raise UserInputError(f"{where}: {field}: missing; calibrate again ('fesdiagram "
                                 "session --imu ... --recalibrate-imu')")
        try:
            rotation = np.array([float(v) for v in entry["rotation"]], dtype=float)
            position = tuple(float(v) for v in entry["position_m"])
        except (KeyError, TypeError, ValueError) as exc:
            raise UserInputError(f"{where}: {field}: {exc!r}; must have position_m (3 numbers, "
                                 "m) and rotation (9 numbers)") from None
        if rotation.shape != (9,) or not np.isfinite(rotation).all():
            raise UserInputError(f"{where}: {field}.rotation: got {len(rotation)} values, must be "
                                 "9 finite numbers (sensor -> shoe, row-major)")
        m = rotation.reshape(3, 3)
        error = float(np.abs(m @ m.T - np.eye(3)).max())
        if error > ROTATION_TOLERANCE or not math.isclose(np.linalg.det(m), 1.0, abs_tol=1e-6):
            raise UserInputError(f"{where}: {field}.rotation: not a rotation (|M M^T - I| = "
                                 f"{error:.2g}, det {np.linalg.det(m):.6f}); allowed: an "
                                 "orthonormal matrix with det +1")
        try:
            mounts[leg] = SensorMount(position, tuple(rotation))
        except ValueError as exc:
            raise UserInputError(f"{where}: {field}.{exc}") from None
    how = (f"{where} (calibrated {section.get('calibrated_utc', 'at an unknown date')}, "
           f"{section.get('how', 'by an unknown method')})")
    return mounts, how
