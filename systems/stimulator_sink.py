"""The stimulator sink: sends each control step's stimulation to a backend and counts charge.

The block is the same in simulation, replay and hardware; only the backend changes
(:class:`systems.stimulator_backend.StimulatorBackend`): :class:`RecordingBackend` here, a serial
ScienceMode backend for the RehaMove3 later. User documentation:
``docs/blocks/stimulator_sink.md``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import Context, DiscreteValues, LeafSystem

from systems.channels import CHANNELS, CONTROL_PERIOD_S, DEFAULT_FREQUENCY_HZ, channel_index
from systems.control_stages import check_offset
from systems.gait_codes import DeviceStatus
from systems.stimulator_backend import ApplyResult, StimulatorBackend

_MA_US_TO_MC = 1e-6
"""mA x us = nC = 1e-6 mC."""

_OK = ApplyResult(int(DeviceStatus.OK))


@dataclass(frozen=True)
class StimulatorSinkParams:
    """Parameters of :class:`StimulatorSink`.

    channels: channel names, in the order of the ``stimulation`` input (default all four,
        :data:`systems.channels.CHANNELS`); must equal the backend's ``channels``.
    frequency_hz: pulse frequency [Hz] (paper: 25 Hz), used for the charge count.
    period_s: control period [s]: one backend command and one charge step per period.
    offset_s: when in each period the update runs [s], in [0, period_s) (the control stage,
        ``systems/control_stages.py``; default 0, the period's start).
    """

    channels: tuple[str, ...] = CHANNELS
    frequency_hz: float = DEFAULT_FREQUENCY_HZ
    period_s: float = CONTROL_PERIOD_S
    offset_s: float = 0.0

    def __post_init__(self) -> None:
        if len(self.channels) == 0:
            raise ValueError(f"channels: got {self.channels!r}, must name at least one channel")
        for name in self.channels:
            channel_index(name)  # raises ValueError naming the channel and the allowed ones
        if len(set(self.channels)) != len(self.channels):
            raise ValueError(f"channels: got {self.channels!r}, names must not repeat")
        for name in ("frequency_hz", "period_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name}: got {value!r}, must be a finite number > 0")
        check_offset("offset_s", self.offset_s, self.period_s)


class StimulatorSink(LeafSystem):
    """Commands the backend once per control step and accumulates the charge delivered.

    Charge convention: one phase of the biphasic pulse, ``q = current [mA] x pulse width [us]``
    per pulse (in nC); at ``frequency_hz`` a step of ``period_s`` carries
    ``frequency_hz * period_s`` pulses on average (0.25 at 25 Hz and 10 ms), so per step and
    channel::

        dq [mC] = current_ma * pulse_width_us * frequency_hz * period_s * 1e-6

    This is exact over any whole number of pulse periods (40 ms at 25 Hz) with a constant
    command; the device delivers whole pulses, so at any instant the count differs from the
    delivered charge by less than one pulse. A pulse width or current of 0 gives no charge.
    Charge counts what was *commanded* whatever status the device returned: an overestimate is
    the safe side for the supervisor's total-charge limit.

    Sanitising: a negative or non-finite pulse width or current is sent (and counted) as 0,
    so a NaN never reaches the device. Limits are the SafetySupervisor's job, upstream.

    Ports: in ``stimulation`` (2n: pulse width [us] per channel, then current [mA] per
    channel, in ``params.channels`` order; n = 4 by default, the layout of
    :mod:`systems.channels`); out ``charge_mc`` (n, cumulative mC per channel) and
    ``device_fault`` (1, :class:`systems.gait_codes.DeviceStatus` of the last ``apply``), both
    read from state. The periodic update at ``period_s`` reads the input at time t, calls
    ``backend.apply(t, pulse_width_us, current_ma)`` and stores the charge and the status, so
    the outputs at t + period include step t.
    """

    def __init__(
        self,
        backend: StimulatorBackend,
        params: StimulatorSinkParams = StimulatorSinkParams(),  # noqa: B008 (frozen)
        *,
        name: str = "stimulator_sink",
    ) -> None:
        super().__init__()
        self.set_name(name)
        backend_channels = tuple(getattr(backend, "channels", ()))
        if backend_channels != tuple(params.channels):
            raise ValueError(
                f"backend.channels: got {backend_channels!r}, must equal params.channels "
                f"{tuple(params.channels)!r}"
            )
        self._backend = backend
        self._params = params
        n = len(params.channels)
        self._n = n
        self._scale = params.frequency_hz * params.period_s * _MA_US_TO_MC
        self._stimulation = self.DeclareVectorInputPort("stimulation", 2 * n)
        self._charge_group = self.DeclareDiscreteState(n)
        self._status_group = self.DeclareDiscreteState(1)
        self.DeclareStateOutputPort("charge_mc", self._charge_group)
        self.DeclareStateOutputPort("device_fault", self._status_group)
        self._charge = int(self._charge_group)  # plain ints index faster on the hot path
        self._status = int(self._status_group)
        self.DeclarePeriodicDiscreteUpdateEvent(params.period_s, params.offset_s, self._update)

    @property
    def backend(self) -> StimulatorBackend:
        """The backend this sink commands (for the runner: open, stop, close)."""
        return self._backend

    @property
    def params(self) -> StimulatorSinkParams:
        """The parameters this sink was built with."""
        return self._params

    def stop(self) -> None:
        """Switch every channel off now (``backend.stop()``; idempotent, never raises)."""
        self._backend.stop()

    def _update(self, context: Context, discrete_state: DiscreteValues) -> None:
        # ``discrete_state`` starts as a copy of the current state: only changes are written.
        n = self._n
        values = self._stimulation.Eval(context).tolist()
        pw = values[:n]
        ma = values[n:]
        scale = self._scale
        added: list[float] | None = None
        for i in range(n):
            w = pw[i]
            a = ma[i]
            if not w > 0.0 or w == math.inf:  # negative, NaN or inf -> 0
                pw[i] = w = 0.0
            if not a > 0.0 or a == math.inf:
                ma[i] = a = 0.0
            q = a * w
            if q > 0.0:
                if added is None:
                    added = [0.0] * n
                added[i] = q * scale
        # The protocol says apply never raises; if a backend does, the exception propagates so
        # the runner's cleanup stops the device and the error is seen.
        status = float(self._backend.apply(context.get_time(), pw, ma).status)
        if added is not None:  # no charge this step (the usual case): nothing to add
            charge = discrete_state.get_mutable_value(self._charge)
            charge[:] = [c + dq for c, dq in zip(charge.tolist(), added, strict=True)]
        discrete_state.get_mutable_value(self._status)[0] = status


class RecordingBackend:
    """A backend that never fails and keeps every command it was sent (simulation, replay, tests).

    Rows ``(t, pulse_width_us..., current_ma...)`` go into a preallocated float array that
    doubles when full, so ``apply`` costs about a microsecond. Read them with :attr:`times`,
    :attr:`pulse_width_us`, :attr:`current_ma` (copies, ``(N,)`` and ``(N, n)``).
    """

    def __init__(self, channels: Sequence[str] = CHANNELS, *, capacity: int = 1024) -> None:
        self.channels: tuple[str, ...] = tuple(channels)
        for name in self.channels:
            channel_index(name)
        self._n = len(self.channels)
        self._rows = np.zeros((max(1, int(capacity)), 1 + 2 * self._n))
        self._count = 0
        self.is_open = False
        self.num_stops = 0

    def open(self) -> None:
        """Nothing to connect; marks the backend open."""
        self.is_open = True

    def apply(
        self, t: float, pulse_width_us: Sequence[float], current_ma: Sequence[float]
    ) -> ApplyResult:
        """Record one step's command; always healthy."""
        if self._count == self._rows.shape[0]:
            self._rows = np.concatenate([self._rows, np.zeros_like(self._rows)])
        self._rows[self._count] = (t, *pulse_width_us, *current_ma)  # one numpy assignment
        self._count += 1
        return _OK

    def stop(self) -> None:
        """Counts the stops (nothing to switch off)."""
        self.num_stops += 1

    def close(self) -> None:
        """Stop, then mark closed."""
        self.stop()
        self.is_open = False

    def clear(self) -> None:
        """Forget the recorded rows."""
        self._count = 0

    @property
    def num_rows(self) -> int:
        """How many commands were recorded."""
        return self._count

    @property
    def times(self) -> np.ndarray:
        """Simulation times of the commands [s], (N,)."""
        return self._rows[: self._count, 0].copy()

    @property
    def pulse_width_us(self) -> np.ndarray:
        """Commanded pulse widths [us], (N, n) in ``channels`` order."""
        return self._rows[: self._count, 1 : 1 + self._n].copy()

    @property
    def current_ma(self) -> np.ndarray:
        """Commanded currents [mA], (N, n) in ``channels`` order."""
        return self._rows[: self._count, 1 + self._n :].copy()
