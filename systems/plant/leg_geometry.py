"""Closed-form sagittal leg geometry: segment lengths, foot+shoe inertia, shoe point sets.

Sagittal plane of the lab: x forward, z up. Every segment angle is measured from the downward
vertical, positive when the distal end is forward of the proximal end (counter-clockwise seen
from the left, +y): thigh ``alpha_t`` (hip -> knee), shank ``alpha_s = alpha_t - knee_flexion``
(knee -> ankle). The shoe frame (x forward, z up, origin at the heel end of the flat sole, see
``systems/shoe.py``) is attached at the ankle and pitched by ``phi = alpha_s + ankle_dorsiflexion``
(toe up positive), so at a neutral ankle under a vertical shank the sole is flat on the ground.

A lab point of the shoe: ``p = ankle + R(phi) (s - s_ankle)`` with ``R(phi) = [[c, -s], [s, c]]``
acting on (x, z).

Anthropometric sources (fractions of body height H and mass M):

* thigh 0.245 H, shank 0.246 H (Drillis & Contini 1966 via Winter 2009, Fig. 4.1; *recalled*,
  fes-models-and-devices.md §1.6 and S32);
* foot mass 0.0137 M, CoM 0.4415 of foot length from the heel, sagittal radius of gyration
  0.257 foot length (de Leva 1996 male, via the BMClab table S31), foot length 0.152 H (S32);
* inter-ASIS distance 0.14 H (design: 0.245 m at 1.75 m, adult pelvis), hip joint centre
  0.19 IAD posterior, 0.30 IAD inferior and 0.14 IAD medial of each ASIS (Bell, Pedersen &
  Brand 1990, J Biomech 23:617; *recalled*);
* the lateral-malleolus marker (``ANK``): on the shank's distal end, which Dempster's segment
  definitions (via Winter, the BMClab table S31: the foot runs from the lateral malleolus to
  the 2nd metatarsal head) put at the ankle, so in the sagittal plane at the ankle joint
  centre; laterally half the malleolar width plus the marker's radius out from it, the offset
  by which Plug-in Gait places the ankle joint centre medially of ``ANK`` (Davis et al. 1991,
  Hum Mov Sci 10:575; *recalled*).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from systems.content_key import Memo

G = 9.81
"""Gravitational acceleration [m/s^2]."""

THIGH_FRACTION = 0.245
SHANK_FRACTION = 0.246
FOOT_LENGTH_FRACTION = 0.152
FOOT_MASS_FRACTION = 0.0137
FOOT_COM_FRACTION = 0.4415
FOOT_GYRATION_FRACTION = 0.257
IAD_FRACTION = 0.14
BELL_POSTERIOR, BELL_INFERIOR, BELL_MEDIAL = 0.19, 0.30, 0.14
ANKLE_MARKER_LATERAL_M = 0.040
"""Lateral offset of the lateral-malleolus marker from the ankle joint centre [m]: half the
malleolar width plus the marker's radius, (66 + 14) / 2 mm: ankle widths 63-69 mm in the two
Plug-in Gait sessions of tests/data that store them (test_small.c3d, walk.c3d, PROCESSING
``L/RAnkleWidth``), the 14 mm marker of Plug-in Gait."""
MTP_SLICE_M = 0.005
"""Half-width [m] of the slice of mesh vertices about the MTP line whose lowest point is the
toe hinge (the outsole bends about its underside)."""


class ShoeLike(Protocol):
    """What the walker needs of ``systems.shoe.ShoeModel``."""

    vertices: np.ndarray
    marker_positions: np.ndarray
    anterior_sole_points: np.ndarray
    ankle_position: np.ndarray
    length_m: float


def lower_hull_2d(points_xz: np.ndarray) -> np.ndarray:
    """Vertices of the 2-D convex hull of ``points_xz`` (n, 2) (Andrew's monotone chain).

    The minimum of any linear function over a point set is reached at a hull vertex, so the
    walker's contact and clearance minima need only these few points instead of the whole mesh.
    The chain runs on Python floats (the same IEEE doubles as numpy's, several times faster
    than indexing arrays point by point).
    """
    pts = np.unique(np.asarray(points_xz, dtype=float), axis=0)
    if len(pts) <= 2:
        return pts
    rows: list[list[float]] = pts.tolist()
    return np.array(_half_hull(rows)[:-1] + _half_hull(rows[::-1])[:-1])


def _half_hull(rows: list[list[float]]) -> list[list[float]]:
    """One half of the monotone chain over ``rows`` (sorted): counter-clockwise turns only."""
    chain: list[list[float]] = []
    for p in rows:
        while len(chain) >= 2:
            o, a = chain[-2], chain[-1]
            if (a[0] - o[0]) * (p[1] - o[1]) - (a[1] - o[1]) * (p[0] - o[0]) <= 0:
                chain.pop()
            else:
                break
        chain.append(p)
    return chain


@dataclass(frozen=True)
class FootInertia:
    """Foot + shoe as one rigid body about the ankle (sagittal)."""

    mass_kg: float
    com_xz_m: tuple[float, float]
    """CoM relative to the ankle, shoe frame (x, z) [m]."""
    inertia_about_ankle_kgm2: float

    @property
    def com_radius_m(self) -> float:
        return math.hypot(*self.com_xz_m)

    @property
    def com_angle_rad(self) -> float:
        return math.atan2(self.com_xz_m[1], self.com_xz_m[0])


def foot_inertia(
    height_m: float, mass_kg: float, shoe: ShoeLike, shoe_mass_kg: float
) -> FootInertia:
    """De Leva foot (0.0137 M, CoM 0.4415 L from the heel) plus the shoe, about the ankle.

    The anatomical foot is placed along the shoe's x axis starting at the heel end, at half the
    ankle height; the shoe's mass is spread over its mesh vertices (a thin-shell approximation).
    """
    ankle = np.asarray(shoe.ankle_position, dtype=float)
    foot_len = FOOT_LENGTH_FRACTION * height_m
    m_f = FOOT_MASS_FRACTION * mass_kg
    com_f = np.array([FOOT_COM_FRACTION * foot_len - ankle[0], 0.5 * ankle[2] - ankle[2]])
    i_f = m_f * (FOOT_GYRATION_FRACTION * foot_len) ** 2 + m_f * float(com_f @ com_f)
    verts = np.asarray(shoe.vertices, dtype=float)[:, [0, 2]] - ankle[[0, 2]]
    com_s = verts.mean(axis=0)
    i_s = shoe_mass_kg * float(np.mean(np.sum(verts**2, axis=1)))
    m = m_f + shoe_mass_kg
    com = (m_f * com_f + shoe_mass_kg * com_s) / m
    return FootInertia(m, (float(com[0]), float(com[1])), i_f + i_s)


@dataclass(frozen=True)
class ShoePoints:
    """The shoe points one leg needs each tick, relative to the ankle, shoe frame (x, z)."""

    markers_xz: np.ndarray
    """(4, 2) MTP1, MTP5, PP2, HEEL."""
    markers_y: np.ndarray
    """(4,) lateral coordinate of the markers relative to the ankle [m]."""
    sole_hull_xz: np.ndarray
    """(k, 2) hull of the mesh behind the MTP line: its lowest point is the stance contact."""
    anterior_hull_xz: np.ndarray
    """(j, 2) hull of the anterior sole points: its lowest point gives toe clearance (rigid
    shoe, toe hinge at 0: swing)."""
    mtp_xz: np.ndarray
    """(2,) the toe hinge: the sole's lowest point on the MTP line (see :func:`shoe_points`)."""
    anterior_rear_hull_xz: np.ndarray
    """(i, 2) hull of the anterior sole points behind the MTP line (rigid with the foot)."""
    toe_hull_xz: np.ndarray
    """(t, 2) hull of the anterior sole points in front of the MTP line and the hinge point,
    relative to the hinge ``mtp_xz`` (they turn with the toe hinge in stance)."""


_SHOE_POINTS: Memo[ShoePoints] = Memo()


def shoe_points(shoe: ShoeLike) -> ShoePoints:
    """Precompute the (few) points of a shoe the walker transforms each tick.

    Kept per process under the exact bytes of the shoe's arrays (``systems/content_key.py``):
    every recording a protocol worker builds wears the same shoes, and the hulls are most of a
    walker's build (read-only arrays: the result is shared)."""
    parts = (shoe.ankle_position, shoe.marker_positions, shoe.vertices, shoe.anterior_sole_points)
    return _SHOE_POINTS.get(
        tuple(np.asarray(p, dtype=float) for p in parts), lambda: _shoe_points(shoe)
    )


def _shoe_points(shoe: ShoeLike) -> ShoePoints:
    ankle = np.asarray(shoe.ankle_position, dtype=float)
    markers = np.asarray(shoe.marker_positions, dtype=float)
    verts = np.asarray(shoe.vertices, dtype=float)
    anterior = np.asarray(shoe.anterior_sole_points, dtype=float)
    # In push-off the toes bend at the metatarsophalangeal joints and the foot rolls over the
    # ball. The shoe is a rigid rear part plus a toe part hinged at the MTP line (the mean x of
    # the MTP1 and MTP5 markers): stance contact uses the rear part, and the walker bends the
    # toe part up about the hinge (the sole's lowest point on that line) just enough to keep it
    # on the belt (``docs/plant.md``, "Toe hinge").
    x_mtp = float(np.mean(markers[:2, 0]))
    behind = verts[verts[:, 0] <= x_mtp]
    near = verts[np.abs(verts[:, 0] - x_mtp) <= MTP_SLICE_M]
    if len(near) == 0:
        near = behind[np.argsort(np.abs(behind[:, 0] - x_mtp))[:1]]
    hinge = np.array([x_mtp, float(near[:, 2].min())])
    # The hinge is a point of the sole (between mesh vertices): part of the rear contact.
    behind = np.vstack([behind, [[hinge[0], 0.0, hinge[1]]]])
    ant_xz = anterior[:, [0, 2]]
    rear = np.vstack([ant_xz[ant_xz[:, 0] <= x_mtp], hinge[None, :]])
    toe = np.vstack([ant_xz[ant_xz[:, 0] > x_mtp], hinge[None, :]])
    return ShoePoints(
        markers_xz=markers[:, [0, 2]] - ankle[[0, 2]],
        markers_y=markers[:, 1] - ankle[1],
        sole_hull_xz=lower_hull_2d(behind[:, [0, 2]] - ankle[[0, 2]]),
        anterior_hull_xz=lower_hull_2d(ant_xz - ankle[[0, 2]]),
        mtp_xz=hinge - ankle[[0, 2]],
        anterior_rear_hull_xz=lower_hull_2d(rear - ankle[[0, 2]]),
        toe_hull_xz=lower_hull_2d(toe - hinge),
    )


@dataclass(frozen=True)
class BodyGeometry:
    """Segment lengths and pelvis landmarks of one participant [m]."""

    thigh_m: float
    shank_m: float
    ankle_height_m: float
    hip_half_width_m: float
    """Lateral distance of each hip joint centre from the mid-sagittal plane."""
    asis_from_hip_xz_m: tuple[float, float]
    """ASIS relative to the hip joint centre in the pelvis frame (anterior, superior)."""
    asis_lateral_from_hip_m: float

    @property
    def leg_length_m(self) -> float:
        """Hip joint centre to floor with the leg straight (for the dimensionless speed)."""
        return self.thigh_m + self.shank_m + self.ankle_height_m


def body_geometry(
    height_m: float,
    shoe: ShoeLike,
    thigh_fraction: float = THIGH_FRACTION,
    shank_fraction: float = SHANK_FRACTION,
) -> BodyGeometry:
    """Segment lengths (fractions of the height [m]: Winter/Drillis-Contini by default, the
    participant's ``segments``) and Bell's hip centre."""
    iad = IAD_FRACTION * height_m
    return BodyGeometry(
        thigh_m=thigh_fraction * height_m,
        shank_m=shank_fraction * height_m,
        ankle_height_m=float(shoe.ankle_position[2]),
        hip_half_width_m=(0.5 - BELL_MEDIAL) * iad,
        asis_from_hip_xz_m=(BELL_POSTERIOR * iad, BELL_INFERIOR * iad),
        asis_lateral_from_hip_m=BELL_MEDIAL * iad,
    )
