"""The participant's own swing: fit the reference kinematics so the toe clears the belt like a
person's, on this body, this shoe and this belt slope.

The reference angles come from other bodies that did not wear this shoe (``reference_gait``).
Replayed unchanged on the walker's shoe they put the rigid toe 20-50 mm *through* the belt at
foot off and give a clearance that rises almost monotonically through swing. Healthy swing
regulates the toe's path tightly (MTC SD about 4 mm at 13 mm mean, Winter 1992), so each
participant's swing is fitted, once per speed and slope, to a toe-clearance profile of the
shape people show over swing (fraction ``s`` of swing, 0 = foot off, 1 = heel strike):

* ``c(0) = 0``: the toe leaves the belt at foot off (no toe through the belt, no snapping
  hinge; the stance-to-swing transition is continuous);
* an early-swing maximum MX1 of ``target_mx1_m`` at ``s`` = :data:`MX1_AT` (MX1 at 10-35 % of
  swing, 20-45 mm: the bands of issue 11 from Winter 1992, Moosabhoy & Gard 2006, Schulz 2011);
* the minimum toe clearance MTC of ``target_mtc_m`` at ``s`` = :data:`MTC_AT` (MTC at about
  51 % of swing, Moosabhoy & Gard 2006; 12.9 mm, Winter 1992);
* rising after it to a late-swing maximum MX2 that the data's own kinematics set, held below
  ``max_mx2_m`` (MX2 33-68 mm, issue 11's band) by a one-sided penalty.

The fit moves hip, knee and ankle by smooth bumps over pre-swing and swing
(``reference_gait.swing_bumps``), in units of the Schwartz 2008 SD of each joint at this speed,
bounded to :data:`MAX_ADJUST_SD` and penalised (:data:`ADJUST_COST_MM_PER_SD`), so the joints
stay close to the normative mean. It is a bounded nonlinear least-squares problem
(``scipy.optimize.least_squares``) on the walker's own closed-form geometry; the result is
cached per (body, shoe, speed, slope, targets), in memory and on disk (``swing_fit_store``:
keyed on the inputs, the fit's source code and the library versions), so a protocol fits each
condition once and a new process reads the fits earlier ones made.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import PchipInterpolator
from scipy.optimize import least_squares

from systems.clearance_profile import swing_profile_features
from systems.plant import swing_fit_store
from systems.plant.leg_geometry import BodyGeometry, ShoePoints
from systems.plant.participant import Participant
from systems.plant.reference_gait import (
    ANKLE,
    KNEE,
    NO_SWING_ADJUSTMENT,
    THIGH,
    ReferenceGait,
    make_reference_gait,
)

MX1_AT = 0.22
"""Where the template puts MX1 [fraction of swing]: the middle of the 10-35 % band (issue 11;
MX1 at about 20-25 % of swing in Winter 1992's toe trajectories)."""
MTC_AT = 0.5
"""Where the template puts MTC [fraction of swing] (51 %, Moosabhoy & Gard 2006)."""
TEMPLATE_END = 0.62
"""The template is fitted from foot off to this fraction of swing; later swing (MX2, heel
strike) is the data's own."""
MAX_ADJUST_SD = 2.0
"""Largest adjustment of a joint [Schwartz SDs]: the fitted swing stays within the normative
+-2 SD band."""
ADJUST_COST_MM_PER_SD = 3.0
"""Penalty of one SD of adjustment, in mm of profile error (a design choice: a 1 SD joint
change is worth ~3 mm of shape error; smaller adjustments are preferred)."""
LIFT_WEIGHT = 5.0
"""Weight of ``c(0) = 0`` relative to one template point (the toe must leave cleanly)."""
FIT_POINTS = 40
"""Template points between foot off and :data:`TEMPLATE_END`."""
PROFILE_POINTS = 400
"""Phase samples per cycle of the nominal profile."""

HEEL_RETRACTION_S = 0.036
"""The earliest before heel strike a fitted swing's heel may stop moving forward relative to
the pelvis [s]. In the shipped recordings (18 annotated heel strikes with heel markers,
0.9-1.4 m/s: Qualisys 200 Hz, test_small and walk.c3d 100 Hz, PlugInC3D 60 Hz) it stops 36 ms
before (median; IQR 31-42 ms, range 7-61 ms): a swing that stops its heel earlier is pulled
to the median, one that stops it later is left as the data's own. Unheld, the Schwartz 2008
slow-speed curves on this body stop the heel 55-76 ms before heel strike at 0.7 m/s: the foot
hangs in the air moving back with the belt, and an online heel-strike detector sees the
landing 17-37 ms early (``tests/systems/test_gait_events.py``,
``test_walker_heel_stops_forward_when_real_heels_do``)."""
RETRACTION_WEIGHT = 4.0
"""Weight of the one-sided heel-retraction residual (the heel moving back relative to the
pelvis :data:`HEEL_RETRACTION_S` before heel strike), per :data:`RETRACTION_SCALE_M_S`."""
RETRACTION_SCALE_M_S = 0.05
"""Heel velocity [m/s] worth one fit unit (2 mm of profile error)."""

TOLERANCE_LIFT_M = 0.002
"""A fit is refused if the rigid toe at foot off is more than this below the belt [m]."""
TOLERANCE_MTC_M = 0.002
"""... or its MTC misses the target by more than this [m] ..."""
TOLERANCE_MX1_M = 0.006
"""... or its MX1 misses the target by more than this [m]."""


MTC_CHANGE_PER_DEG_UPHILL = -0.25 / 3.0
"""Relative change of median MTC per degree of uphill slope: -25 % at +3 deg in young adults
(Khandoker et al. 2010, JNER 7:18, treadmill; fes-models-and-devices.md §4)."""
MTC_CHANGE_PER_DEG_DOWNHILL = 0.33 / 3.0
"""Relative change of median MTC per degree of downhill slope: +33 % at -3 deg (same source)."""
MTC_SLOPE_LIMIT_DEG = 5.0
"""The trend is measured at +-3 deg; it is extrapolated to +-5 deg (the paper's slopes) and
held constant beyond (no data)."""


def slope_mtc_factor(slope_deg: float) -> float:
    """Factor on the level-ground target MTC for a belt slope [deg] (Khandoker et al. 2010)."""
    s = max(-MTC_SLOPE_LIMIT_DEG, min(MTC_SLOPE_LIMIT_DEG, slope_deg))
    per_deg = MTC_CHANGE_PER_DEG_UPHILL if s >= 0.0 else -MTC_CHANGE_PER_DEG_DOWNHILL
    return 1.0 + per_deg * s


@dataclass(frozen=True)
class SwingTargets:
    """The toe-clearance profile a participant's swing produces [m] (FES off)."""

    mtc_m: float
    mx1_m: float
    max_mx2_m: float


@dataclass(frozen=True)
class SwingFit:
    """A fitted swing and the nominal (unperturbed) toe-clearance features it gives."""

    adjust: np.ndarray
    """(3, K) adjustment of hip, knee, ankle [Schwartz SDs] (``make_reference_gait``)."""
    lift_m: float
    """Rigid toe clearance at foot off [m] (0 = the toe leaves the belt there)."""
    mx1_m: float
    mx1_at: float
    mtc_m: float
    mtc_at: float
    mx2_m: float
    mx2_at: float


def _chains(
    body: BodyGeometry,
    ref: ReferenceGait,
    phi: np.ndarray,
    right_ankle_offset_rad: float = 0.0,
    right_flexion_rad: tuple[np.ndarray, np.ndarray] | None = None,
) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Per leg (left, right) the ankle position relative to the hip (x, z) [m] and the foot
    pitch [rad] of the reference at right-leg phases ``phi``."""
    out = []
    for leg, phases in enumerate(((phi + 0.5) % 1.0, phi)):
        v = ref.evaluate(phases)[0]
        th, kn, an = v[THIGH], v[KNEE], v[ANKLE]
        if leg == 1:
            an = an + right_ankle_offset_rad
            if right_flexion_rad is not None:
                th = th + right_flexion_rad[0]
                kn = kn + right_flexion_rad[1]
        al = th - kn
        pitch = al + an
        ax = body.thigh_m * np.sin(th) + body.shank_m * np.sin(al)
        az = -body.thigh_m * np.cos(th) - body.shank_m * np.cos(al)
        out.append((ax, az, pitch))
    return out


def _pelvis_height(
    shoes: tuple[ShoePoints, ShoePoints],
    chains: list[tuple[np.ndarray, np.ndarray, np.ndarray]],
    phi: np.ndarray,
    foot_off: float,
    normal: np.ndarray,
) -> np.ndarray:
    """Hip height above the belt plane's origin [m]: the stance foot that needs the highest
    hip puts its lowest rear-sole point on the belt (``walker_kernel.write_outputs``)."""
    req = [
        -_lowest_along(normal, ax, az, pitch, shoes[leg].sole_hull_xz) / normal[1]
        for leg, (ax, az, pitch) in enumerate(chains)
    ]
    st_l = ((phi + 0.5) % 1.0) < foot_off
    st_r = phi < foot_off
    return np.where(st_l & st_r, np.maximum(req[0], req[1]), np.where(st_l, req[0], req[1]))


def nominal_pelvis_height(
    body: BodyGeometry,
    shoes: tuple[ShoePoints, ShoePoints],
    ref: ReferenceGait,
    normal: np.ndarray,
    phi: np.ndarray,
) -> np.ndarray:
    """Hip height [m] of the unperturbed reference at right-leg phases ``phi``."""
    return _pelvis_height(shoes, _chains(body, ref, phi), phi, ref.foot_off, normal)


def nominal_profile(
    body: BodyGeometry,
    shoes: tuple[ShoePoints, ShoePoints],
    ref: ReferenceGait,
    normal: np.ndarray,
    *,
    num: int = PROFILE_POINTS,
    right_ankle_offset_rad: float = 0.0,
    right_flexion_rad: tuple[np.ndarray, np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Right-leg rigid anterior-sole clearance over the cycle of the unperturbed reference.

    Returns right-leg phases (num,) and clearance [m], the pelvis from
    :func:`nominal_pelvis_height`'s rule. The rigid toe is used throughout (in stance the
    walker bends it about the MTP hinge instead).

    ``right_ankle_offset_rad`` turns the right foot; ``right_flexion_rad`` adds (thigh, knee)
    angles (num,) to the right leg: both measure the clearance's sensitivities.
    """
    phi = np.arange(num) / num
    chains = _chains(body, ref, phi, right_ankle_offset_rad, right_flexion_rad)
    hz = _pelvis_height(shoes, chains, phi, ref.foot_off, normal)
    ax, az, pitch = chains[1]
    c = _lowest_along(normal, ax, az + hz, pitch, shoes[1].anterior_hull_xz)
    return phi, c


def _lowest_along(
    normal: np.ndarray, ax: np.ndarray, az: np.ndarray, pitch: np.ndarray, hull: np.ndarray
) -> np.ndarray:
    """Lowest height along the belt normal [m] of shoe points ``hull`` (k, 2) for ankle
    positions (n,) and foot pitches (n,)."""
    c, s = np.cos(pitch)[:, None], np.sin(pitch)[:, None]
    px = ax[:, None] + c * hull[None, :, 0] - s * hull[None, :, 1]
    pz = az[:, None] + s * hull[None, :, 0] + c * hull[None, :, 1]
    return (normal[0] * px + normal[1] * pz).min(axis=1)


def heel_forward_velocity(
    body: BodyGeometry, shoe: ShoePoints, ref: ReferenceGait, phi: np.ndarray
) -> np.ndarray:
    """Forward velocity of the right HEEL marker relative to the hip [m/s] at right-leg phases
    ``phi`` (the pelvis is held at the belt's origin, so relative to the pelvis too)."""
    v = ref.evaluate(phi)
    th, kn, an = v[0][THIGH], v[0][KNEE], v[0][ANKLE]
    dth, dkn, dan = v[1][THIGH], v[1][KNEE], v[1][ANKLE]
    al, dal = th - kn, dth - dkn
    pitch, dp = al + an, dal + dan
    hx, hz = shoe.markers_xz[3]
    dx = (
        body.thigh_m * np.cos(th) * dth
        + body.shank_m * np.cos(al) * dal
        + (-np.sin(pitch) * hx - np.cos(pitch) * hz) * dp
    )
    return dx / ref.stride_time_s


def swing_fraction(phi: np.ndarray, foot_off: float) -> np.ndarray:
    """Fraction of swing of cycle phases (negative in stance)."""
    return (np.asarray(phi) - foot_off) / (1.0 - foot_off)


def profile_features(phi: np.ndarray, c: np.ndarray, foot_off: float) -> SwingFit:
    """MX1, MTC and MX2 of a nominal swing profile over the cycle phases ``phi`` (``adjust``
    left at zero): :func:`systems.clearance_profile.swing_profile_features` over swing, NaN
    where absent, and the rigid toe's clearance at foot off."""
    s = swing_fraction(phi, foot_off)
    m = s >= 0.0
    lift = float(np.interp(0.0, s[m], c[m]))
    f = swing_profile_features(s[m], c[m])
    return SwingFit(
        NO_SWING_ADJUSTMENT, lift, f.mx1_m, f.mx1_at, f.mtc_m, f.mtc_at, f.mx2_m, f.mx2_at
    )


_CACHE: dict[tuple, SwingFit] = {}


def fit_cache() -> dict[tuple, SwingFit]:
    """The fits made in this process (to hand to worker processes, :func:`seed_fit_cache`)."""
    return dict(_CACHE)


def seed_fit_cache(entries: dict[tuple, SwingFit]) -> None:
    """Add fits made elsewhere (a process pool's initializer): the same inputs give the same
    fit, so a worker need not fit again what its parent fitted while validating."""
    _CACHE.update(entries)


def fit_key(
    body: BodyGeometry,
    shoes: tuple[ShoePoints, ShoePoints],
    speed_m_s: float,
    slope_deg: float,
    targets: SwingTargets,
) -> tuple:
    """Everything of the inputs :func:`fit_swing` reads: the body's lengths, the hulls the
    pelvis and the clearance use, the right shoe's markers (its HEEL marker enters the
    heel-retraction residual), the speed, the slope and the targets. The memory cache's key,
    and the inputs' part of the disk store's (``swing_fit_store``)."""
    return (
        body.thigh_m,
        body.shank_m,
        body.leg_length_m,
        shoes[0].sole_hull_xz.tobytes(),
        shoes[1].sole_hull_xz.tobytes(),
        shoes[1].anterior_hull_xz.tobytes(),
        shoes[1].markers_xz.tobytes(),
        float(speed_m_s),
        float(slope_deg),
        targets,
    )


_FIT_FIELDS: dict[str, type] = {
    f.name: np.ndarray if f.name == "adjust" else float for f in dataclasses.fields(SwingFit)
}
"""The fields of a :class:`SwingFit` as the disk store keeps them."""


def fit_swing(
    body: BodyGeometry,
    shoes: tuple[ShoePoints, ShoePoints],
    speed_m_s: float,
    slope_deg: float,
    targets: SwingTargets,
) -> SwingFit:
    """The swing adjustment whose nominal toe clearance follows the template (module
    docstring) on a belt of ``slope_deg``; cached (deterministic: same inputs, same fit) in
    this process and on disk (``swing_fit_store``: bit for bit the fit that was made)."""
    key = fit_key(body, shoes, speed_m_s, slope_deg, targets)
    hit = _CACHE.get(key)
    if hit is not None:
        return hit
    stored = swing_fit_store.load(key, _FIT_FIELDS)
    if stored is not None:
        hit = SwingFit(**stored)  # type: ignore[arg-type]
        _CACHE[key] = hit
        return hit
    sl = math.radians(slope_deg)
    normal = np.array([-math.sin(sl), math.cos(sl)])
    leg = body.leg_length_m
    template = PchipInterpolator(
        [0.0, MX1_AT, MTC_AT, TEMPLATE_END],
        [0.0, targets.mx1_m, targets.mtc_m, targets.mtc_m + 0.25 * (targets.mx1_m - targets.mtc_m)],
    )
    points = np.linspace(0.0, TEMPLATE_END, FIT_POINTS)
    late = np.linspace(0.7, 1.0, 16)
    want = template(points)
    weight = np.ones(FIT_POINTS)
    weight[0] = LIFT_WEIGHT
    shape = NO_SWING_ADJUSTMENT.shape
    t_stride = make_reference_gait(speed_m_s, slope_deg, leg).stride_time_s
    retract_at = np.array([1.0 - HEEL_RETRACTION_S / t_stride])
    scale_m = 0.002  # residuals in units of 2 mm

    def residuals(p: np.ndarray) -> np.ndarray:
        ref = make_reference_gait(speed_m_s, slope_deg, leg, p.reshape(shape))
        phi, c = nominal_profile(body, shoes, ref, normal)
        s = swing_fraction(phi, ref.foot_off)
        m = s >= -0.05
        got = np.interp(points, s[m], c[m])
        over = np.maximum(np.interp(late, s[m], c[m]) - targets.max_mx2_m, 0.0)
        reg = p * (ADJUST_COST_MM_PER_SD * 0.001 / scale_m)
        heel = heel_forward_velocity(body, shoes[1], ref, retract_at)
        ret = RETRACTION_WEIGHT * np.minimum(heel, 0.0) / RETRACTION_SCALE_M_S
        return np.concatenate([weight * (got - want) / scale_m, 0.5 * over / scale_m, reg, ret])

    sol = least_squares(
        residuals,
        np.zeros(NO_SWING_ADJUSTMENT.size),
        bounds=(-MAX_ADJUST_SD, MAX_ADJUST_SD),
        x_scale=0.5,
        diff_step=1e-3,
    )
    adjust = sol.x.reshape(shape)
    ref = make_reference_gait(speed_m_s, slope_deg, leg, adjust)
    phi, c = nominal_profile(body, shoes, ref, normal)
    f = profile_features(phi, c, ref.foot_off)
    fit = SwingFit(adjust, f.lift_m, f.mx1_m, f.mx1_at, f.mtc_m, f.mtc_at, f.mx2_m, f.mx2_at)
    _CACHE[key] = fit
    swing_fit_store.store(key, {name: getattr(fit, name) for name in _FIT_FIELDS})
    return fit


def check_fit(fit: SwingFit, targets: SwingTargets, where: str, factor: float = 1.0) -> None:
    """Raise ``ValueError`` when a fitted swing misses its targets (the participant's targets
    cannot be met with this body and shoe): names the field, its value, what the swing reaches
    and the allowed deviation. ``factor``: the slope's factor on the level-ground MTC target."""
    bound = f"within +-{MAX_ADJUST_SD:g} SD of the normative joint angles"
    mtc_text = f"{targets.mtc_m / factor!r} m"
    if factor != 1.0:
        mtc_text += f" (x {factor:.2f} on this slope: {1000 * targets.mtc_m:.1f} mm)"
    if not fit.lift_m >= -TOLERANCE_LIFT_M:
        raise ValueError(
            f"target_mtc_m: got {mtc_text} ({where}): the fitted swing leaves the toe "
            f"{-1000 * fit.lift_m:.1f} mm below the belt at foot off ({bound}); allowed: at "
            f"most {1000 * TOLERANCE_LIFT_M:.0f} mm (this body and shoe cannot lift the toe)"
        )
    if not abs(fit.mtc_m - targets.mtc_m) <= TOLERANCE_MTC_M:
        raise ValueError(
            f"target_mtc_m: got {mtc_text} ({where}); the swing reaches "
            f"{1000 * fit.mtc_m:.1f} mm at best {bound}; allowed: a target within "
            f"{1000 * TOLERANCE_MTC_M:.0f} mm of what this body and shoe can reach"
        )
    if not abs(fit.mx1_m - targets.mx1_m) <= TOLERANCE_MX1_M:
        raise ValueError(
            f"swing.target_mx1_m: got {targets.mx1_m!r} m ({where}); the swing reaches "
            f"{1000 * fit.mx1_m:.1f} mm at best {bound}; allowed: a target within "
            f"{1000 * TOLERANCE_MX1_M:.0f} mm of what this body and shoe can reach"
        )
    if not fit.mx2_m > fit.mtc_m + 0.003:  # NaN (no distinct MTC) fails too
        raise ValueError(
            f"target_mtc_m: got {mtc_text} ({where}): the fitted swing has no distinct minimum "
            "toe clearance (late swing does not rise 3 mm above it); allowed: a target below "
            "the late-swing clearance of this body and shoe"
        )


def participant_swing(
    person: Participant,
    body: BodyGeometry,
    shoes: tuple[ShoePoints, ShoePoints],
    speed_m_s: float,
    slope_deg: float,
) -> SwingFit:
    """The participant's swing at this speed and slope: fitted on the slope to the slope's
    target MTC (:func:`slope_mtc_factor`), blended with the level-ground swing by
    ``swing.slope_adaptation``. Raises ``ValueError`` naming the field when the targets cannot
    be met with this body and shoe (:func:`check_fit`)."""
    level = SwingTargets(
        mtc_m=person.target_mtc_m,
        mx1_m=person.swing.target_mx1_m,
        max_mx2_m=person.swing.max_mx2_m,
    )
    flat = fit_swing(body, shoes, speed_m_s, 0.0, level)
    check_fit(flat, level, f"{person.name} at {speed_m_s:g} m/s, level")
    if slope_deg == 0.0:
        return flat
    factor = slope_mtc_factor(slope_deg)
    here = SwingTargets(level.mtc_m * factor, level.mx1_m, level.max_mx2_m)
    sloped = fit_swing(body, shoes, speed_m_s, slope_deg, here)
    check_fit(sloped, here, f"{person.name} at {speed_m_s:g} m/s, {slope_deg:+g} deg", factor)
    alpha = person.swing.slope_adaptation
    adjust = flat.adjust + alpha * (sloped.adjust - flat.adjust)
    nan = float("nan")
    return SwingFit(adjust, nan, nan, nan, nan, nan, nan, nan)
