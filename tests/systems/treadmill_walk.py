"""A synthetic treadmill walk of the default shoes, for the set-up checks' tests: each foot in
stance flat on the belt and carried back along it, in swing lifted, turned and brought forward;
the pelvis markers above, between the feet. Exact kinematics (the belt's slope is known), with
optional capture noise, so the monitors' figures can be checked against the truth."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from systems.gait_codes import Phase
from systems.markers import LEGS, NUM_MARKERS, foot_marker_indices, marker_index
from systems.shoe import ShoeModel

PERIOD_S = 0.01


@dataclass(frozen=True)
class Walk:
    """``frames`` (N, 3M) [m]; ``gait`` (N, 4): each leg's Phase code, then its cycle count
    (1 from the start: synchronised), as the ground monitor's ``gait`` input."""

    frames: np.ndarray
    gait: np.ndarray


def _rot_y(deg: float) -> np.ndarray:
    a = math.radians(deg)
    return np.array([[math.cos(a), 0.0, math.sin(a)], [0.0, 1.0, 0.0],
                     [-math.sin(a), 0.0, math.cos(a)]])


def treadmill_walk(belt_deg: float = 0.0, *, speed_m_s: float = 1.0, seconds: float = 6.0,
                   stride_s: float = 1.2, stance_fraction: float = 0.62, noise_m: float = 0.0,
                   seed: int = 0, rock_deg: float = 0.0) -> Walk:
    """The walk (module docstring) on a belt at ``belt_deg`` (uphill along +X: the belt surface
    rises along +X), at ``speed_m_s`` (0: overground, the stance foot stands still). In stance
    the foot's pitch against the belt goes from +``rock_deg`` to -``rock_deg`` (a foot rolling
    over it; 0: flat throughout); ``noise_m``: capture noise SD per coordinate [m]."""
    rng = np.random.default_rng(seed)
    shoes = {leg: ShoeModel.default(leg) for leg in LEGS}
    belt = _rot_y(-belt_deg)  # the level belt turned to the slope (as sim-lab's belt)
    n = int(round(seconds / PERIOD_S))
    frames = np.full((n, NUM_MARKERS, 3), np.nan)
    gait = np.zeros((n, 4))
    gait[:, 2:] = 1.0
    stance_s = stance_fraction * stride_s
    for i, leg in enumerate(LEGS):
        y = 0.1 if leg == "left" else -0.1
        for k in range(n):
            phase = ((k * PERIOD_S) / stride_s + 0.5 * i) % 1.0
            t = phase * stride_s
            if t < stance_s:  # stance: on the belt, carried back from x0
                u = t / stance_s
                x = 0.3 - speed_m_s * t
                pitch = rock_deg * (1.0 - 2.0 * u)
                z = 0.0 if pitch >= 0 else math.sin(math.radians(-pitch)) * 0.2
                code = Phase.EARLY_STANCE if u < 0.5 else Phase.LATE_STANCE
            else:  # swing: lifted, the toe down then up, forward to x0
                u = (t - stance_s) / (stride_s - stance_s)
                x0 = 0.3 - speed_m_s * stance_s
                x = x0 + (0.3 - x0) * u if speed_m_s > 0 else 0.3 + 0.6 * u
                z = 0.08 * math.sin(math.pi * u)
                pitch = -40.0 * math.sin(math.pi * u) + 20.0 * u * u
                code = Phase.SWING
            rot = belt @ _rot_y(-pitch)
            origin = belt @ np.array([x, y, z])
            frames[k, list(foot_marker_indices(leg))] = shoes[leg].markers_in_lab(rot, origin)
            gait[k, i] = float(code)
    for k in range(n):
        centre = belt @ np.array([0.05, 0.0, 0.93])
        frames[k, marker_index("LASI")] = centre + belt @ np.array([0.0, 0.12, 0.0])
        frames[k, marker_index("RASI")] = centre + belt @ np.array([0.0, -0.12, 0.0])
    frames += rng.normal(0.0, noise_m, frames.shape) if noise_m > 0 else 0.0
    return Walk(np.ascontiguousarray(frames.reshape(n, 3 * NUM_MARKERS)), gait)


def exchange(frames: np.ndarray, a: str, b: str) -> np.ndarray:
    """The frames with the labels of markers ``a`` and ``b`` exchanged."""
    f = frames.copy().reshape(len(frames), NUM_MARKERS, 3)
    i, j = marker_index(a), marker_index(b)
    f[:, [i, j]] = f[:, [j, i]]
    return np.ascontiguousarray(f.reshape(len(frames), 3 * NUM_MARKERS))
