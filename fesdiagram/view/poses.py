"""Per-sample poses of the drawn walk, from the logged markers alone (any log: simulated,
replayed or hardware).

- **Shoe**: the least-squares rigid fit of the shoe's marker centres onto the foot markers
  (``systems/rigid_fit.py``, the clearance estimator's fit), with every marker present in both
  (>= 3; fewer: the shoe is not drawn in that sample).
- **Ankle**: the shoe's ankle point (its sidecar's ``ankle``) carried by that fit. Where the
  shoe cannot be fitted (fewer than 3 shoe markers, e.g. a recording with only the heel and
  toe markers) the leg is still drawn: from the lateral-malleolus marker (ANK) where it is
  seen, the ankle joint centre ``ANKLE_MARKER_LATERAL_M`` medial of it (Plug-in Gait's rule,
  ``systems/plant/leg_geometry.py``), else, where HEEL and PP2 are seen, the default shoe's
  ankle offset from its HEEL marker (``HEEL_TO_ANKLE_M``: along the heel-to-toe line and up);
  the shoe, its lowest point and clearance are then not drawn.
- **Hip**: Bell's hip joint centre from the two ASIS markers (0.19 IAD posterior, 0.30 IAD
  inferior, 0.14 IAD medial of each ASIS, IAD the measured inter-ASIS distance; Bell,
  Pedersen & Brand 1990, as the walker places its pelvis markers,
  ``systems/plant/leg_geometry.py``), the pelvis frame taken level: no posterior pelvis
  markers in the layout give its tilt.
- **Knee**: where the log has the walker's joint angles (``<leg>/hip_deg``, ``knee_deg``,
  ``ankle_deg``: simulated logs), the walker's own chain from the fitted shoe up: the shank's
  angle from the vertical is the shoe's pitch minus the ankle angle, the thigh's is the
  shank's plus the knee flexion (``systems/plant/leg_geometry.py``), so knee and hip are the
  walker's exactly. Elsewhere (replayed and hardware logs: angles NaN), two-link inverse
  kinematics between Bell's hip and the ankle with the participant's thigh and shank lengths,
  the knee in front of the hip-ankle line (a knee flexes forward); a hip-ankle distance longer
  than the leg puts the knee on the straight line.
- **Lowest sole point and clearance**: the anterior sole point of the fitted shoe nearest the
  belt plane and its signed distance to it (the paper's toe clearance, ``docs/method.md``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fesdiagram.view.setup import ViewSetup
from systems.markers import (
    FOOT_MARKERS,
    LEGS,
    ankle_marker_label,
    foot_marker_indices,
    marker_index,
    marker_slice,
)
from systems.plant.leg_geometry import (
    ANKLE_MARKER_LATERAL_M,
    BELL_INFERIOR,
    BELL_MEDIAL,
    BELL_POSTERIOR,
)
from systems.rigid_fit import rigid_fit_batch
from systems.shoe import ShoeModel

ANKLE_FALLBACK_FRACTION_X = 0.21
"""Ankle x as a fraction of the shoe length when a scan's sidecar gives no ankle (the default
shoe's 60 mm of 290 mm)."""
ANKLE_FALLBACK_Z_M = 0.09
"""Ankle height [m] above the flat sole when a scan's sidecar gives no ankle (default shoe)."""
HEEL_TO_ANKLE_M = (0.067, 0.045)
"""Ankle from the HEEL marker [m]: forward along HEEL -> PP2, and up (the default shoe's)."""
_CHUNK = 512


@dataclass(frozen=True)
class LegPoses:
    """One leg over N samples, lab frame [m]; NaN (and ``shoe_ok`` False) where not drawable.

    Attributes:
        rotation: (N, 3, 3) shoe frame -> lab.
        translation: (N, 3) shoe-frame origin in the lab.
        shoe_ok: (N,) the fit had >= 3 markers.
        hip, knee, ankle: (N, 3) joint centres.
        lowest: (N, 3) the anterior sole point nearest the belt plane.
        clearance_m: (N,) its signed distance to the plane (positive above).
    """

    rotation: np.ndarray
    translation: np.ndarray
    shoe_ok: np.ndarray
    hip: np.ndarray
    knee: np.ndarray
    ankle: np.ndarray
    lowest: np.ndarray
    clearance_m: np.ndarray

    @property
    def leg_ok(self) -> np.ndarray:
        """(N,) hip, knee and ankle known: the segments can be drawn."""
        return np.isfinite(np.hstack([self.hip, self.knee, self.ankle])).all(axis=1)


def fit_shoe(shoe: ShoeModel, foot: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rigid fits of ``shoe``'s markers onto ``foot`` (N, 4, 3) [m]: (R, t, ok), by the set of
    markers present in each sample (one batched fit per set)."""
    n = len(foot)
    rot = np.full((n, 3, 3), np.nan)
    trans = np.full((n, 3), np.nan)
    ok = np.zeros(n, dtype=bool)
    model_ok = np.isfinite(shoe.marker_positions).all(axis=1)
    present = np.isfinite(foot).all(axis=2) & model_ok
    codes = present @ (1 << np.arange(present.shape[1]))
    for code in np.unique(codes):
        use = present[np.argmax(codes == code)]
        if use.sum() < 3:
            continue
        rows = np.flatnonzero(codes == code)
        r, t = rigid_fit_batch(shoe.marker_positions[use], foot[rows][:, use])
        rot[rows], trans[rows], ok[rows] = r, t, True
    return rot, trans, ok


def ankle_in_shoe(shoe: ShoeModel) -> np.ndarray:
    """The ankle centre in the shoe frame [m] (the fallback of the module constants when the
    scan's sidecar gives none)."""
    a = np.asarray(shoe.ankle_position, dtype=float)
    if np.isfinite(a).all():
        return a
    return np.array([ANKLE_FALLBACK_FRACTION_X * shoe.length_m, 0.0, ANKLE_FALLBACK_Z_M])


def foot_forward(foot: np.ndarray) -> np.ndarray:
    """The unit HEEL -> PP2 direction (N, 3) of ``foot`` (N, 4, 3); the lab's x where unseen."""
    d = foot[:, FOOT_MARKERS.index("PP2")] - foot[:, FOOT_MARKERS.index("HEEL")]
    with np.errstate(invalid="ignore", divide="ignore"):
        d = d / np.linalg.norm(d, axis=1, keepdims=True)
    return np.where(np.isfinite(d).all(axis=1, keepdims=True), d, [1.0, 0.0, 0.0])


def ankle_from_heel(foot: np.ndarray) -> np.ndarray:
    """The approximate ankle (N, 3) from the HEEL and PP2 markers of ``foot`` (N, 4, 3)
    (``HEEL_TO_ANKLE_M``), NaN where either is missing."""
    heel = foot[:, FOOT_MARKERS.index("HEEL")]
    toe = foot[:, FOOT_MARKERS.index("PP2")]
    with np.errstate(invalid="ignore", divide="ignore"):
        fwd = toe - heel
        fwd /= np.linalg.norm(fwd, axis=1, keepdims=True)
        up = np.array([0.0, 0.0, 1.0]) - fwd[:, 2:] * fwd
        up /= np.linalg.norm(up, axis=1, keepdims=True)
    return heel + HEEL_TO_ANKLE_M[0] * fwd + HEEL_TO_ANKLE_M[1] * up


def ankle_from_malleolus(markers: np.ndarray, leg: str) -> np.ndarray:
    """The ankle joint centre (N, 3) from the leg's lateral-malleolus marker in ``markers``
    (N, 3M): ``ANKLE_MARKER_LATERAL_M`` medially of it along the lab's Y (left), NaN where the
    marker is not seen."""
    medial = -1.0 if leg == "left" else 1.0  # Y points to the participant's left
    return markers[:, marker_slice(ankle_marker_label(leg))] + [
        0.0, medial * ANKLE_MARKER_LATERAL_M, 0.0
    ]


def hip_centres(markers: np.ndarray) -> dict[str, np.ndarray]:
    """Bell's hip joint centres (N, 3) per leg from LASI and RASI (NaN where either is missing)."""
    lasi = markers[:, 3 * marker_index("LASI") : 3 * marker_index("LASI") + 3]
    rasi = markers[:, 3 * marker_index("RASI") : 3 * marker_index("RASI") + 3]
    across = lasi - rasi
    iad = np.linalg.norm(across, axis=1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        y = across / iad
        x = np.array([1.0, 0.0, 0.0]) - y[:, :1] * y  # forward, orthogonal to the ASIS line
        x /= np.linalg.norm(x, axis=1, keepdims=True)
    z = np.cross(x, y)
    back = -BELL_POSTERIOR * iad * x - BELL_INFERIOR * iad * z
    return {
        "left": lasi + back - BELL_MEDIAL * iad * y,
        "right": rasi + back + BELL_MEDIAL * iad * y,
    }


def knee_centres(
    hip: np.ndarray,
    ankle: np.ndarray,
    thigh_m: float,
    shank_m: float,
    forward: np.ndarray | None = None,
) -> np.ndarray:
    """Two-link inverse kinematics: the knee (N, 3) at ``thigh_m`` from the hip and ``shank_m``
    from the ankle, in front of the hip-ankle line (straight leg when they are too far apart);
    ``forward`` (N, 3): the direction the foot points (default the lab's x), so an overground
    recording walking any way bends its knees the right way."""
    axis = ankle - hip
    d = np.linalg.norm(axis, axis=1)
    d = np.clip(d, abs(thigh_m - shank_m) + 1e-9, thigh_m + shank_m)
    with np.errstate(invalid="ignore", divide="ignore"):
        e = axis / np.linalg.norm(axis, axis=1, keepdims=True)
        along = (thigh_m**2 - shank_m**2 + d**2) / (2.0 * d)
        off = np.sqrt(np.maximum(thigh_m**2 - along**2, 0.0))
        ahead = np.array([1.0, 0.0, 0.0]) if forward is None else forward
        fwd = ahead - np.sum(ahead * e, axis=1, keepdims=True) * e
        fwd /= np.linalg.norm(fwd, axis=1, keepdims=True)
    return hip + along[:, None] * e + off[:, None] * fwd


def lowest_sole_points(
    shoe: ShoeModel, rot: np.ndarray, trans: np.ndarray, setup: ViewSetup
) -> tuple[np.ndarray, np.ndarray]:
    """The anterior sole point nearest the belt plane (N, 3) and its distance (N,) [m]."""
    pts = np.asarray(shoe.anterior_sole_points, dtype=float)
    n = len(rot)
    lowest = np.full((n, 3), np.nan)
    clearance = np.full(n, np.nan)
    normal, point = setup.plane.normal, setup.plane.point
    for s in range(0, n, _CHUNK):
        r, t = rot[s : s + _CHUNK], trans[s : s + _CHUNK]
        lab = np.einsum("nij,kj->nki", r, pts) + t[:, None, :]
        height = (lab - point) @ normal
        ok = np.isfinite(height).all(axis=1)
        k = np.argmin(np.where(np.isfinite(height), height, np.inf), axis=1)
        rows = np.arange(len(r))
        lowest[s : s + _CHUNK][ok] = lab[rows, k][ok]
        clearance[s : s + _CHUNK][ok] = height[rows, k][ok]
    return lowest, clearance


def chain_from_shoe(
    rot: np.ndarray, ankle: np.ndarray, knee_deg: np.ndarray, ankle_deg: np.ndarray,
    thigh_m: float, shank_m: float,
) -> tuple[np.ndarray, np.ndarray]:
    """The walker's knee and hip (N, 3) from the shoe pose and its joint angles [deg]: shank
    angle from the downward vertical ``alpha_s = pitch - ankle``, thigh ``alpha_t = alpha_s +
    knee`` (positive with the distal end forward), in the sagittal plane of the ankle."""
    pitch = np.arctan2(rot[:, 2, 0], rot[:, 0, 0])
    alpha_s = pitch - np.radians(ankle_deg)
    alpha_t = alpha_s + np.radians(knee_deg)
    zero = np.zeros_like(alpha_s)
    knee = ankle - shank_m * np.stack([np.sin(alpha_s), zero, -np.cos(alpha_s)], axis=1)
    hip = knee - thigh_m * np.stack([np.sin(alpha_t), zero, -np.cos(alpha_t)], axis=1)
    return knee, hip


def walk_poses(
    markers: np.ndarray,
    setup: ViewSetup,
    angles_deg: dict[str, tuple[np.ndarray, np.ndarray]] | None = None,
) -> dict[str, LegPoses]:
    """Both legs' :class:`LegPoses` from (N, 3M) logged markers [m]; ``angles_deg``: per leg the
    walker's (knee, ankle) angles [deg] (N,) where the log has them (NaN samples use the
    inverse kinematics)."""
    m = np.asarray(markers, dtype=float)
    if m.ndim == 1:
        m = m[None, :]
    hips = hip_centres(m)
    out = {}
    for leg in LEGS:
        shoe = setup.shoes[leg]
        idx = np.array(foot_marker_indices(leg))
        foot = m.reshape(len(m), -1, 3)[:, idx, :]
        rot, trans, ok = fit_shoe(shoe, foot)
        ankle = np.einsum("nij,j->ni", rot, ankle_in_shoe(shoe)) + trans
        marked = ankle_from_malleolus(m, leg)
        fallback = np.where(np.isfinite(marked).all(axis=1, keepdims=True), marked,
                            ankle_from_heel(foot))
        ankle = np.where(ok[:, None], ankle, fallback)
        hip = hips[leg]
        forward = np.where(ok[:, None], rot[:, :, 0], foot_forward(foot))
        knee = knee_centres(hip, ankle, setup.thigh_m, setup.shank_m, forward)
        if angles_deg is not None and leg in angles_deg:
            k_deg, a_deg = (np.asarray(a, dtype=float).reshape(-1) for a in angles_deg[leg])
            use = ok & np.isfinite(k_deg) & np.isfinite(a_deg)
            if use.any():
                knee_w, hip_w = chain_from_shoe(
                    rot[use], ankle[use], k_deg[use], a_deg[use], setup.thigh_m, setup.shank_m
                )
                knee, hip = knee.copy(), hip.copy()
                knee[use], hip[use] = knee_w, hip_w
        lowest, clearance = lowest_sole_points(shoe, rot, trans, setup)
        out[leg] = LegPoses(rot, trans, ok, hip, knee, ankle, lowest, clearance)
    return out
