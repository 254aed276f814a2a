"""The foot-worn IMU in the diagrams: the stations' sensors and the controller's estimators.

A scenario with an ``imu`` section (``systems/imu/config.py``) gets, in its station, an ``imu``
output (N x 2 feet x K x 6, ``docs/ports.md``):

- ``!SimulatedWalker``: ``foot_kinematics`` (:class:`~systems.plant.foot_kinematics.
  FootKinematics`, the walker's shoes in motion) into ``imu`` (:class:`~systems.imu.sensor.
  ImuSensor`, batch 2 N: both feet of every walker), each sensor started by a static
  prelude (the session's standing pose, :func:`~systems.imu.kinematics.standing_prelude`);
- ``!C3dReplay``: the IMU synthesised from the recording's shoe markers
  (:func:`replay_imu`) played by :class:`~systems.imu.recording_source.RecordingImuSource`,
  its prelude the shoe at rest in the recording's flattest still frame;
- ``!LiveMarkers``: the live stream (``fesdiagram/builders/stations/hardware.py``).

and, in its controller, one :class:`~systems.imu.clearance_estimator.ImuClearanceEstimator`
per leg (batch N) on that leg's half of ``imu``, started from the same prelude the station's
sensor read (:func:`estimator_prelude`: the same numbers, computed once more offline).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from fesdiagram.scenario.schema import C3dReplay, LiveMarkers, Scenario, SimulatedWalker
from systems.imu.config import ImuConfig
from systems.imu.kinematics import IMU_SIZE, standing_prelude
from systems.imu.spec import SensorMount
from systems.markers import LEGS

STILL_SPEED_M_S = 0.05
"""A recording's frame counts as still when its shoe moves slower than this [m/s]."""


def imu_config(scenario: Scenario) -> ImuConfig:
    """The scenario's ``imu`` section (``ValueError`` when it has none)."""
    if scenario.imu is None:
        raise ValueError(f"scenario {scenario.name!r} has no imu section")
    return scenario.imu


def station_shoes(scenario: Scenario) -> dict[str, Any]:
    """The shoes the IMUs sit on (the participant's, the walker's): where the sensors are and
    what they measure; the estimators' shoe model may be a session's."""
    from fesdiagram.scenario.schema import resolved_participant
    from systems.shoe import participant_shoes

    person = resolved_participant(scenario)
    return participant_shoes(person.shoe_mesh, person.shoe_markers)


def sensor_shoes(scenario: Scenario, geometry: Any = None) -> dict[str, Any]:
    """The shoes a replay's synthetic IMUs sit on: a session's (``geometry``: fitted to the
    recording's markers, so the rigid fit of the shoe markers holds), else the
    participant's."""
    return dict(geometry.shoes) if geometry is not None else station_shoes(scenario)


def mounts(config: ImuConfig, shoes: dict[str, Any]) -> list[SensorMount]:
    """The sensor's mount on each shoe (left, right)."""
    return [config.sensor_mount(shoes[leg]) for leg in LEGS]


# --------------------------------------------------------------------------------------------
# The simulated walker
# --------------------------------------------------------------------------------------------


def walker_prelude_rows(scenario: Scenario) -> np.ndarray:
    """The static prelude (S, 18) of the simulated session: the shoes flat on the belt."""
    return standing_prelude(scenario.slope_deg, imu_config(scenario).rate_hz)


def add_walker_imu(builder: Any, walker: Any, scenarios: list[Scenario],
                   shoes: list[dict[str, Any]]) -> Any:
    """``foot_kinematics`` and the sensors of ``walker`` (a walker Diagram of
    ``len(scenarios)`` instances in ``builder``); ``shoes``: each instance's (its
    participant's). Returns the sensors' ``imu`` port (N x 2 x 1 x 6)."""
    from systems.imu.sensor import ImuSensor
    from systems.plant.foot_kinematics import FootKinematics

    n = len(scenarios)
    plant = walker.GetSubsystemByName("walker_plant")
    cores = list(getattr(plant, "cores", (plant.core,)))
    feet = builder.AddNamedSystem("foot_kinematics", FootKinematics(
        cores, [(s["left"], s["right"]) for s in shoes], batch=n))
    builder.Connect(walker.GetOutputPort("walker_state"), feet.GetInputPort("walker_state"))
    configs = [imu_config(s) for s in scenarios]
    sensor = builder.AddNamedSystem("imu", ImuSensor(
        [c.spec() for c in configs for _ in LEGS],
        [m for c, sh in zip(configs, shoes, strict=True) for m in mounts(c, sh)],
        seed=[seed for c in configs for seed in c.foot_seeds()], batch=2 * n,
        prelude=np.array([walker_prelude_rows(s) for s in scenarios for _ in LEGS]),
        name="imu"))
    builder.Connect(feet.GetOutputPort("foot_kinematics"), sensor.GetInputPort("shoe_kinematics"))
    return sensor.GetOutputPort("imu")


# --------------------------------------------------------------------------------------------
# A replay
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ReplayImu:
    """The synthetic IMU of a recording: ``samples`` (T, 2 K 6) per tick of the resampled
    recording, both feet (left, right); ``prelude`` (2, S, 6) what each sensor read at rest
    before it; ``still_frame`` per leg, the frame whose pose the prelude holds (-1: none)."""

    samples: np.ndarray
    prelude: np.ndarray
    still_frame: tuple[int, int]


def _still_flat_frame(rot: np.ndarray, pos: np.ndarray, period_s: float) -> int:
    """The frame where the shoe is flattest among those where it is still (slower than
    :data:`STILL_SPEED_M_S`); -1 when no frame is."""
    speed = np.full(len(pos), np.inf)
    speed[1:-1] = np.linalg.norm(pos[2:] - pos[:-2], axis=1) / (2.0 * period_s)
    tilt = np.arccos(np.clip(rot[:, 2, 2], -1.0, 1.0))
    ok = np.isfinite(speed) & np.isfinite(tilt) & (speed < STILL_SPEED_M_S)
    if not ok.any():
        return -1
    return int(np.flatnonzero(ok)[np.argmin(tilt[ok])])


def replay_imu(scenario: Scenario, recording: Any, shoes: dict[str, Any],
               period_s: float = 0.01) -> ReplayImu:
    """The IMU of ``recording`` (a resampled :class:`MarkerRecording`, one frame per tick)
    for both shoes: the rigid fit and the differentiating filter of ``imu_from_markers``,
    then the sensor model over the prelude (the shoe at rest in its still flat frame, then
    the unseen step into walking) and the recording, one sensor run per foot."""
    config = imu_config(scenario)
    left, right = shoes["left"], shoes["right"]
    key = (id(recording), repr(config), left.source, left.leg, right.source, right.leg,
           period_s)
    if key not in _REPLAY_CACHE:
        if len(_REPLAY_CACHE) >= 4:
            _REPLAY_CACHE.pop(next(iter(_REPLAY_CACHE)))
        # the recording is kept with the result, so its id is not reused meanwhile
        _REPLAY_CACHE[key] = (recording, _replay_imu(config, recording, left, right, period_s))
    return _REPLAY_CACHE[key][1]


_REPLAY_CACHE: dict[tuple, tuple[Any, ReplayImu]] = {}
"""The last few recordings' synthetic IMU: the station and the controller of a replay share
one synthesis (the recording is read once, ``fesdiagram/builders/stations/replay.py``)."""


def _replay_imu(config: ImuConfig, recording: Any, left: Any, right: Any,
                period_s: float) -> ReplayImu:
    from systems.imu.from_markers import imu_from_markers, shoe_poses
    from systems.imu.sensor import simulate_imu

    spec = config.spec()
    k = spec.samples_per_tick(period_s)
    ticks = len(recording.t)
    samples = np.full((ticks, 2, k, IMU_SIZE), np.nan)
    preludes, frames = [], []
    for i, (leg, shoe, seed) in enumerate(zip(LEGS, (left, right), config.foot_seeds(),
                                              strict=True)):
        mount = config.sensor_mount(shoe)
        rot, pos, _ = shoe_poses(recording.markers, shoe, leg)
        frame = _still_flat_frame(rot, pos, period_s)
        synth = imu_from_markers(recording.t, recording.markers, shoe, leg, mount, spec, seed)
        static = standing_prelude(0.0, spec.rate_hz)
        if frame >= 0:
            still = np.isfinite(static[:, 0])
            static[still, :9] = rot[frame].ravel()
        rows = np.vstack([static, synth.trajectory.port_rows()])
        imu = simulate_imu(rows, spec, mount, seed)
        preludes.append(imu[:len(static)])
        per_tick = imu[len(static):].reshape(len(synth.tick_t), k, IMU_SIZE)
        index = np.round(synth.tick_t / period_s).astype(int)
        inside = (index >= 0) & (index < ticks)
        samples[index[inside], i] = per_tick[inside]
        frames.append(frame)
    return ReplayImu(samples.reshape(ticks, -1), np.array(preludes),
                     (frames[0], frames[1]))


# --------------------------------------------------------------------------------------------
# The controller's estimators
# --------------------------------------------------------------------------------------------


NO_PRELUDE = "none"
"""``imu_prelude`` of a live session's controller (``build_controller``): its IMUs read nothing
known before t = 0, whatever station the scenario file names (a live run of a scenario written
for the simulated walker must not start its estimators from that walker's prelude)."""


def estimator_prelude(scenario: Scenario, station: Any, shoes: dict[str, Any],
                      recording: Any = None) -> np.ndarray | None:
    """What each foot's sensor read before t = 0 (2, S, 6), which its estimator starts from:
    the simulated walker's and a replay's are known (the same numbers as the station's);
    a live session's is not (None: the first stance initialises the filter)."""
    from systems.imu.sensor import simulate_imu

    config = imu_config(scenario)
    if isinstance(station, SimulatedWalker):
        rows = walker_prelude_rows(scenario)
        return np.array([simulate_imu(rows, config.spec(), m, seed) for m, seed in
                         zip(mounts(config, shoes), config.foot_seeds(), strict=True)])
    if isinstance(station, C3dReplay):
        return replay_imu(scenario, recording, shoes).prelude
    if isinstance(station, LiveMarkers):
        return None
    raise ValueError(f"station: got !{type(station).__name__}, no IMU for it")


def add_imu_estimators(builder: Any, scenarios: Sequence[Scenario], plans: Sequence[Any],
                       geometries: Sequence[Any], preludes: Sequence[np.ndarray | None]
                       ) -> tuple[Any, dict[str, dict[str, Any]]]:
    """One :class:`ImuClearanceEstimator` per leg (``imu_clearance_<leg>``, batch N) on that
    leg's half of the controller's ``imu`` input (split in C++: ``imu_split``); each
    instance's shoe model and floor (``geometries``), its sensor's mount (the geometry's
    calibrated ``imu_mounts``, else the scenario's on the station's shoe), spec, the ground's
    velocity and the prelude its sensor read (``preludes``: (2, S, 6) each, or None: a live
    session's, started at the first stance or from its static pose by the runner). Returns
    the ``imu`` input to export and, per leg, its ports by signal name
    (``fesdiagram.logs.keys.IMU_SIGNALS``: estimate, validity, status) and, with
    ``gait_phase_source: imu``, the gait events' (:func:`add_imu_gait_events`: ``imu_<port>``
    for each of :data:`systems.imu.gait_events.OUTPUTS`)."""
    from systems.batch import add_split, shared
    from systems.imu.clearance_estimator import ImuClearanceEstimator

    n = len(scenarios)
    imu_plans = [p.imu for p in plans]
    estimator = shared("imu estimator settings", [p.estimator for p in imu_plans])
    specs = [p.config.spec() for p in imu_plans]
    k = shared("imu rate", [s.samples_per_tick(estimator.period_s) for s in specs])
    imu_in, halves = add_split(builder, "imu_split", [k * IMU_SIZE] * len(LEGS), n)
    known = all(p is not None for p in preludes)
    legs: dict[str, dict[str, Any]] = {}
    for i, leg in enumerate(LEGS):
        # the mount the session calibrated (a live session's imu_mount), else the scenario's
        # on the station's shoe
        station = [g.imu_mounts[leg] if getattr(g, "imu_mounts", None) else
                   mounts(p.config, sensor_shoes(s, g) if p.replay else station_shoes(s))[i]
                   for p, s, g in zip(imu_plans, scenarios, geometries, strict=True)]
        system = builder.AddNamedSystem(f"imu_clearance_{leg}", ImuClearanceEstimator(
            [g.shoes[leg] for g in geometries], [g.floor for g in geometries], leg, station,
            specs, estimator, batch=n,
            ground_velocity_m_s=[p.ground_velocity_m_s for p in imu_plans],
            prelude_imu=np.array([p[i] for p in preludes]) if known else None,
            name=f"imu_clearance_{leg}"))
        builder.Connect(halves[i], system.GetInputPort("imu"))
        estimate, (c, valid) = add_split(builder, f"imu_clearance_split_{leg}", [1, 1], n)
        builder.Connect(system.GetOutputPort("estimate"), estimate)
        status, parts = add_split(builder, f"imu_status_split_{leg}", [1, 1, 1, 1], n)
        builder.Connect(system.GetOutputPort("status"), status)
        stance, sd, unaided, flags = parts
        legs[leg] = {"imu_clearance": c, "imu_clearance_valid": valid, "imu_stance": stance,
                     "imu_clearance_sd_m": sd, "imu_unaided_s": unaided, "imu_flags": flags}
        if shared("gait_phase_source", [p.gait_phase for p in imu_plans]):
            legs[leg].update(add_imu_gait_events(builder, leg, halves[i], station, specs,
                                                 estimator))
    return imu_in, legs


def add_imu_gait_events(builder: Any, leg: str, imu: Any, station_mounts: Sequence[SensorMount],
                        specs: Sequence[Any], estimator: Any) -> dict[str, Any]:
    """The leg's :class:`~systems.imu.gait_events.ImuGaitEvents` (``imu_gait_events_<leg>``,
    batch N) on its half of the ``imu`` input (``imu``), each instance on its sensor's mount
    and rate, in the estimator's stage; returns its ports as ``imu_<port>``."""
    from systems.imu.gait_events import OUTPUTS, ImuGaitEventParams, ImuGaitEvents

    params = [ImuGaitEventParams(rate_hz=s.rate_hz, period_s=estimator.period_s,
                                 offset_s=estimator.offset_s) for s in specs]
    name = f"imu_gait_events_{leg}"
    system = builder.AddNamedSystem(name, ImuGaitEvents(
        leg, list(station_mounts), params, batch=len(specs), name=name))
    builder.Connect(imu, system.GetInputPort("imu"))
    return {port if port.startswith("imu_") else f"imu_{port}": system.GetOutputPort(port)
            for port in OUTPUTS}
