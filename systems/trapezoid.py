"""Open-loop trapezoid stimulation profile over a gait-phase window, as a Drake LeafSystem.

Used twice in the paper's protocol (``docs/method.md``, "Controllers"): foot-drop induction on
GS (window mid-stance onset -> heel strike, peak just above GS u_thr) and open-loop correction
on the left TA (window toe-off -> heel strike, peak ``u_thr + (u_max - u_thr)/2``). User
documentation: ``docs/blocks/trapezoid.md``.
"""

# No ``from __future__ import annotations``: Drake's yaml_load_typed reads the field types of
# TrapezoidConfig at run time.

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import Context, DiscreteValues, LeafSystem

from systems.batch import per_instance, shared
from systems.channels import CONTROL_PERIOD_S, DEFAULT_SLEW_US_PER_STEP
from systems.control_stages import check_offset
from systems.gait_codes import Phase
from systems.slew import check_slew_step
from systems.trapezoid_step import (
    M_OUTPUT,
    M_PREDICTED,
    MEMORY_SIZE,
    P_DT,
    P_FROM_LATE,
    P_LATE_CODE,
    P_MAX_WINDOW,
    P_MIN_WINDOW,
    P_PEAK,
    P_RAMP_DOWN,
    P_RAMP_UP,
    P_SLEW,
    P_SWING_CODE,
    PARAMS_SIZE,
    trapezoid_step,
)

WINDOWS: tuple[str, ...] = ("swing", "late_stance_and_swing")

DEFAULT_WINDOW_S: dict[str, float] = {"swing": 0.40, "late_stance_and_swing": 0.80}
"""Window duration assumed before the first complete window has been seen [s]: swing lasts
about 0.37-0.45 s at 0.7-1.2 m/s; mid-stance onset -> heel strike about 0.8 s (about 70 % of a
1.1-1.2 s cycle)."""

_LATE_STANCE = float(Phase.LATE_STANCE)
_SWING = float(Phase.SWING)

MEMORY_FIELDS: tuple[str, ...] = ("output_us", "ticks_in_window", "predicted_window_s", "in_window")
"""Layout of the generator's memory (discrete state group 1, per instance), in order."""
assert len(MEMORY_FIELDS) == MEMORY_SIZE


def _check_positive(name: str, value: float) -> None:
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f"{name}: got {value!r}, must be a finite number > 0")


def paper_peak_us(u_thr_us: float, u_max_us: float) -> float:
    """The paper's open-loop TA peak ``u_thr + (u_max - u_thr)/2`` [us]."""
    return u_thr_us + 0.5 * (u_max_us - u_thr_us)


@dataclass
class TrapezoidConfig:
    """Trapezoid profiles, shared by every trapezoid channel: the scenario's ``trapezoid``
    section, defined here once and embedded by the scenario. :meth:`params` makes one
    generator's :class:`TrapezoidParams` from it and the muscle's calibration.

    The TA window is swing (toe-off -> heel strike); the GS window is mid-stance -> heel strike.
    ``ta_peak_us``: the TA plateau [us]; null = the paper's open-loop rule
    ``u_thr + (u_max - u_thr)/2``. ``gs_peak_above_thr_us``: the foot-drop GS plateau is
    ``u_thr + this`` [us] ("just above u_thr", clipped to u_max). The default 10 us follows the
    paper's calibration, "about 10-15 N of plantarflexion force" at the forefoot: the simulated
    participants give 10-15 N at u_thr itself and about 2.5 times that at u_thr + 25 us, because
    recruitment is steep just above threshold (``docs/plant.md``). Ramps [s], slew limit
    [us per 10 ms step], plausible window durations [s] (a window outside is not used to predict
    the next one). A plain (not frozen) dataclass so that Drake's ``yaml_load_typed`` can fill
    it.
    """

    ramp_up_s: float = 0.1
    ramp_down_s: float = 0.1
    slew_us_per_step: float = DEFAULT_SLEW_US_PER_STEP
    min_window_s: float = 0.15
    max_window_s: float = 2.0
    ta_peak_us: float | None = None
    gs_peak_above_thr_us: float = 10.0

    def validate(self) -> None:
        """Raise ``ValueError("<field>: got <value>, must be ...")`` on the first bad field
        (the peaks against a muscle's calibration are checked by :class:`TrapezoidParams`)."""
        _check_ramps_and_windows(self)
        if self.ta_peak_us is not None and not (
            math.isfinite(self.ta_peak_us) and self.ta_peak_us >= 0.0
        ):
            raise ValueError(f"ta_peak_us: got {self.ta_peak_us!r}, must be a number >= 0 us")
        if not (math.isfinite(self.gs_peak_above_thr_us) and self.gs_peak_above_thr_us >= 0.0):
            raise ValueError(
                f"gs_peak_above_thr_us: got {self.gs_peak_above_thr_us!r}, must be a number "
                ">= 0 us"
            )

    def params(
        self, muscle: str, *, u_thr_us: float, u_max_us: float, offset_s: float = 0.0
    ) -> "TrapezoidParams":
        """The generator of ``muscle`` (``"ta"``: swing window, peak ``ta_peak_us``; ``"gs"``:
        mid-stance -> heel strike, peak ``min(u_thr + gs_peak_above_thr_us, u_max)``) for a
        muscle with this calibration [us], updating at ``offset_s`` in each period [s]."""
        if muscle == "ta":
            window, peak = "swing", self.ta_peak_us
        elif muscle == "gs":
            window = "late_stance_and_swing"
            peak = min(u_thr_us + self.gs_peak_above_thr_us, u_max_us)
        else:
            raise ValueError(f"muscle: got {muscle!r}, allowed values are ('ta', 'gs')")
        fields = dataclasses.asdict(self)  # ramps, slew, windows: the parameters' names
        del fields["ta_peak_us"], fields["gs_peak_above_thr_us"]
        return TrapezoidParams(
            u_thr_us=u_thr_us,
            u_max_us=u_max_us,
            window=window,
            peak_us=peak,
            offset_s=offset_s,
            **fields,
        )


def _check_ramps_and_windows(p: "TrapezoidParams | TrapezoidConfig") -> None:
    _check_positive("ramp_up_s", p.ramp_up_s)
    _check_positive("ramp_down_s", p.ramp_down_s)
    check_slew_step("slew_us_per_step", p.slew_us_per_step)
    _check_positive("min_window_s", p.min_window_s)
    if not (math.isfinite(p.max_window_s) and p.max_window_s > p.min_window_s):
        raise ValueError(
            f"max_window_s: got {p.max_window_s!r}, must be > min_window_s ({p.min_window_s!r})"
        )


@dataclass(frozen=True)
class TrapezoidParams:
    """Parameters of :class:`TrapezoidGenerator`.

    u_thr_us, u_max_us: the muscle's motor threshold and maximum pulse width [us]; required,
        ``0 <= u_thr_us < u_max_us``.
    window: ``"swing"`` (TA: toe-off -> heel strike) or ``"late_stance_and_swing"`` (GS:
        mid-stance onset -> heel strike).
    peak_us: plateau pulse width [us], in [u_thr_us, u_max_us]; None (default) = the paper's
        rule ``u_thr + (u_max - u_thr)/2``. For GS induction the paper uses "just above u_thr".
    ramp_up_s, ramp_down_s: linear ramp durations [s] (default 0.1 s each). Commercial
        drop-foot stimulators ramp rise and fall, adjustable, "to prevent a sudden contraction
        that might induce a stretch reflex of the calf" (ODFS); 0.1 s is 10 control steps, short
        against a 0.4 s swing and, for typical plateaus (< 500 us), gentler than the slew limit.
    slew_us_per_step: largest change per control step [us] (paper: 50 per 10 ms).
    period_s: control period [s].
    offset_s: when in each period the update runs [s], in [0, period_s) (the control stage,
        ``systems/control_stages.py``; default 0, the period's start).
    initial_window_s: predicted window duration before any window was observed [s]; None =
        :data:`DEFAULT_WINDOW_S` for the window.
    min_window_s, max_window_s: an observed window outside this range (a missed or spurious
        event) does not update the prediction [s].
    """

    u_thr_us: float
    u_max_us: float
    window: str = "swing"
    peak_us: float | None = None
    # The defaults shared with the YAML-facing config are stated once, in TrapezoidConfig.
    ramp_up_s: float = TrapezoidConfig.ramp_up_s
    ramp_down_s: float = TrapezoidConfig.ramp_down_s
    slew_us_per_step: float = TrapezoidConfig.slew_us_per_step
    period_s: float = CONTROL_PERIOD_S
    offset_s: float = 0.0
    initial_window_s: float | None = None
    min_window_s: float = TrapezoidConfig.min_window_s
    max_window_s: float = TrapezoidConfig.max_window_s

    def __post_init__(self) -> None:
        if not (math.isfinite(self.u_thr_us) and self.u_thr_us >= 0.0):
            raise ValueError(f"u_thr_us: got {self.u_thr_us!r}, must be a finite number >= 0")
        if not (math.isfinite(self.u_max_us) and self.u_max_us > self.u_thr_us):
            raise ValueError(
                f"u_max_us: got {self.u_max_us!r}, must be > u_thr_us ({self.u_thr_us!r})"
            )
        if self.window not in WINDOWS:
            raise ValueError(f"window: got {self.window!r}, allowed values are {WINDOWS}")
        if self.peak_us is not None and not (
            math.isfinite(self.peak_us) and self.u_thr_us <= self.peak_us <= self.u_max_us
        ):
            raise ValueError(
                f"peak_us: got {self.peak_us!r}, must be in [u_thr_us, u_max_us] = "
                f"[{self.u_thr_us!r}, {self.u_max_us!r}] (or None for the paper's rule)"
            )
        _check_ramps_and_windows(self)
        _check_positive("period_s", self.period_s)
        if self.initial_window_s is not None and not (
            math.isfinite(self.initial_window_s)
            and self.min_window_s <= self.initial_window_s <= self.max_window_s
        ):
            raise ValueError(
                f"initial_window_s: got {self.initial_window_s!r}, must be in "
                f"[min_window_s, max_window_s] = [{self.min_window_s!r}, {self.max_window_s!r}]"
            )
        check_offset("offset_s", self.offset_s, self.period_s)

    @property
    def effective_peak_us(self) -> float:
        """The plateau [us]: ``peak_us``, or the paper's rule when it is None."""
        return (
            paper_peak_us(self.u_thr_us, self.u_max_us) if self.peak_us is None else (self.peak_us)
        )

    @property
    def effective_initial_window_s(self) -> float:
        """The window duration predicted before the first window is complete [s]."""
        if self.initial_window_s is not None:
            return self.initial_window_s
        return DEFAULT_WINDOW_S[self.window]


class TrapezoidGenerator(LeafSystem):
    """Ramp up, plateau, ramp down over a gait-phase window, then the slew limit.

    With ``tau = k*period`` the time since the window opened (k = 1 on the first control step
    inside the window), ``D`` the predicted window duration and ``P`` the peak [us], the target
    is::

        target = P * clip(min(tau/ramp_up, (D - tau)/ramp_down), 0, 1)   inside the window
        target = 0                                                        outside it

    so the ramp down ends at the predicted heel strike (a triangle when ramps are longer than
    the window). The heel strike that closes the window is not known in advance, so ``D`` is
    the duration of the previous complete window (within [min_window_s, max_window_s]; before
    the first one, ``initial_window_s``). If the window ends early, the output goes to 0
    through the slew limit; if it outlasts the prediction, the output stays 0 until it ends (no
    stimulation past the predicted heel strike). The output is always in [0, P] (P <= u_max)
    and changes by at most ``slew_us_per_step`` per step. The step is compiled
    (``systems/trapezoid_step.py``, the one copy of this law).

    Window (from the ``phase`` input, :class:`systems.gait_codes.Phase`): ``"swing"`` = phase
    SWING; ``"late_stance_and_swing"`` = LATE_STANCE or SWING. A NaN phase is outside.

    Ports: in ``phase`` (N); out ``pulse_width_us`` (N, us) read from state only. One periodic
    discrete update at ``period_s``. State: group 0 the outputs [us] (for the port); group 1
    per instance ``[output_us, ticks_in_window, predicted_window_s, in_window]``.

    ``batch`` = N generators in one block (``systems/batch.py``): ``params`` is one
    :class:`TrapezoidParams` for all or one per instance; they share ``period_s`` and
    ``offset_s`` (one periodic event).
    """

    def __init__(
        self,
        params: TrapezoidParams | Sequence[TrapezoidParams],
        *,
        batch: int = 1,
        name: str = "trapezoid",
    ) -> None:
        super().__init__()
        self.set_name(name)
        instances = per_instance("params", params, batch, TrapezoidParams)
        period = shared("period_s", [p.period_s for p in instances])
        offset = shared("offset_s", [p.offset_s for p in instances])
        self.batch = batch
        self._instances = tuple(instances)
        table = np.zeros((batch, PARAMS_SIZE))
        for i, p in enumerate(instances):
            table[i, P_PEAK] = p.effective_peak_us
            table[i, P_DT] = p.period_s
            table[i, P_RAMP_UP] = p.ramp_up_s
            table[i, P_RAMP_DOWN] = p.ramp_down_s
            table[i, P_SLEW] = p.slew_us_per_step
            table[i, P_MIN_WINDOW] = p.min_window_s
            table[i, P_MAX_WINDOW] = p.max_window_s
            table[i, P_FROM_LATE] = 1.0 if p.window == "late_stance_and_swing" else 0.0
            table[i, P_LATE_CODE] = _LATE_STANCE
            table[i, P_SWING_CODE] = _SWING
        self._table = table
        memory = np.zeros(batch * MEMORY_SIZE)
        memory[M_PREDICTED::MEMORY_SIZE] = [p.effective_initial_window_s for p in instances]

        self._phase = self.DeclareVectorInputPort("phase", batch)
        self._out_group = self.DeclareDiscreteState(batch)
        self._mem_group = self.DeclareDiscreteState(memory)
        self.DeclareStateOutputPort("pulse_width_us", self._out_group)
        self._out = int(self._out_group)  # plain ints index faster on the hot path
        self._mem = int(self._mem_group)
        self.DeclarePeriodicDiscreteUpdateEvent(period, offset, self._update)

    @property
    def params(self) -> TrapezoidParams:
        """The parameters this generator was built with (instance 0's when batched:
        :attr:`instance_params` has every instance's)."""
        return self._instances[0]

    @property
    def instance_params(self) -> tuple[TrapezoidParams, ...]:
        """Each instance's parameters, in instance order."""
        return self._instances

    def _update(self, context: Context, discrete_state: DiscreteValues) -> None:
        # ``discrete_state`` starts as a copy of the current state: the compiled step advances
        # the memory in place; the outputs are written only when one changed.
        memory = discrete_state.get_mutable_value(self._mem)
        if trapezoid_step(self._phase.Eval(context), memory, self._table):
            discrete_state.get_mutable_value(self._out)[:] = memory[M_OUTPUT::MEMORY_SIZE]
