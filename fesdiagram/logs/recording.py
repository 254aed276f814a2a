"""The ``recording/calibration`` key of a replayed or streamed recording's log, typed.

The replay (``fesdiagram/runs/replay.py``) and a hardware run on a ``c3d:`` stream
(``fesdiagram/runs/realtime/session.py``) write it; the 3D view (``fesdiagram/view/setup.py``)
reads it back. :class:`RecordingCalibration` is the one definition of its fields
(``docs/markers.md``, "Replaying recordings"); :meth:`RecordingCalibration.to_yaml` is the
text the log stores and :meth:`RecordingCalibration.from_yaml` reads it again.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import yaml

from fesdiagram.errors import UserInputError
from fesdiagram.yaml_reading import parse_yaml

SESSION_APPROXIMATION = (
    "session calibration from the recording's own markers; default shoe mesh under them; no "
    "shoe scan (see docs/markers.md, Replaying recordings)"
)
"""What a session calibration is, as the log says it."""
PARTICIPANT_NOTE = "participant's shoe and the scenario's slope plane"
"""The note of a replay with ``--shoe participant`` (no session calibration)."""
Vector = tuple[float, float, float]


@dataclass(frozen=True)
class FloorCalibration:
    """The floor of a session calibration: a point on it [m] and its unit normal (lab frame),
    and how it was found."""

    point_m: Vector
    normal: Vector
    notes: tuple[str, ...] = ()


@dataclass(frozen=True)
class LegShoeCalibration:
    """One leg's session shoe: calibrated or not (``reason`` says why not); the recorded markers
    it used, their template positions [m] (shoe markers ``MTP1``, ``MTP5``, ``PP2``, ``HEEL``
    that the recording has), the default mesh's stretch along the foot, the median rigid-fit
    residual [m], the fraction of frames within 5 mm, and notes."""

    calibrated: bool
    reason: str = ""
    markers: tuple[str, ...] = ()
    marker_positions_m: Mapping[str, Vector] = field(default_factory=dict)
    length_scale: float = 1.0
    residual_median_m: float = math.nan
    fraction_within_5mm: float = math.nan
    notes: tuple[str, ...] = ()

    def as_dict(self) -> dict[str, Any]:
        if not self.calibrated:
            return {"calibrated": False, "reason": self.reason}
        return {
            "calibrated": True,
            "markers": list(self.markers),
            "marker_positions_m": {k: list(v) for k, v in self.marker_positions_m.items()},
            "length_scale": self.length_scale,
            "residual_median_m": self.residual_median_m,
            "fraction_within_5mm": self.fraction_within_5mm,
            "notes": list(self.notes),
        }


@dataclass(frozen=True)
class RecordingCalibration:
    """The clearance geometry a recording's run used: ``shoe`` is ``"session"`` (the floor and
    per-leg shoes calibrated from the recording's own markers) or ``"participant"`` (the
    participant's shoe and the scenario's slope plane: no floor, no legs)."""

    shoe: str
    floor: FloorCalibration | None = None
    legs: Mapping[str, LegShoeCalibration] = field(default_factory=dict)

    def to_yaml(self) -> str:
        """The log's ``recording/calibration`` text."""
        if self.floor is None:
            return yaml.safe_dump({"shoe": self.shoe, "note": PARTICIPANT_NOTE}, sort_keys=False)
        doc: dict[str, Any] = {
            "shoe": self.shoe,
            "approximation": SESSION_APPROXIMATION,
            "floor": {
                "point_m": list(self.floor.point_m),
                "normal": list(self.floor.normal),
                "notes": list(self.floor.notes),
            },
            "legs": {leg: cal.as_dict() for leg, cal in self.legs.items()},
        }
        return yaml.safe_dump(doc, sort_keys=False)

    @classmethod
    def from_yaml(cls, text: str, *, where: str = "log") -> RecordingCalibration:
        """Read a log's ``recording/calibration`` text; ``UserInputError`` naming ``where`` and
        the field when it is not one."""
        what = f"{where}: key 'recording/calibration'"
        doc = parse_yaml(text, what=what)
        if not isinstance(doc, dict) or not isinstance(doc.get("shoe"), str):
            raise UserInputError(f"{what}: must be a mapping with a 'shoe' field")
        try:
            floor_doc = doc.get("floor")
            floor = None
            if isinstance(floor_doc, dict) and "normal" in floor_doc:
                floor = FloorCalibration(_vector(floor_doc["point_m"]),
                                         _vector(floor_doc["normal"]),
                                         tuple(floor_doc.get("notes") or ()))
            legs = {leg: _leg(entry or {}) for leg, entry in (doc.get("legs") or {}).items()}
        except (KeyError, TypeError, ValueError) as exc:
            raise UserInputError(f"{what}: {exc!r}") from None
        return cls(doc["shoe"], floor, legs)


def _vector(values: Any) -> Vector:
    x, y, z = (float(v) for v in values)
    return (x, y, z)


def _leg(entry: Mapping[str, Any]) -> LegShoeCalibration:
    if not entry.get("calibrated"):
        return LegShoeCalibration(False, reason=str(entry.get("reason", "")))
    positions = entry.get("marker_positions_m") or {}
    return LegShoeCalibration(
        True,
        markers=tuple(entry.get("markers") or ()),
        marker_positions_m={str(k): _vector(v) for k, v in positions.items()},
        length_scale=float(entry.get("length_scale", 1.0)),
        residual_median_m=float(entry.get("residual_median_m", math.nan)),
        fraction_within_5mm=float(entry.get("fraction_within_5mm", math.nan)),
        notes=tuple(entry.get("notes") or ()),
    )
