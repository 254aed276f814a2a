"""Shared helpers of the walker tests: stepping the numpy core with phase-timed stimulation.

The tests drive :class:`systems.plant.walker_core.WalkerCore` directly (the same ``step`` the
Drake system calls) so that physics checks over minutes of walking stay fast; the Drake
Diagram itself is tested in ``test_walker.py``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from systems.markers import MARKER_PORT_SIZE
from systems.plant import Participant, Treadmill, WalkerOptions, make_walker_core
from systems.plant.walker_core import (
    I_PHI,
    MTC_WINDOW,
    O_ACT,
    O_ANGLES,
    O_CLEAR,
    O_CONTACT,
    O_EVENTS,
    O_FAT,
    O_MARKERS,
    WalkerCore,
)

NO_STIM = np.array([0, 0, 0, 0, 25, 25, 25, 25], dtype=float)


@dataclass
class Walk:
    core: WalkerCore
    clearance: np.ndarray  # (n, 2)
    events: np.ndarray  # (n, 6)
    angles: np.ndarray  # (n, 6)
    activation: np.ndarray  # (n, 4)
    fatigue: np.ndarray  # (n, 4)
    markers: np.ndarray  # (n, MARKER_PORT_SIZE)
    stimulation: np.ndarray  # (n, 8)
    contact: np.ndarray  # (n, 2) toe contact flags

    def log_arrays(self) -> dict[str, np.ndarray]:
        """The walk as the log keys ``fesdiagram.analysis.walk_fidelity`` reads (the truth
        stands in for the estimate: the core has no estimator); every cycle counts as
        stimulated."""
        n = len(self.clearance)
        out: dict[str, np.ndarray] = {
            "t": np.arange(1, n + 1) * self.core.h,
            "markers": self.markers,
        }
        for k, leg in enumerate(("left", "right")):
            out[f"{leg}/clearance_true_m"] = self.clearance[:, k]
            out[f"{leg}/clearance_m"] = self.clearance[:, k]
            out[f"{leg}/clearance_valid"] = np.ones(n)
            out[f"{leg}/toe_contact"] = self.contact[:, k]
            out[f"{leg}/stimulated_cycle"] = np.ones(n)
            out[f"true/{leg}/heel_strike"] = self.events[:, 3 * k]
            out[f"true/{leg}/toe_off"] = self.events[:, 3 * k + 1]
            for j, joint in enumerate(("hip", "knee", "ankle")):
                out[f"{leg}/{joint}_deg"] = self.angles[:, 3 * k + j]
        return out


def walk(
    participant: Participant,
    speed: float,
    seconds: float,
    *,
    slope: float = 0.0,
    seed: int = 1,
    ta_us: tuple[float, float] = (0.0, 0.0),
    gs_us: tuple[float, float] = (0.0, 0.0),
    ta_from_s: float = 0.0,
    ta_until_s: float = float("inf"),
    options: WalkerOptions = WalkerOptions(marker_noise_m=0.0),  # noqa: B008
) -> Walk:
    """Walk with TA stimulated in swing and GS from mid-stance (30 % of the cycle) to heel
    strike, at fixed pulse widths per leg (left, right) and 25 mA, as the paper's profiles do
    at their plateaus."""
    core = make_walker_core(participant, Treadmill(speed, slope), seed=seed, options=options)
    x = core.initial_state()
    fo = core.ref.foot_off
    n = round(seconds / core.h)
    out = {
        k: []
        for k in (
            "clearance",
            "events",
            "angles",
            "activation",
            "fatigue",
            "markers",
            "stimulation",
            "contact",
        )
    }
    for k in range(n):
        phi = x[I_PHI]
        phases = ((phi + 0.5) % 1.0, phi)
        stim = NO_STIM.copy()
        t = k * core.h
        for leg in (0, 1):
            if phases[leg] >= 0.3:
                stim[2 + leg] = gs_us[leg]
            if phases[leg] >= fo and ta_from_s <= t < ta_until_s:
                stim[leg] = ta_us[leg]
        core.step(x, stim)
        out["clearance"].append(x[O_CLEAR : O_CLEAR + 2].copy())
        out["events"].append(x[O_EVENTS : O_EVENTS + 6].copy())
        out["angles"].append(x[O_ANGLES : O_ANGLES + 6].copy())
        out["activation"].append(x[O_ACT : O_ACT + 4].copy())
        out["fatigue"].append(x[O_FAT : O_FAT + 4].copy())
        out["markers"].append(x[O_MARKERS : O_MARKERS + MARKER_PORT_SIZE].copy())
        out["stimulation"].append(stim)
        out["contact"].append(x[O_CONTACT : O_CONTACT + 2].copy())
    return Walk(core, **{k: np.array(v) for k, v in out.items()})


def swings(w: Walk, leg: int) -> list[np.ndarray]:
    """Tick indices of each complete swing of ``leg`` (toe-off to heel strike)."""
    sw = w.events[:, 3 * leg + 2] > 0
    edges = np.flatnonzero(np.diff(sw.astype(int)))
    out = []
    for a, b in zip(edges[:-1], edges[1:], strict=False):
        if sw[a + 1]:
            out.append(np.arange(a + 1, b + 1))
    return out


def mtc_per_swing(w: Walk, leg: int, skip: int = 1) -> np.ndarray:
    """Minimum toe clearance [m] of each swing: the lowest clearance in the middle half of
    swing (MTC at about 51 % of swing, Moosabhoy & Gard 2006)."""
    out = []
    for idx in swings(w, leg)[skip:]:
        c = w.clearance[idx, leg]
        n = len(c)
        out.append(c[int(MTC_WINDOW[0] * n) : int(MTC_WINDOW[1] * n) + 1].min())
    return np.array(out)


def mtc_both(w: Walk, skip: int = 1) -> np.ndarray:
    return np.concatenate([mtc_per_swing(w, 0, skip), mtc_per_swing(w, 1, skip)])


def cycles(w: Walk, leg: int, column: int, points: int = 51) -> np.ndarray:
    """Angle ``column`` of ``w.angles`` time-normalised over each complete gait cycle of
    ``leg`` (heel strike to heel strike), ``points`` samples each."""
    hs = np.flatnonzero(w.events[:, 3 * leg] > 0)
    out = []
    for a, b in zip(hs[:-1], hs[1:], strict=False):
        seg = w.angles[a : b + 1, column]
        t = np.linspace(0.0, 1.0, len(seg))
        out.append(np.interp(np.linspace(0.0, 1.0, points), t, seg))
    return np.array(out)
