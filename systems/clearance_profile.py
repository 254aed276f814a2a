"""The features of one swing's toe-clearance profile: MX1, MTC, MX2 (numpy only).

One definition, used by the walker's swing fit (``systems/plant/swing_calibration.py``), by
``fesdiagram validate`` on simulated and real recordings, and by its tests. Clearance over a
swing (toe-off to heel strike, fraction ``s`` of swing) rises to an early-swing maximum (MX1),
falls to the minimum toe clearance (MTC) near mid-swing and rises again to a late-swing maximum
(MX2) before heel strike (Winter 1992; Moosabhoy & Gard 2006; Santhiranayagam et al. 2015):

* **MTC**: the lowest *local* minimum of the profile in ``MTC_WINDOW`` of swing whose rise to
  the highest point before it (MX1) and after it (MX2) both exceed ``MIN_PROMINENCE_M``. A
  swing whose clearance only rises (or only falls) through mid-swing has no MTC, as 2-3 % of
  healthy swings (Schulz 2011; Santhiranayagam 2015).
* **MX1**: the highest point from toe-off to the MTC; **MX2**: from the MTC to heel strike.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

MTC_WINDOW = (0.2, 0.8)
"""Fractions of swing in which an MTC is sought (the same window as ``analyze``: healthy MTC
falls at about 50 % of swing, Moosabhoy & Gard 2006)."""
MIN_PROMINENCE_M = 0.0005
"""A local minimum counts as an MTC only if MX1 and MX2 both rise this far above it [m]
(a ripple of half a millimetre is not a distinct minimum)."""


@dataclass(frozen=True)
class SwingProfileFeatures:
    """Features of one swing [m, fractions of swing]; NaN where absent."""

    mtc_m: float
    mtc_at: float
    mx1_m: float
    mx1_at: float
    mx2_m: float
    mx2_at: float

    @property
    def has_mtc(self) -> bool:
        """A distinct minimum toe clearance exists (module docstring)."""
        return bool(np.isfinite(self.mtc_m))


def swing_profile_features(s: np.ndarray, c: np.ndarray) -> SwingProfileFeatures:
    """Features of the clearance ``c`` [m] sampled at swing fractions ``s`` (ascending, from
    toe-off at 0 to heel strike at 1); samples outside [0, 1] and NaN are ignored."""
    s = np.asarray(s, dtype=float)
    c = np.asarray(c, dtype=float)
    keep = (s >= 0.0) & (s <= 1.0) & np.isfinite(c)
    s, c = s[keep], c[keep]
    nan = float("nan")
    if len(c) < 3:
        return SwingProfileFeatures(nan, nan, nan, nan, nan, nan)
    inner = np.zeros(len(c), dtype=bool)
    inner[1:-1] = (c[1:-1] < c[:-2]) & (c[1:-1] <= c[2:])
    inner &= (s >= MTC_WINDOW[0]) & (s <= MTC_WINDOW[1])
    best = -1
    for i in np.flatnonzero(inner):
        rise = min(c[: i + 1].max(), c[i:].max()) - c[i]
        if rise >= MIN_PROMINENCE_M and (best < 0 or c[i] < c[best]):
            best = int(i)
    if best < 0:
        # No MTC: MX1 and MX2 are then undefined too (no minimum to separate them).
        return SwingProfileFeatures(nan, nan, nan, nan, nan, nan)
    i1 = int(np.argmax(c[: best + 1]))
    i2 = best + int(np.argmax(c[best:]))
    return SwingProfileFeatures(
        float(c[best]), float(s[best]), float(c[i1]), float(s[i1]), float(c[i2]), float(s[i2])
    )
