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

    Logged as ``supervisor/fault``. A latching fault holds stimulation at zero until the operator
    resets it (which kinds latch: ``SafetySupervisorParams.latch_*``).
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
    CLEARANCE_INVALID_LEFT = 1 << 4
    """The left foot's clearance was invalid (too few shoe markers seen, a fit too poor), or the
    markers its gait phase needs (LPP2, LASI, RASI) were missing, for longer than the stale
    time: the left TA and GS were held at 0 (the right leg was not affected)."""
    CLEARANCE_INVALID_RIGHT = 1 << 5
    """The same for the right foot (its clearance, or RPP2 and the pelvis markers): the right
    TA and GS were held at 0."""
    STIMULATOR = 1 << 6
    """The stimulator reported a fault (no ack, error ack, corrupt reply, disconnect)."""
    OPERATOR_STOP = 1 << 7
    """The runner stopped stimulation: the end of the run, Ctrl-C, SIGTERM or an exception. Set
    on the log's last sample (after it the stimulator was switched off)."""
    MARKERS_STALE = 1 << 8
    """The marker stream was older than the stale time (it stopped or lags): both legs were
    zeroed, whatever each foot's clearance."""
    GROUND_MISMATCH = 1 << 9
    """The belt under the feet does not match the ground plane the clearance is measured from
    (``systems/ground_monitor.py``: the feet's foot-flat path along the belt): every channel
    zeroed, latched. Added in issue 26 (earlier logs never set it)."""
    MARKER_SWAP = 1 << 10
    """Shoe marker labels exchanged (toe and heel, a marker with the other shoe's, or the two
    shoes; ``systems/marker_monitor.py``): every channel zeroed, latched (issue 26)."""
    MARKER_SLIP = 1 << 11
    """A shoe marker slipped on its shoe (three markers fit the shoe, the fourth does not;
    ``systems/marker_monitor.py``): every channel zeroed, latched (issue 26)."""


FAULT_LAYOUT: int = 2
"""Version of the bit layout above, written in every log as ``supervisor/fault_layout``. Layout 1
(logs written before it, which have no such key) had ``MARKERS_STALE_LEFT`` / ``_RIGHT`` on bits
4 and 5 for both a stale stream and one foot's invalid clearance, and no MARKERS_STALE bit;
``fesdiagram.logs`` maps such logs on loading (``docs/logs.md``, "Fault bits")."""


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
