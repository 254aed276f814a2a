"""Turn a live frame of recorded markers into the layout vector (labels, units, axes, gaps).

Built once from the stream's marker names; :meth:`FrameMapper.to_layout` is then a few numpy
operations per frame, run in the client's thread (not in the control loop).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from systems.markers import (
    MARKER_LABELS,
    MARKER_PORT_SIZE,
    NUM_MARKERS,
    leg_prefix,
    map_labels,
    marker_index,
)
from systems.mocap.label_map import derived_pp2_entry, label_map_from, legs_needing_pp2
from systems.mocap.progression import rotation_for
from systems.mocap.stand_ins import default_shoe_markers, pp2_from_shoe

_PP2_STAND_INS = ("shoe_geometry", "none")


class FrameMapper:
    """Maps frames of ``raw_names`` (K markers) to the marker layout.

    scale: metres per stream unit (Vicon DataStream: mm -> 0.001). progression: the lab's
    walking direction (``"+X"`` for a lab whose X already points along the walkway or belt).
    Gaps: NaN or exactly (0, 0, 0) -> NaN. A missing PP2 is placed from MTP1/MTP5/HEEL with
    ``pp2_stand_in="shoe_geometry"`` (as in :func:`systems.mocap.c3d_recording.read_c3d`).
    """

    def __init__(
        self,
        raw_names: Sequence[str],
        *,
        scale: float = 1e-3,
        progression: str = "+X",
        pp2_stand_in: str = "shoe_geometry",
    ) -> None:
        if pp2_stand_in not in _PP2_STAND_INS:
            raise ValueError(
                f"pp2_stand_in: got {pp2_stand_in!r}, allowed values are {_PP2_STAND_INS}"
            )
        if not (scale > 0.0 and np.isfinite(scale)):
            raise ValueError(f"scale: got {scale}, must be > 0")
        self.raw_names = tuple(raw_names)
        mapping = map_labels(self.raw_names)
        if not mapping:
            raise ValueError(
                f"marker names: none of {self.raw_names[:12]}... maps onto the layout "
                f"{MARKER_LABELS}"
            )
        self.mapping = mapping
        self._src = np.array([self.raw_names.index(m.raw) for m in mapping.values()], dtype=int)
        self._dst = np.array([marker_index(c) for c in mapping], dtype=int)
        self._rotation = rotation_for(progression) * scale
        self.label_map = label_map_from(mapping, "stream")
        self._pp2: list[tuple[int, int, int, int, np.ndarray]] = []
        if pp2_stand_in == "shoe_geometry":
            for leg in legs_needing_pp2(self.label_map):
                p = leg_prefix(leg)
                idx = [marker_index(p + n) for n in ("MTP1", "MTP5", "HEEL", "PP2")]
                self._pp2.append((*idx, default_shoe_markers(leg)))
                self.label_map[p + "PP2"] = derived_pp2_entry(self.label_map, leg)

    def to_layout(self, raw_xyz: np.ndarray) -> np.ndarray:
        """(3M,) layout vector [m] from a (K, 3) frame in stream units and lab axes."""
        raw = np.asarray(raw_xyz, dtype=float).reshape(len(self.raw_names), 3)
        out = np.full((NUM_MARKERS, 3), np.nan)
        out[self._dst] = raw[self._src] @ self._rotation.T
        gap = np.isnan(out).any(axis=1)
        out[gap] = np.nan
        zero = (raw[self._src] == 0.0).all(axis=1)
        out[self._dst[zero]] = np.nan
        for i1, i5, ih, ip, shoe in self._pp2:
            out[ip] = pp2_from_shoe(out[i1][None], out[i5][None], out[ih][None], shoe)[0]
        return out.reshape(MARKER_PORT_SIZE)
