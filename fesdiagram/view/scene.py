"""The walk's Meshcat scene: objects once (:meth:`WalkScene.add_objects`), then one sample at a
time (:meth:`WalkScene.show`), live or into Meshcat's recording (``time_s`` given).

Scene tree (lab frame: x walking direction, y left, z up; metres), under ``/walk``:

- ``belt``: the treadmill belt, a thin box whose top is the belt plane (at its slope);
- ``pelvis``; ``<leg>/thigh``, ``<leg>/shank``: the segments as cylinders, hip-knee-ankle;
- ``<leg>/shank/ta``, ``<leg>/shank/gs``: the tibialis anterior in front of the shank and the
  gastrocnemius-soleus behind it, coloured by the channel's pulse width (``MUSCLE_LEVELS``);
- ``<leg>/shoe``: the shoe's mesh (its scan, or the packaged default shoe) at its fitted pose;
- ``<leg>/lowest``: the lowest anterior sole point; ``<leg>/clearance``: a bar from the belt up
  to it, as long as the clearance, green at or above ``c_min`` and red below;
- ``markers/<label>``: the logged markers (hidden while occluded).

Meshcat animations carry transforms and properties only (no new objects), so a colour that
changes is a set of fixed-colour objects of which one is visible at a time, and the clearance
bar is a unit cylinder scaled along its axis.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from fesdiagram.view.poses import LegPoses
from fesdiagram.view.setup import ViewSetup
from systems.markers import LEGS, MARKER_LABELS

ROOT = "/walk"
BELT_SIZE_M = (2.0, 1.0, 0.02)
"""Belt box: length along the walking direction, width, thickness [m]."""
SEGMENT_RADIUS_M = 0.025
MARKER_RADIUS_M = 0.012
MUSCLE_RADIUS_M = 0.022
MUSCLE_LEVELS: tuple[tuple[float, float, float, float], ...] = (
    (0.55, 0.55, 0.55, 0.6),  # 0: no pulse
    (0.20, 0.35, 0.95, 1.0),  # (0, 20 %] of the channel's u_max
    (0.20, 0.80, 0.90, 1.0),  # (20, 40 %]
    (0.35, 0.85, 0.30, 1.0),  # (40, 60 %]
    (0.98, 0.75, 0.15, 1.0),  # (60, 80 %]
    (0.95, 0.15, 0.10, 1.0),  # above 80 %
)
"""Muscle colours (RGBA) by pulse-width level: grey when off, blue to red up to u_max."""
MUSCLE_PLACES: dict[str, tuple[float, float]] = {"ta": (0.035, 0.05), "gs": (-0.045, 0.10)}
"""Muscle centre in the shank frame (x forward of the shank axis, z up from its middle) [m]."""
CAMERA_TARGET_M = (0.0, 0.0, 0.5)
"""What the camera looks at (lab frame) [m]: mid-leg above the belt's centre."""
CAMERA_OFFSET_M = (0.8, -1.9, 0.35)
"""The camera from its target (lab frame) [m]: front right, slightly above: both legs seen."""
LEG_COLOURS = {"left": (0.85, 0.35, 0.25, 1.0), "right": (0.25, 0.45, 0.85, 1.0)}


def muscle_level(pulse_width_us: np.ndarray | float, u_max_us: float) -> np.ndarray:
    """The colour level (index into :data:`MUSCLE_LEVELS`) of pulse widths [us]: 0 for no pulse
    (<= 0 or NaN), else 1 + the fifth of ``u_max_us`` it falls in (capped at the last)."""
    pw = np.nan_to_num(np.asarray(pulse_width_us, dtype=float), nan=0.0)
    bins = len(MUSCLE_LEVELS) - 1
    level = 1 + np.floor(bins * pw / max(u_max_us, 1e-9) - 1e-9).astype(int)
    return np.where(pw > 0.0, np.clip(level, 1, bins), 0)


def segment_pose(proximal: np.ndarray, distal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A segment's frame: rotation (z from the distal to the proximal end, y the lab's y made
    orthogonal to it, x = y cross z, forward) and its midpoint."""
    z = proximal - distal
    z = z / np.linalg.norm(z)
    y = np.array([0.0, 1.0, 0.0]) - z[1] * z
    y = y / np.linalg.norm(y)
    return np.column_stack([np.cross(y, z), y, z]), 0.5 * (proximal + distal)


def plane_rotation(normal: np.ndarray) -> np.ndarray:
    """A rotation whose z axis is ``normal`` and whose x axis is the lab's x made orthogonal."""
    z = np.asarray(normal, dtype=float)
    x = np.array([1.0, 0.0, 0.0]) - z[0] * z
    x = x / np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


class WalkScene:
    """Draws one :class:`ViewSetup` into a ``pydrake.geometry.Meshcat``.

    ``show`` sends a visibility only when it changes (a cache of what was sent, so a recording
    holds one key per change instead of one per frame); it holds no run state.
    """

    def __init__(self, meshcat: Any, setup: ViewSetup) -> None:
        self.meshcat = meshcat
        self.setup = setup
        self._visible: dict[str, bool] = {}

    # ------------------------------------------------------------------ objects
    def add_objects(
        self, target: np.ndarray | None = None, span_m: tuple[float, float] | None = None
    ) -> None:
        """Every object of the scene, and the camera looking at ``target`` (lab frame [m];
        default ``CAMERA_TARGET_M``, the treadmill's centre). ``span_m``: the (x, y) extent
        the walk covers [m] (an overground recording): the floor slab covers it and the camera
        steps back to see it (default: a treadmill, ``BELT_SIZE_M``)."""
        from pydrake.geometry import Box, Cylinder, Rgba, Sphere
        from pydrake.math import RigidTransform, RotationMatrix

        mc, s = self.meshcat, self.setup
        mc.Delete(ROOT)
        length, width = BELT_SIZE_M[:2]
        if span_m is not None:
            length, width = max(length, span_m[0] + 1.0), max(width, span_m[1] + 1.0)
        belt = Box(length, width, BELT_SIZE_M[2])
        mc.SetObject(f"{ROOT}/belt", belt, Rgba(0.25, 0.25, 0.28, 1.0))
        aim = np.asarray(CAMERA_TARGET_M if target is None else target, dtype=float)
        # The belt under the camera's target (the lab origin on a treadmill), its top the plane.
        n = s.plane.normal
        under = aim - float((aim - s.plane.point) @ n) * n
        centre = under - 0.5 * BELT_SIZE_M[2] * n
        mc.SetTransform(f"{ROOT}/belt", RigidTransform(RotationMatrix(plane_rotation(n)), centre))
        grey = Rgba(0.8, 0.8, 0.8, 1.0)
        mc.SetObject(f"{ROOT}/pelvis", Cylinder(SEGMENT_RADIUS_M, s.hip_width_m), grey)
        for leg in LEGS:
            colour = Rgba(*LEG_COLOURS[leg])
            base = f"{ROOT}/{leg}"
            mc.SetObject(f"{base}/thigh/bone", Cylinder(SEGMENT_RADIUS_M, s.thigh_m), colour)
            mc.SetObject(f"{base}/shank/bone", Cylinder(SEGMENT_RADIUS_M, s.shank_m), colour)
            for muscle, (dx, dz) in MUSCLE_PLACES.items():
                path = f"{base}/shank/{muscle}"
                mc.SetTransform(path, RigidTransform([dx, 0.0, dz]))
                shape = Cylinder(MUSCLE_RADIUS_M, 0.45 * s.shank_m)
                for k, rgba in enumerate(MUSCLE_LEVELS):
                    mc.SetObject(f"{path}/level{k}", shape, Rgba(*rgba))
                    mc.SetProperty(f"{path}/level{k}", "visible", k == 0)
            shoe = s.shoes[leg]
            mc.SetTriangleMesh(
                f"{base}/shoe",
                np.asfortranarray(shoe.vertices.T),
                np.asfortranarray(shoe.faces.T.astype(np.int32)),
                Rgba(0.92, 0.92, 0.88, 1.0),
            )
            mc.SetObject(f"{base}/lowest", Sphere(0.008), Rgba(1.0, 0.1, 0.6, 1.0))
            bar = Cylinder(0.003, 1.0)
            mc.SetObject(f"{base}/clearance/ok/bar", bar, Rgba(0.1, 0.8, 0.2, 1.0))
            mc.SetObject(f"{base}/clearance/low/bar", bar, Rgba(1.0, 0.1, 0.1, 1.0))
        for label in MARKER_LABELS:
            rgba = Rgba(1.0, 0.85, 0.1, 1.0) if "ASI" in label else Rgba(0.1, 0.9, 0.9, 1.0)
            mc.SetObject(f"{ROOT}/markers/{label}", Sphere(MARKER_RADIUS_M), rgba)
        # The camera as properties of the scene tree, so that the saved page keeps it: the
        # camera frame at the target, the camera offset in three.js axes (y up, z = -Drake y).
        mc.SetTransform("/Cameras/default", RigidTransform(aim))
        x, y, z = np.asarray(CAMERA_OFFSET_M) * max(1.0, 0.5 * length / BELT_SIZE_M[0])
        mc.SetProperty("/Cameras/default/rotated/<object>", "position", [x, z, -y])
        mc.SetProperty("/Grid", "visible", False)  # the belt is the floor that matters
        mc.SetProperty("/Axes", "visible", False)
        self.forget_sent()

    def forget_sent(self) -> None:
        """Forget which visibilities were sent: the next :meth:`show` sends every one (the
        first frame of a recording must hold them all)."""
        self._visible.clear()

    # ------------------------------------------------------------------ one sample
    def _show(self, path: str, visible: bool, time_s: float | None) -> None:
        if self._visible.get(path) is visible:
            return
        self._visible[path] = visible
        self.meshcat.SetProperty(path, "visible", visible, time_s)

    def _place(self, path: str, rot: np.ndarray, pos: np.ndarray, time_s: float | None) -> None:
        from pydrake.math import RigidTransform, RotationMatrix

        self.meshcat.SetTransform(path, RigidTransform(RotationMatrix(rot), pos), time_s)

    def _move(self, path: str, pos: np.ndarray, time_s: float | None) -> None:
        """Position only (a sphere's orientation does not show: half the recorded bytes)."""
        self.meshcat.SetProperty(path, "position", [float(v) for v in pos], time_s)

    def _segment(
        self, path: str, proximal: np.ndarray, distal: np.ndarray, ok: bool, time_s: float | None
    ) -> None:
        ok = ok and bool(np.isfinite(proximal).all() and np.isfinite(distal).all())
        self._show(path, ok, time_s)
        if ok:
            self._place(path, *segment_pose(proximal, distal), time_s)

    def show(
        self,
        markers: np.ndarray,
        poses: dict[str, LegPoses],
        i: int,
        pulse_width_us: dict[str, float],
        time_s: float | None = None,
    ) -> None:
        """Draw sample ``i`` of ``poses`` (from :func:`fesdiagram.view.poses.walk_poses`) with
        that sample's ``markers`` (3M,) [m] and per-channel ``pulse_width_us``; ``time_s``:
        the time in the recording (None: live only)."""
        for leg in LEGS:
            p, base = poses[leg], f"{ROOT}/{leg}"
            ok = bool(p.leg_ok[i])
            self._segment(f"{base}/thigh", p.hip[i], p.knee[i], ok, time_s)
            self._segment(f"{base}/shank", p.knee[i], p.ankle[i], ok, time_s)
            for muscle in ("ta", "gs"):
                ch = f"{muscle}_{leg}"
                level = int(muscle_level(pulse_width_us.get(ch, 0.0), self.setup.u_max_us[ch]))
                for k in range(len(MUSCLE_LEVELS)):
                    self._show(f"{base}/shank/{muscle}/level{k}", k == level, time_s)
            shoe_ok = bool(p.shoe_ok[i])
            self._show(f"{base}/shoe", shoe_ok, time_s)
            if shoe_ok:
                self._place(f"{base}/shoe", p.rotation[i], p.translation[i], time_s)
            self._clearance(base, p.lowest[i], float(p.clearance_m[i]), time_s)
        hips_ok = bool(poses["left"].leg_ok[i] and poses["right"].leg_ok[i])
        self._segment(f"{ROOT}/pelvis", poses["left"].hip[i], poses["right"].hip[i], hips_ok,
                      time_s)
        xyz = np.asarray(markers, dtype=float).reshape(-1, 3)
        for label, pos in zip(MARKER_LABELS, xyz, strict=True):
            path = f"{ROOT}/markers/{label}"
            seen = bool(np.isfinite(pos).all())
            self._show(path, seen, time_s)
            if seen:
                self._move(path, pos, time_s)

    def _clearance(
        self, base: str, lowest: np.ndarray, clearance_m: float, time_s: float | None
    ) -> None:
        ok = bool(np.isfinite(lowest).all() and np.isfinite(clearance_m))
        self._show(f"{base}/lowest", ok, time_s)
        low = ok and clearance_m < self.setup.c_min_m
        self._show(f"{base}/clearance/ok", ok and not low, time_s)
        self._show(f"{base}/clearance/low", low, time_s)
        if not ok:
            return

        self._move(f"{base}/lowest", lowest, time_s)
        n = self.setup.plane.normal
        rot = plane_rotation(n)
        length = max(abs(clearance_m), 1e-4)
        centre = lowest - 0.5 * clearance_m * n
        for kind in ("ok", "low"):
            self._place(f"{base}/clearance/{kind}", rot, centre, time_s)
            self.meshcat.SetProperty(
                f"{base}/clearance/{kind}/bar", "scale", [1.0, 1.0, length], time_s
            )
