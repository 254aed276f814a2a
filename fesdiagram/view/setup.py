"""What a log says about its 3D scene: shoes, belt plane, segment lengths, pulse-width ranges.

Everything comes from the log itself (``docs/logs.md``): the participant (``participant_yaml``:
height, shoe scan, each channel's ``u_max_us``), the scenario (``scenario_yaml``: the treadmill
slope), and for a replayed or streamed recording its session calibration
(``recording/calibration``: the floor plane and each leg's template shoe, the default mesh
stretched by ``length_scale`` under the recorded markers, as the clearance estimator used it).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from fesdiagram.errors import UserInputError
from fesdiagram.logs.recording import LegShoeCalibration, RecordingCalibration
from fesdiagram.yaml_reading import parse_yaml
from systems.channels import CHANNELS
from systems.ground_plane import GroundPlane
from systems.markers import FOOT_MARKERS, LEGS, MARKER_LABELS
from systems.plant.leg_geometry import (
    BELL_MEDIAL,
    IAD_FRACTION,
    SHANK_FRACTION,
    THIGH_FRACTION,
)
from systems.shoe import ShoeModel, participant_shoes

DEFAULT_HEIGHT_M = 1.78
"""Body height [m] when a log's participant gives none (``Participant.height_m``'s default)."""
DEFAULT_U_MAX_US = 400.0
"""Top of a channel's colour scale [us] when the participant gives no ``u_max_us``."""


@dataclass(frozen=True)
class ViewSetup:
    """The fixed part of a walk's scene.

    Attributes:
        shoes: per leg, the shoe whose markers are fitted to the log's foot markers.
        plane: the belt plane clearance is measured from (lab frame).
        slope_deg: the treadmill slope of the scenario [deg] (uphill positive).
        thigh_m, shank_m: segment lengths [m] (Drillis & Contini fractions of the height, as
            the walker uses, ``systems/plant/leg_geometry.py``).
        hip_width_m: distance between the hip joint centres [m] (Bell's, from the height).
        u_max_us: per channel, the pulse width drawn in the hottest colour [us] (the
            participant's calibrated maximum).
        c_min_m: clearance below which the clearance bar turns red [m] (the scenario's
            ``assist_as_needed.c_min_mm``).
        source: where the shoes and the plane came from, for the page title and notes.
    """

    shoes: dict[str, ShoeModel]
    plane: GroundPlane
    slope_deg: float
    thigh_m: float
    shank_m: float
    hip_width_m: float
    u_max_us: dict[str, float]
    c_min_m: float
    source: str


def _yaml(text: str, key: str, where: str) -> dict[str, Any]:
    """A log's YAML text as plain data (a scenario's ``station: !C3dReplay`` read as its
    mapping: the view needs a few fields, not the scenario's classes); {} when empty."""
    doc = parse_yaml(text, what=f"{where}: key {key!r}")
    return doc if isinstance(doc, dict) else {}


def check_markers(log: Any) -> None:
    """Raise ``UserInputError`` naming the file when the log cannot be drawn: no ``markers``,
    the wrong layout, or no finite foot marker at all."""
    where = str(log.path)
    if "markers" not in log:
        raise UserInputError(
            f"{where}: log has no key 'markers' (the lab-frame marker positions, docs/logs.md); "
            "the 3D view draws the legs and shoes from them"
        )
    markers = np.asarray(log["markers"], dtype=float)
    if markers.ndim != 2 or markers.shape[1] != 3 * len(MARKER_LABELS):
        raise UserInputError(
            f"{where}: key 'markers': got shape {markers.shape}, must be (N, "
            f"{3 * len(MARKER_LABELS)}) for the layout {MARKER_LABELS}"
        )
    if len(markers) == 0 or not np.isfinite(markers).any():
        raise UserInputError(
            f"{where}: key 'markers': no finite marker position in {len(markers)} samples "
            "(every marker occluded); nothing to draw"
        )


def _session_shoe(leg: str, entry: LegShoeCalibration | None) -> ShoeModel | None:
    """A replay's session shoe of one leg from ``recording/calibration`` (None: none)."""
    if entry is None or not entry.calibrated:
        return None
    positions = entry.marker_positions_m
    markers = np.full((len(FOOT_MARKERS), 3), np.nan)
    for i, name in enumerate(FOOT_MARKERS):
        if name in positions:
            markers[i] = np.asarray(positions[name], dtype=float)
    default = ShoeModel.default(leg)
    stretch = np.array([entry.length_scale, 1.0, 1.0])
    return ShoeModel(
        default.vertices * stretch,
        default.faces,
        markers,
        default.ankle_position * stretch,
        leg=leg,
        params=default.params,
        source=f"session shoe of the recording ({leg}; default mesh under its markers)",
    )


def _participant_shoes(participant: dict[str, Any], where: str) -> dict[str, ShoeModel]:
    """The shoes of a log's ``participant_yaml`` (:func:`systems.shoe.participant_shoes`)."""
    mesh, sidecar = participant.get("shoe_mesh") or "", participant.get("shoe_markers") or ""
    try:
        return participant_shoes(mesh, sidecar)
    except (OSError, ValueError) as exc:
        raise UserInputError(
            f"{where}: participant_yaml: shoe_mesh {mesh!r} / shoe_markers {sidecar!r}: {exc}"
        ) from exc


def setup_from_log(log: Any) -> ViewSetup:
    """The :class:`ViewSetup` of a loaded log (``fesdiagram.logs.load``)."""
    check_markers(log)
    calibration = log.get("recording/calibration")
    return setup_from_texts(
        log.scenario_yaml,
        log.participant_yaml,
        None if calibration is None else str(calibration),
        where=str(log.path),
    )


def setup_from_texts(
    scenario_yaml: str,
    participant_yaml: str,
    calibration_yaml: str | None = None,
    *,
    where: str = "scenario",
) -> ViewSetup:
    """The :class:`ViewSetup` from a log's (or a run's) ``scenario_yaml``, ``participant_yaml``
    and, for a replayed recording, ``recording/calibration`` texts."""
    scenario = _yaml(scenario_yaml, "scenario_yaml", where)
    participant = _yaml(participant_yaml, "participant_yaml", where)
    slope = float(scenario.get("slope_deg", 0.0) or 0.0)
    height = float(participant.get("height_m", DEFAULT_HEIGHT_M) or DEFAULT_HEIGHT_M)
    segments = participant.get("segments") or {}  # logs before the cohort: the defaults
    aan = scenario.get("assist_as_needed") or {}
    c_min = 1e-3 * float(aan.get("c_min_mm", 10.0))
    shoes = _participant_shoes(participant, where)
    plane = GroundPlane.from_slope(slope)
    source = "participant's shoe, the scenario's slope plane"
    if calibration_yaml is not None:
        cal = RecordingCalibration.from_yaml(calibration_yaml, where=where)
        if cal.floor is not None:
            plane = GroundPlane(np.asarray(cal.floor.point_m), np.asarray(cal.floor.normal))
            source = "the recording's session calibration (floor and shoes)"
        for leg in LEGS:
            shoe = _session_shoe(leg, cal.legs.get(leg))
            if shoe is not None:
                shoes[leg] = shoe
    u_max = {}
    for ch in CHANNELS:
        entry = participant.get(ch) or {}
        u_max[ch] = float(entry.get("u_max_us", DEFAULT_U_MAX_US) or DEFAULT_U_MAX_US)
    return ViewSetup(
        shoes=shoes,
        plane=plane,
        slope_deg=slope,
        thigh_m=float(segments.get("thigh_fraction", THIGH_FRACTION)) * height,
        shank_m=float(segments.get("shank_fraction", SHANK_FRACTION)) * height,
        hip_width_m=2.0 * (0.5 - BELL_MEDIAL) * IAD_FRACTION * height,
        u_max_us=u_max,
        c_min_m=c_min,
        source=source,
    )
