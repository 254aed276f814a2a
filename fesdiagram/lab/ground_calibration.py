"""Ground calibration from two static poses of the unloaded shoes (0 deg and the tilted pose).

The method (``docs/method.md``, "Per-participant calibration"; the lab's steps in
``docs/hardware.md``, "Running a session"): the unloaded shoes stand still on the belt, recorded
with the treadmill at 0 deg and at 10 deg. Each pose's belt plane comes from the shoe markers and
the shoe model (where the marker centres sit above the sole): :meth:`GroundPlane.
from_static_poses`, the project's one definition of zero clearance. The tilt axis is the line the
two planes share; the plane at any protocol slope is the level plane turned about it.

Before anything is fitted every pose is checked, and a pose that fails is refused with a
:class:`~fesdiagram.errors.UserInputError` naming the pose, the marker, the value and the limit
(nothing is written): a shoe marker seen in fewer than ``min_visible_fraction`` of the frames
(missing), a marker that travelled more than ``max_motion_m`` during the pose (the shoes moved),
a shoe whose markers do not fit the shoe model (rigid-fit residual above ``max_shoe_residual_m``),
and two poses whose planes are not ``tilted_deg`` apart within ``angle_tolerance_deg``.

:func:`record_ground` is the procedure of ``fesdiagram calibrate ground``: the two poses from
marker sources (the operator asked to set each angle of a live stream), the calibration, the
session file's ``ground`` section.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fesdiagram.errors import UserInputError
from fesdiagram.lab.operator import Console
from systems.ground_plane import GroundPlane
from systems.markers import (
    LEGS,
    MARKER_PORT_SIZE,
    as_matrix,
    foot_marker_indices,
    foot_marker_labels,
)
from systems.shoe import ShoeModel

PROTOCOL_SLOPES_DEG: tuple[float, ...] = (-5.0, 0.0, 5.0)
"""The slopes the paper's protocol walks at [deg]: the planes the calibration writes by default."""


@dataclass(frozen=True)
class GroundCalibrationLimits:
    """When a static pose is refused (the paper gives none of these; each is named here).

    Attributes:
        max_motion_m: largest distance [m] a shoe marker may be from its mean position in any
            frame of a pose. 3 mm: a still shoe moves by the capture noise only (well under
            1 mm); a shoe nudged or a belt creeping moves by more. Range (0, 0.05].
        min_visible_fraction: fraction of a pose's frames in which every shoe marker must be
            seen; below it the marker counts as missing. 0.9. Range (0, 1].
        max_shoe_residual_m: largest RMS rigid-fit residual [m] of a shoe's markers onto the
            shoe model; 5 mm, the clearance estimator's own validity threshold. Range (0, 0.05].
        angle_tolerance_deg: the two poses' planes must be ``tilted_deg`` apart within this
            [deg]; 0.5 (the issue's "10 +- 0.5 deg"). Range (0, 5].
    """

    max_motion_m: float = 0.003
    min_visible_fraction: float = 0.9
    max_shoe_residual_m: float = 0.005
    angle_tolerance_deg: float = 0.5

    def __post_init__(self) -> None:
        if not (0.0 < self.max_motion_m <= 0.05):
            raise ValueError(f"max_motion_m: got {self.max_motion_m}, must be in (0, 0.05] m")
        if not (0.0 < self.min_visible_fraction <= 1.0):
            raise ValueError(
                f"min_visible_fraction: got {self.min_visible_fraction}, must be in (0, 1]"
            )
        if not (0.0 < self.max_shoe_residual_m <= 0.05):
            raise ValueError(
                f"max_shoe_residual_m: got {self.max_shoe_residual_m}, must be in (0, 0.05] m"
            )
        if not (0.0 < self.angle_tolerance_deg <= 5.0):
            raise ValueError(
                f"angle_tolerance_deg: got {self.angle_tolerance_deg}, must be in (0, 5] deg"
            )


@dataclass(frozen=True)
class StaticPose:
    """One static recording: ``frames`` (N, 3M) [m] in the marker layout (lab frame, NaN where
    occluded), the treadmill angle it was taken at [deg], and where it came from (a spec)."""

    frames: np.ndarray
    slope_deg: float
    source: str


@dataclass(frozen=True)
class PoseReport:
    """What one accepted pose measured.

    plane_fit_residual_m: RMS signed distance [m] of the shoes' contact points (each
    registered shoe's heel-end sole origin and its lowest anterior sole point) from the pose's
    fitted plane: 0 for shoes lying flat on one plane. shoe_residual_m: per leg, the RMS
    rigid-fit residual of the mean markers onto the shoe model. max_motion_m: the largest
    distance of any shoe marker from its mean over the pose. plane: the fitted plane.
    """

    slope_deg: float
    source: str
    num_frames: int
    plane: GroundPlane
    plane_fit_residual_m: float
    shoe_residual_m: dict[str, float]
    max_motion_m: float


@dataclass(frozen=True)
class GroundCalibration:
    """The result: the two poses, the angle between them, the tilt axis, one plane per slope."""

    level: PoseReport
    tilted: PoseReport
    angle_between_poses_deg: float
    axis_point_m: np.ndarray
    axis_direction: np.ndarray
    planes: dict[float, GroundPlane]


def _pose_markers(pose: StaticPose, where: str, limits: GroundCalibrationLimits) -> tuple[
    dict[str, np.ndarray], float
]:
    """Per leg the (frames, 4, 3) shoe markers of a pose, after the missing and moved checks."""
    frames = np.asarray(pose.frames, dtype=float)
    if frames.ndim != 2 or frames.shape[1] != MARKER_PORT_SIZE or len(frames) == 0:
        raise UserInputError(
            f"{where}: got {frames.shape} marker frames, need (N >= 1, {MARKER_PORT_SIZE})"
        )
    n = len(frames)
    per_leg: dict[str, np.ndarray] = {}
    worst = 0.0
    for leg in LEGS:
        idx = list(foot_marker_indices(leg))
        a = as_matrix(frames)[:, idx, :]
        for k, label in enumerate(foot_marker_labels(leg)):
            seen = ~np.isnan(a[:, k, :]).any(axis=1)
            if seen.sum() < limits.min_visible_fraction * n:
                raise UserInputError(
                    f"{where}: marker {label} missing (seen in {int(seen.sum())} of {n} frames, "
                    f"need >= {limits.min_visible_fraction:.0%}); uncover or relabel it and "
                    "record the pose again"
                )
            pts = a[seen, k, :]
            motion = float(np.max(np.linalg.norm(pts - pts.mean(axis=0), axis=1)))
            if motion > limits.max_motion_m:
                raise UserInputError(
                    f"{where}: the {leg} shoe moved: marker {label} was up to "
                    f"{motion * 1e3:.1f} mm from its mean position (allowed <= "
                    f"{limits.max_motion_m * 1e3:.1f} mm); keep the shoes still and record the "
                    "pose again"
                )
            worst = max(worst, motion)
        per_leg[leg] = a
    return per_leg, worst


def _contact_residual(
    shoes: dict[str, ShoeModel], means: dict[str, np.ndarray], plane: GroundPlane
) -> float:
    """RMS distance [m] of the registered shoes' sole contact points from ``plane``."""
    distances = []
    for leg, mean in means.items():
        reg = shoes[leg].register(mean)
        sole = shoes[leg].anterior_sole_points @ reg.rotation.T + reg.translation
        distances.append(float(np.min(plane.signed_distance(sole))))
        distances.append(float(plane.signed_distance(reg.translation)))
    return float(np.sqrt(np.mean(np.square(distances))))


def _check_pose(
    shoes: dict[str, ShoeModel], pose: StaticPose, where: str, limits: GroundCalibrationLimits
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray], dict[str, float], float]:
    per_leg, motion = _pose_markers(pose, where, limits)
    means = {leg: np.nanmean(a, axis=0) for leg, a in per_leg.items()}
    residuals = {}
    for leg, mean in means.items():
        reg = shoes[leg].register(mean)
        residuals[leg] = reg.residual_m
        if reg.residual_m > limits.max_shoe_residual_m:
            raise UserInputError(
                f"{where}: the {leg} shoe's markers do not fit the shoe model: rigid-fit "
                f"residual {reg.residual_m * 1e3:.1f} mm (allowed <= "
                f"{limits.max_shoe_residual_m * 1e3:.1f} mm); check the markers' labels and "
                "positions or calibrate the shoe"
            )
    return per_leg, means, residuals, motion


def calibrate_ground(
    shoes: dict[str, ShoeModel],
    level: StaticPose,
    tilted: StaticPose,
    *,
    slopes_deg: Sequence[float] = PROTOCOL_SLOPES_DEG,
    limits: GroundCalibrationLimits = GroundCalibrationLimits(),  # noqa: B008 (frozen)
) -> GroundCalibration:
    """The belt planes at ``slopes_deg`` from a level and a tilted static pose (module doc).

    ``shoes``: ``{"left": ShoeModel, "right": ShoeModel}``. Raises ``UserInputError`` for a
    refused pose (the message names the pose, the marker or shoe, the value and the limit).
    """
    if level.slope_deg != 0.0:
        raise UserInputError(f"level pose: got slope {level.slope_deg} deg, must be 0 deg")
    tilted_deg = float(tilted.slope_deg)
    if not (2.0 <= abs(tilted_deg) < 45.0):
        raise UserInputError(f"--tilted-deg: got {tilted_deg}, |angle| must be in [2, 45) deg")
    where0 = f"pose at 0 deg ({level.source})"
    where1 = f"pose at {tilted_deg:g} deg ({tilted.source})"
    rec0, mean0, res0, mot0 = _check_pose(shoes, level, where0, limits)
    rec1, mean1, res1, mot1 = _check_pose(shoes, tilted, where1, limits)
    try:
        plane0 = GroundPlane.from_static_poses(shoes, rec0)
        plane1 = GroundPlane.from_static_poses(
            shoes, rec0, rec1, tilted_deg=tilted_deg, slope_deg=tilted_deg
        )
        on_axis = GroundPlane.from_static_poses(
            shoes, rec0, rec1, tilted_deg=tilted_deg, slope_deg=0.0
        ).point
        planes = {
            float(s): GroundPlane.from_static_poses(
                shoes, rec0, rec1, tilted_deg=tilted_deg, slope_deg=float(s)
            )
            for s in slopes_deg
        }
    except ValueError as exc:
        raise UserInputError(f"ground calibration: {exc}") from None
    # the tilted pose's own plane (not the rotated level one) for its residual and the angle
    own1 = GroundPlane.from_static_poses(shoes, rec1)
    angle = math.degrees(math.acos(float(np.clip(plane0.normal @ own1.normal, -1.0, 1.0))))
    if abs(angle - abs(tilted_deg)) > limits.angle_tolerance_deg:
        raise UserInputError(
            f"{where1}: the belt planes of the two poses are {angle:.2f} deg apart, must be "
            f"{abs(tilted_deg):g} +- {limits.angle_tolerance_deg:g} deg; check the treadmill's "
            "angle display and --tilted-deg, then record the poses again"
        )
    axis = np.cross(plane0.normal, own1.normal)
    axis /= np.linalg.norm(axis)
    if axis[1] < 0.0:
        axis = -axis  # report the axis pointing to the left (+Y), like the lab's Y axis
    return GroundCalibration(
        level=PoseReport(0.0, level.source, len(level.frames), plane0,
                         _contact_residual(shoes, mean0, plane0), res0, mot0),
        tilted=PoseReport(tilted_deg, tilted.source, len(tilted.frames), plane1,
                          _contact_residual(shoes, mean1, own1), res1, mot1),
        angle_between_poses_deg=angle,
        axis_point_m=on_axis,
        axis_direction=axis,
        planes=planes,
    )


def report_lines(cal: GroundCalibration) -> list[str]:
    """The lines ``fesdiagram calibrate ground`` prints."""
    lines = []
    for name, pose in (("level", cal.level), ("tilted", cal.tilted)):
        shoe = ", ".join(f"{leg} {r * 1e3:.2f} mm" for leg, r in pose.shoe_residual_m.items())
        lines.append(
            f"pose {pose.slope_deg:+g} deg ({name}, {pose.num_frames} frames, {pose.source}): "
            f"plane fit residual {pose.plane_fit_residual_m * 1e3:.2f} mm, shoe fit {shoe}, "
            f"max marker motion {pose.max_motion_m * 1e3:.2f} mm"
        )
    lines.append(
        f"angle between poses: {cal.angle_between_poses_deg:.2f} deg "
        f"(expected {abs(cal.tilted.slope_deg):g})"
    )
    p, d = cal.axis_point_m, cal.axis_direction
    lines.append(
        f"tilt axis: through ({p[0]:.3f}, {p[1]:.3f}, {p[2]:.3f}) m, direction "
        f"({d[0]:.3f}, {d[1]:.3f}, {d[2]:.3f})"
    )
    for slope, plane in cal.planes.items():
        n = plane.normal
        lines.append(
            f"belt plane at {slope:+g} deg: normal ({n[0]:.4f}, {n[1]:.4f}, {n[2]:.4f}), "
            f"height {plane.offset_m / n[2] * 1e3:.1f} mm at the lab origin"
        )
    return lines


# ------------------------------------------------------------------------------ the procedure


@dataclass(frozen=True)
class GroundRequest:
    """One ground calibration (the flags of ``calibrate ground``).

    markers: the marker source specs of the poses: two (the 0 deg pose, then the tilted one),
    or one live stream for both. session: the session file. participant: whose shoe scan is
    the shoe model (None: the session's calibrated shoe, else the packaged default).
    tilted_deg: the treadmill's angle of the second pose. slopes_deg: the slopes to write a
    plane for. pose_s: the length of a live pose [s].
    """

    markers: tuple[str, ...]
    session: Path
    participant: str | None = None
    tilted_deg: float = 10.0
    slopes_deg: tuple[float, ...] = PROTOCOL_SLOPES_DEG
    pose_s: float = 2.0


@dataclass(frozen=True)
class GroundOutcome:
    """The calibration and the session file it was written into."""

    calibration: GroundCalibration
    session: Path


def record_ground(request: GroundRequest, console: Console) -> GroundOutcome:
    """Record both poses, calibrate, write the ``ground`` section; ``UserInputError`` (nothing
    written) for bad input, a refused pose, or no answer when asked to set an angle."""
    from fesdiagram.lab.session_file import ground_section, write_section
    from fesdiagram.lab.static_pose import record_pose
    from fesdiagram.scenario.marker_specs import describe, parse_marker_spec
    from fesdiagram.scenario.schema import C3dStream

    if len(request.markers) > 2:
        raise UserInputError(f"--markers: got {len(request.markers)}, give one or two (one per "
                             "pose)")
    sources = [parse_marker_spec(s) for s in request.markers]
    if len(sources) == 1:
        if isinstance(sources[0], C3dStream):
            raise UserInputError(
                "--markers: a c3d: file holds one pose; give --markers twice (the 0 deg pose, "
                "then the tilted pose)"
            )
        sources = [sources[0], sources[0]]
    shoes, shoe_name = calibration_shoes(request.participant, request.session)
    for s in request.slopes_deg:
        if not (-10.0 <= s <= 10.0):
            raise UserInputError(f"--slopes: got {s}, must be in [-10, 10] deg (a scenario's)")
    poses = []
    for source, angle in zip(sources, (0.0, float(request.tilted_deg)), strict=True):
        if not isinstance(source, C3dStream) and console.ask is not None:
            answer = console.ask(
                f"Set the treadmill to {angle:g} deg, unloaded shoes standing still on the "
                "belt; press Enter to record the pose: ")
            if answer is None:
                raise UserInputError("ground calibration aborted (no answer on stdin)")
        frames = record_pose(source, request.pose_s)
        console.note(f"pose {angle:+g} deg: {len(frames)} frames from {describe(source)}")
        poses.append(StaticPose(frames, angle, describe(source)))
    cal = calibrate_ground(shoes, poses[0], poses[1], slopes_deg=request.slopes_deg)
    for line in report_lines(cal):
        console.say(line)
    stamp = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    path = write_section(
        request.session,
        "ground",
        ground_section(cal, shoe=shoe_name, calibrated_utc=stamp),
        participant=request.participant,
    )
    return GroundOutcome(cal, path)


def calibration_shoes(participant: str | None, session: Path | None = None
                      ) -> tuple[dict[str, ShoeModel], str]:
    """The shoe models a calibration fits poses with (the session's calibrated shoe, else the
    participant's scan, else the packaged default shoe) and how to name them."""
    from fesdiagram.lab.session_file import read_session, session_shoes
    from fesdiagram.scenario.participants import load_participant
    from systems.shoe import participant_shoes

    if session and Path(session).exists():
        doc = read_session(session)
        shoes = session_shoes(doc, where=str(session))
        if shoes is not None:
            return shoes, f"session shoe {doc['shoe']['mesh']}"
    if participant:
        person = load_participant(participant, field="--participant")
        if person.shoe_mesh:
            try:
                shoes = participant_shoes(person.shoe_mesh, person.shoe_markers)
            except ValueError as exc:
                raise UserInputError(f"participant {participant}: shoe: {exc}") from None
            return shoes, f"{person.shoe_mesh} + {person.shoe_markers}"
    return participant_shoes(), "default"
