"""The interface between the StimulatorSink block and whatever delivers the pulses.

A backend is the sink's window on the world: the simulated/recording backend keeps what was
commanded, the serial backend (``systems/hardware/``) speaks ScienceMode to a RehaMove3. The sink
calls :meth:`StimulatorBackend.apply` once per control step from its periodic update and stores
the returned status in its discrete state, so the device's health is part of the simulation state
(and of the log) rather than a hidden attribute.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol, runtime_checkable


@dataclass(frozen=True)
class ApplyResult:
    """What one control step did at the device.

    status: a :class:`systems.gait_codes.DeviceStatus` value (0 healthy).
    wrote_at_s: ``time.monotonic()`` when the step's bytes were written (NaN when nothing was
        written, e.g. in simulation or when the command did not change and no keep-alive was due).
    """

    status: int
    wrote_at_s: float = float("nan")


@runtime_checkable
class StimulatorBackend(Protocol):
    """Delivers per-channel pulse width [us] and current [mA] to a stimulator.

    ``apply`` must never block the control step for longer than a few hundred microseconds and
    must never raise: failures are reported as a non-zero status. ``stop`` switches every channel
    off and must be safe to call at any time, repeatedly, including after a failure.
    """

    channels: tuple[str, ...]

    def open(self) -> None:
        """Connect and initialise the device (may block; called before the run)."""

    def apply(
        self, t: float, pulse_width_us: Sequence[float], current_ma: Sequence[float]
    ) -> ApplyResult:
        """Command every channel for the coming control step (simulation time ``t`` [s])."""

    def stop(self) -> None:
        """Switch all channels off now (idempotent, never raises)."""

    def close(self) -> None:
        """Stop, then release the device (idempotent, never raises)."""
