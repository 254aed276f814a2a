"""Stimulation channels and the layout of the ``stimulation`` vector that stations accept.

Four channels, named ``<muscle>_<leg>``: TA (tibialis anterior, dorsiflexor) and GS
(gastrocnemius/soleus, plantarflexor) of each leg. The ``stimulation`` port carries
``[pulse_width_us per channel..., current_ma per channel...]`` in :data:`CHANNELS` order:
pulse width in microseconds and current in milliamperes, what the stimulator and the paper use.

Defaults are the paper's: pulse-width modulation at 25 Hz and 25 mA, controller period 10 ms
(``docs/method.md``, "Lab setup" and "Controllers").
"""

from __future__ import annotations

from systems.markers import check_leg

CHANNELS: tuple[str, ...] = ("ta_left", "ta_right", "gs_left", "gs_right")
NUM_CHANNELS: int = len(CHANNELS)
STIMULATION_PORT_SIZE: int = 2 * NUM_CHANNELS
MUSCLES: tuple[str, str] = ("ta", "gs")

CONTROL_PERIOD_S: float = 0.01
"""Controller and capture period [s] (100 Hz)."""
DEFAULT_FREQUENCY_HZ: float = 25.0
"""Stimulation pulse frequency [Hz]."""
DEFAULT_CURRENT_MA: float = 25.0
"""Stimulation current [mA]."""
DEFAULT_SLEW_US_PER_STEP: float = 50.0
"""Largest change of pulse width per control step [us per 10 ms]."""


def channel_index(name: str) -> int:
    """Index of a channel name in :data:`CHANNELS`."""
    try:
        return CHANNELS.index(name)
    except ValueError:
        raise ValueError(f"channel: got {name!r}, allowed channels are {CHANNELS}") from None


def channel_name(muscle: str, leg: str) -> str:
    """``channel_name("ta", "left") == "ta_left"``."""
    if muscle not in MUSCLES:
        raise ValueError(f"muscle: got {muscle!r}, allowed muscles are {MUSCLES}")
    return f"{muscle}_{check_leg(leg)}"


def leg_channels(leg: str) -> tuple[str, str]:
    """The (TA, GS) channel names of one leg."""
    return channel_name("ta", leg), channel_name("gs", leg)


def pulse_width_slice() -> slice:
    """Slice of the ``stimulation`` vector holding the pulse widths [us]."""
    return slice(0, NUM_CHANNELS)


def current_slice() -> slice:
    """Slice of the ``stimulation`` vector holding the currents [mA]."""
    return slice(NUM_CHANNELS, STIMULATION_PORT_SIZE)
