"""How a walk's swing compares with real walking: per-swing toe-clearance features, event timing,
joint angles and contacts of one log (simulated or replayed). Numpy only.

A walk is read from a log (``docs/logs.md``):

* **simulated walker** logs carry the truth: the clearance this project measures
  (``<leg>/clearance_true_m``, the shortest distance of the anterior sole to the belt plane),
  the model's own events (``true/<leg>/heel_strike``, ``true/<leg>/toe_off``: toe-off is the
  toe's lift-off), joint angles and ``<leg>/toe_contact``;
* **replayed recordings** carry the clearance *estimated* from the shoe markers with the
  session calibration (``<leg>/clearance_m`` where ``<leg>/clearance_valid``) and the
  recording's annotated events (``recording/<leg>/...``; the detected ones where the file has
  none). Marker noise is smoothed offline with a centred :data:`SMOOTHING_SAMPLES`-sample mean.

Both also give a **toe-marker clearance**: the height of the toe marker (PP2 or its substitute)
along the floor normal above its own median height in mid-stance (15-40 % of the cycle), the
classic single-marker measure (Winter 1992). Every recording with a toe marker has it, so it
compares the walker with all of them, shoe markers or not.

The features of a swing (MX1, MTC, MX2) are :func:`systems.clearance_profile.
swing_profile_features`: one definition for the walker's fit, this report and its tests.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from systems.clearance_profile import swing_profile_features

LEGS = ("left", "right")
SWING_POINTS = 51
"""Samples of a swing profile (0, 2, .., 100 % of swing)."""
CYCLE_POINTS = 101
"""Samples of a gait-cycle profile (0, 1, .., 100 % of the cycle, from heel strike)."""
SMOOTHING_SAMPLES = 5
"""Centred moving-mean window for estimated (marker-based) clearance of recordings [samples at
100 Hz]: 50 ms, below the 6 Hz a toe trajectory needs."""
TOE_MARKER_INDEX = {"left": 2, "right": 6}
"""Index of the PP2 slot (toe marker or its substitute) in the 10-marker layout."""
MIN_VALID_SHARE = 0.8
"""A swing counts only where at least this share of its samples has a clearance."""
MID_STANCE = (0.15, 0.40)
"""Fractions of the cycle over which the toe marker's stance height is taken."""


@dataclass
class WalkFeatures:
    """Everything the validation reads from one walk (pooled over both legs)."""

    label: str
    kind: str
    """``"walker"`` (simulated, true clearance) or ``"recording"`` (estimated clearance)."""
    speed_m_s: float = float("nan")
    slope_deg: float = float("nan")
    condition: str = ""
    participant: str = ""
    mtc_m: list[float] = field(default_factory=list)
    """Per swing (NaN: no distinct MTC), and likewise below."""
    mtc_at: list[float] = field(default_factory=list)
    mx1_m: list[float] = field(default_factory=list)
    mx1_at: list[float] = field(default_factory=list)
    mx2_m: list[float] = field(default_factory=list)
    mx2_at: list[float] = field(default_factory=list)
    mtc_sd_per_leg_m: list[float] = field(default_factory=list)
    """Cycle-to-cycle SD of MTC of each leg with at least 5 MTCs [m]."""
    swing_profiles: list[np.ndarray] = field(default_factory=list)
    """Clearance over each swing (``SWING_POINTS``) [m]."""
    toe_marker_mtc_m: list[float] = field(default_factory=list)
    toe_marker_mx1_m: list[float] = field(default_factory=list)
    toe_marker_mx2_m: list[float] = field(default_factory=list)
    toe_marker_profiles: list[np.ndarray] = field(default_factory=list)
    estimate_cycles: list[np.ndarray] = field(default_factory=list)
    """Estimated clearance over each gait cycle (``CYCLE_POINTS``) [m] (push-off dip)."""
    toe_off_pct: list[float] = field(default_factory=list)
    stride_s: list[float] = field(default_factory=list)
    stride_cv: list[float] = field(default_factory=list)
    """Stride-time CV of each leg with at least 5 strides."""
    angle_cycles: dict[str, list[np.ndarray]] = field(default_factory=dict)
    """Per joint (hip, knee, ankle) each cycle's angle (``SWING_POINTS`` over the cycle)."""
    swing_mean_deg: dict[str, list[float]] = field(default_factory=dict)
    """Per joint each swing's mean angle from toe-off to heel strike [deg]."""
    worst_true_clearance_m: float = float("nan")
    toe_contacts: int = 0
    """Swings with at least one toe contact (after lift-off)."""
    swings: int = 0
    flat_heel_speed_m_s: list[float] = field(default_factory=list)
    """Walker: the heel's speed relative to the belt at every foot-flat sample
    (``stance_on_belt.py``), and below its dragged toe-offs, toe-offs and per-stride pelvis
    fore-aft excursions [m]."""
    dragged_toe_offs: int = 0
    toe_offs: int = 0
    pelvis_excursion_m: list[float] = field(default_factory=list)

    @property
    def share_with_mtc(self) -> float:
        m = np.asarray(self.mtc_m)
        return float(np.isfinite(m).mean()) if len(m) else float("nan")


def _flags(arrays: Mapping[str, np.ndarray], key: str) -> np.ndarray:
    return np.flatnonzero(np.asarray(arrays[key]) > 0.5) if key in arrays else np.zeros(0, int)


def _smooth(x: np.ndarray, n: int) -> np.ndarray:
    """Centred moving mean of ``n`` samples, NaN-aware (a window with a NaN gives NaN)."""
    if n <= 1:
        return x
    kernel = np.ones(n) / n
    out = np.convolve(x, kernel, mode="same")
    bad = np.convolve(~np.isfinite(x), np.ones(n), mode="same") > 0
    out[bad] = np.nan
    # The edges: np.convolve zero-pads; leave them unsmoothed.
    h = n // 2
    out[:h], out[-h:] = x[:h], x[-h:]
    return out


def _resample(y: np.ndarray, points: int) -> np.ndarray:
    t = np.linspace(0.0, 1.0, len(y))
    good = np.isfinite(y)
    if good.sum() < 2:
        return np.full(points, np.nan)
    return np.interp(np.linspace(0.0, 1.0, points), t[good], y[good])


def _events(arrays: Mapping[str, np.ndarray], leg: str, kind: str) -> tuple[np.ndarray, ...]:
    """Heel strikes and toe-offs of a leg: the truth (walker) or the recording's annotations
    (else the detected ones)."""
    if kind == "walker":
        return _flags(arrays, f"true/{leg}/heel_strike"), _flags(arrays, f"true/{leg}/toe_off")
    hs = _flags(arrays, f"recording/{leg}/heel_strike")
    to = _flags(arrays, f"recording/{leg}/toe_off")
    if len(hs) == 0 or len(to) == 0:
        hs, to = _flags(arrays, f"{leg}/heel_strike"), _flags(arrays, f"{leg}/toe_off")
    return hs, to


def _floor_normal(slope_deg: float) -> np.ndarray:
    s = np.radians(slope_deg if np.isfinite(slope_deg) else 0.0)
    return np.array([-np.sin(s), 0.0, np.cos(s)])


def walk_features(
    arrays: Mapping[str, np.ndarray],
    label: str,
    *,
    kind: str,
    speed_m_s: float = float("nan"),
    slope_deg: float = float("nan"),
    condition: str = "",
    participant: str = "",
    skip_first_cycles: int = 1,
    only_stimulated: bool = False,
) -> WalkFeatures:
    """The features of one walk's log arrays (module docstring). ``skip_first_cycles``: cycles
    of the walker skipped at the start (its feed-forward starts at rest); recordings skip none.
    ``only_stimulated``: keep only the swings of cycles the gate drew for stimulation
    (``<leg>/stimulated_cycle``; the FD condition, without its catch cycles).

    Long: one pass per leg over the clean swings fills every feature of :class:`WalkFeatures`
    together (clearance, toe marker, joint angles, strides), so a swing counts once for all of
    them.
    """
    if kind not in ("walker", "recording"):
        raise ValueError(f"kind: got {kind!r}, must be 'walker' or 'recording'")
    out = WalkFeatures(label, kind, speed_m_s, slope_deg, condition, participant)
    t = np.asarray(arrays["t"], dtype=float)
    markers = np.asarray(arrays["markers"], dtype=float).reshape(len(t), -1, 3)
    normal = _floor_normal(slope_deg if kind == "walker" else 0.0)
    skip = skip_first_cycles if kind == "walker" else 0
    worst = []
    for leg in LEGS:
        hs, to = _events(arrays, leg, kind)
        if kind == "walker":
            c = np.asarray(arrays[f"{leg}/clearance_true_m"], dtype=float)
            worst.append(np.nanmin(c))
            contact = np.asarray(arrays.get(f"{leg}/toe_contact", np.zeros(len(t))))
        else:
            c = np.asarray(arrays[f"{leg}/clearance_m"], dtype=float).copy()
            c[np.asarray(arrays[f"{leg}/clearance_valid"]) < 0.5] = np.nan
            c = _smooth(c, SMOOTHING_SAMPLES)
            contact = np.zeros(len(t))
        estimate = np.asarray(arrays[f"{leg}/clearance_m"], dtype=float).copy()
        estimate[np.asarray(arrays[f"{leg}/clearance_valid"]) < 0.5] = np.nan
        toe = markers[:, TOE_MARKER_INDEX[leg], :] @ normal
        stimulated = np.asarray(arrays.get(f"{leg}/stimulated_cycle", np.zeros(len(t))))
        leg_mtc = []
        strides = []
        cycles = list(zip(hs[:-1], hs[1:], strict=True))[skip:]
        for a, b in cycles:
            offs = to[(to > a) & (to < b)]
            strides.append((b - a) * (t[1] - t[0]))
            if len(offs) != 1:
                continue  # a cycle without exactly one toe-off is not a clean cycle
            o = int(offs[0])
            if only_stimulated and not stimulated[(o + b) // 2] > 0.5:
                continue  # a catch cycle of a stimulated run (the gate drew no stimulation)
            sw = c[o : b + 1]
            s = np.linspace(0.0, 1.0, len(sw))
            if np.isfinite(sw).mean() < MIN_VALID_SHARE:
                continue  # no clearance for this swing (a recording without shoe markers)
            f = swing_profile_features(s, sw)
            out.toe_off_pct.append(100.0 * (o - a) / (b - a))
            out.swings += 1
            out.mtc_m.append(f.mtc_m)
            out.mtc_at.append(f.mtc_at)
            out.mx1_m.append(f.mx1_m)
            out.mx1_at.append(f.mx1_at)
            out.mx2_m.append(f.mx2_m)
            out.mx2_at.append(f.mx2_at)
            if f.has_mtc:
                leg_mtc.append(f.mtc_m)
            out.swing_profiles.append(_resample(sw, SWING_POINTS))
            out.toe_contacts += int(np.any(contact[o : b + 1] > 0.5))
            out.estimate_cycles.append(_resample(estimate[a : b + 1], CYCLE_POINTS))
            _toe_marker(out, toe, a, o, b)
            for joint in ("hip", "knee", "ankle"):
                key = f"{leg}/{joint}_deg"
                if key in arrays and np.isfinite(arrays[key][a : b + 1]).any():
                    angle = np.asarray(arrays[key][a : b + 1], dtype=float)
                    out.angle_cycles.setdefault(joint, []).append(_resample(angle, SWING_POINTS))
                    out.swing_mean_deg.setdefault(joint, []).append(
                        float(np.nanmean(angle[o - a :]))
                    )
        if kind == "recording":
            # Recordings without three shoe markers have no shoe-fit clearance, but their toe
            # marker still gives the single-marker clearance of every clean swing.
            for a, b in cycles:
                offs = to[(to > a) & (to < b)]
                if len(offs) == 1 and not np.isfinite(c[int(offs[0]) : b + 1]).any():
                    _toe_marker(out, toe, a, int(offs[0]), b)
                    out.toe_off_pct.append(100.0 * (int(offs[0]) - a) / (b - a))
        if kind == "walker":
            _stance_on_belt(out, markers, LEGS.index(leg), hs[skip:], to, t[1] - t[0])
        if len(leg_mtc) >= 5:
            out.mtc_sd_per_leg_m.append(float(np.std(leg_mtc, ddof=1)))
        if len(strides) >= 5:
            out.stride_cv.append(float(np.std(strides, ddof=1) / np.mean(strides)))
        out.stride_s.extend(strides)
    out.worst_true_clearance_m = float(min(worst)) if worst else float("nan")
    return out


def _stance_on_belt(out: WalkFeatures, markers: np.ndarray, leg: int, hs: np.ndarray,
                    to: np.ndarray, dt: float) -> None:
    """The walker's stance on the belt (``stance_on_belt.py``), after the skipped cycles."""
    from fesdiagram.analysis import stance_on_belt as belt

    if len(hs) == 0:
        return
    later = to[to > hs[0]]
    out.flat_heel_speed_m_s.extend(belt.foot_flat_heel_speeds(
        markers, leg, hs, to, belt_speed_m_s=out.speed_m_s, slope_deg=out.slope_deg, dt=dt
    ).tolist())
    out.dragged_toe_offs += belt.dragged_toe_offs(markers, leg, later, dt)
    out.toe_offs += len(later)
    if leg == 1:
        out.pelvis_excursion_m.extend(belt.pelvis_excursions(markers, hs, out.slope_deg))


def _toe_marker(out: WalkFeatures, toe: np.ndarray, a: int, o: int, b: int) -> None:
    """The toe-marker clearance of the swing ``o..b`` of the cycle ``a..b`` (module docstring)."""
    n = b - a
    mid = toe[a + int(MID_STANCE[0] * n) : a + int(MID_STANCE[1] * n) + 1]
    if np.isfinite(mid).sum() < 2:
        return
    tm = _smooth(toe[o : b + 1] - np.nanmedian(mid), SMOOTHING_SAMPLES)
    if np.isfinite(tm).mean() < MIN_VALID_SHARE:
        return
    out.toe_marker_profiles.append(_resample(tm, SWING_POINTS))
    f = swing_profile_features(np.linspace(0.0, 1.0, len(tm)), tm)
    out.toe_marker_mtc_m.append(f.mtc_m)
    out.toe_marker_mx1_m.append(f.mx1_m)
    out.toe_marker_mx2_m.append(f.mx2_m)


def mean_profile(profiles: list[np.ndarray]) -> np.ndarray:
    """Pointwise mean of profiles (NaN where none)."""
    if not profiles:
        return np.full(SWING_POINTS, np.nan)
    stack = np.vstack(profiles)
    counts = np.isfinite(stack).sum(axis=0)
    sums = np.nansum(stack, axis=0)
    return np.where(counts > 0, sums / np.maximum(counts, 1), np.nan)


def profile_peaks(profile: np.ndarray) -> tuple[float, float, float]:
    """(MX1, MTC, MX2) [m] of a mean swing profile (NaN where there is no distinct MTC)."""
    f = swing_profile_features(np.linspace(0.0, 1.0, len(profile)), profile)
    return f.mx1_m, f.mtc_m, f.mx2_m
