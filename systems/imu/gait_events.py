"""Gait events of one foot from its foot-worn IMU: heel strike, toe-off and foot flat from the
gyroscope's sagittal angular velocity, into the marker detector's gait phase.

``ImuGaitEvents`` has the five outputs of :class:`systems.gait_phase.GaitPhaseEstimator`
(``phase``, ``cycle_index``, ``toe_off``, ``heel_strike``, ``mid_stance``; the same codes, the
same one-step flags, the same lock-on at the first heel strike), so the trapezoids, the gates
and the controllers take their gait phase from either detector unchanged (the scenario's
``gait_phase_source``). What it reads is the foot's sensor (``ImuSensor``'s ``imu`` layout);
the rules, the thresholds' sources, the latency and the accuracy are in
``docs/blocks/imu_gait_events.md``. The per-sample logic is the compiled kernel of
:mod:`systems.imu.gait_events_kernel`.

The rate read is the shoe's sagittal angular velocity, ``w = (M w_sensor)_y`` [rad/s] (``M``
the mount's rotation, sensor -> shoe; the shoe's y axis points left, so ``w > 0`` turns the
toe down): the foot-mounted gyroscope's classic gait signal (Sabatini et al. 2005; Jasiewicz
et al. 2006; Mariani et al. 2013; Trojaniello et al. 2014 compare such rules).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import Context, DiscreteValues, LeafSystem

from systems.batch import per_instance, shared
from systems.channels import CONTROL_PERIOD_S
from systems.control_stages import check_offset
from systems.imu import gait_events_kernel as kernel
from systems.imu.spec import SensorMount, check_ranges
from systems.markers import check_leg

OUTPUTS: tuple[str, ...] = (
    "phase", "cycle_index", "toe_off", "heel_strike", "mid_stance", "imu_seen",
)
"""The output ports, state entries 0..5 in order (bit ``i`` of the kernel's change mask): the
marker detector's five, then whether the sensor is there (0/1: no more than ``max_gap_s`` of
lost samples; the supervisor's gait validity of the leg)."""


@dataclass(frozen=True)
class ImuGaitEventParams:
    """Parameters of :class:`ImuGaitEvents` (``docs/blocks/imu_gait_events.md`` gives each
    one's source; none is fitted on the simulated walker or the recordings).

    rate_hz: the sensor's sample rate [Hz] (K = rate * period samples per tick).
    period_s, offset_s: the update period and its offset in the period [s] (the phase stage).
    push_off_rate_rad_s: toe-down rate that arms the push-off peak (default 1.0: twice the
        clearance estimator's still-foot tolerance of 0.5 rad/s; a rolling stance foot turns at
        0.1-0.5 rad/s, the push-off peaks at 4-6 rad/s).
    push_off_s: how long the rate must have been above it before a peak counts [s] (0.02: a
        push-off stays above 1 rad/s for about 100 ms; one sample above it, such as a start-up
        transient, is no push-off).
    toe_off_drop: toe-off when the toe-down rate has fallen to this fraction of its push-off
        peak (default 0.9: on the analytic walk's healthy template toe-off comes 37-50 ms after
        the peak, at 0.85 of it; 0.9 is crossed 6-9 ms before it, which the step until the port
        shows it makes up).
    swing_rate_rad_s: toe-up rate that shows a swing (default 1.0; the mid-swing peak is 3-5
        rad/s at 0.7-1.2 m/s): a heel strike needs it first; in stance it is a toe-off that
        was not seen (lost samples, a start mid-swing).
    heel_strike_fraction: heel strike when the rate, after the swing's toe-up peak, rises back
        through this fraction of that peak's size, toe down (default 0.3: on the analytic walk
        the foot-slap rotation at the template's heel strike is 0.38 of the swing peak, 0.3 is
        crossed 8-11 ms before it; the sign change, 0, comes 37-49 ms before).
    flat_rate_rad_s: a foot turning slower than this is flat (default 0.5, the clearance
        estimator's zero-velocity tolerance).
    flat_s: how long it must stay flat for the foot-flat (mid-stance) event [s] (0.03).
    flat_wait_s: after a heel strike without a foot slap (a flat landing), a foot flat counts
        from this long after it [s] (0.1).
    min_stance_s, min_swing_s: shortest stance and swing [s] (0.2, 0.15: the marker
        detector's).
    max_gap_s: lost samples longer than this forget the push-off peak [s] (0.05).
    max_swing_s: a swing with no heel strike found by then ends, without an event, back in
        early stance [s] (default 1.0: swing lasts 0.35-0.5 s in adults and under 0.8 s in slow
        walking; a swing window must not stay open through a stance).
    """

    rate_hz: float = 100.0
    period_s: float = CONTROL_PERIOD_S
    offset_s: float = 0.0
    push_off_rate_rad_s: float = 1.0
    push_off_s: float = 0.02
    toe_off_drop: float = 0.9
    swing_rate_rad_s: float = 1.0
    heel_strike_fraction: float = 0.3
    flat_rate_rad_s: float = 0.5
    flat_s: float = 0.03
    flat_wait_s: float = 0.1
    min_stance_s: float = 0.2
    min_swing_s: float = 0.15
    max_gap_s: float = 0.05
    max_swing_s: float = 1.0

    def __post_init__(self) -> None:
        checks = (
            ("rate_hz", 50.0, 1000.0, "Hz"), ("period_s", 1e-4, 0.1, "s"),
            ("push_off_rate_rad_s", 0.1, 10.0, "rad/s"), ("push_off_s", 0.0, 0.2, "s"),
            ("toe_off_drop", 0.1, 1.0, ""),
            ("swing_rate_rad_s", 0.1, 10.0, "rad/s"), ("heel_strike_fraction", 0.0, 1.0, ""),
            ("flat_rate_rad_s", 0.01, 5.0, "rad/s"), ("flat_s", 0.0, 0.5, "s"),
            ("flat_wait_s", 0.0, 1.0, "s"), ("min_stance_s", 0.0, 2.0, "s"),
            ("min_swing_s", 0.0, 2.0, "s"), ("max_gap_s", 0.0, 1.0, "s"),
            ("max_swing_s", 0.3, 5.0, "s"),
        )
        check_ranges(self, checks)
        k = self.rate_hz * self.period_s
        if abs(k - round(k)) > 1e-9 or round(k) < 1:
            raise ValueError(f"rate_hz: got {self.rate_hz}, must give a whole number of "
                             f"samples per {self.period_s} s tick")
        check_offset("offset_s", self.offset_s, self.period_s)

    @property
    def samples_per_tick(self) -> int:
        return int(round(self.rate_hz * self.period_s))

    def samples(self, seconds: float) -> int:
        """Whole samples in ``seconds`` (rounded)."""
        return int(round(seconds * self.rate_hz))


def pack_instance(params: ImuGaitEventParams, mount: SensorMount) -> np.ndarray:
    """The kernel's config row of one instance."""
    axis = np.asarray(mount.rotation, dtype=float).reshape(3, 3)[1]  # shoe y in sensor axes
    return kernel.pack_config(
        axis=axis, push_rate=params.push_off_rate_rad_s, to_drop=params.toe_off_drop,
        swing_rate=params.swing_rate_rad_s, hs_fraction=params.heel_strike_fraction,
        flat_rate=params.flat_rate_rad_s, flat_samples=max(1, params.samples(params.flat_s)),
        flat_wait=params.samples(params.flat_wait_s),
        min_stance=params.samples(params.min_stance_s),
        min_swing=params.samples(params.min_swing_s), max_gap=params.samples(params.max_gap_s),
        max_swing=params.samples(params.max_swing_s),
        push_samples=max(1, params.samples(params.push_off_s)),
    )


class ImuGaitEvents(LeafSystem):
    """Gait phase, cycle count and one-step gait events of one foot from its IMU.

    Input ``imu`` (N x K x 6: per sample ``[f (3) m/s^2, w (3) rad/s]``, sensor frame, oldest
    first; NaN = a lost sample). Outputs (each N, state-backed: a discrete group per output
    served by ``DeclareStateOutputPort``, updated every ``period_s`` at ``offset_s``): those of
    :class:`~systems.gait_phase.GaitPhaseEstimator`, and ``imu_seen`` (:data:`OUTPUTS`). The
    samples up to tick ``k`` decide what the ports show from ``t_k + period_s`` on.

    ``mount`` (the sensor's pose on the shoe: its rotation gives the sagittal axis) and
    ``params`` are one value or one per instance; the instances share the rate, period and
    offset. A batch of N is N solo detectors bit for bit.
    """

    def __init__(
        self,
        leg: str,
        mount: SensorMount | Sequence[SensorMount],
        params: ImuGaitEventParams | Sequence[ImuGaitEventParams] = ImuGaitEventParams(),  # noqa: B008
        *,
        batch: int = 1,
        name: str = "",
    ) -> None:
        super().__init__()
        self.leg = check_leg(leg)
        instances = per_instance("params", params, batch, ImuGaitEventParams)
        mounts = per_instance("mount", mount, batch, SensorMount)
        shared("rate_hz", [p.rate_hz for p in instances])  # one K for the port
        period = shared("period_s", [p.period_s for p in instances])
        offset = shared("offset_s", [p.offset_s for p in instances])
        self.batch = batch
        self.params = instances[0]
        self.samples_per_tick = instances[0].samples_per_tick
        self.set_name(name or f"imu_gait_events_{leg}")
        self._config = np.ascontiguousarray(
            np.array([pack_instance(p, m) for p, m in zip(instances, mounts, strict=True)]))
        x0 = np.array(kernel.initial_state() * batch)
        self._imu = self.DeclareVectorInputPort(
            "imu", batch * self.samples_per_tick * kernel.SAMPLE_SIZE)
        self._xd = int(self.DeclareDiscreteState(x0))
        self._outputs: list[tuple[int, int]] = []
        for index, port in enumerate(OUTPUTS):
            group = self.DeclareDiscreteState(np.array(x0[index :: kernel.STATE_SIZE]))
            self.DeclareStateOutputPort(port, group)
            self._outputs.append((index, int(group)))
        self.DeclarePeriodicDiscreteUpdateEvent(period, offset, self._update)

    def _update(self, context: Context, discrete_state: DiscreteValues) -> None:
        state = discrete_state.get_mutable_value(self._xd)
        changed = kernel.events_tick(state, self._imu.Eval(context), self._config)
        if changed:
            for bit, (index, group) in enumerate(self._outputs):
                if changed >> bit & 1:
                    discrete_state.get_mutable_value(group)[:] = state[index :: kernel.STATE_SIZE]

    def run(self, imu: np.ndarray, instance: int = 0) -> np.ndarray:
        """The same kernel offline over ``imu`` ((S, 6) samples, S = K * ticks, of
        ``instance``): rows (ticks, 6) of :data:`OUTPUTS` as the ports show them from
        ``t_k + period_s``."""
        samples = np.ascontiguousarray(np.asarray(imu, dtype=np.float64).reshape(-1))
        k = self.samples_per_tick
        ticks = samples.size // (k * kernel.SAMPLE_SIZE)
        if ticks * k * kernel.SAMPLE_SIZE != samples.size:
            raise ValueError(f"imu: got {np.shape(imu)}, must be (K * ticks, 6) with K = {k}")
        x = np.array(kernel.initial_state())
        rows = np.empty((ticks, kernel.NUM_OUTPUTS))
        kernel.events_run(x, samples, np.ascontiguousarray(self._config[instance:instance + 1]),
                          ticks, rows)
        return rows
