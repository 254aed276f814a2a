"""Stand-in for a layout marker that a recording does not have: PP2 from the other shoe markers.

Qualisys-style marker sets (FM1/FM5/FCC, MT_1/MT_5/HEEL) have no marker near the 2nd proximal
phalanx, but the gait-phase estimator follows PP2. With MTP1, MTP5 and HEEL all visible in a
frame, the shoe's pose is known, so PP2 is placed where the shoe model carries it: the rigid
transform that best maps the model's (MTP1, MTP5, HEEL) onto the measured three (least squares,
:func:`systems.rigid_fit.rigid_fit_batch`) is applied to the model's PP2. The result is
consistent with the same rigid fit the clearance estimator makes, so it adds no contradiction to
the registration; its error is the difference between the recorded foot and the model shoe (a
few mm to about 2 cm at the toe). A frame missing any of the three gives NaN.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import numpy as np
import yaml

from systems.markers import FOOT_MARKERS
from systems.rigid_fit import rigid_fit_batch

_DEFAULT_SHOE_YAML = Path(__file__).resolve().parents[1] / "data" / "default_shoe.yaml"


def default_shoe_markers(leg: str) -> np.ndarray:
    """(4, 3) shoe-frame marker centres [m] of the packaged default shoe, FOOT_MARKERS order.

    Uses ``ShoeModel.default(leg).marker_positions`` when ``systems.shoe`` is available, else
    reads ``systems/data/default_shoe.yaml`` (a right shoe; the left is its mirror in y).
    Loaded once per leg; a fresh copy is returned.
    """
    return _default_shoe_markers(leg).copy()


@lru_cache(maxsize=2)
def _default_shoe_markers(leg: str) -> np.ndarray:
    try:
        from systems.shoe import ShoeModel  # optional; heavy (trimesh)

        return np.asarray(ShoeModel.default(leg).marker_positions, dtype=float)
    except ImportError:
        pass
    data = yaml.safe_load(_DEFAULT_SHOE_YAML.read_text())
    scale = {"mm": 1e-3, "m": 1.0}[data.get("units", "mm")]
    p = np.array([data["markers"][name] for name in FOOT_MARKERS], dtype=float) * scale
    side = data.get("side", "right")
    if side != leg:
        p[:, 1] *= -1.0
    return p


def pp2_from_shoe(
    mtp1: np.ndarray, mtp5: np.ndarray, heel: np.ndarray, shoe_markers: np.ndarray
) -> np.ndarray:
    """PP2 (N, 3) placed by the rigid fit of the shoe's MTP1, MTP5 and HEEL to the measured ones.

    ``mtp1``, ``mtp5``, ``heel`` (N, 3) lab frame, NaN = missing; ``shoe_markers`` (4, 3) in
    FOOT_MARKERS order (MTP1, MTP5, PP2, HEEL) in the shoe frame, same units.
    """
    model = shoe_markers[[0, 1, 3]]
    measured = np.stack([mtp1, mtp5, heel], axis=1)
    out = np.full(mtp1.shape, np.nan)
    ok = np.isfinite(measured).all(axis=(1, 2))
    if ok.any():
        r, t = rigid_fit_batch(model, measured[ok])
        out[ok] = np.einsum("nij,j->ni", r, shoe_markers[2]) + t
    return out
