"""MarkerMonitor: the shoe markers checked every step, a slipped or swapped marker named.

The clearance estimator's validity (``systems/clearance_estimator.py``: RMS residual of the
shoe fit <= 5 mm) holds a leg's stimulation while its markers do not fit the shoe, but it cannot
say why, and it passes a marker that slipped a centimetre (a 10 mm slip of HEEL along the shoe
gives 4.3 mm RMS: valid, and the clearance biased). This block looks at the fit itself:

- **slip.** All four markers of a shoe seen, the labelled fit's residual r at least
  ``slip_min_residual_mm`` and the best of the four fits that leave one marker out at most
  ``slip_ratio`` times r: three markers still fit the shoe and the fourth moved on it. A leaky
  count of such frames naming the same marker (up one per frame, down one per four-marker frame
  without it) reaching ``slip_time_s`` names it. Thresholds from the fit's own noise: a rigid
  shoe under 0.5 mm capture noise per coordinate has r of 0.6 mm on average (the RMS of
  ``sqrt((3 * 4 - 6) / 4)`` noise SDs) and 0.9 mm at the 95th percentile, so 2 mm is over three
  times the mean; the best leave-one-out fit is then about half of r (fewer markers, fewer
  residual degrees of freedom), so 0.35 leaves noise out. On the shipped recordings'
  skin-mounted markers (residuals 1-3.7 mm) no frame meets both tests. A slip perpendicular to
  the shoe's surface is partly absorbed by the fit (20 mm of HEEL height: 2 mm RMS) and may go
  unnamed; it biases the clearance (``docs/blocks/clearance.md``).
- **swap.** The labelled fit worse than ``bad_residual_m`` (the clearance estimator's threshold)
  and a fit with two of the shoe's markers exchanged (the toe and heel, say), or with one
  marker exchanged with the other shoe's marker of the same name (LMTP1 <-> RMTP1: both shoes
  then fit), at most ``swap_residual_mm``, for ``swap_time_s``.
- **sides.** The left shoe's markers right of the pelvis midline (LASI-RASI) and the right
  shoe's left of it, each by at least ``side_min_m``, for ``swap_time_s``: the two shoes' labels
  exchanged (a mirrored shoe fits the other foot within 6 mm, so the fit alone cannot tell).

- **gait markers.** Each leg's PP2 and the two ASIS markers, which the gait phase needs
  (``systems/gait_phase.py``): without them it holds its phase, and a swing held through a
  2 s pelvis dropout kept the right TA at its u_max for the 2 s (sim-lab, issue 26).
  ``gait_markers_seen`` goes into the supervisor's validity of that leg (the controller
  multiplies it with the clearance's): held at 0 after ``stale_time_s``, not latched, like a
  hidden shoe.

The first confirmed finding of a shoe latches its code (``marker_check``); ``marker_swap`` /
``marker_slip`` go to the safety supervisor (``MARKER_SWAP`` / ``MARKER_SLIP``: every channel 0,
latched). The per-step math is :func:`systems.clearance_fit.marker_step` (compiled; its state
is the block's discrete state). :func:`describe_marker_check` names a code.
"""

# No ``from __future__ import annotations``: Drake's yaml_load_typed reads the field types of
# MarkerMonitorConfig at run time.

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from pydrake.systems.framework import Context, DiscreteValues, LeafSystem

from systems.batch import per_instance, shared
from systems.channels import CONTROL_PERIOD_S
from systems.clearance_fit import (
    CODE_CROSS,
    CODE_PAIR,
    CODE_SIDES,
    CODE_SLIP,
    MC_BAD,
    MC_GOOD,
    MC_SIDE_MIN,
    MC_SIZE,
    MC_SLIP_FRAMES,
    MC_SLIP_MIN,
    MC_SLIP_RATIO,
    MC_SWAP_FRAMES,
    ML_CODE,
    ML_GAIT,
    ML_RESIDUAL,
    ML_SIZE,
    MS_LEG,
    MS_SLIP,
    MS_SWAP,
    marker_state,
    marker_step,
    marker_step_batch,
)
from systems.control_stages import check_offset
from systems.field_ranges import raise_first_out_of_range
from systems.ground_monitor import shoe_arrays
from systems.markers import FOOT_MARKERS, LEGS, MARKER_PORT_SIZE, leg_prefix, marker_index


@dataclass
class MarkerMonitorConfig:
    """The marker check of a scenario (section ``marker_check``): defined here once, embedded by
    the scenario. Plain (not frozen) so that Drake's ``yaml_load_typed`` can fill it. The
    module docstring says where each default comes from.

    slip_min_residual_mm: least RMS residual of the labelled fit in a slip frame [mm] (2).
        Range (0, 50].
    slip_ratio: the best leave-one-out fit at most this fraction of it (0.35). Range (0, 1).
    slip_time_s: net time of slip frames naming one marker [s] (0.5). Range [0.05, 10].
    swap_residual_mm: a fit with the labels exchanged fits at most this [mm] (3). Range
        (0, 50].
    swap_time_s: a swap or the sides for this long [s] (0.1). Range [0.02, 10].
    side_min_m: least distance of each shoe from the pelvis midline for the sides [m] (0.02;
        the feet walk 0.05-0.12 m either side of it). Range (0, 0.5].
    """

    slip_min_residual_mm: float = 2.0
    slip_ratio: float = 0.35
    slip_time_s: float = 0.5
    swap_residual_mm: float = 3.0
    swap_time_s: float = 0.1
    side_min_m: float = 0.02

    def validate(self) -> None:
        """Raise ``ValueError("<field>: got <value>, must be ...")`` on the first bad field."""
        self.params()

    def params(self, *, period_s: float = CONTROL_PERIOD_S, offset_s: float = 0.0,
               bad_residual_m: float = 0.005) -> "MarkerMonitorParams":
        """The block's parameters at the control ``period_s`` and stage ``offset_s``;
        ``bad_residual_m``: the clearance estimator's residual threshold (a worse labelled fit
        is tested for swaps)."""
        checks = (
            ("slip_min_residual_mm", 0.0 < self.slip_min_residual_mm <= 50.0, "(0, 50] mm"),
            ("slip_ratio", 0.0 < self.slip_ratio < 1.0, "(0, 1)"),
            ("slip_time_s", 0.05 <= self.slip_time_s <= 10.0, "[0.05, 10] s"),
            ("swap_residual_mm", 0.0 < self.swap_residual_mm <= 50.0, "(0, 50] mm"),
            ("swap_time_s", 0.02 <= self.swap_time_s <= 10.0, "[0.02, 10] s"),
            ("side_min_m", 0.0 < self.side_min_m <= 0.5, "(0, 0.5] m"),
        )
        raise_first_out_of_range(self, checks)
        return MarkerMonitorParams(
            slip_min_residual_m=self.slip_min_residual_mm * 1e-3,
            slip_ratio=float(self.slip_ratio),
            slip_frames=max(1, round(self.slip_time_s / period_s)),
            bad_residual_m=float(bad_residual_m),
            swap_residual_m=self.swap_residual_mm * 1e-3,
            swap_frames=max(1, round(self.swap_time_s / period_s)),
            side_min_m=float(self.side_min_m),
            period_s=period_s,
            offset_s=offset_s,
        )


@dataclass(frozen=True)
class MarkerMonitorParams:
    """The block's parameters (:meth:`MarkerMonitorConfig.params`: the config's fields in
    metres and frames, the clearance estimator's residual threshold, the control stage)."""

    slip_min_residual_m: float = 0.002
    slip_ratio: float = MarkerMonitorConfig.slip_ratio
    slip_frames: int = 50
    bad_residual_m: float = 0.005
    swap_residual_m: float = 0.003
    swap_frames: int = 10
    side_min_m: float = MarkerMonitorConfig.side_min_m
    period_s: float = CONTROL_PERIOD_S
    offset_s: float = 0.0

    def __post_init__(self) -> None:
        if not 0.0 < self.bad_residual_m <= 0.05:
            raise ValueError(f"bad_residual_m: got {self.bad_residual_m}, must be in (0, 0.05] m")
        check_offset("offset_s", self.offset_s, self.period_s)

    def config_array(self) -> np.ndarray:
        """The kernel's ``config`` (``systems/clearance_fit.py``, marker monitor layout)."""
        config = np.zeros(MC_SIZE)
        config[MC_SLIP_MIN] = self.slip_min_residual_m
        config[MC_SLIP_RATIO] = self.slip_ratio
        config[MC_SLIP_FRAMES] = float(self.slip_frames)
        config[MC_BAD] = self.bad_residual_m
        config[MC_GOOD] = self.swap_residual_m
        config[MC_SWAP_FRAMES] = float(self.swap_frames)
        config[MC_SIDE_MIN] = self.side_min_m
        return config


def describe_marker_check(leg: str, code: int) -> str:
    """What a ``marker_check`` code of ``leg``'s shoe says, with the layout's labels ("" for 0)."""
    code = int(code)
    p = leg_prefix(leg)
    if code == 0:
        return ""
    if code == CODE_SIDES:
        return "the left and right shoes' markers exchanged (each shoe on the other side)"
    if CODE_CROSS <= code < CODE_CROSS + len(FOOT_MARKERS):
        name = FOOT_MARKERS[code - CODE_CROSS]
        return f"L{name} and R{name} exchanged"  # the same pair seen from either shoe
    if CODE_PAIR <= code < CODE_PAIR + 16:
        a, b = divmod(code - CODE_PAIR, 4)
        return f"{p}{FOOT_MARKERS[a]} and {p}{FOOT_MARKERS[b]} exchanged"
    if CODE_SLIP <= code < CODE_SLIP + len(FOOT_MARKERS):
        return f"{p}{FOOT_MARKERS[code - CODE_SLIP]} slipped on the {leg} shoe"
    return f"unknown marker check code {code}"


class MarkerMonitor(LeafSystem):
    """The shoe markers checked every step (module docstring), both shoes.

    Input ``markers`` (3M, m; the layout of `systems/markers.py`; NaN = occluded). Outputs,
    state-backed (updated every
    ``params.period_s`` at ``params.offset_s``): ``marker_swap`` and ``marker_slip`` (1 each,
    0/1, latched), ``marker_check`` (2: the left and right shoe's code,
    :func:`describe_marker_check`; 0 = nothing found), ``gait_markers_seen`` (2: 1 when the
    leg's PP2, LASI and RASI are all seen this step, the markers its gait phase needs; the
    controller holds the leg like an invalid clearance when they are not) and
    ``fit_residual_m`` (2: each shoe's labelled fit RMS residual this step [m], NaN with fewer
    than 3 markers).

    ``batch`` = N monitors in one block (``systems/batch.py``; every port N times its size,
    instance-major): ``shoes`` and ``params`` are one value for all or one per instance (they
    share ``period_s`` and ``offset_s``); each instance has its own state and latches
    (:func:`systems.clearance_fit.marker_step_batch`).
    """

    def __init__(self, shoes: Mapping[str, Any] | Sequence[Mapping[str, Any]],
                 params: MarkerMonitorParams | Sequence[MarkerMonitorParams] = (
                     MarkerMonitorParams()  # noqa: B008 (frozen)
                 ),
                 *, batch: int = 1, name: str = "marker_check") -> None:
        super().__init__()
        all_shoes = per_instance("shoes", shoes, batch, Mapping)
        instances = per_instance("params", params, batch, MarkerMonitorParams)
        period = shared("period_s", [p.period_s for p in instances])
        offset = shared("offset_s", [p.offset_s for p in instances])
        self.set_name(name)
        self.batch = batch
        self.params = instances[0]
        self.instance_params = tuple(instances)
        # per instance, stacked (the batch kernel's); instance 0's alone (step, run)
        self._configs = np.ascontiguousarray([p.config_array() for p in instances])
        arrays = [shoe_arrays(s) for s in all_shoes]
        self._all_bases = np.ascontiguousarray([b for b, _ in arrays])
        self._all_models = np.ascontiguousarray([m for _, m in arrays])
        self._config, self._bases, self._model = (
            self._configs[0], self._all_bases[0], self._all_models[0]
        )
        self._layout = np.array([3 * marker_index(m) for m in ("LASI", "RASI", "LPP2", "RPP2")],
                                dtype=np.int64)
        self._markers = self.DeclareVectorInputPort("markers", batch * MARKER_PORT_SIZE)
        one = marker_state()
        self._size = len(one)  # one instance's state
        x0 = np.tile(one, batch)
        # Group 0: every instance's monitor state; groups 1-5 mirror its outputs (served in
        # C++), each instance's entries in turn.
        self._xd = int(self.DeclareDiscreteState(x0))  # int: faster lookups
        self._groups: list[tuple[int, np.ndarray]] = []
        for port, entries in (
            ("marker_swap", [MS_SWAP]),
            ("marker_slip", [MS_SLIP]),
            ("marker_check", [MS_LEG + leg * ML_SIZE + ML_CODE for leg in (0, 1)]),
            ("gait_markers_seen", [MS_LEG + leg * ML_SIZE + ML_GAIT for leg in (0, 1)]),
            ("fit_residual_m", [MS_LEG + leg * ML_SIZE + ML_RESIDUAL for leg in (0, 1)]),
        ):
            at = (self._size * np.arange(batch)[:, None] + np.array(entries)).ravel()
            group = self.DeclareDiscreteState(x0[at])
            self.DeclareStateOutputPort(port, group)
            self._groups.append((int(group), at))
        self.DeclarePeriodicDiscreteUpdateEvent(period, offset, self._update)

    def step(self, x: np.ndarray, markers: np.ndarray, instance: int = 0) -> int:
        """One step of the kernel (``instance``'s parameters) on the state ``x`` (in place); 1
        when a flag or code changed."""
        i = instance
        return int(marker_step(x, np.ascontiguousarray(markers, dtype=float), self._configs[i],
                               self._layout, self._all_bases[i], self._all_models[i]))

    def _update(self, context: Context, discrete_state: DiscreteValues) -> None:
        state = discrete_state.get_mutable_value(self._xd)
        changed = marker_step_batch(state, self._markers.Eval(context), self._configs,
                                    self._layout, self._all_bases, self._all_models)
        groups = self._groups if changed else self._groups[4:]  # the residuals: every step
        for group, at in groups:
            discrete_state.get_mutable_value(group)[:] = state[at]

    def run(self, frames: np.ndarray, instance: int = 0) -> "MarkerFindings":
        """The same kernel stepped over ``frames`` (N, 3M) from the initial state of
        ``instance`` (offline: the pre-flight check, tests): per shoe its code, the sample it
        latched, and the median residual."""
        x = marker_state()
        first = {leg: -1 for leg in LEGS}
        residuals: dict[str, list[float]] = {leg: [] for leg in LEGS}
        for k in range(len(frames)):
            self.step(x, frames[k], instance)
            for i, leg in enumerate(LEGS):
                o = MS_LEG + i * ML_SIZE
                if x[o + ML_CODE] != 0 and first[leg] < 0:
                    first[leg] = k
                if math.isfinite(x[o + ML_RESIDUAL]):
                    residuals[leg].append(float(x[o + ML_RESIDUAL]))
        codes = {leg: int(x[MS_LEG + i * ML_SIZE + ML_CODE]) for i, leg in enumerate(LEGS)}
        median = {leg: float(np.median(v)) if v else math.nan for leg, v in residuals.items()}
        return MarkerFindings(codes, first, median)

    def findings(self, context: Context, instance: int = 0) -> dict[str, int]:
        """Each shoe's latched code of ``instance`` in ``context`` (the block's own)."""
        start = self._size * instance
        x = context.get_discrete_state(self._xd).value()[start : start + self._size]
        return {leg: int(x[MS_LEG + i * ML_SIZE + ML_CODE]) for i, leg in enumerate(LEGS)}


@dataclass(frozen=True)
class MarkerFindings:
    """The marker check over a window: per shoe its code (0: nothing found), the sample it
    latched at (-1) and its labelled fit's median residual [m] (NaN: never 3 markers)."""

    codes: dict[str, int]
    first: dict[str, int]
    median_residual_m: dict[str, float]

    def texts(self) -> list[str]:
        """What was found, one text per finding (the sides once)."""
        out: list[str] = []
        for leg in LEGS:
            text = describe_marker_check(leg, self.codes[leg])
            if text and text not in out:
                out.append(text)
        return out
