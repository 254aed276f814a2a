"""The simulated walker: a Drake Diagram standing in for a participant on the treadmill.

``make_simulated_walker(participant, treadmill, seed=...)`` returns a Diagram named ``"walker"``
with the ports of ``docs/ports.md``:

* input ``stimulation`` (8): pulse width [us] of ``ta_left ta_right gs_left gs_right``, then the
  currents [mA] of the same channels; read at each 10 ms update.
* outputs (all discrete state, updated every ``options.period_s``):
  ``markers`` (3M, m, lab frame, NaN when occluded), ``true_clearance_m`` (2: left, right),
  ``joint_angles_deg`` (6: hip, knee, ankle of left then right; hip and knee flexion and ankle
  dorsiflexion positive; hip is relative to the pelvis as in Plug-in Gait),
  ``true_events`` (6: heel_strike, toe_off, swing of left then right; the first two are 1 for
  the one sample after the event), ``muscle_activation`` (4, 0..1 per channel) and ``fatigue``
  (4, Riener fitness per channel, 1 = fresh); ``walker_state`` (the whole state vector, for
  ``systems/plant/foot_kinematics.py``).

Everything a controller may not read (clearance, angles, events, activation, fatigue) is ground
truth for analysis only. See ``docs/plant.md`` for the model.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder, LeafSystem

from systems.batch import add_split, per_instance, shared
from systems.channels import (
    CONTROL_PERIOD_S,
    DEFAULT_FREQUENCY_HZ,
    STIMULATION_PORT_SIZE,
    current_slice,
)
from systems.plant import walker_kernel
from systems.plant.leg_geometry import ShoeLike
from systems.plant.participant import Participant
from systems.plant.walker_core import OUTPUT_LAYOUT, OUTPUT_SIZE, STATE_SIZE, WalkerCore


@dataclass(frozen=True)
class Treadmill:
    """Belt speed [m/s] (0.4-1.6) and slope [deg] (-10..+10, > 0 = walking uphill)."""

    speed_m_s: float = 1.2
    slope_deg: float = 0.0

    def __post_init__(self) -> None:
        if not (0.4 <= self.speed_m_s <= 1.6) or not math.isfinite(self.speed_m_s):
            raise ValueError(f"speed_m_s: got {self.speed_m_s!r}, must be in [0.4, 1.6] m/s")
        if not (-10.0 <= self.slope_deg <= 10.0) or not math.isfinite(self.slope_deg):
            raise ValueError(f"slope_deg: got {self.slope_deg!r}, must be in [-10, 10] deg")


@dataclass(frozen=True)
class WalkerOptions:
    """Measurement model and numerics of the simulated walker."""

    marker_noise_m: float = 0.0005
    """SD of the Gaussian noise on each marker coordinate [m] (Vicon-class systems: ~0.5 mm)."""
    occlusion_rate_hz: float = 0.0
    """Occlusion bursts per marker per second (0 = no occlusions)."""
    occlusion_burst_s: float = 0.05
    """Mean occlusion burst length [s] (geometric distribution)."""
    period_s: float = CONTROL_PERIOD_S
    """Capture and update period [s] (100 Hz, the paper's Vicon rate)."""
    stimulation_frequency_hz: float = DEFAULT_FREQUENCY_HZ
    """Pulse frequency; the muscle model is calibrated at 25 Hz only (see docs/plant.md)."""

    def __post_init__(self) -> None:
        checks = (
            ("marker_noise_m", self.marker_noise_m, 0.0, 0.05),
            ("occlusion_rate_hz", self.occlusion_rate_hz, 0.0, 100.0),
            ("occlusion_burst_s", self.occlusion_burst_s, 0.0, 60.0),
            ("period_s", self.period_s, 1e-4, 0.1),
        )
        for name, value, low, high in checks:
            if not (low <= value <= high) or not math.isfinite(value):
                raise ValueError(f"{name}: got {value!r}, must be in [{low}, {high}]")
        if self.occlusion_rate_hz > 0.0 and self.occlusion_burst_s <= 0.0:
            raise ValueError(
                f"occlusion_burst_s: got {self.occlusion_burst_s!r}, must be > 0 when "
                "occlusion_rate_hz > 0"
            )
        if self.stimulation_frequency_hz != DEFAULT_FREQUENCY_HZ:
            raise ValueError(
                f"stimulation_frequency_hz: got {self.stimulation_frequency_hz!r}, the muscle "
                f"model is calibrated at {DEFAULT_FREQUENCY_HZ} Hz only"
            )


OUTPUT_SIZES = OUTPUT_LAYOUT
"""(port name, size) of the walker's outputs, in order."""


class WalkerPlant(LeafSystem):
    """The walker's one LeafSystem: all memory in one discrete-state vector, one periodic update.

    The state vector (layout in ``walker_kernel.py``) starts with the outputs in
    ``OUTPUT_SIZES`` order, followed by the internal state (gait clock, stride counters, ankle
    deviations, activation, recruitment history). Output port ``state`` is that vector; the
    walker Diagram splits it with a C++ ``Demultiplexer`` so no Python runs when outputs are
    read. The periodic update calls the compiled tick ``walker_kernel.step`` once.

    ``batch`` = N walkers in one block (``systems/batch.py``), one :class:`WalkerCore` each
    (participant, speed, slope, seed, measurement model): the input is N x 8 and the state
    N x ``STATE_SIZE``, instance-major; the update calls ``walker_kernel.step_batch``, which
    ticks each instance with its own tables (stacked here once).
    """

    def __init__(
        self, core: WalkerCore | Sequence[WalkerCore], *, batch: int = 1,
        name: str = "walker_plant",
    ) -> None:
        super().__init__()
        self.set_name(name)
        cores = per_instance("core", core, batch, WalkerCore)
        self.batch = batch
        self._cores = tuple(cores)
        self._core = cores[0]
        shared("period_s", [c.h for c in cores])
        self._stim = self.DeclareVectorInputPort("stimulation", batch * STIMULATION_PORT_SIZE)
        self._state = self.DeclareDiscreteState(np.concatenate([c.initial_state() for c in cores]))
        self.DeclareStateOutputPort("state", self._state)
        self.DeclarePeriodicDiscreteUpdateEvent(cores[0].h, 0.0, self._update)
        # The update's whole Python work: the compiled tick and its constant arguments.
        if batch == 1:
            self._kernel_step = walker_kernel.step
            self._kernel_args = cores[0].kernel_args
        else:
            self._kernel_step = walker_kernel.step_batch
            self._kernel_args = stacked_kernel_args(cores)

    @property
    def core(self) -> WalkerCore:
        """The walker's core (instance 0's when batched: :attr:`cores` has every instance's)."""
        return self._core

    @property
    def cores(self) -> tuple[WalkerCore, ...]:
        """Each instance's core, in instance order."""
        return self._cores

    def _update(self, context, discrete_state) -> None:  # noqa: ANN001 (pydrake types)
        # The DiscreteValues passed in holds the current state: step it in place with the
        # compiled tick (pydrake gives a writeable contiguous float64 view of the state and a
        # float64 array for the input, the types the kernel is compiled for).
        x = discrete_state.get_mutable_vector(self._state).get_mutable_value()
        self._kernel_step(x, self._stim.Eval(context), *self._kernel_args)


def stacked_kernel_args(cores: Sequence[WalkerCore]) -> tuple[np.ndarray, ...]:
    """The arguments after ``(x, stim)`` of ``walker_kernel.step_batch``: each of the cores'
    :attr:`~WalkerCore.kernel_args` stacked on a leading instance axis, the arrays whose length
    differs between walkers (toe-hinge cells, occlusion rows) zero-padded to the longest (the
    tick never reads past its own: ``walker_kernel._BATCH_TABLE_TYPES``)."""
    stacked = []
    for j in range(len(cores[0].kernel_args)):
        arrays = [c.kernel_args[j] for c in cores]
        shape = np.max([a.shape for a in arrays], axis=0)
        out = np.zeros((len(arrays), *shape), dtype=arrays[0].dtype)
        for i, a in enumerate(arrays):
            out[(i, *(slice(0, n) for n in a.shape))] = a
        stacked.append(out)
    return tuple(stacked)


def default_shoes(participant: Participant) -> tuple[ShoeLike, ShoeLike]:
    """The participant's shoes (left, right): :func:`systems.shoe.participant_shoes`."""
    from systems.shoe import participant_shoes

    shoes = participant_shoes(participant.shoe_mesh, participant.shoe_markers)
    return shoes["left"], shoes["right"]


def check_swing_targets(
    participant: Participant,
    speed_m_s: float,
    slope_deg: float,
    shoe: ShoeLike | tuple[ShoeLike, ShoeLike] | None = None,
) -> None:
    """Raise ``ValueError`` (field, value, allowed) when the participant's swing targets cannot
    be met at this speed and slope with their body and shoes: the check a loader runs before
    anything is simulated (the fit is cached, so the walker does not fit again)."""
    from systems.plant.leg_geometry import shoe_points
    from systems.plant.swing_calibration import participant_swing

    participant.validate()
    shoes = _shoes(participant, shoe)
    body = participant.body_geometry(shoes[1])
    points = (shoe_points(shoes[0]), shoe_points(shoes[1]))
    participant_swing(participant, body, points, speed_m_s, slope_deg)


def _shoes(
    participant: Participant, shoe: ShoeLike | tuple[ShoeLike, ShoeLike] | None
) -> tuple[ShoeLike, ShoeLike]:
    """(left, right) shoes from ``shoe`` (``make_simulated_walker``'s argument)."""
    if shoe is None:
        return default_shoes(participant)
    if isinstance(shoe, tuple):
        return shoe
    mirrored = getattr(shoe, "mirrored", None)
    if mirrored is None:
        raise ValueError("shoe: a single shoe must have .mirrored(); or pass (left, right)")
    return mirrored(), shoe


def make_walker_core(
    participant: Participant,
    treadmill: Treadmill,
    *,
    seed: int,
    options: WalkerOptions = WalkerOptions(),  # noqa: B008 (frozen dataclass)
    shoe: ShoeLike | tuple[ShoeLike, ShoeLike] | None = None,
) -> WalkerCore:
    """The numpy core of a walker (what :func:`make_simulated_walker` wraps)."""
    participant.validate()
    shoes = _shoes(participant, shoe)
    return WalkerCore(
        participant,
        treadmill.speed_m_s,
        treadmill.slope_deg,
        shoes,
        seed=seed,
        period_s=options.period_s,
        marker_noise_m=options.marker_noise_m,
        occlusion_rate_hz=options.occlusion_rate_hz,
        occlusion_burst_s=options.occlusion_burst_s,
    )


def make_simulated_walker(
    participant: Participant | Sequence[Participant],
    treadmill: Treadmill | Sequence[Treadmill],
    *,
    seed: int | Sequence[int],
    options: WalkerOptions | Sequence[WalkerOptions] = WalkerOptions(),  # noqa: B008 (frozen)
    shoe: ShoeLike | tuple[ShoeLike, ShoeLike] | Sequence[object] | None = None,
    batch: int = 1,
) -> Diagram:
    """The walker Diagram (named ``"walker"``); ports in the module docstring.

    ``shoe``: ``None`` = the participant's shoes (``default_shoes``); one ``ShoeModel`` (the
    right shoe; the left is its mirror image); or a ``(left, right)`` pair.

    ``batch`` = N walkers in one Diagram (one :class:`WalkerPlant` of N instances; every port N
    times its size, instance-major, ``systems/batch.py``): ``participant``, ``treadmill``,
    ``seed`` and ``options`` are one value for all or one per instance; ``shoe`` is None or one
    of the forms above per instance. The outputs are split from the state in C++ (a
    ``Demultiplexer`` alone, a ``Selector`` batched).
    """
    participants = per_instance("participant", participant, batch, Participant)
    treadmills = per_instance("treadmill", treadmill, batch, Treadmill)
    seeds = per_instance("seed", seed, batch, int)
    all_options = per_instance("options", options, batch, WalkerOptions)
    if batch == 1 or shoe is None:
        shoes = [shoe] * batch
    elif isinstance(shoe, Sequence) and len(shoe) == batch:
        shoes = list(shoe)
    else:
        raise ValueError(f"shoe: got {shoe!r}; must be None or one per instance ({batch})")
    cores = [
        make_walker_core(p, t, seed=sd, options=o, shoe=sh)  # type: ignore[arg-type]
        for p, t, sd, o, sh in zip(participants, treadmills, seeds, all_options, shoes,
                                   strict=True)
    ]
    builder = DiagramBuilder()
    plant = builder.AddNamedSystem("walker_plant", WalkerPlant(cores, batch=batch))
    sizes = [n for _, n in OUTPUT_SIZES] + [STATE_SIZE - OUTPUT_SIZE]
    state, outputs = add_split(builder, "walker_outputs", sizes, batch)
    builder.Connect(plant.GetOutputPort("state"), state)
    builder.ExportInput(plant.get_input_port(0), "stimulation")
    for i, (port, _) in enumerate(OUTPUT_SIZES):
        builder.ExportOutput(outputs[i], port)
    # the whole state, for blocks that read the walker's pose beyond its outputs
    # (systems/plant/foot_kinematics.py: the shoes' motion for a simulated IMU)
    builder.ExportOutput(plant.GetOutputPort("state"), "walker_state")
    diagram = builder.Build()
    diagram.set_name("walker")
    return diagram


def record_unstimulated_walk(
    participant: Participant, treadmill: Treadmill, seconds: float, *, seed: int
) -> tuple[np.ndarray, np.ndarray]:
    """The walker Diagram with no stimulation (25 mA, 0 us on every channel), sampled once per
    10 ms: ``(markers (N, 3M) [m], true_events (N, 6))`` at t = 0, 0.01, ... (N = seconds /
    0.01). The recording the gait-event tests and ``benchmarks/events.py`` evaluate the
    detector on."""
    from pydrake.systems.analysis import Simulator

    walker = make_simulated_walker(participant, treadmill, seed=seed)
    context = walker.CreateDefaultContext()
    stimulation = np.zeros(STIMULATION_PORT_SIZE)
    stimulation[current_slice()] = 25.0
    walker.GetInputPort("stimulation").FixValue(context, stimulation)
    simulator = Simulator(walker, context)
    simulator.Initialize()
    markers_port, events_port = walker.GetOutputPort("markers"), walker.GetOutputPort("true_events")
    n = int(round(seconds / CONTROL_PERIOD_S))
    markers, events = np.empty((n, markers_port.size())), np.empty((n, events_port.size()))
    for k in range(n):
        simulator.AdvanceTo(k * CONTROL_PERIOD_S)
        markers[k], events[k] = markers_port.Eval(context), events_port.Eval(context)
    return markers, events
