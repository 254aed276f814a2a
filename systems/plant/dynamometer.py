"""One muscle on an isometric ankle dynamometer, stepped at 10 ms: the simulated identification's
dynamometer and ``fesdiagram sim-lab``'s ``dyno CHANNEL``.

The muscle is the walker's own model (``muscle.py``: recruitment, electromechanical delay,
critically damped activation lag, Riener fatigue and recovery), with the ankle held at neutral:
``torque = max_torque_nm * mu * max(0, a)`` [N*m]. A reading adds seeded Gaussian noise of
``noise_nm`` (the dynamometer's resolution). With the participant also contracting (a share
``a_v`` of the muscle group's maximal voluntary torque ``T_vol``), the stimulation adds only
what it recruits beyond the voluntary units: ``T_vol a_v + torque (1 - overlap a_v)``
(``walker_kernel.fes_share``, the walker's own combination).
"""

from __future__ import annotations

import math

import numpy as np

from systems.channels import CHANNELS, CONTROL_PERIOD_S
from systems.plant.muscle import MAX_DELAY_TICKS, make_muscle_bank
from systems.plant.participant import Participant
from systems.plant.walker_kernel import fes_share


class IsometricMuscle:
    """One channel's muscle at an isometric dynamometer: ``step(r)`` advances one tick of
    ``period_s`` with recruitment ``r`` (0..1, held over the tick), ``reading()`` is the torque
    [N*m] with the dynamometer's noise. All state is in the instance (a clearly stepped model:
    the same recruitment sequence and seed give the same readings)."""

    def __init__(self, participant: Participant, channel: str, *, noise_nm: float,
                 seed: int, period_s: float = CONTROL_PERIOD_S) -> None:
        if channel not in CHANNELS:
            raise ValueError(f"channel: got {channel!r}, allowed channels are {CHANNELS}")
        c = CHANNELS.index(channel)
        self.channel = channel
        self.period_s = period_s
        self._bank = bank = make_muscle_bank(participant, period_s)
        self._c = c
        self._trans = bank.transition[c].tolist()
        self._mean = bank.mean[c].tolist()
        self._m = int(bank.delay_ticks[c])
        self._inv_tf, self._inv_tr = 1.0 / bank.fatigue_time_s[c], 1.0 / bank.recovery_time_s[c]
        self._mu_min, self._tmax = float(bank.fatigue_min[c]), float(bank.max_torque_nm[c])
        self._noise = noise_nm
        self._overlap = participant.response.overlap
        ankle = participant.ankle
        self.voluntary_max_nm = (
            ankle.max_dorsiflexion_torque_nm if channel.startswith("ta")
            else ankle.max_plantarflexion_torque_nm
        )
        """The muscle group's maximal voluntary torque [N*m] (dorsiflexors for a TA channel,
        plantarflexors for GS)."""
        self._rng = np.random.default_rng([seed, participant.seed, c])
        self._a, self._ad, self._mu = 0.0, 0.0, 1.0
        self._hist = [0.0] * MAX_DELAY_TICKS
        self._tick = 0

    def recruitment(self, pulse_width_us: float, current_ma: float) -> float:
        """Recruited fraction of this channel at a pulse width [us] and current [mA]."""
        pw = np.full(len(CHANNELS), float(pulse_width_us))
        return float(self._bank.recruit(pw, np.full(len(CHANNELS), float(current_ma)))[self._c])

    def step(self, r: float) -> None:
        """Advance one tick with recruitment ``r`` entering the delay line."""
        hist, tick, m = self._hist, self._tick, self._m
        hist[tick % MAX_DELAY_TICKS] = r
        r_new = hist[(tick - m) % MAX_DELAY_TICKS]
        r_old = hist[(tick - m - 1) % MAX_DELAY_TICKS]
        s = (self._a, self._ad, r_old, r_new)
        am = min(1.0, max(0.0, sum(w * v for w, v in zip(self._mean, s, strict=True))))
        self._a, self._ad = (sum(w * v for w, v in zip(row, s, strict=True)) for row in self._trans)
        rate = am * self._inv_tf + (1.0 - am) * self._inv_tr
        target = (self._mu_min * am * self._inv_tf + (1.0 - am) * self._inv_tr) / rate
        self._mu = target + (self._mu - target) * math.exp(-rate * self.period_s)
        self._tick = tick + 1

    def torque_nm(self, voluntary_activation: float = 0.0) -> float:
        """The noise-free isometric torque [N*m] now, with the participant contracting the
        muscle group at ``voluntary_activation`` (0..1 of its maximal voluntary torque)."""
        evoked = self._tmax * self._mu * max(0.0, self._a)
        if voluntary_activation == 0.0:
            return evoked
        if not 0.0 <= voluntary_activation <= 1.0:
            raise ValueError(
                f"voluntary_activation: got {voluntary_activation!r}, must be in [0, 1]"
            )
        return (self.voluntary_max_nm * voluntary_activation
                + evoked * fes_share(self._overlap, voluntary_activation))

    def reading(self, voluntary_activation: float = 0.0) -> float:
        """The dynamometer's reading [N*m] now: the torque plus one draw of its noise."""
        return self.torque_nm(voluntary_activation) + self._noise * self._rng.standard_normal()
