"""The shoe: scanned surface, marker centres, anterior sole points, and marker registration.

The paper scans each shoe with its reflective markers on (EinScan HX), so one scan gives the
shoe's surface and the marker centres in the same frame. Toe clearance is then computed by
registering the scan to the live shoe markers (the least-squares rigid fit of
``systems/rigid_fit.py``) and taking the
anterior half of the scanned sole (``docs/method.md``, "Toe clearance").

**Shoe frame** (every attribute of :class:`ShoeModel`): x forward (heel -> toe, along the foot's
long axis: heel centre -> second toe), y to the wearer's left, z up, metres; origin at the heel
end of the sole on the plane the unloaded shoe stands on. So the flat part of the sole is at
z = 0 and the toe spring lifts the toe tip above it.

**Scan input.** A mesh in any format trimesh reads (OBJ, STL, PLY, ...) and a YAML sidecar::

    units: mm              # units of the marker coordinates (mm, cm or m); required
    mesh_units: mm         # optional, default = units
    frame: scan            # "scan" (default): estimate the shoe frame; "shoe": already in it
    side: right            # optional, left / right (informative; default right)
    markers:               # marker centres (not surface points); >= 3 of the four
      MTP1: [x, y, z]
      MTP5: [x, y, z]
      PP2: [x, y, z]
      HEEL: [x, y, z]
    ankle: [x, y, z]       # optional: ankle joint centre

Labels are the :data:`systems.markers.FOOT_MARKERS` names or the layout's aliases (``HEE``,
``FM1``, ``TOE``, with or without a side prefix). With ``frame: scan`` the shoe frame is found
from the scan: z is the inward normal of the plane the shoe stands on (the largest face of the
mesh's convex hull facing away from the markers, with the faces coplanar with it), x is the
HEEL -> PP2 direction projected on that plane, and the origin is the heel end of the mesh on
the line through HEEL.
"""

from __future__ import annotations

import copy
import functools
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import trimesh
import yaml

from systems.content_key import cleared_with_memos
from systems.markers import FOOT_MARKERS, canonical_label, check_leg
from systems.rigid_fit import rigid_fit

DATA_DIR = Path(__file__).resolve().parent / "data"
DEFAULT_MESH = DATA_DIR / "default_shoe.obj"
DEFAULT_SIDECAR = DATA_DIR / "default_shoe.yaml"

_UNITS = {"mm": 1e-3, "cm": 1e-2, "m": 1.0}
_FRAMES = ("scan", "shoe")


@dataclass(frozen=True)
class ShoeParams:
    """How the anterior sole points are selected from the scan.

    Attributes:
        sole_height_m: a mesh point is a sole point when it lies within this height [m] above
            the lowest mesh point in its slice along x (slices ``slice_m`` long), i.e. within
            ``sole_height_m`` of the local sole surface (which follows the toe spring). The
            paper does not give a value; 10 mm keeps the outsole and its lower edge and leaves
            out the upper. Range (0, 0.05].
        anterior_fraction: the front part of the shoe used for clearance, as a fraction of the
            shoe length from the toe tip; 0.5 = the anterior half (the paper). Range (0, 1].
        slice_m: length of the slices along x [m] used to find the local sole surface.
            Range (0, 0.05].
        max_sole_z_m: sole points must also lie at most this high [m] above the ground plane
            of the shoe frame (z = 0): the toe spring plus the sole edge. 40 mm (default)
            catches a scan whose frame or units are wrong, or that has no sole. Range (0, 0.1].
    """

    sole_height_m: float = 0.010
    anterior_fraction: float = 0.5
    slice_m: float = 0.005
    max_sole_z_m: float = 0.040

    def __post_init__(self) -> None:
        if not (0.0 < self.sole_height_m <= 0.05):
            raise ValueError(f"sole_height_m: got {self.sole_height_m}, must be in (0, 0.05] m")
        if not (0.0 < self.anterior_fraction <= 1.0):
            raise ValueError(
                f"anterior_fraction: got {self.anterior_fraction}, must be in (0, 1]"
            )
        if not (0.0 < self.slice_m <= 0.05):
            raise ValueError(f"slice_m: got {self.slice_m}, must be in (0, 0.05] m")
        if not (0.0 < self.max_sole_z_m <= 0.1):
            raise ValueError(f"max_sole_z_m: got {self.max_sole_z_m}, must be in (0, 0.1] m")


@dataclass(frozen=True)
class Registration:
    """A rigid fit of the shoe to measured markers: ``p_lab = rotation @ p_shoe + translation``.

    Attributes:
        rotation: (3, 3) rotation matrix, shoe frame -> lab frame.
        translation: (3,) position of the shoe-frame origin in the lab frame [m].
        residual_m: RMS distance [m] between the fitted and the measured marker centres.
        num_markers: number of markers used in the fit (>= 3).
    """

    rotation: np.ndarray
    translation: np.ndarray
    residual_m: float
    num_markers: int


def _foot_label(raw: Any, sidecar: str) -> str:
    """Map a sidecar marker label (layout name or alias, side prefix optional) to FOOT_MARKERS."""
    text = str(raw).strip().upper()
    if text in FOOT_MARKERS:
        return text
    for candidate in (text, "R" + text):
        try:
            canonical = canonical_label(candidate).canonical
        except ValueError:
            continue
        name = canonical[1:]
        if name in FOOT_MARKERS:
            return name
    raise ValueError(
        f"{sidecar}: markers: unknown marker label {raw!r}; allowed are {FOOT_MARKERS} or "
        "their layout aliases (e.g. HEE, CAL, FM1, MT5, TOE), optionally side-prefixed"
    )


def _xyz(value: Any, what: str, sidecar: str) -> np.ndarray:
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        a = np.array([])
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ValueError(
            f"{sidecar}: {what}: got {value!r}, must be three finite numbers [x, y, z]"
        )
    return a


def _check_spread(markers: np.ndarray, where: str) -> None:
    """Raise unless the present markers span a plane (a rigid fit needs 3 off one line)."""
    pts = markers[~np.isnan(markers).any(axis=1)]
    spread = np.linalg.svd(pts - pts.mean(axis=0), compute_uv=False)
    if spread[1] < 0.01:
        raise ValueError(
            f"{where}: the markers are (nearly) collinear (second singular value "
            f"{spread[1]:.4f} m, must be >= 0.01 m); a rigid fit needs three markers off one line"
        )


def _read_sidecar(path: Path) -> dict[str, Any]:
    """Parse and validate the YAML sidecar; coordinates returned in metres (scan frame).

    Parsed once per (file, modification time, size) in a process, like :func:`_read_mesh`
    (a protocol worker reads the packaged sidecar about six times per recording); every caller
    gets its own copy."""
    if not path.is_file():
        raise ValueError(f"markers_yaml_path: file {str(path)!r} does not exist")
    stat = path.stat()
    return copy.deepcopy(_parse_sidecar(str(path), stat.st_mtime_ns, stat.st_size))


@cleared_with_memos
@functools.lru_cache(maxsize=8)
def _parse_sidecar(name: str, mtime_ns: int, size: int) -> dict[str, Any]:
    """The body of :func:`_read_sidecar` (``mtime_ns`` and ``size`` are the cache key only)."""
    path = Path(name)
    try:
        doc = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise ValueError(f"markers_yaml_path: {name!r} is not valid YAML: {exc}") from None
    if not isinstance(doc, dict):
        raise ValueError(f"{name}: got {type(doc).__name__}, must be a mapping with 'markers'")
    units = doc.get("units")
    if units not in _UNITS:
        raise ValueError(f"{name}: units: got {units!r}, allowed values are {tuple(_UNITS)}")
    mesh_units = doc.get("mesh_units", units)
    if mesh_units not in _UNITS:
        raise ValueError(
            f"{name}: mesh_units: got {mesh_units!r}, allowed values are {tuple(_UNITS)}"
        )
    frame = doc.get("frame", "scan")
    if frame not in _FRAMES:
        raise ValueError(f"{name}: frame: got {frame!r}, allowed values are {_FRAMES}")
    side = doc.get("side", "right")
    try:
        check_leg(side)
    except ValueError:
        raise ValueError(
            f"{name}: side: got {side!r}, allowed values are ('left', 'right')"
        ) from None
    raw_markers = doc.get("markers")
    if not isinstance(raw_markers, dict):
        raise ValueError(
            f"{name}: markers: got {raw_markers!r}, must be a mapping label -> [x, y, z]"
        )
    scale = _UNITS[units]
    markers = np.full((len(FOOT_MARKERS), 3), np.nan)
    for raw, value in raw_markers.items():
        label = _foot_label(raw, name)
        i = FOOT_MARKERS.index(label)
        if not np.isnan(markers[i, 0]):
            raise ValueError(f"{name}: markers: {raw!r} is a second entry for {label}")
        markers[i] = _xyz(value, f"markers: {raw}", name) * scale
    count = int(np.sum(~np.isnan(markers[:, 0])))
    if count < 3:
        raise ValueError(
            f"{name}: markers: got {count} shoe markers, need >= 3 of {FOOT_MARKERS} "
            "(a rigid registration needs three non-collinear points)"
        )
    _check_spread(markers, f"{name}: markers")
    ankle = doc.get("ankle")
    ankle_m = None if ankle is None else _xyz(ankle, "ankle", name) * scale
    unknown = set(doc) - {"units", "mesh_units", "frame", "side", "markers", "ankle"}
    if unknown:
        raise ValueError(
            f"{name}: unknown keys {sorted(unknown)}; allowed keys are units, mesh_units, "
            "frame, side, markers, ankle"
        )
    return {
        "mesh_scale": _UNITS[mesh_units],
        "frame": frame,
        "side": side,
        "markers": markers,
        "ankle": ankle_m,
    }


def _stance_frame(
    vertices: np.ndarray, markers: np.ndarray, sidecar: str
) -> tuple[np.ndarray, np.ndarray]:
    """Rotation R (rows = shoe axes in scan coordinates) and origin o: p_shoe = R (p - o)."""
    i_heel, i_pp2 = FOOT_MARKERS.index("HEEL"), FOOT_MARKERS.index("PP2")
    if np.isnan(markers[i_heel, 0]) or np.isnan(markers[i_pp2, 0]):
        raise ValueError(
            f"{sidecar}: frame: 'scan' needs the HEEL and PP2 markers to define the forward "
            "axis; add them or give the scan already in the shoe frame with frame: shoe"
        )
    hull = trimesh.convex.convex_hull(vertices)
    centre = hull.centroid
    up_hint = np.nanmean(markers, axis=0) - centre
    normals = hull.face_normals
    areas = hull.area_faces
    # faces looking away from the markers (within 60 deg of straight down from them)
    down = normals @ (up_hint / np.linalg.norm(up_hint)) < -0.5
    if not np.any(down):
        raise ValueError(f"{sidecar}: cannot find the sole: every hull face faces the markers")
    k = np.flatnonzero(down)[np.argmax(areas[down])]
    # the stance plane: the largest downward hull face and the faces coplanar with it
    # (normal within 3 degrees, corners within 0.2 mm of its plane), area-weighted
    off = hull.triangles @ normals[k] - normals[k] @ hull.triangles[k, 0]
    flat = np.abs(off).max(axis=1) < 2e-4
    close = down & flat & (normals @ normals[k] > math.cos(math.radians(3.0)))
    n = (normals[close] * areas[close, None]).sum(axis=0)
    ez = -n / np.linalg.norm(n)
    fwd = markers[i_pp2] - markers[i_heel]
    fwd = fwd - (fwd @ ez) * ez
    if np.linalg.norm(fwd) < 1e-3:
        raise ValueError(f"{sidecar}: HEEL and PP2 are on one vertical line; no forward axis")
    ex = fwd / np.linalg.norm(fwd)
    ey = np.cross(ez, ex)
    rot = np.vstack([ex, ey, ez])
    local = vertices @ rot.T
    heel_local = rot @ markers[i_heel]
    origin_local = np.array([local[:, 0].min(), heel_local[1], local[:, 2].min()])
    return rot, rot.T @ origin_local


def select_anterior_sole(
    vertices: np.ndarray, params: ShoeParams, length_m: float
) -> np.ndarray:
    """Mesh points of the anterior sole (shoe frame): front part, near the local sole surface.

    A point is kept when ``x >= x_toe - anterior_fraction * length`` and it lies within
    ``sole_height_m`` above the lowest mesh point of its ``slice_m``-long slice along x, and
    at most ``max_sole_z_m`` above the shoe frame's ground (z = 0).
    """
    x = vertices[:, 0]
    x_front = x.max() - params.anterior_fraction * length_m
    front = vertices[x >= x_front]
    if len(front) == 0:
        return front
    bins = np.floor((front[:, 0] - x_front) / params.slice_m).astype(int)
    low = np.full(bins.max() + 1, np.inf)
    np.minimum.at(low, bins, front[:, 2])
    keep = (front[:, 2] <= low[bins] + params.sole_height_m) & (front[:, 2] <= params.max_sole_z_m)
    return front[keep]


@cleared_with_memos
@functools.lru_cache(maxsize=8)
def _read_mesh(path: str, mtime_ns: int, size: int) -> tuple[np.ndarray, np.ndarray]:
    """A mesh file's (vertices (n, 3), faces (f, 3)), read-only, as trimesh reads them.

    Cached per (file, modification time, size): a protocol worker builds about six shoes per
    recording from the same packaged mesh, and reading it is most of their cost (about 20 ms
    each); a changed file is read again. ``mtime_ns`` and ``size`` are the cache key only."""
    try:
        mesh = trimesh.load(path, force="mesh")
    except Exception as exc:  # trimesh raises many types for unreadable files
        raise ValueError(f"mesh_path: {path!r} is not a mesh trimesh can read: {exc}") from None
    vertices = np.array(getattr(mesh, "vertices", np.empty((0, 3))), dtype=float)
    faces = np.array(getattr(mesh, "faces", np.empty((0, 3), int)))
    vertices.flags.writeable = False
    faces.flags.writeable = False
    return vertices, faces


class ShoeModel:
    """A shoe scan in the shoe frame (see module docstring): surface, markers, sole, ankle.

    Attributes:
        vertices: (n, 3) mesh vertices [m], shoe frame.
        faces: (f, 3) triangle vertex indices.
        marker_positions: (4, 3) marker centres [m] in FOOT_MARKERS order (MTP1, MTP5, PP2,
            HEEL); a row of NaN for a marker the sidecar does not list.
        anterior_sole_points: (k, 3) sole points of the anterior part [m] (see ShoeParams).
        ankle_position: (3,) ankle joint centre [m], or NaN if the sidecar gives none.
        length_m: heel-to-toe length [m] (extent of the mesh along x).
        leg: "left" or "right".
        params: the ShoeParams used for the sole selection.
        source: where the shoe came from (file names), for logs.
    """

    def __init__(
        self,
        vertices: np.ndarray,
        faces: np.ndarray,
        marker_positions: np.ndarray,
        ankle_position: np.ndarray | None = None,
        *,
        leg: str = "right",
        params: ShoeParams = ShoeParams(),  # noqa: B008 (frozen dataclass)
        source: str = "",
    ) -> None:
        """Build from arrays already in the shoe frame [m]; prefer :meth:`load`, :meth:`default`."""
        name = source or "ShoeModel"
        self.vertices = np.array(vertices, dtype=float)
        self.faces = np.array(faces, dtype=np.int64)
        if self.vertices.ndim != 2 or self.vertices.shape[1] != 3 or len(self.vertices) < 4:
            raise ValueError(
                f"{name}: vertices: got shape {self.vertices.shape}, must be (n >= 4, 3)"
            )
        if not np.all(np.isfinite(self.vertices)):
            raise ValueError(f"{name}: vertices: must all be finite")
        self.marker_positions = np.array(marker_positions, dtype=float).reshape(
            len(FOOT_MARKERS), 3
        )
        present = ~np.isnan(self.marker_positions).any(axis=1)
        if int(present.sum()) < 3:
            raise ValueError(
                f"{name}: marker_positions: got {int(present.sum())} markers, need >= 3 of "
                f"{FOOT_MARKERS}"
            )
        _check_spread(self.marker_positions, f"{name}: marker_positions")
        self.ankle_position = (
            np.full(3, np.nan) if ankle_position is None else np.array(ankle_position, float)
        )
        self.leg = check_leg(leg)
        self.params = params
        self.source = source
        self.length_m = float(np.ptp(self.vertices[:, 0]))
        if not (0.05 <= self.length_m <= 0.6):
            raise ValueError(
                f"{name}: shoe length: got {self.length_m:.4f} m along x, must be in "
                "[0.05, 0.6] m (check the units and the frame)"
            )
        self.anterior_sole_points = select_anterior_sole(self.vertices, params, self.length_m)
        if len(self.anterior_sole_points) == 0:
            raise ValueError(
                f"{name}: anterior_sole_points: got 0 sole points in the front "
                f"{params.anterior_fraction} of the shoe at most max_sole_z_m "
                f"({params.max_sole_z_m} m, allowed (0, 0.1]) above the ground z = 0; the mesh "
                "needs a sole there (check the scan, its units and its frame)"
            )
        self._present = present

    # ------------------------------------------------------------------ construction
    @classmethod
    def load(
        cls,
        mesh_path: str | Path,
        markers_yaml_path: str | Path,
        params: ShoeParams = ShoeParams(),  # noqa: B008 (frozen dataclass)
    ) -> ShoeModel:
        """Load a scan (mesh + YAML sidecar of marker centres) and express it in the shoe frame.

        Raises ``ValueError`` naming the file, the entry, its value and what is allowed.
        """
        mesh_path, sidecar_path = Path(mesh_path), Path(markers_yaml_path)
        side = _read_sidecar(sidecar_path)
        if not mesh_path.is_file():
            raise ValueError(f"mesh_path: file {str(mesh_path)!r} does not exist")
        stat = mesh_path.stat()
        vertices, faces = _read_mesh(str(mesh_path.resolve()), stat.st_mtime_ns, stat.st_size)
        if len(vertices) < 4:
            raise ValueError(
                f"mesh_path: {str(mesh_path)!r} has {len(vertices)} vertices, need >= 4"
            )
        vertices = vertices * side["mesh_scale"]
        markers, ankle = side["markers"], side["ankle"]
        if side["frame"] == "scan":
            rot, origin = _stance_frame(vertices, markers, str(sidecar_path))
            vertices = (vertices - origin) @ rot.T
            markers = (markers - origin) @ rot.T
            ankle = None if ankle is None else rot @ (ankle - origin)
        return cls(
            vertices,
            faces,
            markers,
            ankle,
            leg=side["side"],
            params=params,
            source=f"{mesh_path} + {sidecar_path}",
        )

    @classmethod
    def default(cls, leg: str = "right", params: ShoeParams = ShoeParams()) -> ShoeModel:  # noqa: B008
        """The packaged default shoe (right; the left one is its mirror image in y).

        Generated by ``tools/make_default_shoe.py``: 290 mm long, 100 mm wide, 15 mm toe spring.
        """
        shoe = cls.load(DEFAULT_MESH, DEFAULT_SIDECAR, params)
        return shoe if check_leg(leg) == shoe.leg else shoe.mirrored()

    def mirrored(self) -> ShoeModel:
        """The mirror image in y (a left shoe from a right one and vice versa)."""
        flip = np.array([1.0, -1.0, 1.0])
        return ShoeModel(
            self.vertices * flip,
            self.faces[:, ::-1],  # keep outward normals after the reflection
            self.marker_positions * flip,
            self.ankle_position * flip,
            leg="left" if self.leg == "right" else "right",
            params=self.params,
            source=f"mirror of {self.source}",
        )

    # ------------------------------------------------------------------ registration
    def register(self, measured: np.ndarray) -> Registration:
        """Rigid fit of the shoe's markers onto measured lab-frame markers.

        ``measured``: (4, 3) [m] in FOOT_MARKERS order; a row with any NaN is a missing marker.
        Uses every marker present in both the model and the measurement; raises ``ValueError``
        when fewer than 3 remain.
        """
        y = np.asarray(measured, dtype=float).reshape(len(FOOT_MARKERS), 3)
        use = self._present & ~np.isnan(y).any(axis=1)
        k = int(use.sum())
        if k < 3:
            raise ValueError(f"measured: got {k} usable shoe markers, need >= 3")
        r, t, rms = rigid_fit(self.marker_positions[use], y[use])
        return Registration(rotation=r, translation=t, residual_m=rms, num_markers=k)

    def markers_in_lab(self, rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
        """Marker centres (4, 3) [m] in the lab frame for a shoe pose ``p_lab = R p + t``."""
        return self.marker_positions @ np.asarray(rotation).T + np.asarray(translation)

    def to_trimesh(self) -> trimesh.Trimesh:
        """The shoe surface as a trimesh (shoe frame, metres), e.g. to export an OBJ for Drake."""
        return trimesh.Trimesh(self.vertices, self.faces, process=False)

    def __repr__(self) -> str:
        return (
            f"ShoeModel(leg={self.leg!r}, length_m={self.length_m:.3f}, "
            f"vertices={len(self.vertices)}, anterior_sole_points="
            f"{len(self.anterior_sole_points)}, source={self.source!r})"
        )


def participant_shoes(shoe_mesh: str = "", shoe_markers: str = "") -> dict[str, ShoeModel]:
    """A participant's shoes by leg: their scan (``shoe_mesh`` with its marker sidecar
    ``shoe_markers``, the right shoe; the left one is its mirror image) or, with no scan, the
    packaged default shoe. The one definition the simulated walker, the controller, the
    calibrations, the simulated lab and the 3D view use (``Participant.shoe_mesh``,
    ``shoe_markers``). Raises ``ValueError`` for a scan or sidecar that cannot be read."""
    if shoe_mesh:
        right = ShoeModel.load(shoe_mesh, shoe_markers)
        return {"left": right.mirrored(), "right": right}
    return {"left": ShoeModel.default("left"), "right": ShoeModel.default("right")}
