"""Generate the packaged default shoe: ``systems/data/default_shoe.obj`` + ``default_shoe.yaml``.

Run from the repository root (deterministic: no randomness, same files every time)::

    .venv/bin/python tools/make_default_shoe.py

The shoe stands in for the paper's 3D scan (EinScan HX) when no scan of the participant's own
shoe is available. It is a plausible adult **right** running shoe, built as a closed, watertight
triangulated surface (a lofted tube with one pole at each end), in the shoe frame of
:mod:`systems.shoe`: x forward (heel -> toe), y to the wearer's left, z up, metres, origin at
the heel end of the sole on the plane the unloaded shoe stands on.

Dimensions (typical of an EU 42-43 / US 9 men's trainer; a shoe is about 2-3 cm longer than the
foot it holds):

- length 290 mm, width 100 mm across the ball, 70 mm at the heel;
- outsole flat (z = 0) from a small heel bevel to 70 % of the length, then a toe spring that
  lifts the sole quadratically to 15 mm at the toe tip over the front 30 %;
- sole (outsole + midsole) 25 mm thick at the heel, 15 mm at the ball; the upper rises to
  about 95 mm at the instep and falls to about 40 mm over the toe box.

Markers (14 mm spheres, so each centre sits 7 mm off the upper surface along its normal):
MTP1 over the first metatarsal head (medial, +y on a right shoe), MTP5 over the fifth
(lateral, -y), PP2 on the toe box over the second proximal phalanx, HEEL on the heel counter.
The metatarsal heads sit at about 73 % (first) and 63 % (fifth) of foot length from the heel and
the second proximal phalanx at about 85 % (foot-proportion data in Winter, *Biomechanics and
Motor Control of Human Movement*, 4th ed., 2009, ch. 4); the foot here is 260 mm long and starts
10 mm in front of the shoe's heel end. HEEL and PP2 lie on the line y = 0: the foot's long axis
(heel centre -> second toe), which is how :mod:`systems.shoe` defines the shoe's x axis for a
scan.

Ankle joint centre: 60 mm in front of the shoe's heel end and 90 mm above the ground, i.e. the
barefoot ankle height of an adult (about 0.039 x body height = 66 mm for 1.70 m, Winter 2009,
Fig. 4.1 segment proportions; de Leva 1996, J Biomech 29:1223, places the ankle joint centre
about 23 % of foot length in front of the heel) plus the 25 mm heel sole.

The sidecar stores marker centres in millimetres (``units: mm``); the OBJ is in metres
(``mesh_units: m``), what Drake and meshcat expect.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh
import yaml
from scipy.interpolate import PchipInterpolator

LENGTH_M = 0.290
TOE_SPRING_M = 0.015
TOE_SPRING_START = 0.70  # fraction of length where the toe spring begins
MARKER_OFFSET_M = 0.007  # 14 mm sphere: centre 7 mm off the surface
NUM_STATIONS = 72  # rings along x (plus the two poles)
NUM_AROUND = 48  # vertices per ring
FOOT_START_M = 0.010  # the foot's heel sits 10 mm in front of the shoe's heel end
FOOT_LENGTH_M = 0.260
ANKLE_M = (0.060, 0.0, 0.090)

OUT_DIR = Path(__file__).resolve().parents[1] / "systems" / "data"


def _half_width(x: np.ndarray) -> np.ndarray:
    """Half-width of the outline [m] at x: heel 35 mm, waist 38 mm, ball 50 mm, round toe."""
    knots = np.array([0.0, 0.06, 0.12, 0.45, 0.62, 0.70]) * LENGTH_M
    vals = np.array([0.028, 0.035, 0.036, 0.038, 0.048, 0.050])
    w = PchipInterpolator(knots, vals)(np.clip(x, 0.0, TOE_SPRING_START * LENGTH_M))
    # elliptical toe box over the front 30 %
    s = np.clip((x - TOE_SPRING_START * LENGTH_M) / ((1 - TOE_SPRING_START) * LENGTH_M), 0, 1)
    w = np.where(x > TOE_SPRING_START * LENGTH_M, 0.050 * np.sqrt(np.clip(1 - s**2, 0, 1)), w)
    # rounded heel in plan view (radius about 30 mm)
    r = 0.03
    heel = np.sqrt(np.clip(1 - ((r - x) / r) ** 2, 0, 1))
    return np.where(x < r, w * heel, w)


def _centre_y(x: np.ndarray) -> np.ndarray:
    """Outline centre line [m]: the forefoot bulges medially (+y on a right shoe)."""
    knots = np.array([0.0, 0.30, 0.55, 0.72, 0.86, 1.0]) * LENGTH_M
    vals = np.array([0.0, 0.0, 0.004, 0.008, 0.0, -0.006])
    return PchipInterpolator(knots, vals)(x)


def _bottom_z(x: np.ndarray) -> np.ndarray:
    """Outsole height [m]: flat at 0, toe spring rising to 15 mm at the tip."""
    s = np.clip((x - TOE_SPRING_START * LENGTH_M) / ((1 - TOE_SPRING_START) * LENGTH_M), 0, 1)
    return TOE_SPRING_M * s**2


def _top_z(x: np.ndarray) -> np.ndarray:
    """Height of the upper [m]: heel counter, instep, toe box."""
    knots = np.array([0.0, 0.06, 0.30, 0.50, 0.70, 0.85, 1.0]) * LENGTH_M
    vals = np.array([0.080, 0.088, 0.095, 0.080, 0.060, 0.048, 0.036])
    return PchipInterpolator(knots, vals)(x)


def _end_factor(x: np.ndarray) -> np.ndarray:
    """Vertical rounding at the ends: heel radius 12 mm, toe radius 30 mm (1 inside)."""
    f = np.ones_like(x)
    rh, rt = 0.012, 0.030
    f = np.where(x < rh, np.sqrt(np.clip(1 - ((rh - x) / rh) ** 2, 0, 1)), f)
    xt = LENGTH_M - rt
    f = np.where(x > xt, np.sqrt(np.clip(1 - ((x - xt) / rt) ** 2, 0, 1)), f)
    return f


def build_mesh() -> trimesh.Trimesh:
    """The lofted shoe surface: rings of super-elliptic cross-sections between two poles."""
    t = np.linspace(0.0, 1.0, NUM_STATIONS + 2)[1:-1]
    x = LENGTH_M * (1 - np.cos(np.pi * t)) / 2  # denser near the rounded ends
    w = _half_width(x)
    cy = _centre_y(x)
    zb, zt = _bottom_z(x), _top_z(x)
    f = _end_factor(x)
    h_full = (zt - zb) / 2
    zm = zb + h_full
    h = h_full * f
    phi = np.linspace(0.0, 2 * np.pi, NUM_AROUND, endpoint=False) - np.pi / 2  # start at bottom
    c, s = np.cos(phi), np.sin(phi)
    # bottom half: nearly flat sole (super-ellipse exponent 8); top half: rounded upper (2.5)
    p = np.where(s < 0, 8.0, 2.5)
    cy_e = np.sign(c) * np.abs(c) ** (2 / p)
    sz_e = np.sign(s) * np.abs(s) ** (2 / p)
    sz_e = np.where(sz_e < -0.97, -1.0, sz_e)  # a flat tread band across most of the width
    ys = cy[:, None] + w[:, None] * cy_e[None, :]
    zs = zm[:, None] + h[:, None] * sz_e[None, :]
    xs = np.repeat(x[:, None], NUM_AROUND, axis=1)
    rings = np.stack([xs, ys, zs], axis=-1).reshape(-1, 3)
    heel_pole = np.array([[0.0, 0.0, zm[0]]])
    toe_pole = np.array([[LENGTH_M, _centre_y(np.array([LENGTH_M]))[0], zm[-1]]])
    vertices = np.vstack([rings, heel_pole, toe_pole])
    ih, it = len(rings), len(rings) + 1
    faces = []
    m = NUM_AROUND
    for i in range(NUM_STATIONS - 1):
        for j in range(m):
            a, b = i * m + j, i * m + (j + 1) % m
            c2, d = (i + 1) * m + j, (i + 1) * m + (j + 1) % m
            faces += [[a, c2, b], [b, c2, d]]
    last = (NUM_STATIONS - 1) * m
    for j in range(m):
        faces.append([ih, j, (j + 1) % m])
        faces.append([it, last + (j + 1) % m, last + j])
    mesh = trimesh.Trimesh(vertices=vertices, faces=np.array(faces), process=True)
    trimesh.repair.fix_normals(mesh)  # outward normals
    if not mesh.is_watertight or mesh.volume <= 0:
        raise RuntimeError("generated shoe mesh is not a closed, outward-facing surface")
    return mesh


def _ray_hit(mesh: trimesh.Trimesh, origin: np.ndarray, direction: np.ndarray) -> tuple:
    """First intersection of a ray with the mesh (Moller-Trumbore) and that face's normal."""
    d = direction / np.linalg.norm(direction)
    tri = mesh.triangles
    e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    pv = np.cross(d, e2)
    det = np.einsum("ij,ij->i", e1, pv)
    ok = np.abs(det) > 1e-12
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    tv = origin - tri[:, 0]
    u = np.einsum("ij,ij->i", tv, pv) * inv
    qv = np.cross(tv, e1)
    v = (qv @ d) * inv
    dist = np.einsum("ij,ij->i", e2, qv) * inv
    hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (dist > 0)
    k = np.flatnonzero(hit)[np.argmin(dist[hit])]
    return origin + dist[k] * d, mesh.face_normals[k]


def marker_centres(mesh: trimesh.Trimesh) -> dict[str, np.ndarray]:
    """Marker centres [m]: surface point of a ray from inside, plus 7 mm along the normal."""
    fx = FOOT_START_M
    fl = FOOT_LENGTH_M
    specs = {
        # label: (ray origin inside the shoe, ray direction)
        "MTP1": ((fx + 0.73 * fl, 0.0, 0.035), (0.0, 1.0, 0.7)),
        "MTP5": ((fx + 0.63 * fl, 0.0, 0.030), (0.0, -1.0, 0.7)),
        "PP2": ((fx + 0.85 * fl, 0.0, 0.025), (0.0, 0.0, 1.0)),
        "HEEL": ((0.06, 0.0, 0.045), (-1.0, 0.0, 0.0)),
    }
    out = {}
    for label, (o, d) in specs.items():
        point, normal = _ray_hit(mesh, np.array(o), np.array(d))
        out[label] = point + MARKER_OFFSET_M * normal
    return out


def main() -> None:
    mesh = build_mesh()
    markers = marker_centres(mesh)
    OUT_DIR.mkdir(parents=True, exist_ok=True)
    mesh_path = OUT_DIR / "default_shoe.obj"
    mesh.export(mesh_path, file_type="obj", include_normals=False, digits=6)
    sidecar = {
        "units": "mm",
        "mesh_units": "m",
        "frame": "shoe",
        "side": "right",
        "markers": {k: [round(float(c) * 1000, 3) for c in v] for k, v in markers.items()},
        "ankle": [round(c * 1000, 3) for c in ANKLE_M],
    }
    header = (
        "# Default shoe marker centres (right shoe). GENERATED by tools/make_default_shoe.py;\n"
        "# do not edit by hand, rerun the script. Shoe frame: x heel->toe, y left, z up,\n"
        "# origin at the heel end of the sole on the ground plane.\n"
    )
    yaml_path = OUT_DIR / "default_shoe.yaml"
    yaml_path.write_text(header + yaml.safe_dump(sidecar, sort_keys=False, default_flow_style=None))
    lo, hi = mesh.bounds
    print(f"wrote {mesh_path} ({len(mesh.vertices)} vertices, {len(mesh.faces)} faces)")
    print(f"wrote {yaml_path}")
    print(f"bounds [m]: min {np.round(lo, 4)}, max {np.round(hi, 4)}; volume {mesh.volume:.6f} m^3")
    for k, v in markers.items():
        print(f"  {k}: {np.round(v * 1000, 1)} mm")


if __name__ == "__main__":
    main()
