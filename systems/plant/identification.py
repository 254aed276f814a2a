"""The paper's muscle identification, run on the simulated muscles with a simulated dynamometer.

Protocol (``docs/method.md``, "Per-participant calibration"): for each muscle, pulse width raised
in 50 us steps at 25 Hz and 25 mA, each burst 1 s followed by 5 s of rest, ankle torque read by a
dynamometer with the ankle held at neutral (isometric). ``u_thr`` is the first step with
measurable torque; ``u_max`` the step at which the torque saturates (the next step adds less
than ``saturation_fraction`` of it), or the protocol's pulse-width limit (discomfort) if reached
first.

The muscle is the walker's own model on an isometric dynamometer (``dynamometer.py``,
``IsometricMuscle``: recruitment, delay, activation lag, fatigue and recovery between bursts),
stepped at 10 ms; the dynamometer adds seeded Gaussian noise of ``torque_noise_nm`` to each
sample. ``fesdiagram sim-lab``'s ``dyno`` publishes the same model's readings.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from systems.channels import CHANNELS, CONTROL_PERIOD_S, DEFAULT_CURRENT_MA
from systems.plant.dynamometer import IsometricMuscle
from systems.plant.participant import IDENTIFICATION_STEP_US, Participant

PEAK_AFTER_BURST_S: float = 0.3
"""A burst's peak reading is taken over the burst and this long after it [s]: the activation's
tail (delay and lag) outlasts the pulses (design value)."""


@dataclass(frozen=True)
class IdentificationProtocol:
    """Parameters of the simulated identification (defaults: the paper's protocol)."""

    step_us: float = IDENTIFICATION_STEP_US
    start_us: float = IDENTIFICATION_STEP_US
    burst_s: float = 1.0
    rest_s: float = 5.0
    current_ma: float = DEFAULT_CURRENT_MA
    max_pulse_width_us: float = 600.0
    """Highest pulse width tried (stands for the discomfort limit)."""
    measurable_torque_nm: float = 0.3
    """Smallest peak torque counted as a response (dynamometer resolution; design value)."""
    saturation_fraction: float = 0.05
    """Saturation: the next step raises the peak torque by less than this fraction."""
    torque_noise_nm: float = 0.02
    """SD of the dynamometer's noise per sample [N*m] (design value)."""
    seed: int = 0

    def __post_init__(self) -> None:
        checks = (
            ("step_us", self.step_us, 1.0, 500.0),
            ("start_us", self.start_us, 0.0, 1000.0),
            ("burst_s", self.burst_s, 0.05, 10.0),
            ("rest_s", self.rest_s, 0.0, 600.0),
            ("current_ma", self.current_ma, 0.0, 150.0),
            ("max_pulse_width_us", self.max_pulse_width_us, 1.0, 2000.0),
            ("measurable_torque_nm", self.measurable_torque_nm, 0.0, 10.0),
            ("saturation_fraction", self.saturation_fraction, 0.0, 1.0),
            ("torque_noise_nm", self.torque_noise_nm, 0.0, 1.0),
        )
        for name, value, low, high in checks:
            if not (low <= value <= high) or not math.isfinite(value):
                raise ValueError(f"{name}: got {value!r}, must be in [{low}, {high}]")


@dataclass(frozen=True)
class IdentificationResult:
    """What the identification found for one channel."""

    channel: str
    u_thr_us: float | None
    """None when no step gave a measurable torque."""
    u_max_us: float | None
    limited_by: str
    """``"saturation"``, ``"limit"`` (max_pulse_width_us reached) or ``"no response"``."""
    pulse_widths_us: tuple[float, ...] = field(default=())
    peak_torques_nm: tuple[float, ...] = field(default=())


def _burst_peaks(
    participant: Participant, channel: str, widths: list[float], protocol: IdentificationProtocol
) -> list[float]:
    """Peak dynamometer torque [N*m] of each burst, bursts in order with rests between."""
    muscle = IsometricMuscle(participant, channel, noise_nm=protocol.torque_noise_nm,
                             seed=protocol.seed, period_s=CONTROL_PERIOD_S)
    n_burst = round(protocol.burst_s / CONTROL_PERIOD_S)
    n_rest = round(protocol.rest_s / CONTROL_PERIOD_S)
    n_after = round(PEAK_AFTER_BURST_S / CONTROL_PERIOD_S)
    peaks = []
    for pw in widths:
        r_on = muscle.recruitment(pw, protocol.current_ma)
        peak = 0.0
        for k in range(n_burst + n_rest):
            muscle.step(r_on if k < n_burst else 0.0)
            if k < n_burst + n_after:  # the burst and PEAK_AFTER_BURST_S after it
                peak = max(peak, muscle.reading())
        peaks.append(peak)
    return peaks


def ladder_result(
    channel: str,
    widths: list[float],
    peaks: list[float],
    protocol: IdentificationProtocol,
    *,
    final: bool,
) -> IdentificationResult | None:
    """The method's decision on a ladder read so far (``peaks[i]`` after the burst at
    ``widths[i]``): ``u_thr`` the first step with a measurable response, ``u_max`` the step
    after which the next adds less than ``saturation_fraction``; ``None`` while neither is
    decided and more steps follow (``final=False``), else the result ("limit" when the last
    step was reached unsaturated, "no response" when nothing was measurable). The simulated
    identification and ``fesdiagram identify --hardware`` both decide with it."""
    u_thr: float | None = None
    for i, pw_i in enumerate(widths):
        if u_thr is None and peaks[i] >= protocol.measurable_torque_nm:
            u_thr = pw_i
        if u_thr is not None and i >= 1 and widths[i - 1] >= u_thr:
            if peaks[i] - peaks[i - 1] < protocol.saturation_fraction * peaks[i - 1]:
                return IdentificationResult(
                    channel,
                    u_thr,
                    widths[i - 1],
                    "saturation",
                    tuple(widths[: i + 1]),
                    tuple(peaks[: i + 1]),
                )
    if not final:
        return None
    if u_thr is None:
        return IdentificationResult(channel, None, None, "no response", tuple(widths), tuple(peaks))
    return IdentificationResult(channel, u_thr, widths[-1], "limit", tuple(widths), tuple(peaks))


def ladder_widths(protocol: IdentificationProtocol) -> list[float]:
    """The pulse widths of the ladder [us]: ``start_us`` in ``step_us`` steps up to
    ``max_pulse_width_us``."""
    widths: list[float] = []
    pw = protocol.start_us
    while pw <= protocol.max_pulse_width_us + 1e-9:
        widths.append(pw)
        pw += protocol.step_us
    return widths


def identify_muscle(
    participant: Participant,
    channel: str,
    protocol: IdentificationProtocol = IdentificationProtocol(),  # noqa: B008 (frozen)
) -> IdentificationResult:
    """Run the identification on one channel of ``participant`` (module docstring)."""
    if channel not in CHANNELS:
        raise ValueError(f"channel: got {channel!r}, allowed channels are {CHANNELS}")
    widths = ladder_widths(protocol)
    # Bursts are causal: the bursts the protocol would stop after do not change earlier ones,
    # so simulate the whole ladder once and stop where the protocol would have.
    peaks = _burst_peaks(participant, channel, widths, protocol)
    result = ladder_result(channel, widths, peaks, protocol, final=True)
    assert result is not None
    return result


def identify_participant(
    participant: Participant,
    protocol: IdentificationProtocol = IdentificationProtocol(),  # noqa: B008 (frozen)
    channels: tuple[str, ...] = CHANNELS,
) -> dict[str, IdentificationResult]:
    """:func:`identify_muscle` for each channel."""
    return {c: identify_muscle(participant, c, protocol) for c in channels}
