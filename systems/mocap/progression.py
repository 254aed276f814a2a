"""Progression (walking) direction of a recording and the rotation into the layout frame.

Labs set their axes differently: the shared recordings walk along +X, -X or +Y, always with Z
up. The layout frame (``systems/markers.py``) has X along the walking direction, Y to the
walker's left and Z up. Rotating a recording about Z so that its progression direction becomes
+X keeps Z up and, because the rotation is proper (determinant +1), turns the lab's left into +Y
whenever the lab frame is right-handed. :func:`check_left_of_right` verifies that with the ASIS
markers, so a mirrored lab frame or swapped L/R labels is caught instead of stimulating the
wrong leg.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from systems.markers import foot_marker_labels, marker_index

DIRECTIONS: tuple[str, ...] = ("+X", "-X", "+Y", "-Y")
METHODS: tuple[str, ...] = ("given", "pelvis", "foot_swing")

# Rotation R (layout <- lab), p_layout = R @ p_lab, for each lab progression direction.
_ROTATIONS: dict[str, np.ndarray] = {
    "+X": np.eye(3),
    "-X": np.diag([-1.0, -1.0, 1.0]),
    "+Y": np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]),
    "-Y": np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]),
}


def check_direction(direction: str) -> str:
    """Return ``direction`` if it is one of :data:`DIRECTIONS`, else raise ``ValueError``."""
    if direction not in DIRECTIONS:
        raise ValueError(f"progression: got {direction!r}, allowed values are {DIRECTIONS}")
    return direction


@dataclass(frozen=True)
class Progression:
    """Where the walker goes in the lab frame of the recording.

    direction: lab axis and sign of walking (``"+X"``, ``"-X"``, ``"+Y"``, ``"-Y"``).
    method: ``"given"`` (an option), ``"pelvis"`` (net ASIS-midpoint travel, overground) or
        ``"foot_swing"`` (direction of the fast foot movements: treadmill, no net travel).
    travel_m: net horizontal pelvis travel along the direction [m] (NaN when not measured).
    """

    direction: str
    method: str
    travel_m: float = math.nan

    def __post_init__(self) -> None:
        check_direction(self.direction)
        if self.method not in METHODS:
            raise ValueError(f"method: got {self.method!r}, allowed values are {METHODS}")

    @property
    def rotation(self) -> np.ndarray:
        """(3, 3) rotation taking lab coordinates into the layout frame (``R @ p_lab``)."""
        return _ROTATIONS[self.direction].copy()

    def describe(self) -> str:
        """One line for the log, e.g. ``"+Y (pelvis travel 1.97 m): rotated to +X"``."""
        how = {
            "given": "given as an option",
            "pelvis": f"pelvis travel {self.travel_m:.2f} m",
            "foot_swing": "foot swing direction, no net pelvis travel",
        }[self.method]
        return f"progression {self.direction} ({how}); rotated about Z so walking is +X"


def rotation_for(direction: str) -> np.ndarray:
    """(3, 3) rotation taking lab coordinates with progression ``direction`` to the layout."""
    return _ROTATIONS[check_direction(direction)].copy()


def _direction(axis: int, sign: float) -> str:
    return ("+" if sign > 0 else "-") + "XY"[axis]


def pelvis_travel(markers: np.ndarray) -> np.ndarray | None:
    """Net horizontal travel (2,) [m] of the pelvis between its first and last valid frame.

    ``markers`` (N, 3M) in the lab frame of the recording. The pelvis is the LASI/RASI midpoint
    where both are valid, else whichever ASIS is valid (only frames of the same kind are
    compared, so a one-sided frame never mixes with a midpoint). None without two valid frames.
    """
    m = markers.reshape(len(markers), -1, 3)
    lasi, rasi = m[:, marker_index("LASI")], m[:, marker_index("RASI")]
    for track in (0.5 * (lasi + rasi), lasi, rasi):
        ok = np.flatnonzero(np.isfinite(track).all(axis=1))
        if len(ok) >= 2:
            return track[ok[-1], :2] - track[ok[0], :2]
    return None


def foot_swing_direction(markers: np.ndarray, rate_hz: float) -> str | None:
    """Walking direction from the shoe markers' velocities, for recordings without net travel.

    The swing foot moves forwards faster than anything moves backwards (on a treadmill the
    stance foot moves back at belt speed v, the swing foot forward at 1.5-2 v; overground the
    stance foot is still). So the axis is the horizontal axis with the larger foot velocity
    variance (anterior-posterior beats medio-lateral) and the sign is the sign of the third
    moment of the velocity along it. None if fewer than 20 velocity samples exist.
    """
    m = markers.reshape(len(markers), -1, 3)
    vs = []
    for leg in ("left", "right"):
        for label in foot_marker_labels(leg):
            p = m[:, marker_index(label), :2]
            v = np.diff(p, axis=0) * rate_hz
            vs.append(v[np.isfinite(v).all(axis=1)])
    v = np.concatenate(vs) if vs else np.zeros((0, 2))
    if len(v) < 20:
        return None
    axis = int(np.argmax((v**2).sum(axis=0)))
    skew = float((v[:, axis] ** 3).sum())
    if skew == 0.0:
        return None
    return _direction(axis, skew)


def detect_progression(
    markers: np.ndarray, rate_hz: float, *, given: str | None = None, min_travel_m: float = 0.5
) -> Progression:
    """Progression of a recording (``markers`` (N, 3M), lab frame of the file, metres).

    ``given`` wins. Otherwise the pelvis's net horizontal travel decides when it exceeds
    ``min_travel_m`` (overground), else the foot swing direction (treadmill). Raises
    ``ValueError`` naming the ``progression`` option when neither works.
    """
    if given is not None:
        return Progression(check_direction(given), "given")
    travel = pelvis_travel(markers)
    if travel is not None:
        axis = int(np.argmax(np.abs(travel)))
        if abs(travel[axis]) >= min_travel_m:
            return Progression(_direction(axis, travel[axis]), "pelvis", float(abs(travel[axis])))
    direction = foot_swing_direction(markers, rate_hz)
    if direction is None:
        raise ValueError(
            "progression: could not detect the walking direction (no pelvis travel of "
            f">= {min_travel_m} m and too few foot marker samples); give it as an option, "
            f"one of {DIRECTIONS}"
        )
    return Progression(direction, "foot_swing")


def check_left_of_right(markers: np.ndarray) -> float | None:
    """Mean LASI-minus-RASI Y [m] in the layout frame (> 0 when left is left); None if unknown."""
    m = markers.reshape(len(markers), -1, 3)
    dy = m[:, marker_index("LASI"), 1] - m[:, marker_index("RASI"), 1]
    dy = dy[np.isfinite(dy)]
    return float(dy.mean()) if len(dy) else None
