"""Integer codes carried on ports and stored in logs: gait phase, supervisor faults, device status.

Codes travel as floats on Drake vector ports and as integers in logs; compare with ``int(x)``.
"""

from __future__ import annotations

from enum import IntEnum, IntFlag


class Phase(IntEnum):
    """Gait phase of one leg, as the ``phase`` port carries it.

    A gait cycle runs heel strike -> heel strike: EARLY_STANCE from heel strike to mid-stance
    onset, LATE_STANCE from mid-stance onset to toe-off, SWING from toe-off to heel strike.
    """

    EARLY_STANCE = 0
    LATE_STANCE = 1
    SWING = 2


class Fault(IntFlag):
    """Reasons the safety supervisor intervened (bit flags, OR-ed when several apply).

    Logged as ``supervisor/fault``. A fault latches until the operator resets it.
    """

    NONE = 0
    PULSE_WIDTH_LIMIT = 1 << 0
    """A channel's commanded pulse width exceeded its hard limit."""
    CURRENT_LIMIT = 1 << 1
    """A channel's commanded current exceeded its hard limit."""
    CHARGE_PER_PULSE_LIMIT = 1 << 2
    """Pulse width x current exceeded the charge-per-pulse limit."""
    TOTAL_CHARGE_LIMIT = 1 << 3
    """The run's cumulative charge on a channel reached its limit."""
    MARKERS_STALE_LEFT = 1 << 4
    """The left leg's markers (or clearance) were stale or invalid for too long."""
    MARKERS_STALE_RIGHT = 1 << 5
    """The right leg's markers (or clearance) were stale or invalid for too long."""
    STIMULATOR = 1 << 6
    """The stimulator reported a fault (no ack, error ack, corrupt reply, disconnect)."""
    OPERATOR_STOP = 1 << 7
    """The operator or the runner stopped stimulation (Ctrl-C, end of run, exception)."""


class DeviceStatus(IntEnum):
    """What a stimulator backend reports after each control step (0 is healthy)."""

    OK = 0
    NO_ACK = 1
    ERROR_ACK = 2
    CORRUPT_REPLY = 3
    DISCONNECTED = 4
    WATCHDOG_EXPIRED = 5
    NOT_OPEN = 6
    STOPPED = 7
