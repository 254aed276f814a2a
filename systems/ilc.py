"""Stride-to-stride iterative learning control of the TA pulse-width profile, as a LeafSystem.

After Seel et al. 2016 (Control Engineering Practice 48: 87-97, "Iterative learning control of
a drop foot neuroprosthesis: generating physiological foot motion in paretic gait by automatic
feedback control"): the stimulation profile over the (normalised) swing is a vector that is
corrected once per stride, from the whole error of the stride just finished, rather than
sample by sample. Here the error is the toe clearance's shortfall from a reference. User
documentation: ``docs/blocks/ilc.md``.
"""

# No ``from __future__ import annotations``: Drake's yaml_load_typed reads the field types of
# IterativeLearningConfig at run time.

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import Context, DiscreteValues, LeafSystem

from systems.assist_as_needed import calibrated_instances
from systems.batch import shared
from systems.channels import CONTROL_PERIOD_S, DEFAULT_SLEW_US_PER_STEP
from systems.control_stages import check_offset
from systems.gait_codes import Phase
from systems.ilc_step import (
    HEAD,
    M_OUTPUT,
    M_PREDICTED,
    P_C_REF,
    P_CLIP,
    P_FORGETTING,
    P_GAIN,
    P_LEAD,
    P_MAX_TICKS,
    P_MIN_TICKS,
    P_MIN_VALID,
    P_Q_WIDTH,
    P_SLEW,
    P_SWING_CODE,
    P_U_MAX,
    P_U_THR,
    PARAMS_SIZE,
    ilc_step,
    learn,
)
from systems.slew import check_slew_step

_SWING = float(Phase.SWING)

MEMORY_FIELDS: tuple[str, ...] = (
    "output_us",
    "ticks_in_swing",
    "predicted_swing_ticks",
    "prev_swing",
    "stimulated",
    "strides_learned",
)
"""Layout of the head of the controller's memory (discrete state group 2); the per-bin lowest
clearance of the current swing [mm] (``num_bins`` values, +inf where no valid sample) follows."""
assert len(MEMORY_FIELDS) == HEAD


def _check(name: str, value: float, ok: bool, what: str) -> None:
    if not (isinstance(value, int | float) and math.isfinite(value) and ok):
        raise ValueError(f"{name}: got {value!r}, must be {what}")


@dataclass
class IterativeLearningConfig:
    """Configuration of :class:`IterativeLearningController`: the scenario's ``ilc`` section,
    defined here once and embedded by the scenario. The participant's calibration (u_thr,
    u_max) and the control stage's offset are constructor arguments, not part of it.

    num_bins: samples of the profile over normalised swing (toe-off = 0, heel strike = 1);
        20 bins are 20 ms each in a 0.4 s swing, two control periods.
    c_ref_mm: the clearance each bin is steered to [mm]; 20 mm lies between the assist-as-needed
        law's c_min (10) and c_thr (25), above the healthy MTC (about 13 mm).
    learning_gain_us_per_mm: L, the profile's change per mm of error per stride [us/mm];
        Seel et al. tune L to about half the inverse of the plant's gain for monotonic
        convergence: the simulated TA gives roughly 0.1-0.3 mm of clearance per us, so 2.
    error_clip_mm: each bin's error is clipped to +/- this [mm] before learning, so that the
        naturally high clearance of late swing (toe rising to heel strike) only lowers the
        profile gently and a single stumble cannot move it by more than L * clip.
    lead_bins: the error of bin ``j + lead`` corrects bin ``j`` (Seel's time shift for the
        muscle's activation delay, about 40-80 ms): 2 bins, about 40 ms.
    q_width_bins: width of the moving-average Q-filter over the corrected profile (odd, >= 1;
        1 = none): Seel's low-pass that keeps the learning robust to the stride's noise.
    forgetting: lambda in [0, 1): each stride the profile relaxes by this fraction towards
        u_thr before the correction, so an unneeded assistance decays (0 = none).
    initial_fraction: the first stride's profile, as a fraction of [u_thr, u_max] (0 = u_thr).
    min_valid_fraction: a stride teaches only if this share of its bins saw a valid clearance.
    min_swing_s, max_swing_s: plausible swing durations [s]; a swing outside is not used to
        predict the next one nor to learn. default_swing_s: the swing assumed before the first
        plausible one [s].
    slew_us_per_step: largest change of the output per control step [us] (paper: 50 per 10 ms).

    A plain (not frozen) dataclass so that Drake's ``yaml_load_typed`` can fill it; the block
    keeps its own frozen copy (:class:`IterativeLearningParams`).
    """

    num_bins: int = 20
    c_ref_mm: float = 20.0
    learning_gain_us_per_mm: float = 2.0
    error_clip_mm: float = 15.0
    lead_bins: int = 2
    q_width_bins: int = 3
    forgetting: float = 0.0
    initial_fraction: float = 0.0
    min_valid_fraction: float = 0.5
    min_swing_s: float = 0.15
    max_swing_s: float = 1.0
    default_swing_s: float = 0.40
    slew_us_per_step: float = DEFAULT_SLEW_US_PER_STEP

    def validate(self) -> None:
        """Raise ``ValueError("<field>: got <value>, must be ...")`` on the first bad field."""
        n = self.num_bins
        if not (isinstance(n, int) and 2 <= n <= 200):
            raise ValueError(f"num_bins: got {n!r}, must be an integer in [2, 200]")
        _check("c_ref_mm", self.c_ref_mm, 0.0 < self.c_ref_mm <= 200.0, "in (0, 200] mm")
        _check("learning_gain_us_per_mm", self.learning_gain_us_per_mm,
               0.0 <= self.learning_gain_us_per_mm <= 100.0, "in [0, 100] us/mm")
        _check("error_clip_mm", self.error_clip_mm, self.error_clip_mm > 0.0, "> 0 mm")
        if not (isinstance(self.lead_bins, int) and 0 <= self.lead_bins < n):
            raise ValueError(f"lead_bins: got {self.lead_bins!r}, must be an integer in "
                             f"[0, num_bins) = [0, {n})")
        q = self.q_width_bins
        if not (isinstance(q, int) and q >= 1 and q % 2 == 1 and q <= n):
            raise ValueError(f"q_width_bins: got {q!r}, must be an odd integer in [1, {n}]")
        _check("forgetting", self.forgetting, 0.0 <= self.forgetting < 1.0, "in [0, 1)")
        _check("initial_fraction", self.initial_fraction, 0.0 <= self.initial_fraction <= 1.0,
               "in [0, 1]")
        _check("min_valid_fraction", self.min_valid_fraction,
               0.0 <= self.min_valid_fraction <= 1.0, "in [0, 1]")
        _check("min_swing_s", self.min_swing_s, self.min_swing_s > 0.0, "> 0 s")
        _check("max_swing_s", self.max_swing_s, self.max_swing_s > self.min_swing_s,
               f"> min_swing_s ({self.min_swing_s!r})")
        _check("default_swing_s", self.default_swing_s,
               self.min_swing_s <= self.default_swing_s <= self.max_swing_s,
               f"in [min_swing_s, max_swing_s] = [{self.min_swing_s!r}, {self.max_swing_s!r}]")
        check_slew_step("slew_us_per_step", self.slew_us_per_step)


def learn_profile(
    profile_us: np.ndarray,
    lowest_mm: np.ndarray,
    config: IterativeLearningConfig,
    u_thr_us: float,
    u_max_us: float,
) -> np.ndarray:
    """One stride's learning update of the profile [us] (the law, stated once; computed by the
    compiled :func:`systems.ilc_step.learn`, which the block's step calls).

    With ``e_j = clip(c_ref - c_j, -clip, clip)`` [mm] the stride's error in bin j (``c_j`` its
    lowest valid clearance; 0 where the bin saw none) and ``s`` = ``lead_bins``::

        v_j     = u_thr + (1 - lambda) * (u_j - u_thr) + L * e_{min(j + s, N - 1)}
        u_j^new = clip( (Q v)_j , u_thr, u_max )

    ``Q``: a centred moving average of ``q_width_bins`` (edges use the bins that exist).
    """
    out = np.empty(len(profile_us))
    learn(np.ascontiguousarray(profile_us, dtype=float), np.ascontiguousarray(lowest_mm,
          dtype=float), _instance_params(config, u_thr_us, u_max_us, CONTROL_PERIOD_S), out)
    return out


def _instance_params(
    config: IterativeLearningConfig, u_thr_us: float, u_max_us: float, period_s: float
) -> np.ndarray:
    """One instance's row of the compiled step's ``params`` (``systems/ilc_step.py``)."""
    row = np.zeros(PARAMS_SIZE)
    row[P_U_THR] = u_thr_us
    row[P_U_MAX] = u_max_us
    row[P_SLEW] = config.slew_us_per_step
    row[P_MIN_TICKS] = config.min_swing_s / period_s
    row[P_MAX_TICKS] = config.max_swing_s / period_s
    row[P_MIN_VALID] = config.min_valid_fraction
    row[P_C_REF] = config.c_ref_mm
    row[P_GAIN] = config.learning_gain_us_per_mm
    row[P_CLIP] = config.error_clip_mm
    row[P_LEAD] = config.lead_bins
    row[P_Q_WIDTH] = config.q_width_bins
    row[P_FORGETTING] = config.forgetting
    row[P_SWING_CODE] = _SWING
    return row


class IterativeLearningController(LeafSystem):
    """TA pulse width over swing from a profile learnt stride to stride (``docs/blocks/ilc.md``).

    Within a swing (phase SWING), at control step ``k`` since toe-off, the bin is
    ``j = min(floor(N * k / K_pred), N - 1)`` with ``K_pred`` the predicted swing length in
    steps (the last plausible swing, ``default_swing_s`` before one) and the target is the
    profile's ``u_j`` (always in [u_thr, u_max]); outside swing the target is 0; the output
    follows the target through the slew limit. During the swing the lowest valid clearance of
    each bin is kept; when the swing ends (phase leaves SWING) and the stride was stimulated
    (``stimulated_cycle`` >= 0.5 at some step of the swing: catch strides teach nothing), lasted a
    plausible time and saw a valid clearance in at least ``min_valid_fraction`` of its bins, the
    profile is updated by :func:`learn_profile`.

    Output invariants (as the assist-as-needed controller's): never above u_max, never below 0,
    never changes by more than ``slew_us_per_step`` per step, and either 0, in [u_thr, u_max]
    or on a slew ramp between 0 and u_thr. The profile is always in [u_thr, u_max].

    Ports (B instances): in ``clearance`` (B, m; NaN when invalid), ``clearance_valid`` (B,
    0/1), ``phase`` (B, :class:`systems.gait_codes.Phase` code), ``stimulated_cycle`` (B, 0/1,
    the gate's draw); out ``pulse_width_us`` (B, us) and ``profile_us`` (B x N, us), both from
    state (no direct feedthrough, so the loop through the gate has no algebraic loop). One
    periodic discrete update at ``period_s``. State: group 0 the outputs [us]; group 1 the
    profiles [us]; group 2 the memory, per instance (:data:`MEMORY_FIELDS`, then the N per-bin
    lowest clearances [mm]).

    The step is compiled (``systems/ilc_step.py``, the one copy of these rules). ``batch`` = B
    controllers in one block (``systems/batch.py``): ``config``, ``u_thr_us`` and ``u_max_us``
    are one value for all or one per instance; they share ``num_bins``, ``period_s`` and
    ``offset_s`` (port sizes, one periodic event).
    """

    def __init__(
        self,
        config: IterativeLearningConfig | Sequence[IterativeLearningConfig] | None = None,
        *,
        u_thr_us: float | Sequence[float],
        u_max_us: float | Sequence[float],
        period_s: float = CONTROL_PERIOD_S,
        offset_s: float = 0.0,
        batch: int = 1,
        name: str = "ilc",
    ) -> None:
        """config: the learning settings (None: the defaults; the block keeps a copy).
        u_thr_us, u_max_us: this TA's calibration [us] (``0 <= u_thr_us < u_max_us``).
        period_s: control period [s]. offset_s: when in each period the update runs [s].
        batch: instances in this block; config and calibration per instance or shared.
        Raises ``ValueError`` naming the field on a bad value."""
        super().__init__()
        self.set_name(name)
        # the AAN's rules: each config validated, 0 <= u_thr < u_max
        configs, thresholds, maxima = calibrated_instances(
            IterativeLearningConfig, config, u_thr_us, u_max_us, batch
        )
        _check("period_s", period_s, period_s > 0.0, "> 0")
        check_offset("offset_s", offset_s, period_s)
        n = shared("num_bins", configs, key=lambda c: c.num_bins).num_bins
        self.batch = batch
        self._n = n
        self._configs = tuple(configs)
        self._calibrations = tuple(zip(thresholds, maxima, strict=True))
        self._table = np.array([
            _instance_params(c, u_thr, u_max, period_s)
            for c, u_thr, u_max in zip(configs, thresholds, maxima, strict=True)
        ])

        self._clearance = self.DeclareVectorInputPort("clearance", batch)
        self._valid = self.DeclareVectorInputPort("clearance_valid", batch)
        self._phase = self.DeclareVectorInputPort("phase", batch)
        self._stim = self.DeclareVectorInputPort("stimulated_cycle", batch)
        out = self.DeclareDiscreteState(batch)
        profile = np.concatenate([
            np.full(n, u_thr + c.initial_fraction * (u_max - u_thr))
            for c, u_thr, u_max in zip(configs, thresholds, maxima, strict=True)
        ])
        memory = np.zeros(batch * (HEAD + n))
        for i, c in enumerate(configs):
            m = i * (HEAD + n)
            memory[m + M_PREDICTED] = c.default_swing_s / period_s
            memory[m + HEAD : m + HEAD + n] = np.inf
        profile_group = self.DeclareDiscreteState(profile)
        mem = self.DeclareDiscreteState(memory)
        self.DeclareStateOutputPort("pulse_width_us", out)
        self.DeclareStateOutputPort("profile_us", profile_group)
        self._out, self._profile, self._mem = int(out), int(profile_group), int(mem)
        self.DeclarePeriodicDiscreteUpdateEvent(period_s, offset_s, self._update)

    @property
    def config(self) -> IterativeLearningConfig:
        """A copy of the configuration this controller was built with (instance 0's)."""
        return dataclasses.replace(self._configs[0])

    @property
    def calibration(self) -> tuple[float, float]:
        """(u_thr_us, u_max_us) this controller was built with (instance 0's)."""
        return self._calibrations[0]

    def _update(self, context: Context, discrete_state: DiscreteValues) -> None:
        # ``discrete_state`` starts as a copy of the current state: the compiled step advances
        # the memory and the profiles in place; the outputs are written only when one changed.
        memory = discrete_state.get_mutable_value(self._mem)
        if ilc_step(self._clearance.Eval(context), self._valid.Eval(context),
                    self._phase.Eval(context), self._stim.Eval(context), memory,
                    discrete_state.get_mutable_value(self._profile), self._table):
            discrete_state.get_mutable_value(self._out)[:] = memory[M_OUTPUT :: HEAD + self._n]
