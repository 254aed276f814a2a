"""Reference sagittal kinematics over the gait cycle as a function of walking speed and slope.

Built once per walker (never on the hot path) from :mod:`systems.plant.reference_data`:

* **Level shape** (adult): the OpenSim "normal gait" cycle. The thigh's angle to the vertical is
  ``hip_flexion + pelvis_tilt`` in OpenSim's convention; knee flexion and ankle dorsiflexion as
  recorded.
* **Speed** (Schwartz et al. 2008, 5 speed classes of dimensionless speed
  ``v* = v / sqrt(g L_leg)``): the adult curve plus the Schwartz difference between the class
  curves at ``v*`` and at the free-speed class (linear interpolation between class centres,
  clamped at the end classes). The adult curve is taken to be at free speed. Pelvic tilt (Plug-in
  Gait convention, anterior positive) is the Schwartz mean at ``v*``; hip flexion relative to
  that pelvis is then ``thigh + tilt``, which is what Plug-in-Gait hip flexion measures.
* **Slope** ``s`` [deg] (uphill > 0), published trends (McIntosh et al. 2006 J Biomech 39:2491;
  Lay et al. 2006 J Biomech 39:1621, both *recalled*: hip flexion rises by about 1 deg per deg
  of incline through the cycle, knee flexion in stance by about 0.8 deg per deg uphill, and
  early-stance knee flexion rises when walking downhill): thigh ``+1.0 s``, stance knee
  ``+0.8 s`` uphill / ``+0.6 |s|`` early stance downhill, and the ankle by geometric closure
  ``s - d(thigh) + d(knee)`` so the foot keeps its level-walking pitch relative to the belt.
* **Cadence**: step length ``s_l = 1.04 L_leg (v*)^0.42`` (power law of Grieve 1968 / Kuo 2001,
  exponent 0.42, *recalled*; the factor puts 115 steps/min at 1.3 m/s for a 0.93 m leg, the
  adult natural cadence of Winter 1991, fes-models-and-devices.md §4), stride time
  ``2 s_l / v``.
* **Foot off** (fraction of the cycle): Schwartz 2008's ipsilateral foot off per class,
  interpolated in ``v*`` like the angles.

Curves are stored as truncated Fourier series in the cycle phase (0 = heel strike), so angles,
velocities and accelerations are analytic; :data:`NUM_HARMONICS` (20) harmonics reproduce the
51-point tables within 0.1 deg.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from systems.content_key import Memo
from systems.plant import reference_data as rd
from systems.plant.leg_geometry import G

NUM_HARMONICS = 20
JOINTS: tuple[str, ...] = ("thigh", "knee", "ankle", "pelvis_tilt")
THIGH, KNEE, ANKLE, TILT = range(4)

SPEED_CLASS_VSTAR: dict[str, float] = {
    "VerySlow": 0.15,
    "Slow": 0.27,
    "Free": 0.40,
    "Fast": 0.50,
    "VeryFast": 0.60,
}
"""Representative dimensionless speed of each Schwartz 2008 speed class (*recalled* from the
paper's Table 1, class centres; verify against the paper)."""

STEP_LENGTH_FACTOR = 1.04
STEP_LENGTH_EXPONENT = 0.42
SLOPE_THIGH_DEG_PER_DEG = 1.0
SLOPE_KNEE_UPHILL_DEG_PER_DEG = 0.8
SLOPE_KNEE_DOWNHILL_DEG_PER_DEG = 0.6


def dimensionless_speed(speed_m_s: float, leg_length_m: float) -> float:
    """Froude-type speed ``v / sqrt(g L)`` used by Schwartz 2008 to define its speed classes."""
    return speed_m_s / math.sqrt(G * leg_length_m)


def stride_time_s(speed_m_s: float, leg_length_m: float) -> float:
    """Nominal stride time [s] from the step-length power law (module docstring)."""
    vstar = dimensionless_speed(speed_m_s, leg_length_m)
    step = STEP_LENGTH_FACTOR * leg_length_m * vstar**STEP_LENGTH_EXPONENT
    return 2.0 * step / speed_m_s


def _class_weights(vstar: float) -> dict[str, float]:
    names = rd.SPEED_CLASSES
    centres = [SPEED_CLASS_VSTAR[n] for n in names]
    v = min(max(vstar, centres[0]), centres[-1])
    weights = dict.fromkeys(names, 0.0)
    for i in range(len(names) - 1):
        if centres[i] <= v <= centres[i + 1]:
            f = (v - centres[i]) / (centres[i + 1] - centres[i])
            weights[names[i]] += 1.0 - f
            weights[names[i + 1]] += f
            break
    return weights


def schwartz_curve(angle: str, vstar: float, stat: str = "mean") -> np.ndarray:
    """Schwartz 2008 mean (or SD) curve of one angle interpolated at ``vstar`` (51 points, deg)."""
    table = rd.SCHWARTZ_MEAN_DEG if stat == "mean" else rd.SCHWARTZ_SD_DEG
    out = np.zeros(51)
    for name, w in _class_weights(vstar).items():
        if w:
            out += w * np.asarray(table[name][angle])
    return out


def foot_off_fraction(vstar: float) -> float:
    """Ipsilateral foot off [fraction of the cycle] interpolated at ``vstar`` (Schwartz 2008)."""
    return sum(w * rd.SCHWARTZ_FOOT_OFF[n] for n, w in _class_weights(vstar).items())


def fourier_fit(samples_51: np.ndarray, num_harmonics: int = NUM_HARMONICS) -> np.ndarray:
    """Coefficients ``[c0, a1, b1, ..., aK, bK]`` of a periodic curve sampled at 0, 2, .., 100 %."""
    y = np.asarray(samples_51, dtype=float)[:50]
    phi = np.arange(50) / 50.0
    cols = [np.ones(50)]
    for k in range(1, num_harmonics + 1):
        cols += [np.cos(2 * math.pi * k * phi), np.sin(2 * math.pi * k * phi)]
    basis = np.stack(cols, axis=1)
    coeffs, *_ = np.linalg.lstsq(basis, y, rcond=None)
    return coeffs


_BASES: Memo[np.ndarray] = Memo()


def fourier_basis(phi: np.ndarray, num_harmonics: int = NUM_HARMONICS) -> np.ndarray:
    """(3, n, 2K+1): basis, d/dphi and d2/dphi2 at phases ``phi`` (n,).

    Kept per process under the exact phases (``systems/content_key.py``; read-only): every
    walker a protocol worker builds evaluates the same table grids."""
    phi = np.atleast_1d(np.asarray(phi, dtype=float))
    return _BASES.get((phi, int(num_harmonics)), lambda: _fourier_basis(phi, num_harmonics))


def _fourier_basis(phi: np.ndarray, num_harmonics: int) -> np.ndarray:
    k = np.arange(1, num_harmonics + 1)
    w = 2 * math.pi * k
    arg = np.outer(phi, w)
    c, s = np.cos(arg), np.sin(arg)
    n = len(phi)
    out = np.zeros((3, n, 2 * num_harmonics + 1))
    out[0, :, 0] = 1.0
    out[0, :, 1::2], out[0, :, 2::2] = c, s
    out[1, :, 1::2], out[1, :, 2::2] = -w * s, w * c
    out[2, :, 1::2], out[2, :, 2::2] = -(w**2) * c, -(w**2) * s
    return out


def _slope_offsets(slope_deg: float) -> np.ndarray:
    """(4, 51) offsets [deg] for thigh, knee, ankle, tilt on a slope (module docstring)."""
    pct = np.linspace(0.0, 1.0, 51)
    # Periodic raised-cosine weights: "stance" peaks at mid-stance (30 %), is 0 in mid-swing;
    # "early" is a bump over loading response (12 %, SD 8 %).
    stance = 0.5 * (1.0 + np.cos(2.0 * math.pi * (pct - 0.3)))
    early = np.exp(-0.5 * ((pct - 0.12) / 0.08) ** 2)
    off = np.zeros((4, 51))
    off[THIGH] = SLOPE_THIGH_DEG_PER_DEG * slope_deg
    if slope_deg >= 0:
        off[KNEE] = SLOPE_KNEE_UPHILL_DEG_PER_DEG * slope_deg * stance
    else:
        off[KNEE] = SLOPE_KNEE_DOWNHILL_DEG_PER_DEG * (-slope_deg) * early
    # Geometric closure: the foot keeps its level-walking pitch relative to the belt,
    # pitch = thigh - knee + ankle, so d(ankle) = slope - d(thigh) + d(knee).
    off[ANKLE] = slope_deg - off[THIGH] + off[KNEE]
    return off


@dataclass(frozen=True)
class ReferenceGait:
    """Reference curves for one speed and slope (radians, Fourier coefficients per joint)."""

    speed_m_s: float
    slope_deg: float
    vstar: float
    stride_time_s: float
    foot_off: float
    swing_adjust: np.ndarray
    """(3, K) swing adjustment of hip, knee, ankle in Schwartz SDs (:func:`make_reference_gait`)."""
    coeffs: np.ndarray
    """(4, 2K+1) Fourier coefficients [rad] of thigh, knee, ankle, pelvis tilt."""

    def evaluate(self, phi: np.ndarray) -> np.ndarray:
        """(3, 4, n): value, d/dphi, d2/dphi2 of the four curves at phases ``phi`` [rad]."""
        b = fourier_basis(phi)
        return np.einsum("jk,dnk->djn", self.coeffs, b)

    def samples_deg(self) -> dict[str, np.ndarray]:
        """The reference at 0, 2, .., 100 % in degrees, with ``hip`` = thigh + tilt."""
        v = np.degrees(self.evaluate(np.linspace(0.0, 1.0, 51))[0])
        return {
            "thigh": v[THIGH],
            "knee": v[KNEE],
            "ankle": v[ANKLE],
            "pelvis_tilt": v[TILT],
            "hip": v[THIGH] + v[TILT],
        }


SWING_BUMP_CENTRES: tuple[float, ...] = (0.0, 0.22, 0.5, 0.78)
"""Centres of the swing adjustment bumps, in fractions of swing (0 = foot off, 1 = heel
strike): at toe-off (lift-off of the toe), early swing (MX1), mid-swing (MTC), late swing."""
SWING_BUMP_HALF_WIDTHS: tuple[float, ...] = (0.25, 0.25, 0.3, 0.22)
"""Half-widths of the bumps [fractions of swing]. The first reaches back into pre-swing (the
trailing foot's heel rise), the last ends at heel strike: stance from loading response to
mid-stance is never changed."""
ADJUSTED_JOINTS: tuple[tuple[int, str], ...] = (
    (THIGH, "hip_flexion"),
    (KNEE, "knee_flexion"),
    (ANKLE, "ankle_dorsiflexion"),
)
"""The joints the swing adjustment moves, with the Schwartz 2008 angle whose SD scales it."""


def swing_bumps(foot_off: float, pct: np.ndarray | None = None) -> np.ndarray:
    """(K, n) raised-cosine bumps ``cos^2(pi/2 (s - c)/w)`` over the swing fraction
    ``s = (pct - foot_off)/(1 - foot_off)`` at cycle fractions ``pct`` (default 0, 2, .., 100 %).
    """
    pct = np.linspace(0.0, 1.0, 51) if pct is None else np.asarray(pct, dtype=float)
    s = (pct - foot_off) / (1.0 - foot_off)
    out = np.zeros((len(SWING_BUMP_CENTRES), len(pct)))
    for i, (c, w) in enumerate(zip(SWING_BUMP_CENTRES, SWING_BUMP_HALF_WIDTHS, strict=True)):
        x = (s - c) / w
        out[i] = np.where(np.abs(x) < 1.0, np.cos(0.5 * math.pi * x) ** 2, 0.0)
    return out


NO_SWING_ADJUSTMENT = np.zeros((len(ADJUSTED_JOINTS), len(SWING_BUMP_CENTRES)))
"""The unadjusted reference (the data's own swing)."""


def make_reference_gait(
    speed_m_s: float,
    slope_deg: float,
    leg_length_m: float,
    swing_adjust: np.ndarray = NO_SWING_ADJUSTMENT,
) -> ReferenceGait:
    """Reference kinematics at a belt speed [m/s] and slope [deg] for a leg length [m].

    ``swing_adjust`` (3 joints x :data:`SWING_BUMP_CENTRES`, in units of the Schwartz SD of that
    joint at this speed) adds ``sum_k adjust[j, k] * bump_k(s) * SD_j`` to hip (thigh) flexion,
    knee flexion and ankle dorsiflexion from pre-swing to heel strike: the participant's own
    swing, fitted by :mod:`systems.plant.swing_calibration` so that the toe-clearance profile
    of this shoe and body has the participant's shape (the data's bodies did not wear this shoe).
    """
    vstar = dimensionless_speed(speed_m_s, leg_length_m)
    vfree = SPEED_CLASS_VSTAR["Free"]

    def delta(angle: str) -> np.ndarray:
        return schwartz_curve(angle, vstar) - schwartz_curve(angle, vfree)

    thigh_adult = np.add(rd.ADULT_HIP_FLEXION_DEG, rd.ADULT_PELVIS_TILT_DEG)
    thigh = thigh_adult + delta("hip_flexion") - delta("pelvis_tilt")
    knee = np.asarray(rd.ADULT_KNEE_FLEXION_DEG) + delta("knee_flexion")
    ankle = np.asarray(rd.ADULT_ANKLE_DORSIFLEXION_DEG) + delta("ankle_dorsiflexion")
    tilt = schwartz_curve("pelvis_tilt", vstar)
    foot_off = foot_off_fraction(vstar)
    curves = np.stack([thigh, knee, ankle, tilt]) + _slope_offsets(slope_deg)
    adjust = np.asarray(swing_adjust, dtype=float)
    if adjust.shape != NO_SWING_ADJUSTMENT.shape:
        raise ValueError(
            f"swing_adjust: got shape {adjust.shape}, must be {NO_SWING_ADJUSTMENT.shape}"
        )
    if adjust.any():
        bumps = swing_bumps(foot_off)
        for row, (joint, name) in enumerate(ADJUSTED_JOINTS):
            curves[joint] = curves[joint] + (adjust[row] @ bumps) * schwartz_curve(
                name, vstar, "sd"
            )
    coeffs = np.radians(np.stack([fourier_fit(c) for c in curves]))
    return ReferenceGait(
        speed_m_s=speed_m_s,
        slope_deg=slope_deg,
        vstar=vstar,
        stride_time_s=stride_time_s(speed_m_s, leg_length_m),
        foot_off=foot_off,
        swing_adjust=adjust.copy(),
        coeffs=coeffs,
    )


def reference_band_deg(speed_m_s: float, leg_length_m: float) -> dict[str, tuple[np.ndarray, ...]]:
    """Schwartz 2008 mean and SD (51 points) at this speed, for hip, knee, ankle, pelvis tilt."""
    vstar = dimensionless_speed(speed_m_s, leg_length_m)
    names = {
        "hip": "hip_flexion",
        "knee": "knee_flexion",
        "ankle": "ankle_dorsiflexion",
        "pelvis_tilt": "pelvis_tilt",
    }
    return {k: (schwartz_curve(v, vstar), schwartz_curve(v, vstar, "sd")) for k, v in names.items()}
