"""GroundMonitor: is the belt under the feet the ground plane the clearance is measured from?

The clearance (``systems/clearance_estimator.py``) is measured from a ground plane given before
the run: the session's calibrated belt plane for the scenario's slope, or the ideal slope plane.
A treadmill left at another slope, or a plane of another set-up, makes every clearance wrong
while every marker check passes (a level belt under a +5 deg plane reads the foot 20 mm low
at one end of the stance and 20 mm high at the other). This block checks the plane against
the walk itself, every stance:

- **foot flat.** In stance the foot rides on the belt. Per control step the shoe is registered
  to its markers (the clearance estimator's fit) and three numbers of the frame go into a ring
  of the last ``window_frames`` frames: the sole's pitch against the plane [deg], and the
  height above the plane and the travel along it of one point of the sole (the shoe-frame
  point ``reference_fraction`` of the shoe's length ahead of the heel end, on the sole). The
  stance's foot-flat window is the ring in which the pitch varied least (the foot translates
  without rotating) while the foot travelled at least ``min_travel_m``;
- **the belt's slope.** A belt carries the stance foot along its own surface, so in that window
  the height changes with the travel by ``tan(belt slope - plane slope)``: the least-squares
  slope of height against travel is the belt's slope against the plane (the **slope error**,
  deg; it does not depend on where the foot is, on how it is pitched, or on the walking
  direction);
- **decision.** At toe-off (the gait phase's SWING) the stance is decided when its foot-flat
  window varied by at most ``flat_spread_deg``; ``confirm_stances`` consecutive decided stances
  (either foot) with ``|slope error| > max_slope_error_deg`` latch ``ground_mismatch``, which
  the safety supervisor turns into the ``GROUND_MISMATCH`` fault (every channel 0, latched).

Overground the stance foot does not travel: no stance is decided and nothing can be checked
(a level floor is what a recording's session calibration assumes,
``systems/shoe_calibration.py``).

The per-step math is :func:`systems.clearance_fit.ground_step` (compiled; its state is the
block's discrete state, so a context clones and batches with it).
"""

# No ``from __future__ import annotations``: Drake's yaml_load_typed reads the field types of
# GroundMonitorConfig at run time.

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from pydrake.systems.framework import Context, DiscreteValues, LeafSystem

from systems.batch import per_instance, shared
from systems.channels import CONTROL_PERIOD_S
from systems.clearance_fit import (
    GC_CONFIRM,
    GC_FLAT_SPREAD,
    GC_MAX_ERROR,
    GC_MAX_RMS,
    GC_MIN_TRAVEL,
    GC_SIZE,
    GC_SWING,
    GC_WINDOW,
    GP_D,
    GP_F,
    GP_N,
    GP_SIZE,
    GS_DECIDED,
    GS_ERROR,
    GS_LAST_LEG,
    GS_MISMATCH,
    GS_MISMATCH_LEG,
    ground_state,
    ground_step,
    ground_step_batch,
    pack_model,
)
from systems.control_stages import check_offset
from systems.field_ranges import raise_first_out_of_range
from systems.gait_codes import Phase
from systems.ground_plane import GroundPlane
from systems.markers import LEGS, MARKER_PORT_SIZE, foot_marker_indices


@dataclass
class GroundMonitorConfig:
    """The ground check of a scenario (section ``ground_check``): defined here once, embedded by
    the scenario. A plain (not frozen) dataclass so that Drake's ``yaml_load_typed`` can fill it.

    window_s: length of a foot-flat window [s] (default 0.1 s: 10 frames; the foot is flat on
        the belt for 0.2-0.4 s of a stance at 0.7-1.2 m/s). Range [0.05, 0.3].
    flat_spread_deg: the sole's pitch may vary by at most this in a foot-flat window [deg]
        (default 1.5: the walker's flattest windows vary by 0.4-0.9 deg, its heel strike and
        heel rise by 5-50 deg in 0.1 s). Range (0, 10].
    min_travel_m: least travel of the foot along the belt in the window [m] (default 0.03:
        the belt carries it 0.05-0.12 m in 0.1 s at 0.7-1.2 m/s; overground it stands still and
        nothing is decided). Range (0, 0.5].
    max_slope_error_deg: largest slope error of a stance [deg] (default 3: the protocol's
        slopes are 5 deg apart; the foot-flat slope error of the simulated walker on the right
        plane has an SD of 0.6-0.8 deg per stance and stays within 2.5 deg, so 3 deg is about
        four of its SDs and catches a belt one protocol step off; ``benchmarks/ground_check.py``
        measures it). Range (0, 45).
    confirm_stances: consecutive decided stances beyond it for a mismatch (default 2: one per
        foot, a single odd stance never stops a run). Range [1, 20].
    """

    window_s: float = 0.1
    flat_spread_deg: float = 1.5
    min_travel_m: float = 0.03
    max_slope_error_deg: float = 3.0
    confirm_stances: int = 2

    def validate(self) -> None:
        """Raise ``ValueError("<field>: got <value>, must be ...")`` on the first bad field."""
        self.params()

    def params(self, *, period_s: float = CONTROL_PERIOD_S, offset_s: float = 0.0,
               max_residual_m: float = 0.005) -> "GroundMonitorParams":
        """The block's parameters at the control ``period_s`` and stage ``offset_s``;
        ``max_residual_m``: the clearance estimator's residual threshold (a frame whose fit is
        worse is not used)."""
        checks = (
            ("window_s", 0.05 <= self.window_s <= 0.3, "[0.05, 0.3] s"),
            ("flat_spread_deg", 0.0 < self.flat_spread_deg <= 10.0, "(0, 10] deg"),
            ("min_travel_m", 0.0 < self.min_travel_m <= 0.5, "(0, 0.5] m"),
            ("max_slope_error_deg", 0.0 < self.max_slope_error_deg < 45.0, "(0, 45) deg"),
        )
        raise_first_out_of_range(self, checks)
        if not (isinstance(self.confirm_stances, int) and 1 <= self.confirm_stances <= 20):
            raise ValueError(f"confirm_stances: got {self.confirm_stances!r}, must be an "
                             "integer in [1, 20]")
        return GroundMonitorParams(
            window_frames=max(3, round(self.window_s / period_s)),
            flat_spread_deg=float(self.flat_spread_deg),
            min_travel_m=float(self.min_travel_m),
            max_slope_error_deg=float(self.max_slope_error_deg),
            confirm_stances=int(self.confirm_stances),
            max_residual_m=float(max_residual_m),
            period_s=period_s,
            offset_s=offset_s,
        )


@dataclass(frozen=True)
class GroundMonitorParams:
    """The block's parameters (:meth:`GroundMonitorConfig.params`; the config's fields in
    frames and the control stage). reference_fraction: where along the shoe (from the heel end
    of the sole, as a fraction of its length) the point whose height and travel are followed
    sits (0.4: mid-foot, so a slow heel or forefoot rocker moves it little)."""

    window_frames: int = 10
    flat_spread_deg: float = GroundMonitorConfig.flat_spread_deg
    min_travel_m: float = GroundMonitorConfig.min_travel_m
    max_slope_error_deg: float = GroundMonitorConfig.max_slope_error_deg
    confirm_stances: int = GroundMonitorConfig.confirm_stances
    max_residual_m: float = 0.005
    reference_fraction: float = 0.4
    period_s: float = CONTROL_PERIOD_S
    offset_s: float = 0.0

    def __post_init__(self) -> None:
        if not 3 <= self.window_frames <= 100:
            raise ValueError(f"window_frames: got {self.window_frames}, must be in [3, 100]")
        if not 0.0 < self.max_residual_m <= 0.05:
            raise ValueError(f"max_residual_m: got {self.max_residual_m}, must be in (0, 0.05] m")
        if not 0.0 <= self.reference_fraction <= 1.0:
            raise ValueError(f"reference_fraction: got {self.reference_fraction}, must be in "
                             "[0, 1]")
        check_offset("offset_s", self.offset_s, self.period_s)

    def config_array(self) -> np.ndarray:
        """The kernel's ``config`` (``systems/clearance_fit.py``, ground monitor layout)."""
        config = np.zeros(GC_SIZE)
        config[GC_WINDOW] = float(self.window_frames)
        config[GC_FLAT_SPREAD] = self.flat_spread_deg
        config[GC_MIN_TRAVEL] = self.min_travel_m
        config[GC_MAX_ERROR] = self.max_slope_error_deg
        config[GC_CONFIRM] = float(self.confirm_stances)
        config[GC_MAX_RMS] = self.max_residual_m
        config[GC_SWING] = float(Phase.SWING)
        return config


def plane_array(ground: GroundPlane) -> np.ndarray:
    """The kernel's ``plane``: unit normal, offset, and the lab's +X projected on the plane
    (the direction the travel is measured along)."""
    n = ground.normal
    forward = np.array([1.0, 0.0, 0.0]) - n * n[0]
    forward /= np.linalg.norm(forward)
    plane = np.zeros(GP_SIZE)
    plane[GP_N : GP_N + 3] = n
    plane[GP_D] = ground.offset_m
    plane[GP_F : GP_F + 3] = forward
    return plane


def shoe_arrays(shoes: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """Both legs' ``(bases (2, 4), model (2, 16, 6, 3))`` of :func:`pack_model` (3 markers
    make a fit)."""
    bases, models = [], []
    for leg in LEGS:
        b, m = pack_model(shoes[leg].marker_positions,
                          [3 * int(i) for i in foot_marker_indices(leg)], 3)
        bases.append(b)
        models.append(m)
    return np.ascontiguousarray(bases), np.ascontiguousarray(models)


class GroundMonitor(LeafSystem):
    """The ground plane checked against the walk (module docstring), both legs.

    Inputs: ``markers`` (3M, m; the layout of `systems/markers.py`; NaN = occluded),
    ``gait`` (4: the left and right gait phase,
    :class:`systems.gait_codes.Phase` codes, then their cycle counts: a leg counts once its
    phase is synchronised, ``cycle_index`` > 0). Outputs, state-backed (updated every
    ``params.period_s`` at ``params.offset_s``): ``ground_mismatch`` (1: 0/1, latched) and
    ``slope_error_deg`` (2: the left and right foot's last decided slope error of the belt
    against the plane [deg], > 0 when the belt rises along the walk more than the plane; NaN
    until a stance of that foot is decided).

    ``batch`` = N monitors in one block (``systems/batch.py``; ports N x 3M, N x 4, N and
    N x 2, instance-major): ``shoes``, ``ground`` and ``params`` are one value for all or one
    per instance (they share ``period_s`` and ``offset_s``); each instance has its own state
    and latch (:func:`systems.clearance_fit.ground_step_batch`).
    """

    def __init__(self, shoes: Mapping[str, Any] | Sequence[Mapping[str, Any]],
                 ground: GroundPlane | Sequence[GroundPlane],
                 params: GroundMonitorParams | Sequence[GroundMonitorParams] = (
                     GroundMonitorParams()  # noqa: B008 (frozen)
                 ),
                 *, batch: int = 1, name: str = "ground_check") -> None:
        super().__init__()
        all_shoes = per_instance("shoes", shoes, batch, Mapping)
        grounds = per_instance("ground", ground, batch, GroundPlane)
        instances = per_instance("params", params, batch, GroundMonitorParams)
        period = shared("period_s", [p.period_s for p in instances])
        offset = shared("offset_s", [p.offset_s for p in instances])
        self.set_name(name)
        self.batch = batch
        self.params = instances[0]
        self.ground = grounds[0]
        self.instances = tuple(zip(grounds, instances, strict=True))
        """(ground, params) of each instance."""
        # per instance, stacked (the batch kernel's); instance 0's alone (step, run)
        self._configs = np.ascontiguousarray([p.config_array() for p in instances])
        arrays = [shoe_arrays(s) for s in all_shoes]
        self._all_bases = np.ascontiguousarray([b for b, _ in arrays])
        self._all_models = np.ascontiguousarray([m for _, m in arrays])
        self._planes = np.ascontiguousarray([plane_array(g) for g in grounds])
        self._prefs = np.ascontiguousarray(
            [[[p.reference_fraction * s[leg].length_m, 0.0, 0.0] for leg in LEGS]
             for s, p in zip(all_shoes, instances, strict=True)]
        )
        self._config, self._bases, self._model = (
            self._configs[0], self._all_bases[0], self._all_models[0]
        )
        self._plane, self._pref = self._planes[0], self._prefs[0]
        self._markers = self.DeclareVectorInputPort("markers", batch * MARKER_PORT_SIZE)
        self._gait = self.DeclareVectorInputPort("gait", batch * 4)
        states = [ground_state(p.window_frames) for p in instances]
        self._starts = np.cumsum([0] + [len(x) for x in states]).astype(np.int64)
        x0 = np.concatenate(states)
        first = self._starts[:-1]
        self._mismatch_at = first + GS_MISMATCH
        self._error_at = (first[:, None] + GS_ERROR + np.arange(2)).ravel()
        # Group 0: every instance's monitor state, stepped in place by the compiled kernel;
        # groups 1 and 2 mirror its outputs, so Drake serves them in C++
        # (DeclareStateOutputPort).
        self._xd = int(self.DeclareDiscreteState(x0))  # int: faster lookups
        mismatch = self.DeclareDiscreteState(x0[self._mismatch_at])
        error = self.DeclareDiscreteState(x0[self._error_at])
        self.DeclareStateOutputPort("ground_mismatch", mismatch)
        self.DeclareStateOutputPort("slope_error_deg", error)
        self._mismatch, self._error = int(mismatch), int(error)
        self.DeclarePeriodicDiscreteUpdateEvent(period, offset, self._update)

    def step(self, x: np.ndarray, markers: np.ndarray, gait: np.ndarray,
             instance: int = 0) -> int:
        """One step of the kernel (``instance``'s parameters) on the state ``x`` (in place); 1
        when an output changed."""
        i = instance
        return int(ground_step(x, np.ascontiguousarray(markers, dtype=float),
                               np.ascontiguousarray(gait, dtype=float), self._configs[i],
                               self._all_bases[i], self._all_models[i], self._planes[i],
                               self._prefs[i]))

    def _update(self, context: Context, discrete_state: DiscreteValues) -> None:
        state = discrete_state.get_mutable_value(self._xd)
        if ground_step_batch(state, self._starts, self._markers.Eval(context),
                             self._gait.Eval(context), self._configs, self._all_bases,
                             self._all_models, self._planes, self._prefs):
            discrete_state.get_mutable_value(self._mismatch)[:] = state[self._mismatch_at]
            discrete_state.get_mutable_value(self._error)[:] = state[self._error_at]

    def run(self, frames: np.ndarray, gait: np.ndarray, instance: int = 0) -> "GroundFindings":
        """The same kernel stepped over ``frames`` (N, 3M) and ``gait`` (N, 4: the legs' phase
        codes, then their cycle counts) from the initial state of ``instance`` (offline: the
        pre-flight check, tests): every decided stance and the final verdict."""
        ground, params = self.instances[instance]
        x = ground_state(params.window_frames)
        decided: list[tuple[int, str, float]] = []
        for k in range(len(frames)):
            count = x[GS_DECIDED]
            self.step(x, frames[k], gait[k], instance)
            if x[GS_DECIDED] > count:
                leg = int(x[GS_LAST_LEG])
                decided.append((k, LEGS[leg], float(x[GS_ERROR + leg])))
        leg = int(x[GS_MISMATCH_LEG])
        return GroundFindings(decided, bool(x[GS_MISMATCH]), LEGS[leg] if leg >= 0 else "",
                              ground.slope_deg(), params.max_slope_error_deg)

    def mismatch(self, context: Context, instance: int = 0) -> "GroundFindings":
        """The verdict of ``instance`` in ``context`` (the block's own): the last decided error
        of each foot."""
        ground, params = self.instances[instance]
        x = context.get_discrete_state(self._xd).value()[
            self._starts[instance] : self._starts[instance + 1]
        ]
        leg = int(x[GS_MISMATCH_LEG])
        decided = [(-1, LEGS[i], float(x[GS_ERROR + i])) for i in (0, 1)
                   if math.isfinite(x[GS_ERROR + i])]
        return GroundFindings(decided, bool(x[GS_MISMATCH]), LEGS[leg] if leg >= 0 else "",
                              ground.slope_deg(), params.max_slope_error_deg)


@dataclass(frozen=True)
class GroundFindings:
    """What the monitor found: ``decided`` (sample, leg, slope error [deg]) per decided stance,
    whether it latched a mismatch (and on which foot's stance), the plane's own slope [deg] and
    the tolerance [deg]."""

    decided: list[tuple[int, str, float]]
    mismatch: bool
    leg: str
    plane_slope_deg: float
    tolerance_deg: float

    def median_error_deg(self) -> float:
        """The median slope error of the decided stances [deg] (NaN: none)."""
        errors = [e for _, _, e in self.decided]
        return float(np.median(errors)) if errors else math.nan

    def belt_slope_deg(self) -> float:
        """The belt's slope the feet show [deg]: the plane's plus the median error."""
        return self.plane_slope_deg + self.median_error_deg()

    def text(self) -> str:
        """One line: the measured and the expected slope."""
        n = len(self.decided)
        return (f"the feet in foot flat show the belt at {self.belt_slope_deg():+.1f} deg, the "
                f"ground plane is at {self.plane_slope_deg:+.1f} deg (median of {n} "
                f"stance{'s' if n != 1 else ''}, tolerance {self.tolerance_deg:g} deg)")
