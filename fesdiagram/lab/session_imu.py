"""The foot-worn IMU's mount on each shoe, calibrated once per lab session.

``fesdiagram session --imu lsl:NAME --session FILE`` calibrates, before its first recording
(when FILE has no ``imu_mount`` section yet, or with ``--recalibrate-imu``), where each
sensor sits on its shoe from the sensors themselves (``systems/imu/calibration.py``,
``docs/imu.md``, "Calibration"):

1. a **static pose** (:data:`STATIC_S`: standing still, shoes flat on the level belt): the
   shoe's z axis in each sensor's frame (gravity) and the gyroscope's bias;
2. **a few steps** (:data:`WALK_S` of walking on the treadmill): the shoe's y axis from the
   swing's rotation axis, its sign from heel rise.

Both are recorded on the estimators' grid (``fesdiagram/runs/realtime/imu_start.py``,
``record_grid``: resampled by the samples' LSL time stamps). The sensor's position is not
observable from them: it is the scenario's ``imu.mount.position_m`` on the session's shoe
(measured with a ruler or the scan). A pose that moved (the gravity direction's spread over
:data:`MAX_TILT_SD_DEG`) or steps that were not straight walking (planarity under
:data:`MIN_PLANARITY`, or no turn after a stance) are refused with the shoe and the reason, and
nothing is written. What is written (the session file's ``imu_mount``, per shoe: position,
rotation, the gyroscope's bias, the fit's figures; when and how) serves every later ``fesdiagram
run --imu ... --session FILE`` (``fesdiagram/lab/recording.py`` says on the terminal which mount
the run uses).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from fesdiagram.errors import UserInputError
from fesdiagram.lab.session_file import IMU_MOUNT_SECTION, read_session, write_section
from systems.markers import LEGS

STATIC_S = 3.0
"""The static pose [s] (2-5 s: ``docs/imu.md``, "Calibration")."""
WALK_S = 15.0
"""The steps [s]: 10-15 strides at a comfortable speed (the calibration needs at least 0.5 s of
swing and one stance followed by a turn)."""
MAX_TILT_SD_DEG = 1.0
"""The largest spread of the static pose's gravity direction [deg] (a still sensor: < 0.1)."""
MIN_PLANARITY = 0.8
"""The smallest share of the swing's angular-velocity variance about one axis (straight walking
reads 0.94-0.99 on the real recordings, ``docs/imu.md``)."""


def calibrate_mounts(static: np.ndarray, walking: np.ndarray, positions: dict[str, tuple],
                     rate_hz: float) -> dict[str, Any]:
    """Each shoe's :class:`~systems.imu.calibration.MountCalibration` from the static pose
    (S, 12) and the steps (W, 12) (both feet, the stream's layout) at ``rate_hz``;
    ``positions``: each sensor's position on its shoe [m]. ``UserInputError`` naming the shoe
    and what the data lacks."""
    from systems.imu.calibration import calibrate_mount

    out = {}
    for i, leg in enumerate(LEGS):
        part = slice(6 * i, 6 * i + 6)
        try:
            cal = calibrate_mount(static[:, part], walking[:, part], positions[leg], rate_hz)
        except ValueError as exc:
            raise UserInputError(f"imu calibration: {leg} shoe: {exc}; nothing written") from None
        if cal.static_tilt_sd_deg > MAX_TILT_SD_DEG:
            raise UserInputError(
                f"imu calibration: {leg} shoe: the static pose moved (gravity's direction "
                f"spread {cal.static_tilt_sd_deg:.2f} deg, allowed <= {MAX_TILT_SD_DEG:g}); "
                "stand still and calibrate again; nothing written")
        if cal.planarity < MIN_PLANARITY:
            raise UserInputError(
                f"imu calibration: {leg} shoe: the steps were not straight walking (planarity "
                f"{cal.planarity:.2f}, allowed >= {MIN_PLANARITY:g}); nothing written")
        out[leg] = cal
    return out


def mount_section(calibrations: dict[str, Any], *, source: str, calibrated_utc: str,
                  static_s: float, walk_s: float, rate_hz: float) -> dict[str, Any]:
    """The session file's ``imu_mount`` section of ``calibrations`` (per shoe)."""

    def shoe(cal: Any) -> dict[str, Any]:
        return {
            "position_m": [round(float(v), 6) for v in cal.mount.position_m],
            "rotation": [round(float(v), 12) for v in cal.mount.rotation],
            "gyro_bias_rad_s": [round(float(v), 8) for v in cal.gyro_bias_rad_s],
            "static_tilt_sd_deg": round(float(cal.static_tilt_sd_deg), 4),
            "planarity": round(float(cal.planarity), 4),
            "steps": int(cal.steps),
        }

    return {
        "calibrated_utc": calibrated_utc,
        "source": source,
        "how": (f"static pose {static_s:g} s + {walk_s:g} s of walking at {rate_hz:g} Hz "
                "(calibrate_mount: tilt from gravity, heading from the swing axis)"),
        **{leg: shoe(calibrations[leg]) for leg in LEGS},
    }


def calibrate_session_imu(
    client: Any,
    session_file: Path,
    *,
    source: str,
    positions: dict[str, tuple],
    rate_hz: float,
    say: Callable[[str], None],
    ask: Callable[[str], str | None] | None,
    calibrated_utc: str,
    static_s: float = STATIC_S,
    walk_s: float = WALK_S,
) -> dict[str, Any]:
    """Record the static pose and the steps from the started ``client`` (the operator asked
    before each, unless ``ask`` is None), calibrate both shoes and write the section into
    ``session_file`` (module docstring); returns the section."""
    from fesdiagram.runs.realtime.imu_start import record_grid

    for what, seconds in (("stand still, shoes flat on the level belt", static_s),
                          ("walk on the treadmill at a comfortable speed", walk_s)):
        text = f"imu calibration: {what} ({seconds:g} s)"
        if ask is not None:
            if ask(f"{text}; Enter when ready: ") is None:
                raise UserInputError("imu calibration: stopped by the operator; nothing written")
        else:
            say(text)
        samples = record_grid(client, rate_hz, seconds)
        if what.startswith("stand"):
            static = samples
        else:
            walking = samples
    calibrations = calibrate_mounts(static, walking, positions, rate_hz)
    section = mount_section(calibrations, source=source, calibrated_utc=calibrated_utc,
                            static_s=static_s, walk_s=walk_s, rate_hz=rate_hz)
    write_section(session_file, IMU_MOUNT_SECTION, section)
    for leg in LEGS:
        c = calibrations[leg]
        say(f"imu calibration: {leg} shoe: gravity spread {c.static_tilt_sd_deg:.2f} deg, swing "
            f"planarity {c.planarity:.2f}, {c.steps} steps")
    say(f"imu calibration: written to {session_file} ({IMU_MOUNT_SECTION})")
    return section


def session_mount_note(session_file: Path | None) -> str:
    """What the session file says of its IMU mount (for the operator), or that it has none."""
    if session_file is None:
        return "imu mount: the scenario's (no --session file)"
    from fesdiagram.lab.session_file import session_imu_mounts

    found = session_imu_mounts(read_session(session_file), where=str(session_file))
    return f"imu mount: {found[1]}" if found else f"imu mount: none in {session_file} yet"
