"""Marker spheres in a 3D scan of a shoe: their centres, and their FOOT_MARKERS labels.

The paper scans each shoe with its reflective markers on, so the scan holds the marker balls
(14 mm in diameter by default) on the shoe's surface. :func:`find_marker_spheres` finds them by
voting: every vertex on a ball of radius r, moved by r against its outward normal, lands on the
ball's centre, so the centres are where many such votes agree (within ``tolerance_m``); a flat
or differently curved surface spreads its votes out. Each centre is refined as the mean of its
votes. :func:`label_markers` names four centres by position: HEEL is the one farthest from the
other three, PP2 the one farthest from HEEL; of the two left, MTP1 is on the medial side (the
wearer's left for a right shoe), with "up" from the scan's centroid towards the markers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from systems.markers import FOOT_MARKERS, check_leg


@dataclass(frozen=True)
class SphereSearch:
    """How marker balls are found.

    radius_m: ball radius [m] (7 mm: the 14 mm markers of the paper's set-up). Range
    [0.002, 0.02]. tolerance_m: votes closer than this [m] agree (1 mm: scanner noise of a
    hand-held structured-light scanner is ~0.1 mm). Range (0, 0.005]. min_votes: fewest
    agreeing vertices for a ball (30; a scanned hemisphere has hundreds). Range >= 4.
    """

    radius_m: float = 0.007
    tolerance_m: float = 0.001
    min_votes: int = 30

    def __post_init__(self) -> None:
        if not (0.002 <= self.radius_m <= 0.02):
            raise ValueError(f"radius_m: got {self.radius_m}, must be in [0.002, 0.02] m")
        if not (0.0 < self.tolerance_m <= 0.005):
            raise ValueError(f"tolerance_m: got {self.tolerance_m}, must be in (0, 0.005] m")
        if self.min_votes < 4:
            raise ValueError(f"min_votes: got {self.min_votes}, must be >= 4")


def find_marker_spheres(
    vertices: np.ndarray, vertex_normals: np.ndarray, search: SphereSearch = SphereSearch(),  # noqa: B008
    *, max_spheres: int = 4,
) -> list[tuple[np.ndarray, int]]:
    """Up to ``max_spheres`` ball centres [scan units as given, metres expected] with their
    vote counts, most votes first (see the module docstring)."""
    from scipy.spatial import cKDTree

    v = np.asarray(vertices, dtype=float)
    n = np.asarray(vertex_normals, dtype=float)
    votes = v - search.radius_m * n
    tree = cKDTree(votes)
    counts = np.array([len(x) for x in tree.query_ball_point(votes, search.tolerance_m)])
    alive = np.ones(len(votes), dtype=bool)
    found: list[tuple[np.ndarray, int]] = []
    order = np.argsort(-counts, kind="stable")
    for i in order:
        if len(found) >= max_spheres or counts[i] < search.min_votes:
            break
        if not alive[i]:
            continue
        near = np.array(tree.query_ball_point(votes[i], search.tolerance_m), dtype=int)
        near = near[alive[near]]
        if len(near) < search.min_votes:
            continue
        centre = votes[near].mean(axis=0)
        found.append((centre, int(len(near))))
        # every vote of this ball (and of the vertices on it) is used up
        alive[np.linalg.norm(votes - centre, axis=1) < 2.0 * search.radius_m] = False
        alive[np.linalg.norm(v - centre, axis=1) < 1.5 * search.radius_m] = False
    return found


def label_markers(
    centres: np.ndarray, scan_centroid: np.ndarray, side: str
) -> dict[str, np.ndarray]:
    """``{label: centre}`` for four ball centres (4, 3) by position (module docstring)."""
    c = np.asarray(centres, dtype=float)
    if c.shape != (4, 3):
        raise ValueError(f"centres: got shape {c.shape}, need the four shoe markers (4, 3)")
    check_leg(side)
    dist = np.linalg.norm(c[:, None] - c[None], axis=2)
    heel = int(np.argmax(dist.sum(axis=1)))
    pp2 = int(np.argmax(dist[heel]))
    rest = [i for i in range(4) if i not in (heel, pp2)]
    forward = c[pp2] - c[heel]
    forward /= np.linalg.norm(forward)
    up = c.mean(axis=0) - np.asarray(scan_centroid, dtype=float)
    up -= (up @ forward) * forward
    up /= np.linalg.norm(up)
    left = np.cross(up, forward)  # the wearer's left
    a, b = rest
    a_left = (c[a] - c[heel]) @ left > (c[b] - c[heel]) @ left
    # medial is the wearer's left on a right shoe, the right on a left shoe
    mtp1, mtp5 = (a, b) if (a_left == (side == "right")) else (b, a)
    picks = {"MTP1": mtp1, "MTP5": mtp5, "PP2": pp2, "HEEL": heel}
    return {label: c[picks[label]] for label in FOOT_MARKERS}
