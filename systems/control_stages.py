"""Control stages: when, inside each control period, each block's periodic update runs.

Drake handles all discrete updates that fall at one instant against the same context, so a
chain of discrete blocks (marker latch -> gait phase -> channel controller -> gate/supervisor/
stimulator) passes a marker frame on by one period per block: the command written at step k
would be computed from the frame of step k - 2 or k - 3. Staggering the blocks' update times
inside the period (Drake's ``offset_sec`` of a periodic event) makes each stage see the
previous stage's result of the same step, so one frame reaches the stimulator in one step.

The stages, in order (the last at the period's start so that the command of step k is written
at ``t = k * period`` and the logger, which samples at ``k * period`` before that instant's
updates, records exactly the command written then):

=========  ===========================  =========================================================
stage      offset in the period         blocks
=========  ===========================  =========================================================
markers    ``period - 2 * spacing_s``   LiveMarkerSource's latch: an unrestricted update, which
                                        Drake applies before the discrete updates of the same
                                        instant, so it shares its time with the phase stage
phase      ``period - 2 * spacing_s``   GaitPhaseEstimator (the estimator is feedthrough)
control    ``period - spacing_s``       TrapezoidGenerator, AssistAsNeededController
delivery   ``0``                        StimulationGate, SafetySupervisor, StimulatorSink, the
                                        walker plant, RecordingMarkerSource (which preloads the
                                        next step's sample, so it needs no stage of its own)
=========  ===========================  =========================================================

A staged step is therefore three simulator steps (a real-time step: latch + phase, control,
delivery).

``spacing_s = 0`` puts every block at the period's start (the pipelined step: cheapest to
simulate, 2-3 periods from frame to command); ``spacing_s > 0`` is the staged step (one
simulator step per stage, about twice the simulation cost; the hardware runner always uses it,
:data:`HARDWARE_SPACING_S` unless the scenario sets another spacing). See ``docs/hardware.md``,
"Latency and deadlines".
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from systems.channels import CONTROL_PERIOD_S

STAGES: tuple[str, ...] = ("markers", "phase", "control", "delivery")
"""The stages of one control step, in the order they run."""

MAX_SPACING_S: float = 0.001
"""Largest allowed spacing [s]: the stages then span 2 ms of a 10 ms period."""

HARDWARE_SPACING_S: float = 0.00025
"""Spacing the hardware runner uses when the scenario leaves ``stage_spacing_s`` at 0 [s]:
short against the 10 ms deadline; the whole step (latch to bytes) spans 0.5 ms of simulated
time, and frame-paced runs execute the stages back to back anyway."""


def check_offset(name: str, offset_s: float, period_s: float) -> None:
    """Raise ``ValueError`` naming ``name`` unless ``0 <= offset_s < period_s``."""
    if not (isinstance(offset_s, int | float) and math.isfinite(offset_s)):
        raise ValueError(f"{name}: got {offset_s!r}, must be a finite number of seconds")
    if not 0.0 <= offset_s < period_s:
        raise ValueError(f"{name}: got {offset_s}, must be in [0, period_s ({period_s})) s")


@dataclass(frozen=True)
class ControlStages:
    """The stage timing of a diagram.

    spacing_s: time between consecutive stages [s], in [0, MAX_SPACING_S]; 0 = all at the
        period's start (pipelined).
    period_s: the control period [s].
    """

    spacing_s: float = 0.0
    period_s: float = CONTROL_PERIOD_S

    def __post_init__(self) -> None:
        if not (math.isfinite(self.period_s) and self.period_s > 0.0):
            raise ValueError(f"period_s: got {self.period_s}, must be > 0 s")
        upper = min(MAX_SPACING_S, self.period_s / (2 * len(STAGES)))
        if not (math.isfinite(self.spacing_s) and 0.0 <= self.spacing_s <= upper):
            raise ValueError(f"stage_spacing_s: got {self.spacing_s}, must be in [0, {upper:g}] s")

    @property
    def staged(self) -> bool:
        """True when the stages run one after another (one frame to the device in one step)."""
        return self.spacing_s > 0.0

    def offset_s(self, stage: str) -> float:
        """The periodic-event offset [s] of ``stage`` (one of :data:`STAGES`)."""
        if stage not in STAGES:
            raise ValueError(f"stage: got {stage!r}, allowed {STAGES}")
        # markers and phase share an instant (unrestricted latch, then discrete phase update)
        before_delivery = {"markers": 2, "phase": 2, "control": 1, "delivery": 0}[stage]
        if before_delivery == 0 or self.spacing_s == 0.0:
            return 0.0
        return self.period_s - before_delivery * self.spacing_s

    @property
    def latch_lead_s(self) -> float:
        """Simulated time from a step's marker latch to its delivery [s] (0 when pipelined):
        the latch of the step delivered at ``t`` is at ``t - latch_lead_s``."""
        return -self.offset_s("markers") % self.period_s

    @property
    def step_end_s(self) -> float:
        """Simulated time from a step's delivery instant to a point after it and before the
        next step's first stage: ``AdvanceTo(k * period + step_end_s)`` runs step k whole."""
        return 0.5 * (self.spacing_s if self.staged else self.period_s)
