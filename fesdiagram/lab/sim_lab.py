"""A simulated lab to rehearse a session against: a treadmill, a participant, a dynamometer.

``fesdiagram sim-lab`` serves a fake RehaMove3 on a pseudo-terminal and publishes one LSL marker
stream (100 Hz, metres, channel labels ``LMTP1_X`` ...) of what stands on the simulated belt, and
beside it the shoes' IMUs (stream ``<name>-imu``, ``fesdiagram/lab/sim_lab_imu.py``), in one
of four modes set from the treadmill console:

- ``shoes``: the unloaded shoes lying flat on the belt (for ``fesdiagram calibrate ground``);
- ``stand``: the participant standing still on the belt (shoes flat, pelvis markers at standing
  height), for static poses;
- ``walk``: the participant's simulated walker (``systems/plant``, the same Drake Diagram and
  seed as ``fesdiagram simulate``) on the treadmill at the console's speed and slope, stepped
  once per 10 ms frame in a Drake context; its muscles are driven by what the fake device is
  executing (the decoded Ml_update of the real driver's bytes), so the real driver, the real
  marker client and the physics close one loop. ``walk sync`` (rehearsal only: no person
  does this) also restarts the walker from its initial state whenever the stimulator is
  initialised (Ml_init), so a recording starts where its offline simulation starts: same
  strides, same seeded variability; ``walk at-init`` (rehearsal only, for a run that starts
  with a static pose, ``fesdiagram run --imu``) keeps the participant standing while the
  stimulator is not initialised and starts the walker from its initial state at each Ml_init,
  standing again when the stimulator stops (Ml_stop): the pre-flight's stimulator check (Ml_init,
  then Ml_stop) is a few steps, the run's static pose, recorded before its own Ml_init, is
  standing, and the shoes go from rest to the walker's first stride once, before the run's
  first step, instead of jumping from one stride to the walker's start in the middle of the
  run;
- ``dyno CHANNEL``: the leg on an isometric dynamometer; the torque of that channel's muscle
  (``systems/plant/dynamometer.py``, the model the simulated identification uses) under the
  decoded pulse width and current is published as LSL stream ``<name>-force`` (1 channel,
  N*m, 100 Hz); the marker stream carries NaN (nobody on the belt).

The belt is the simulated walker's: the plane :meth:`GroundPlane.from_slope` gives, tilting
about the lab Y axis through the origin. Randomness (capture noise of shoes and standing pose,
the dynamometer's noise; the walker's own seeded tables) comes from seeds printed on start.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from fesdiagram.lab.sim_lab_faults import LabFaults, belt_rotation, fault_command
from systems.channels import CHANNELS, CONTROL_PERIOD_S, NUM_CHANNELS
from systems.imu.kinematics import UNSEEN_S
from systems.markers import LEGS, NUM_MARKERS, foot_marker_indices, marker_index
from systems.plant.identification import IdentificationProtocol

SHOE_PLACES: dict[str, tuple[float, float, float]] = {
    "left": (0.10, 0.12, 3.0),
    "right": (-0.05, -0.12, -2.0),
}
"""Where the shoes lie on the level belt: x, y [m] of the shoe-frame origin, yaw [deg]."""

STAND_PLACES: dict[str, tuple[float, float, float]] = {
    "left": (0.0, 0.10, 0.0),
    "right": (0.0, -0.10, 0.0),
}
"""Where the shoes stand when the participant stands still: x, y [m], yaw [deg]."""

ASIS_HEIGHT_PER_HEIGHT: float = 0.53
"""Standing ASIS height over body height (anthropometric proportion, design value)."""
ASIS_HALF_WIDTH_M: float = 0.12
"""Half the distance between the ASIS markers [m] (design value)."""
ASIS_FORWARD_M: float = 0.06
"""ASIS markers ahead of the shoe-frame origins when standing [m] (design value)."""

LATE_GAP_S: float = 0.02
"""A gap between two published frames longer than this (two periods) counts as late: the host
did not run the simulated lab on time (``stats`` reports them, so a rehearsal can tell a
stalled simulated lab from a fault of the system under test)."""

UNSEEN_TICKS = round(UNSEEN_S / CONTROL_PERIOD_S)
"""Ticks after a walker (re)start whose IMU samples read NaN (``TreadmillWalker.
foot_kinematics``): the jump to the walker's mid-stride start is no motion."""


@dataclass(frozen=True)
class _Output:
    """A device output record with nothing delivered (no device given)."""

    state: str
    channels: tuple = ()


_IDLE = _Output("idle")


@dataclass(frozen=True)
class SimLabParams:
    """rate_hz: marker stream rate (100 Hz, the control rate). noise_m: standard deviation of
    the capture noise on each coordinate of the static modes [m] (0.3 mm, optical motion
    capture; the walker has its own, the scenario's ``marker_noise_m``). seed: the seed of that
    noise and of the dynamometer's. dyno_noise_nm: SD of the dynamometer's noise [N*m] (the
    simulated identification's ``torque_noise_nm``)."""

    rate_hz: float = 100.0
    noise_m: float = 0.0003
    seed: int = 0
    dyno_noise_nm: float = IdentificationProtocol.torque_noise_nm


def _flat_shoes(shoes: dict[str, Any], places: dict[str, tuple[float, float, float]],
                frame: np.ndarray) -> None:
    for leg in LEGS:
        x, y, yaw = places[leg]
        c, s = math.cos(math.radians(yaw)), math.sin(math.radians(yaw))
        rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        frame[list(foot_marker_indices(leg))] = shoes[leg].markers_in_lab(rot,
                                                                          np.array([x, y, 0.0]))


def shoes_frame(shoes: dict[str, Any], slope_deg: float, rng: np.random.Generator,
                noise_m: float) -> np.ndarray:
    """One marker frame (3M,) [m]: the unloaded shoes flat on the belt at ``slope_deg``; pelvis
    NaN (nobody on the treadmill)."""
    frame = np.full((NUM_MARKERS, 3), np.nan)
    _flat_shoes(shoes, SHOE_PLACES, frame)
    frame = frame @ belt_rotation(slope_deg).T
    frame[:8] += rng.normal(0.0, noise_m, size=(8, 3))
    return frame.reshape(3 * NUM_MARKERS)


def standing_frame(shoes: dict[str, Any], height_m: float, slope_deg: float,
                   rng: np.random.Generator, noise_m: float) -> np.ndarray:
    """One marker frame (3M,) [m]: the participant standing still on the belt at ``slope_deg``
    (shoes flat side by side, LASI/RASI at :data:`ASIS_HEIGHT_PER_HEIGHT` of the body height;
    no ankle markers: they are optional, and only the walking walker places them)."""
    frame = np.full((NUM_MARKERS, 3), np.nan)
    _flat_shoes(shoes, STAND_PLACES, frame)
    z = ASIS_HEIGHT_PER_HEIGHT * height_m
    frame[marker_index("LASI")] = (ASIS_FORWARD_M, ASIS_HALF_WIDTH_M, z)
    frame[marker_index("RASI")] = (ASIS_FORWARD_M, -ASIS_HALF_WIDTH_M, z)
    frame = frame @ belt_rotation(slope_deg).T
    frame += rng.normal(0.0, noise_m, size=frame.shape)
    return frame.reshape(3 * NUM_MARKERS)


class TreadmillWalker:
    """The participant's walker Diagram (``make_simulated_walker``) in its own Drake context,
    stepped one 10 ms tick per :meth:`step` with the stimulation held over the tick.

    The state lives in the context, so a walker built with the same participant, treadmill,
    seed and options walks exactly as the offline simulation's (``fesdiagram simulate``)
    under the same stimulation."""

    def __init__(self, participant: Any, speed_m_s: float, slope_deg: float, *, seed: int,
                 marker_noise_m: float) -> None:
        from pydrake.systems.analysis import Simulator
        from pydrake.systems.framework import DiagramBuilder

        from systems.plant import Treadmill, WalkerOptions, make_simulated_walker
        from systems.plant.foot_kinematics import FootKinematics
        from systems.plant.walker import default_shoes

        self.speed_m_s, self.slope_deg, self.seed = speed_m_s, slope_deg, seed
        builder = DiagramBuilder()
        walker = builder.AddSystem(make_simulated_walker(
            participant, Treadmill(speed_m_s=speed_m_s, slope_deg=slope_deg), seed=seed,
            options=WalkerOptions(marker_noise_m=marker_noise_m),
        ))
        # the shoes' motion, for the simulated IMU stream (systems/plant/foot_kinematics.py)
        feet = builder.AddSystem(FootKinematics(
            walker.GetSubsystemByName("walker_plant").core, default_shoes(participant)))
        builder.Connect(walker.GetOutputPort("walker_state"), feet.GetInputPort("walker_state"))
        builder.ExportInput(walker.GetInputPort("stimulation"), "stimulation")
        for port in ("markers", "true_clearance_m"):
            builder.ExportOutput(walker.GetOutputPort(port), port)
        builder.ExportOutput(feet.GetOutputPort("foot_kinematics"), "foot_kinematics")
        self.diagram = builder.Build()
        self.diagram.set_name("sim_lab_walker")
        self._sim = Simulator(self.diagram)
        self._context = self._sim.get_mutable_context()
        self._stim = self.diagram.GetInputPort("stimulation")
        self._markers = self.diagram.GetOutputPort("markers")
        self._clearance = self.diagram.GetOutputPort("true_clearance_m")
        self._feet = self.diagram.GetOutputPort("foot_kinematics")
        self._stim.FixValue(self._context, np.zeros(2 * NUM_CHANNELS))
        self._ticks = 0

    def restart(self) -> None:
        """Back to the walker's initial state at t = 0 (right heel strike, fresh muscles)."""
        self.diagram.SetDefaultContext(self._context)
        self._context.SetTime(0.0)
        self._sim.Initialize()
        self._ticks = 0

    def step(self, stimulation: np.ndarray) -> np.ndarray:
        """One tick with ``stimulation`` (8: us then mA); returns the markers (3M) after it."""
        self._stim.FixValue(self._context, stimulation)
        self._ticks += 1
        self._sim.AdvanceTo(self._ticks * CONTROL_PERIOD_S)
        return np.array(self._markers.Eval(self._context))

    def foot_kinematics(self) -> np.ndarray:
        """The shoes' motion (2, 18) one tick before the markers of the last step
        (``systems/plant/foot_kinematics.py``), NaN for the first :data:`~systems.imu.
        kinematics.UNSEEN_S` after a (re)start: the walker starts mid-stride, a jump from
        standing (or from another stride) that no foot makes, so its IMUs read nothing there,
        as a sensor that lost its link would, and the estimators take it as a dropout (a
        shorter gap they would bridge, integrating the jump as motion)."""
        rows = np.array(self._feet.Eval(self._context)).reshape(2, -1)
        if self._ticks <= UNSEEN_TICKS:
            rows[:] = np.nan
        return rows

    def true_clearance_m(self) -> np.ndarray:
        """Ground truth (left, right) [m], for checks only (the stream carries markers)."""
        return np.array(self._clearance.Eval(self._context))


@dataclass(frozen=True)
class WalkerSpec:
    """What the simulated walker is: the participant, its seed, its marker noise [m]."""

    participant: Any
    seed: int
    marker_noise_m: float


class SimLab:
    """The console state and the publisher thread (``start()``/``stop()``).

    ``device``: returns what the stimulator executes now, an object with ``state`` and
    ``channels`` (the fake RehaMove3's output record, a new object at every change); decoded
    into the muscles' stimulation each frame. ``stimulator``: the fake RehaMove3 itself, for
    the console's device faults (``fesdiagram/lab/sim_lab_faults.py``; None: none).
    ``imu``: the shoes' IMUs and their stream (``fesdiagram/lab/sim_lab_imu.py``; None: none),
    one sample published with every marker frame.
    """

    def __init__(self, shoes: dict[str, Any], lsl_name: str, params: SimLabParams, *,
                 walker: WalkerSpec | None = None,
                 device: Callable[[], Any] | None = None, stimulator: Any = None,
                 imu: Any = None) -> None:
        from systems.mocap.lsl_client import layout_channel_labels
        from systems.mocap.lsl_library import pylsl as lsl_module

        pylsl = lsl_module()  # liblsl's log kept off the terminal

        self.shoes = shoes
        self.params = params
        self.walker_spec = walker
        self.slope_deg = 0.0
        self.speed_m_s = 0.0
        self.mode = "shoes"
        self._device = device or (lambda: _IDLE)
        self._stimulator = stimulator
        self.imu = imu
        self._rows: np.ndarray | None = None  # the walker's shoe motion of the last frame
        self.faults = LabFaults()
        self._walker: TreadmillWalker | None = None
        self._parked: TreadmillWalker | None = None
        self._sync = False
        self._armed: TreadmillWalker | None = None  # walk at-init: the walker that will walk
        self._at_init = False  # walk at-init: standing whenever the stimulator is stopped
        self._last_output: Any = None
        self._dyno: Any = None
        self._rng = np.random.default_rng(params.seed)
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self.frames = 0
        self._max_gap_s = 0.0
        self._late = 0
        info = pylsl.StreamInfo(lsl_name, "Mocap", 3 * NUM_MARKERS, params.rate_hz,
                                pylsl.cf_float32, f"fesdiagram-sim-lab-{lsl_name}")
        channels = info.desc().append_child("channels")
        for label in layout_channel_labels():
            ch = channels.append_child("channel")
            ch.append_child_value("label", label)
            ch.append_child_value("unit", "meters")
        self._outlet = pylsl.StreamOutlet(info)
        force = pylsl.StreamInfo(f"{lsl_name}-force", "Force", 1, params.rate_hz,
                                 pylsl.cf_float32, f"fesdiagram-sim-lab-{lsl_name}-force")
        ch = force.desc().append_child("channels").append_child("channel")
        ch.append_child_value("label", "torque")
        ch.append_child_value("unit", "N*m")
        self._force_outlet = pylsl.StreamOutlet(force)
        self._thread = threading.Thread(target=self._publish, name="sim_lab_lsl", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(2.0)

    def stimulation(self) -> np.ndarray:
        """The stimulation (8) the device delivers now, decoded from its output."""
        from systems.hardware.decoded_stimulation import stimulation_vector

        out = self._device()
        fresh = out is not self._last_output
        initialised = fresh and out.state == "initialized"
        if initialised and self._armed is not None and self.mode == "stand":
            # walk at-init: the participant stood until the stimulator was initialised
            self._walker, self._armed, self.mode, self._sync = self._armed, None, "walk", True
            self._walker.restart()
        elif self._at_init and fresh and out.state == "idle" and self.mode == "walk" \
                and self._walker is not None:
            # walk at-init: the stimulator stopped (the pre-flight's check, a run's end): the
            # participant stands until the next Ml_init
            self._armed, self._walker, self.mode = self._walker, None, "stand"
        elif self._sync and initialised and self._walker is not None:
            self._walker.restart()  # walk sync: the stimulator was initialised (Ml_init)
        self._last_output = out
        return stimulation_vector(out.state, out.channels)

    def tick(self, scheduled: float | None = None) -> np.ndarray:
        """One frame of the current mode (3M,) [m] as the capture delivers it, the console's
        faults on; steps the walker or the dynamometer. ``scheduled``: the frame's time on
        the publisher's schedule (``time.monotonic()``; the IMU sample is stamped with it)."""
        frame = self._frame()
        with self._lock:
            walking = self.mode == "walk" and self._walker is not None
            slope = self._walker.slope_deg if walking else self.slope_deg
            rows, self._rows = (self._rows if walking else None), None
        if self.imu is not None:
            late = 0.0 if scheduled is None else time.monotonic() - scheduled
            self.imu.publish(rows, slope, late)
        return self.faults.apply(frame, self.shoes, slope, time.monotonic())

    def _frame(self) -> np.ndarray:
        """One frame of the current mode (3M,) [m]; steps the walker or the dynamometer."""
        with self._lock:
            mode = self.mode
            if mode == "walk" and self._walker is not None:
                stimulation = self.stimulation()
                if self.mode == "walk":
                    frame = self._walker.step(stimulation)
                    self._rows = self._walker.foot_kinematics()
                    return frame
                mode = self.mode  # walk at-init: the stimulator stopped, standing from here
            if mode == "dyno" and self._dyno is not None:
                c = CHANNELS.index(self._dyno.channel)
                stim = self.stimulation()
                self._dyno.step(self._dyno.recruitment(stim[c], stim[NUM_CHANNELS + c]))
                self._force_outlet.push_sample([float(self._dyno.reading())])
                return np.full(3 * NUM_MARKERS, np.nan)
            if mode == "stand":
                if self._armed is not None:
                    self.stimulation()  # watches for the Ml_init that starts the walk
                    if self.mode == "walk":
                        frame = self._walker.step(self.stimulation())
                        self._rows = self._walker.foot_kinematics()
                        return frame
                height = getattr(self.walker_spec.participant, "height_m", 1.75) \
                    if self.walker_spec else 1.75
                return standing_frame(self.shoes, height, self.slope_deg, self._rng,
                                      self.params.noise_m)
            return shoes_frame(self.shoes, self.slope_deg, self._rng, self.params.noise_m)

    def _publish(self) -> None:
        period = 1.0 / self.params.rate_hz
        start = time.monotonic()
        k = 0
        last = None
        while not self._stop.is_set():
            if self.faults.stalled(time.monotonic()):
                # fault stall: the capture publishes nothing (not counted as a late gap) and
                # resumes on a fresh schedule (no burst of frames to catch up)
                self._stop.wait(period)
                last, start, k = None, time.monotonic(), 0
                continue
            frame = self.tick(start + k * period)
            self._outlet.push_sample(frame.astype(np.float32).tolist())
            now = time.monotonic()
            if last is not None:
                gap = now - last
                with self._lock:
                    self._max_gap_s = max(self._max_gap_s, gap)
                    self._late += gap > LATE_GAP_S
            last = now
            self.frames += 1
            k += 1
            delay = start + k * period - time.monotonic()
            if delay < -0.5:  # fell far behind (a stall): restart the schedule, no burst
                start, k = time.monotonic(), 0
            self._stop.wait(max(0.0, delay))

    def _start_walker(self, sync: bool | None = None, at_init: bool = False) -> str:
        """Build the walker at the console's speed and slope (outside the lock: a first fit
        takes a while, frames of the old mode go on meanwhile), then switch to it."""
        from systems.plant import Treadmill

        spec = self.walker_spec
        if spec is None:
            return "error: walk: no participant"
        try:
            Treadmill(speed_m_s=self.speed_m_s, slope_deg=self.slope_deg)
        except ValueError as exc:
            return f"error: walk: the walker needs speed in [0.4, 1.6] m/s and slope in " \
                   f"[-10, 10] deg ({exc}); set 'speed V' first"
        parked = self._parked
        if parked is not None and (parked.speed_m_s, parked.slope_deg) == (self.speed_m_s,
                                                                           self.slope_deg):
            walker = parked  # the participant stood still: the same walker, from its start
            walker.restart()
        else:
            walker = TreadmillWalker(spec.participant, self.speed_m_s, self.slope_deg,
                                     seed=spec.seed, marker_noise_m=spec.marker_noise_m)
        self._parked = None
        with self._lock:
            self._at_init = at_init
            if at_init:  # standing until the next Ml_init (its output record is new then)
                self._armed, self._walker, self.mode, self._dyno = walker, None, "stand", None
                self._last_output = self._device()
                self._sync = True
                return (f"ok walk {self.speed_m_s:g} m/s {self.slope_deg:+g} deg (walker seed "
                        f"{spec.seed}; standing until Ml_init)")
            self._walker, self.mode, self._armed = walker, "walk", None
            if sync is not None:
                self._sync = sync
            synced = self._sync
        return (f"ok walk {self.speed_m_s:g} m/s {self.slope_deg:+g} deg "
                f"(walker seed {spec.seed}{'; sync' if synced else ''})")

    def command(self, line: str) -> tuple[str, bool]:
        """Apply one console line; ``(answer, keep_serving)``."""
        words = line.split()
        if not words:
            return "", True
        verb, args = words[0].lower(), words[1:]
        if verb == "quit":
            return "ok quit", False
        if verb in ("slope", "speed"):
            low, high = (-15.0, 15.0) if verb == "slope" else (0.0, 3.0)
            try:
                value = float(args[0])
                if len(args) != 1 or not (low <= value <= high):
                    raise ValueError
            except (IndexError, ValueError):
                return f"error: {verb}: got {' '.join(args)!r}, must be one number in " \
                       f"[{low:g}, {high:g}]", True
            with self._lock:
                if self._armed is not None:  # walk at-init: not at this belt; stand (re-arm)
                    self._parked, self._armed = self._armed, None
                if verb == "slope":
                    self.slope_deg = value
                    self.faults.belt_deg = None  # the treadmill set: no belt fault any more
                else:
                    self.speed_m_s = value
                walking = self.mode == "walk"
            if walking:  # the belt changed under the walker: a new walker at the new setting
                answer = self._start_walker()
                if answer.startswith("error"):
                    with self._lock:
                        self.mode, self._walker = "stand", None
                    return answer + " (now standing)", True
                return f"ok {verb} {value:g}; {answer[3:]}", True
            return f"ok {verb} {value:g}", True
        if verb == "fault":
            if self._stimulator is None and args[:1] in (["unplug"], ["ack-late"], ["garble"]):
                return "error: fault: this lab has no stimulator", True
            with self._lock:
                slope = self._walker.slope_deg if self.mode == "walk" and self._walker else \
                    self.slope_deg
            return fault_command(self.faults, args, slope_deg=slope,
                                 stimulator=self._stimulator), True
        if verb == "stats":
            with self._lock:
                text = (f"ok stats frames {self.frames} max_gap_ms {1e3 * self._max_gap_s:.1f} "
                        f"late_gaps {self._late}")
                self._max_gap_s, self._late = 0.0, 0
            return text, True
        if verb in ("shoes", "stand"):
            with self._lock:
                # a walker built is kept: 'walk' at the same belt setting restarts it at once
                # instead of building it again (which can stall the streams for > 50 ms)
                self._parked = self._walker or self._armed or self._parked
                self.mode, self._walker, self._dyno, self._armed = verb, None, None, None
                self._at_init = False
            return f"ok {verb}", True
        if verb == "walk":
            if args not in ([], ["sync"], ["at-init"]):
                return f"error: walk: got {' '.join(args)!r}, must be 'walk', 'walk sync' or " \
                    "'walk at-init'", True
            if args == ["at-init"]:
                return self._start_walker(at_init=True), True
            return self._start_walker(sync=bool(args)), True
        if verb == "dyno":
            if len(args) != 1 or args[0] not in CHANNELS:
                return f"error: dyno: got {' '.join(args)!r}, must be one channel of " \
                       f"{', '.join(CHANNELS)}", True
            if self.walker_spec is None:
                return "error: dyno: no participant", True
            from systems.plant.dynamometer import IsometricMuscle

            muscle = IsometricMuscle(self.walker_spec.participant, args[0],
                                     noise_nm=self.params.dyno_noise_nm, seed=self.params.seed)
            with self._lock:
                self.mode, self._walker, self._dyno, self._armed = "dyno", None, muscle, None
                self._at_init = False
            return f"ok dyno {args[0]}", True
        return (f"error: unknown command {verb!r}; allowed: speed V, slope DEG, walk, stand, "
                "shoes, dyno CHANNEL, fault ..., stats, quit"), True


def sim_lab_of_scenario(scenario: Any, lsl_name: str, seed: int) -> tuple[SimLab, Any]:
    """The simulated lab of a loaded scenario (``fesdiagram sim-lab``): its participant's
    shoes on the belt, its walker (the scenario's seed and marker noise, the default noise for
    a station that is not ``!SimulatedWalker``) at its speed and slope, and a fake RehaMove3
    (unstarted) whose executed output drives the walker's muscles, and the shoes' IMUs
    (the scenario's ``imu`` section or its defaults; ``fesdiagram/lab/sim_lab_imu.py``).
    ``seed``: the static poses' capture noise, the dynamometer's and, without an ``imu``
    section, the IMUs'."""
    from fesdiagram.lab.sim_lab_imu import LabImu
    from fesdiagram.scenario.schema import SimulatedWalker, resolved_participant
    from systems.hardware.fake_rehamove3 import FakeRehaMove3, FakeRehaMove3Params
    from systems.imu.config import ImuConfig
    from systems.shoe import participant_shoes

    person = resolved_participant(scenario)
    station = scenario.station
    noise = station.marker_noise_m if isinstance(station, SimulatedWalker) else \
        SimulatedWalker().marker_noise_m
    spec = WalkerSpec(person, int(scenario.seeds.walker), float(noise))
    fake = FakeRehaMove3(FakeRehaMove3Params())
    shoes = participant_shoes(person.shoe_mesh, person.shoe_markers)
    imu = LabImu(shoes, scenario.imu or ImuConfig(), lsl_name, seed)
    lab = SimLab(shoes, lsl_name, SimLabParams(seed=seed), walker=spec,
                 device=lambda: fake.core.output, stimulator=fake, imu=imu)
    lab.speed_m_s, lab.slope_deg = scenario.speed_m_s, scenario.slope_deg
    return lab, fake
