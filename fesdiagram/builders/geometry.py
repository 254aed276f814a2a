"""The clearance geometry a run measures with: each leg's shoe and the floor, defined once.

By default the clearance estimators use the participant's shoes (their scan, or the packaged
default shoe: :func:`systems.shoe.participant_shoes`) over the scenario's slope plane. A session
replaces both with what it calibrated: a replayed or streamed recording's own session
calibration (``fesdiagram/runs/replay.py``), or the session file's shoe and belt plane of a lab
recording (``fesdiagram/lab/recording.py``). Either way the controller builder gets one
:class:`SessionGeometry`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from systems.ground_plane import GroundPlane
from systems.markers import LEGS


@dataclass(frozen=True)
class SessionGeometry:
    """Each leg's shoe model (``{"left": ShoeModel, "right": ShoeModel}``) and the floor plane
    the clearance is measured from (lab frame); ``imu_mounts``: each leg's foot-worn IMU mount
    as a session calibrated it (``{"left": SensorMount, "right": SensorMount}``, the session
    file's ``imu_mount``), which the IMU clearance estimators then use instead of the
    scenario's ``imu.mount`` (None: the scenario's)."""

    shoes: Mapping[str, Any]
    floor: GroundPlane
    imu_mounts: Mapping[str, Any] | None = None

    def __post_init__(self) -> None:
        missing = [leg for leg in LEGS if leg not in self.shoes]
        if missing:
            raise ValueError(f"shoes: got legs {sorted(self.shoes)}, missing {missing}")
        if self.imu_mounts is not None and sorted(self.imu_mounts) != sorted(LEGS):
            raise ValueError(f"imu_mounts: got legs {sorted(self.imu_mounts)}, must be "
                             f"{sorted(LEGS)}")

    @classmethod
    def of_participant(cls, participant: Any, slope_deg: float) -> SessionGeometry:
        """The participant's shoes over the ideal plane of the treadmill's ``slope_deg`` [deg]
        through the origin (a simulation, or a session that calibrated neither)."""
        from systems.shoe import participant_shoes

        shoes = participant_shoes(participant.shoe_mesh, participant.shoe_markers)
        return cls(shoes, GroundPlane.from_slope(slope_deg))
