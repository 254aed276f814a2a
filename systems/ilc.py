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
from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import Context, DiscreteValues, LeafSystem

from systems.assist_as_needed import check_calibration
from systems.channels import CONTROL_PERIOD_S, DEFAULT_SLEW_US_PER_STEP
from systems.control_stages import check_offset
from systems.gait_codes import Phase
from systems.slew import check_slew_step, slew_limit

_SWING = float(Phase.SWING)
_MAX_CLEARANCE_M = 10.0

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
_HEAD = len(MEMORY_FIELDS)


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
    """One stride's learning update of the profile [us] (the law, stated once).

    With ``e_j = clip(c_ref - c_j, -clip, clip)`` [mm] the stride's error in bin j (``c_j`` its
    lowest valid clearance; 0 where the bin saw none) and ``s`` = ``lead_bins``::

        v_j     = u_thr + (1 - lambda) * (u_j - u_thr) + L * e_{min(j + s, N - 1)}
        u_j^new = clip( (Q v)_j , u_thr, u_max )

    ``Q``: a centred moving average of ``q_width_bins`` (edges use the bins that exist).
    """
    e = np.where(np.isfinite(lowest_mm), config.c_ref_mm - lowest_mm, 0.0)
    e = np.clip(e, -config.error_clip_mm, config.error_clip_mm)
    n = profile_us.shape[0]
    shifted = e[np.minimum(np.arange(n) + config.lead_bins, n - 1)]
    v = u_thr_us + (1.0 - config.forgetting) * (profile_us - u_thr_us)
    v = v + config.learning_gain_us_per_mm * shifted
    half = config.q_width_bins // 2
    if half:
        c = np.concatenate(([0.0], np.cumsum(v)))
        lo = np.maximum(np.arange(n) - half, 0)
        hi = np.minimum(np.arange(n) + half + 1, n)
        v = (c[hi] - c[lo]) / (hi - lo)
    return np.clip(v, u_thr_us, u_max_us)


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

    Ports: in ``clearance`` (1, m; NaN when invalid), ``clearance_valid`` (1, 0/1), ``phase``
    (1, :class:`systems.gait_codes.Phase` code), ``stimulated_cycle`` (1, 0/1, the gate's draw);
    out ``pulse_width_us`` (1, us) and ``profile_us`` (N, us), both from state (no direct
    feedthrough, so the loop through the gate has no algebraic loop). One periodic discrete
    update at ``period_s``. State: group 0 the output [us]; group 1 the profile [us]; group 2
    the memory (:data:`MEMORY_FIELDS`, then the N per-bin lowest clearances [mm]).
    """

    def __init__(
        self,
        config: IterativeLearningConfig | None = None,
        *,
        u_thr_us: float,
        u_max_us: float,
        period_s: float = CONTROL_PERIOD_S,
        offset_s: float = 0.0,
        name: str = "ilc",
    ) -> None:
        """config: the learning settings (None: the defaults; the block keeps a copy).
        u_thr_us, u_max_us: this TA's calibration [us] (``0 <= u_thr_us < u_max_us``).
        period_s: control period [s]. offset_s: when in each period the update runs [s].
        Raises ``ValueError`` naming the field on a bad value."""
        super().__init__()
        self.set_name(name)
        config = IterativeLearningConfig() if config is None else dataclasses.replace(config)
        config.validate()
        check_calibration(u_thr_us, u_max_us)  # the AAN's rule: 0 <= u_thr < u_max
        _check("period_s", period_s, period_s > 0.0, "> 0")
        check_offset("offset_s", offset_s, period_s)
        self._config = config
        self._n = config.num_bins
        self._u_thr = float(u_thr_us)
        self._u_max = float(u_max_us)
        self._slew = config.slew_us_per_step
        self._min_ticks = config.min_swing_s / period_s
        self._max_ticks = config.max_swing_s / period_s
        self._min_valid = config.min_valid_fraction

        self._clearance = self.DeclareVectorInputPort("clearance", 1)
        self._valid = self.DeclareVectorInputPort("clearance_valid", 1)
        self._phase = self.DeclareVectorInputPort("phase", 1)
        self._stim = self.DeclareVectorInputPort("stimulated_cycle", 1)
        out = self.DeclareDiscreteState(1)
        initial = self._u_thr + config.initial_fraction * (self._u_max - self._u_thr)
        profile = self.DeclareDiscreteState(np.full(self._n, initial))
        memory = np.zeros(_HEAD + self._n)
        memory[MEMORY_FIELDS.index("predicted_swing_ticks")] = config.default_swing_s / period_s
        memory[_HEAD:] = np.inf
        mem = self.DeclareDiscreteState(memory)
        self.DeclareStateOutputPort("pulse_width_us", out)
        self.DeclareStateOutputPort("profile_us", profile)
        self._out, self._profile, self._mem = int(out), int(profile), int(mem)
        self.DeclarePeriodicDiscreteUpdateEvent(period_s, offset_s, self._update)

    @property
    def config(self) -> IterativeLearningConfig:
        """A copy of the configuration this controller was built with."""
        return dataclasses.replace(self._config)

    @property
    def calibration(self) -> tuple[float, float]:
        """(u_thr_us, u_max_us) this controller was built with."""
        return self._u_thr, self._u_max

    def _update(self, context: Context, discrete_state: DiscreteValues) -> None:
        c_m = self._clearance.Eval(context)[0]
        valid = self._valid.Eval(context)[0] > 0.5 and -_MAX_CLEARANCE_M < c_m < _MAX_CLEARANCE_M
        swing = self._phase.Eval(context)[0] == _SWING  # NaN phase -> not swing
        memory = discrete_state.get_mutable_value(self._mem)
        previous, ticks, predicted, prev_swing, stimulated, learned = memory[:_HEAD].tolist()
        lowest = memory[_HEAD:]
        profile = discrete_state.get_mutable_value(self._profile)

        if swing:
            if prev_swing < 0.5:  # toe-off: a new swing
                ticks, stimulated = 0.0, 0.0
                lowest[:] = np.inf
            j = min(int(self._n * ticks / predicted), self._n - 1)
            target = float(profile[j])
            if valid:
                c_mm = 1000.0 * c_m
                if c_mm < lowest[j]:
                    lowest[j] = c_mm
            if self._stim.Eval(context)[0] >= 0.5:
                stimulated = 1.0
            ticks += 1.0
        else:
            target = 0.0
            if prev_swing > 0.5:  # heel strike: the swing just ended; learn from it
                plausible = self._min_ticks <= ticks <= self._max_ticks
                seen = float(np.isfinite(lowest).mean())
                if plausible:
                    predicted = ticks
                if plausible and stimulated > 0.5 and seen >= self._min_valid:
                    profile[:] = learn_profile(
                        np.asarray(profile), np.asarray(lowest), self._config,
                        self._u_thr, self._u_max,
                    )
                    learned += 1.0

        output = slew_limit(previous, target, self._slew)
        if output != previous:
            discrete_state.get_mutable_value(self._out)[0] = output
        memory[:_HEAD] = (output, ticks, predicted, 1.0 if swing else 0.0, stimulated, learned)
