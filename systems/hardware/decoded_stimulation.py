"""What a stimulator is delivering, as the ``stimulation`` vector the walker's muscles read.

The fake RehaMove3 records the Ml_update channel configs it executes
(:class:`~systems.hardware.fake_rehamove3.StimulationRecord`); this turns one record into the
8-vector of ``systems/channels.py`` (pulse width [us] of each channel, then its current [mA]),
so the simulated lab's walker and dynamometer are driven by the decoded bytes of the real
driver, not by the controller's intent.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from systems.channels import CHANNELS, NUM_CHANNELS, STIMULATION_PORT_SIZE

DEFAULT_DEVICE_CHANNELS: tuple[tuple[str, int], ...] = (
    ("ta_left", 0), ("ta_right", 1), ("gs_left", 2), ("gs_right", 3),
)  # fmt: skip
"""Channel name -> device channel: the backend's ``DEFAULT_CHANNEL_MAP`` (red, blue, black,
white), repeated here so the plant side needs no serial port library (a test checks they agree)."""


def stimulation_vector(
    state: str,
    channels: Sequence,  # noqa: ANN001 (ChannelConfig, duck-typed)
    channel_map: Sequence[tuple[str, int]] = DEFAULT_DEVICE_CHANNELS,
) -> np.ndarray:
    """The 8-vector of one device output: for each enabled device channel, the pulse width of
    its first (positive) point [us] and that point's current [mA]; zeros for channels not
    enabled, and for every channel unless ``state == "running"`` (paused, idle: no pulses)."""
    out = np.zeros(STIMULATION_PORT_SIZE)
    if state != "running":
        return out
    index = {device: CHANNELS.index(name) for name, device in channel_map}
    for config in channels:
        i = index.get(config.channel)
        if i is None or not config.points:
            continue
        first = config.points[0]
        out[i] = float(first.duration_us)
        out[NUM_CHANNELS + i] = abs(float(first.current_ma))
    return out
