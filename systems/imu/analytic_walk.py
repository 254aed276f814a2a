"""An analytic walk: a shoe's motion in closed form, with exact derivatives, to test the IMU path
against a known truth (``docs/imu.md``, "Accuracy").

Each stride of the foot (sagittal plane; pitch ``theta`` about the shoe's y axis, > 0 toe down)
is a **foot flat** (``foot_flat_s``: the shoe stands still, flat on the ground) and a **moving
phase** (heel rise, push-off, swing, heel strike, foot slap) in which the pitch, the height and
the forward travel of the shoe-frame origin are polynomials in ``u`` (the fraction of the
moving phase)::

    theta(u) = sum_j c_j B_j(u)           z(u) = sum_j d_j B_j(u) + lift 64 u^3 (1 - u)^3
    x(u)     = L (10 u^3 - 15 u^4 + 6 u^5) + sum_j e_j B_j(u)      B_j = u^3 (1 - u)^3 P_j(2u - 1)

(``P_j`` Legendre polynomials, j < :data:`NUM_SHAPES`; ``L`` the stride length). Every
``B_j`` vanishes with its first two derivatives at both ends, so the motion joins the still
foot flats with continuous position, velocity and acceleration (continuous IMU readings). The
coefficients are the least-squares fit, with a penalty on jerk, to templates of a healthy
swing at about 1.2 m/s (:data:`PITCH_TEMPLATE_DEG`, :data:`HEIGHT_TEMPLATE_M`,
:data:`TRAVEL_TEMPLATE`: toe off at 50-60 deg pitch, MX1 25-40 mm, MTC 10-20 mm, heel strike at
-15 deg; the walker's swing, docs/plant.md), fitted once per stride duration. Stride time and
the mid-swing lift vary from stride to stride (seeded), so MTC varies like people's (SD a few
mm).

Overground the foot advances ``L = speed * stride`` per stride; on a treadmill
(``treadmill=True``) the same motion is seen from the lab with the belt moving at ``-speed``.
A slope turns the walk about the lab Y axis (the ground rising along +X for ``slope_deg > 0``).

Not a model of gait: a smooth, plausible, exactly known motion with the phases a foot-worn IMU
must handle (stillness, rolling on and off the ground, swing).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.polynomial import Legendre, Polynomial

from systems.imu.kinematics import ShoeTrajectory

NUM_SHAPES = 10
"""Shape functions per channel."""
JERK_PENALTY = 1e-9
"""Weight of the jerk penalty (dimensionless, against the template error in template units)."""
PITCH_TEMPLATE_DEG: tuple[tuple[float, float], ...] = (
    (0.0, 0.0), (0.1, 5.0), (0.2, 20.0), (0.3, 48.0), (0.36, 60.0), (0.44, 52.0),
    (0.55, 25.0), (0.7, -8.0), (0.78, -18.0), (0.83, -15.0), (0.9, -5.0), (1.0, 0.0),
)
"""Pitch of the shoe [deg] over the moving phase (u, theta): heel rise, toe-off at u = 0.3,
swing, heel strike at u = 0.83, foot slap."""
HEIGHT_TEMPLATE_M: tuple[tuple[float, float], ...] = (
    (0.0, 0.0), (0.1, 0.012), (0.2, 0.07), (0.3, 0.21), (0.36, 0.28), (0.44, 0.26),
    (0.55, 0.115), (0.65, 0.04), (0.72, 0.016), (0.78, 0.012), (0.83, 0.004), (0.9, 0.0),
    (1.0, 0.0),
)
"""Height of the shoe-frame origin (the heel end of the sole) [m] over the moving phase."""
TRAVEL_TEMPLATE: tuple[tuple[float, float], ...] = (
    (0.0, 0.0), (0.15, 0.005), (0.3, 0.07), (0.4, 0.22), (0.55, 0.55), (0.7, 0.88),
    (0.83, 1.0), (1.0, 1.0),
)
"""Forward travel of the origin [fraction of the stride length] over the moving phase."""
TOE_OFF_U, HEEL_STRIKE_U = 0.3, 0.83
"""Where in the moving phase the templates put toe-off and heel strike."""


@dataclass(frozen=True)
class AnalyticWalkParams:
    """The walk (module docstring): speed [m/s], times [s], lengths [m], angles [deg].

    Attributes:
        speed_m_s: walking (or belt) speed.
        stride_s: mean stride time.
        foot_flat_s: how long the foot stands still and flat in each stride.
        lateral_m: the shoe's constant lateral position (y).
        slope_deg: ground slope (> 0 uphill along +X).
        treadmill: seen from a treadmill's lab (the stance foot moves back at ``speed``).
        stride_time_cv: stride-to-stride coefficient of variation of the stride time.
        lift_sd_m: SD of the stride-to-stride mid-swing lift (varies MTC).
    """

    speed_m_s: float = 1.2
    stride_s: float = 1.1
    foot_flat_s: float = 0.2
    lateral_m: float = -0.1
    slope_deg: float = 0.0
    treadmill: bool = False
    stride_time_cv: float = 0.02
    lift_sd_m: float = 0.003

    def __post_init__(self) -> None:
        if not (0.5 <= self.stride_s - self.foot_flat_s <= 2.5 and self.foot_flat_s >= 0.05):
            raise ValueError(
                f"stride_s, foot_flat_s: got {self.stride_s}, {self.foot_flat_s}; the foot "
                "flat must be >= 0.05 s and the moving phase 0.5-2.5 s"
            )
        if not (0.0 < self.speed_m_s <= 3.0):
            raise ValueError(f"speed_m_s: got {self.speed_m_s}, must be in (0, 3] m/s")
        if not abs(self.slope_deg) <= 15.0:
            raise ValueError(f"slope_deg: got {self.slope_deg}, must be in [-15, 15] deg")


def _shapes() -> list[Polynomial]:
    """The shape functions ``u^3 (1 - u)^3 P_j(2u - 1)`` as polynomials in u."""
    u = Polynomial([0.0, 1.0])
    window = u**3 * (1 - u) ** 3
    out = []
    for j in range(NUM_SHAPES):
        legendre = Legendre.basis(j).convert(kind=Polynomial)
        out.append(window * legendre(2 * u - 1))
    return out


def _fit(knots: tuple[tuple[float, float], ...], base: Polynomial) -> Polynomial:
    """``base`` plus the shape functions' least-squares fit to the template through ``knots``
    (linear between them), with a penalty on the added part's jerk (module docstring)."""
    shapes = _shapes()
    grid = np.linspace(0.0, 1.0, 201)
    ks, kv = zip(*knots, strict=True)
    target = np.interp(grid, ks, kv) - base(grid)
    w = math.sqrt(JERK_PENALTY)
    design = np.concatenate([np.stack([s(grid) for s in shapes], axis=1),
                             w * np.stack([s.deriv(3)(grid) for s in shapes], axis=1)])
    rhs = np.concatenate([target, np.zeros(len(grid))])
    coef = np.linalg.lstsq(design, rhs, rcond=None)[0]
    out = base
    for c, s in zip(coef, shapes, strict=True):
        out = out + float(c) * s
    return out


_U = Polynomial([0.0, 1.0])
_MIN_JERK = 10 * _U**3 - 15 * _U**4 + 6 * _U**5
_PITCH = _fit(tuple((u, math.radians(v)) for u, v in PITCH_TEMPLATE_DEG), Polynomial([0.0]))
_HEIGHT = _fit(HEIGHT_TEMPLATE_M, Polynomial([0.0]))
_TRAVEL = _fit(TRAVEL_TEMPLATE, _MIN_JERK)
_LIFT = 64.0 * _U**3 * (1 - _U) ** 3


class AnalyticWalk:
    """A seeded sequence of strides of one foot (module docstring).

    Times start at the first stride's foot flat. :meth:`trajectory` evaluates the exact
    motion at any times; :attr:`toe_off_s` and :attr:`heel_strike_s` are the strides'
    template events, :attr:`duration_s` the walk's length.
    """

    def __init__(self, params: AnalyticWalkParams = AnalyticWalkParams(), *,  # noqa: B008
                 strides: int = 20, seed: int = 0) -> None:
        self.params = params
        rng = np.random.default_rng(seed)
        stride = params.stride_s * (1.0 + params.stride_time_cv * rng.standard_normal(strides))
        self._lift = params.lift_sd_m * rng.standard_normal(strides)
        self._starts = np.concatenate([[0.0], np.cumsum(stride)])
        self._moving = stride - params.foot_flat_s
        self._x0 = np.concatenate([[0.0], np.cumsum(params.speed_m_s * stride)])
        self.duration_s = float(self._starts[-1])
        begin = self._starts[:-1] + params.foot_flat_s
        self.toe_off_s = begin + TOE_OFF_U * self._moving
        self.heel_strike_s = begin + HEEL_STRIKE_U * self._moving

    def _planar(self, t: np.ndarray) -> np.ndarray:
        """(9, N): theta, theta', theta'', x, x', x'', z, z', z'' in the ground's frame."""
        par = self.params
        out = np.zeros((9, len(t)))
        k = np.clip(np.searchsorted(self._starts, t, side="right") - 1, 0, len(self._moving) - 1)
        for i in np.unique(k):
            sel = np.flatnonzero(k == i)
            tau = t[sel] - self._starts[i] - par.foot_flat_s
            moving = (tau >= 0.0) & (tau <= self._moving[i])
            out[3, sel] = np.where(tau < 0.0, self._x0[i], self._x0[i + 1])
            if not moving.any():
                continue
            d = self._moving[i]
            u = tau[moving] / d
            cols = sel[moving]
            length = self._x0[i + 1] - self._x0[i]
            channels = (
                (0, _PITCH, 1.0, 0.0),
                (3, _TRAVEL, length, self._x0[i]),
                (6, _HEIGHT + self._lift[i] * _LIFT, 1.0, 0.0),
            )
            for row, poly, scale, offset in channels:
                out[row, cols] = offset + scale * poly(u)
                out[row + 1, cols] = scale * poly.deriv(1)(u) / d
                out[row + 2, cols] = scale * poly.deriv(2)(u) / d**2
        return out

    def trajectory(self, t: np.ndarray) -> ShoeTrajectory:
        """The exact motion at times ``t`` [s] (lab frame, module docstring)."""
        t = np.asarray(t, dtype=float)
        par = self.params
        th, thd, thdd, x, xd, xdd, z, zd, zdd = self._planar(t)
        if par.treadmill:
            x = x - par.speed_m_s * t
            xd = xd - par.speed_m_s
        n = len(t)
        c, s = np.cos(th), np.sin(th)
        rot = np.zeros((n, 3, 3))  # Ry(theta): theta > 0 turns the toe (x axis) down
        rot[:, 0, 0], rot[:, 0, 2], rot[:, 1, 1] = c, s, 1.0
        rot[:, 2, 0], rot[:, 2, 2] = -s, c
        zero = np.zeros(n)
        pos = np.stack([x, np.full(n, par.lateral_m), z], axis=1)
        vel = np.stack([xd, zero, zd], axis=1)
        acc = np.stack([xdd, zero, zdd], axis=1)
        omega = np.stack([zero, thd, zero], axis=1)
        alpha = np.stack([zero, thdd, zero], axis=1)
        a = math.radians(par.slope_deg)
        tilt = np.array([[math.cos(a), 0.0, -math.sin(a)], [0.0, 1.0, 0.0],
                         [math.sin(a), 0.0, math.cos(a)]])  # ground -> lab: +X rises
        return ShoeTrajectory(t, tilt @ rot, pos @ tilt.T, vel @ tilt.T, acc @ tilt.T,
                              omega @ tilt.T, alpha @ tilt.T)

    def ground_velocity_m_s(self) -> tuple[float, float, float]:
        """The ground's velocity in the lab [m/s]: the belt's on a treadmill, else 0."""
        if not self.params.treadmill:
            return (0.0, 0.0, 0.0)
        a = math.radians(self.params.slope_deg)
        v = self.params.speed_m_s
        return (-v * math.cos(a), 0.0, -v * math.sin(a))
