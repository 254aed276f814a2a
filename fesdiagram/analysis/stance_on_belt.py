"""Is the stance foot on the belt? Three measures from a walk's markers (numpy and scipy).

- **Heel speed relative to the belt in foot-flat** [m/s]: the HEEL marker's velocity along the
  belt plus the belt speed (0 when the heel moves with the belt). Foot-flat: stance samples
  (true heel strike to true toe-off) whose foot pitch (the HEEL -> MTP1 marker line against the
  belt) turns by less than :data:`CALM_DEG_S` and lies within :data:`FLAT_DEG` of that stance's
  median calm pitch. The velocity is the slope of a straight line through
  :data:`VELOCITY_WINDOW` samples (80 ms at 100 Hz: the 0.5 mm marker noise then moves it by
  about 0.007 m/s), kept where the whole window is foot-flat.
- **Dragged toe-offs**: true toe-offs before which the toe marker (PP2) had already moved
  forward relative to the pelvis on each of the 3 samples before
  (:func:`fesdiagram.analysis.events.moving_forward_before`): a toe still on the belt moves
  back with it.
- **Pelvis fore-aft excursion** [m]: per stride (right heel strike to the next), the range of
  the mid-ASIS along the belt.
"""

from __future__ import annotations

import math

import numpy as np

from fesdiagram.analysis.events import moving_forward_before

CALM_DEG_S = 20.0
"""Largest foot pitch rate in foot-flat [deg/s] (after a 5-sample centred mean)."""
FLAT_DEG = 1.5
"""Largest departure of the foot pitch from the stance's flat pitch [deg]."""
VELOCITY_WINDOW = 9
"""Samples of the straight-line velocity fit."""
HEEL, MTP1, PP2 = 3, 0, 2
"""Marker slots of one leg's four shoe markers (``systems.markers``: MTP1 MTP5 PP2 HEEL)."""
LASI, RASI = 8, 9


def _belt_axes(slope_deg: float) -> tuple[np.ndarray, np.ndarray]:
    s = math.radians(slope_deg if math.isfinite(slope_deg) else 0.0)
    return np.array([math.cos(s), 0.0, math.sin(s)]), np.array([-math.sin(s), 0.0, math.cos(s)])


def _smooth(x: np.ndarray, n: int = 5) -> np.ndarray:
    out = np.convolve(x, np.ones(n) / n, mode="same")
    h = n // 2
    out[:h], out[-h:] = x[:h], x[-h:]
    return out


def _line_slope(y: np.ndarray, n: int, dt: float) -> np.ndarray:
    """Least-squares slope of a straight line through each centred ``n``-sample window
    [units per s] (NaN at the ends)."""
    t = (np.arange(n) - (n - 1) / 2) * dt
    w = t / np.sum(t * t)
    out = np.full(len(y), np.nan)
    if len(y) >= n:
        out[n // 2 : len(y) - n // 2] = np.convolve(y, w[::-1], mode="valid")
    return out


def foot_flat_heel_speeds(
    markers: np.ndarray, leg: int, heel_strikes: np.ndarray, toe_offs: np.ndarray,
    *, belt_speed_m_s: float, slope_deg: float, dt: float,
) -> np.ndarray:
    """The heel's speed relative to the belt at every foot-flat sample of the leg's complete
    stances (module docstring) [m/s]. ``markers`` (N, 10, 3); ``heel_strikes``, ``toe_offs``:
    sample indices of the leg's true events."""
    along, normal = _belt_axes(slope_deg)
    heel = markers[:, 4 * leg + HEEL]
    foot = markers[:, 4 * leg + MTP1] - heel
    pitch = np.degrees(np.arctan2(foot @ normal, foot @ along))
    rate = np.gradient(_smooth(pitch), dt)
    speed = _line_slope(heel @ along, VELOCITY_WINDOW, dt) + belt_speed_m_s
    half = VELOCITY_WINDOW // 2
    out = []
    for a in heel_strikes:
        later = toe_offs[toe_offs > a]
        if not len(later):
            continue
        seg = slice(int(a), int(later[0]))
        calm = np.abs(rate[seg]) < CALM_DEG_S
        if calm.sum() < VELOCITY_WINDOW:
            continue
        flat = calm & (np.abs(pitch[seg] - np.median(pitch[seg][calm])) < FLAT_DEG)
        # the whole velocity window inside foot-flat: erode by half a window each side
        whole = np.convolve(flat.astype(float), np.ones(VELOCITY_WINDOW), mode="same")
        keep = whole >= VELOCITY_WINDOW - 1e-9
        keep[:half], keep[len(keep) - half :] = False, False
        out.append(speed[seg][keep])
    return np.concatenate(out) if out else np.zeros(0)


def dragged_toe_offs(markers: np.ndarray, leg: int, toe_offs: np.ndarray, dt: float) -> int:
    """The leg's true toe-offs (sample indices) before which its toe had moved forward
    relative to the pelvis (module docstring)."""
    pelvis = 0.5 * (markers[:, LASI, 0] + markers[:, RASI, 0])
    toe = markers[:, 4 * leg + PP2, 0] - pelvis
    return len(moving_forward_before(toe, np.asarray(toe_offs) * dt, dt, 3))


def pelvis_excursions(markers: np.ndarray, heel_strikes: np.ndarray,
                      slope_deg: float) -> list[float]:
    """Per stride between consecutive heel strikes (sample indices), the range of the mid-ASIS
    along the belt [m]."""
    along, _ = _belt_axes(slope_deg)
    mid = 0.5 * (markers[:, LASI] + markers[:, RASI]) @ along
    return [float(np.nanmax(mid[a:b]) - np.nanmin(mid[a:b]))
            for a, b in zip(heel_strikes[:-1], heel_strikes[1:], strict=True) if b > a]
