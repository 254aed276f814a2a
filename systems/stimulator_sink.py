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

from systems.batch import check_batch, per_instance, shared
from systems.channels import CHANNELS, CONTROL_PERIOD_S, DEFAULT_FREQUENCY_HZ, channel_index
from systems.control_stages import check_offset
from systems.gait_codes import DeviceStatus
from systems.stimulator_backend import ApplyResult, StimulatorBackend
from systems.stimulator_sink_step import sink_step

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
    the outputs at t + period include step t. The sanitising and the charge count are compiled
    (``systems/stimulator_sink_step.py``).

    ``batch`` = N sinks in one block (``systems/batch.py``; ports N x 2n, N x n, N,
    instance-major), for N recordings simulated together: the backend then serves all N (its
    ``batch`` is N) and the update calls ``backend.apply_batch(t, pulse_width_us, current_ma)``
    with (N, n) arrays, which returns the N statuses (:class:`RecordingBackend` does); one
    instance's device status never touches another's. ``params`` is one
    :class:`StimulatorSinkParams` for all or one per instance (they share channels, period and
    offset). The hardware path is ``batch = 1`` and ``apply``, as always.
    """

    def __init__(
        self,
        backend: StimulatorBackend,
        params: StimulatorSinkParams | Sequence[StimulatorSinkParams] = StimulatorSinkParams(),  # noqa: B008
        *,
        batch: int = 1,
        name: str = "stimulator_sink",
    ) -> None:
        super().__init__()
        self.set_name(name)
        instances = per_instance("params", params, batch, StimulatorSinkParams)
        channels = shared("channels", [tuple(p.channels) for p in instances])
        period = shared("period_s", [p.period_s for p in instances])
        offset = shared("offset_s", [p.offset_s for p in instances])
        backend_channels = tuple(getattr(backend, "channels", ()))
        if backend_channels != channels:
            raise ValueError(
                f"backend.channels: got {backend_channels!r}, must equal params.channels "
                f"{channels!r}"
            )
        if int(getattr(backend, "batch", 1)) != batch:
            raise ValueError(
                f"backend.batch: got {getattr(backend, 'batch', 1)!r}, must equal batch "
                f"({batch}): a batched sink commands one backend for all its instances"
            )
        self._backend = backend
        self._params = instances[0]
        self.batch = batch
        n = len(channels)
        self._n = n
        self._scale = np.array(
            [p.frequency_hz * p.period_s * _MA_US_TO_MC for p in instances], dtype=float
        )
        self._sent = (np.zeros(batch * n), np.zeros(batch * n))  # pulse widths, currents
        self._added = np.zeros(batch * n)  # scratch: this step's charge [mC]
        self._stimulation = self.DeclareVectorInputPort("stimulation", batch * 2 * n)
        self._charge_group = self.DeclareDiscreteState(batch * n)
        self._status_group = self.DeclareDiscreteState(batch)
        self.DeclareStateOutputPort("charge_mc", self._charge_group)
        self.DeclareStateOutputPort("device_fault", self._status_group)
        self._charge = int(self._charge_group)  # plain ints index faster on the hot path
        self._status = int(self._status_group)
        self.DeclarePeriodicDiscreteUpdateEvent(period, offset, self._update)

    @property
    def backend(self) -> StimulatorBackend:
        """The backend this sink commands (for the runner: open, stop, close)."""
        return self._backend

    @property
    def params(self) -> StimulatorSinkParams:
        """The parameters this sink was built with (instance 0's)."""
        return self._params

    def stop(self) -> None:
        """Switch every channel off now (``backend.stop()``; idempotent, never raises)."""
        self._backend.stop()

    def _update(self, context: Context, discrete_state: DiscreteValues) -> None:
        # ``discrete_state`` starts as a copy of the current state: only changes are written.
        pw, ma = self._sent
        added = self._added
        charged = sink_step(self._stimulation.Eval(context), self._scale, pw, ma, added)
        # The protocol says apply never raises; if a backend does, the exception propagates so
        # the runner's cleanup stops the device and the error is seen.
        if self.batch == 1:
            status = self._backend.apply(context.get_time(), pw.tolist(), ma.tolist()).status
            discrete_state.get_mutable_value(self._status)[0] = float(status)
        else:
            shape = (self.batch, self._n)
            statuses = self._backend.apply_batch(  # type: ignore[attr-defined]
                context.get_time(), pw.reshape(shape), ma.reshape(shape)
            )
            discrete_state.get_mutable_value(self._status)[:] = statuses
        if charged:  # no charge this step (the usual case): nothing to add
            charge = discrete_state.get_mutable_value(self._charge)
            charge += added


class RecordingBackend:
    """A backend that never fails and keeps every command it was sent (simulation, replay, tests).

    Rows ``(t, pulse_width_us..., current_ma...)`` go into a preallocated float array that
    doubles when full, so ``apply`` costs about a microsecond. Read them with :attr:`times`,
    :attr:`pulse_width_us`, :attr:`current_ma` (copies, ``(N,)`` and ``(N, n)``).

    ``batch`` = B: the backend of a batched sink (B recordings simulated together):
    :meth:`apply_batch` records all B instances' commands of a step in one row and returns B
    healthy statuses; :attr:`pulse_width_us` and :attr:`current_ma` are then ``(N, B, n)``.
    """

    def __init__(
        self, channels: Sequence[str] = CHANNELS, *, capacity: int = 1024, batch: int = 1
    ) -> None:
        self.channels: tuple[str, ...] = tuple(channels)
        for name in self.channels:
            channel_index(name)
        self.batch = check_batch(batch)
        self._n = len(self.channels)
        self._rows = np.zeros((max(1, int(capacity)), 1 + 2 * self._n * batch))
        self._count = 0
        self._healthy = np.full(batch, float(DeviceStatus.OK))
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

    def apply_batch(
        self, t: float, pulse_width_us: np.ndarray, current_ma: np.ndarray
    ) -> np.ndarray:
        """Record one step's commands of every instance ((B, n) each); B healthy statuses."""
        if self._count == self._rows.shape[0]:
            self._rows = np.concatenate([self._rows, np.zeros_like(self._rows)])
        row = self._rows[self._count]
        size = pulse_width_us.size
        row[0] = t
        row[1 : 1 + size] = pulse_width_us.ravel()
        row[1 + size :] = current_ma.ravel()
        self._count += 1
        return self._healthy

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
        """Commanded pulse widths [us], (N, n) in ``channels`` order ((N, B, n) batched)."""
        return self._commands(0)

    @property
    def current_ma(self) -> np.ndarray:
        """Commanded currents [mA], (N, n) in ``channels`` order ((N, B, n) batched)."""
        return self._commands(1)

    def _commands(self, which: int) -> np.ndarray:
        size = self._n * self.batch
        block = self._rows[: self._count, 1 + which * size : 1 + (which + 1) * size].copy()
        return block if self.batch == 1 else block.reshape(self._count, self.batch, self._n)
