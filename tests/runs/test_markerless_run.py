"""A live run on the foot IMUs alone (``fesdiagram run --imu lsl:NAME`` without markers): the
``!NoMarkers`` station, steps on the IMU stream's clock, the gait phase and the clearance from the
IMUs, the TA trapezoid stimulating in the IMU's swings through the fake RehaMove3, and a lost
IMU stream stopping the stimulation (the supervisor's stale-stream fault)."""

from __future__ import annotations

import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from fesdiagram.builders.imu import mounts, station_shoes
from fesdiagram.builders.marker_sources import make_marker_client
from fesdiagram.builders.stations.hardware import make_backend
from fesdiagram.errors import UserInputError
from fesdiagram.lab.recording import MARKERLESS_NOTE, _without_markers
from fesdiagram.logs import load
from fesdiagram.runs.realtime import hardware_station, run_realtime
from fesdiagram.scenario.loading import load_scenario
from fesdiagram.scenario.schema import NoMarkers
from systems.channels import CHANNELS
from systems.gait_codes import Fault, Phase
from systems.hardware.fake_rehamove3 import FakeRehaMove3, FakeRehaMove3Params
from systems.imu.analytic_walk import AnalyticWalk, AnalyticWalkParams
from systems.imu.config import LslImu
from systems.imu.kinematics import standing_prelude
from systems.imu.sensor import simulate_imu
from systems.markers import LEGS
from systems.mocap.lsl_imu import ImuResampler, ResampleStats
from systems.mocap.marker_client import BackgroundMarkerClient

STANDING_S = 3.0  # the runner records a 2 s static pose first


class FakeImuStream(BackgroundMarkerClient):
    """An IMU stream in real time: ``samples`` (S, 12) at 100 Hz from ``start()``, each stamped
    with its arrival and read like ``LslImuClient`` (``resample`` by capture time, the same
    ``ImuResampler``); it goes silent after ``stop_after_s`` (None: never)."""

    def __init__(self, samples: np.ndarray, stop_after_s: float | None = None) -> None:
        super().__init__()
        self.rate_hz = 100.0
        self._samples = samples
        self._resampler = ImuResampler(self.rate_hz)
        self._stop_after = stop_after_s
        self._newest_arrival = float("nan")

    def _run(self, stop_event: threading.Event) -> None:
        start = time.monotonic()
        for j, sample in enumerate(self._samples):
            due = start + j / self.rate_hz
            if self._stop_after is not None and due - start > self._stop_after:
                return
            while not stop_event.is_set() and time.monotonic() < due:
                stop_event.wait(max(0.0, min(0.002, due - time.monotonic())))
            if stop_event.is_set():
                return
            now = time.monotonic()
            with self._arrived:
                self._resampler.add(np.array([now]), sample[None])
                self._newest_arrival = now
                self._newest = (sample, now)
                self._frames += 1
                self._arrived.notify_all()
            self._have_frame.set()

    def resample(self, times: np.ndarray) -> tuple[np.ndarray, float, ResampleStats]:
        """``LslImuClient.resample``: the values at ``times`` [monotonic s], the newest
        arrival, the counts."""
        with self._lock:
            values = self._resampler.at(times)
            return values, self._newest_arrival, ResampleStats(**self._resampler.stats.__dict__)

    def newest_capture(self) -> float:
        """The newest sample's capture time [monotonic s] (NaN before the first)."""
        with self._lock:
            return self._resampler.newest_t


def _stream(scenario: Any, seconds: float) -> np.ndarray:
    """Both feet on the scenario's treadmill: standing, then the analytic walk (the right
    foot half a stride after the left), read by the scenario's sensors on its mounts."""
    config = scenario.imu
    rows = []
    for i, (leg, mount, seed) in enumerate(zip(
            LEGS, mounts(config, station_shoes(scenario)), config.foot_seeds(), strict=True)):
        walk = AnalyticWalk(AnalyticWalkParams(speed_m_s=scenario.speed_m_s, treadmill=True,
                                               lateral_m=0.1 if leg == "left" else -0.1),
                            strides=int(seconds) + 2, seed=i)
        t = np.arange(int(seconds * 100)) * 0.01 + 0.55 * i
        still = standing_prelude(scenario.slope_deg, 100.0, STANDING_S)
        still = still[np.isfinite(still[:, 0])]
        rows.append(simulate_imu(np.vstack([still, walk.trajectory(t).port_rows()]),
                                 config.spec(), mount, seed))
    return np.hstack(rows)


def _markerless_run(tmp_path: Path, seconds: float, stop_after_s: float | None
                    ) -> tuple[Any, Any]:
    scenario = load_scenario(imu=LslImu(name="Feet"))
    scenario.delivery_probability = 1.0  # every cycle stimulated
    notes: list[str] = []
    _without_markers(scenario, notes.append)
    assert notes == [MARKERLESS_NOTE]
    with FakeRehaMove3(FakeRehaMove3Params()) as fake:
        station = hardware_station(scenario, port=fake.device_path, imu=True)
        assert isinstance(station.markers, NoMarkers)
        imu = FakeImuStream(_stream(scenario, seconds + STANDING_S + 5.0), stop_after_s)
        result = run_realtime(
            scenario, tmp_path / "run.npz", station=station,
            client=make_marker_client(station.markers, imu),
            backend=make_backend(scenario, station), duration_s=seconds, status=None,
            imu_client=imu, verify_sides=False, handle_signals=False, realtime_priority=False,
            static={"run/markerless": MARKERLESS_NOTE},
        )
    return result, load(result.log_path)


def test_a_run_on_the_imus_alone_stimulates_in_their_swings(tmp_path: Path) -> None:
    result, log = _markerless_run(tmp_path, 7.0, None)
    assert result.end_reason == "completed", result.end_reason
    phase, ta = log["left/phase"], log["ta_left/pulse_width_us"]
    # the gait phase is the IMU's: it locked on and swung; the TA trapezoid ran in its swings
    assert log["left/cycle_index"].max() >= 3 and log["right/cycle_index"].max() >= 3
    swing = phase == Phase.SWING
    assert ta.max() > 0.0
    assert np.all(ta[~(swing | np.roll(swing, 1) | np.roll(swing, 2))] == 0.0)
    # no markers: the marker clearance never valid, the controllers' clearance the IMU's
    assert not np.any(log["left/marker_clearance_valid"])
    assert np.mean(log["right/imu_clearance_valid"][300:]) > 0.5
    assert log.fault[-1] & ~Fault.OPERATOR_STOP == 0  # no fault but the end's operator stop
    assert "no markers" in str(log["run/markerless"])


def test_a_lost_imu_stream_stops_the_stimulation(tmp_path: Path) -> None:
    # the stream goes silent 6.5 s after it starts (the run starts about 2.5 s in): the steps
    # go on by the clock, the stream's age grows and the supervisor stops every channel
    result, log = _markerless_run(tmp_path, 8.0, STANDING_S + 3.5)
    stale = np.flatnonzero(log.fault & Fault.MARKERS_STALE)
    assert len(stale), result.end_reason
    assert log["ta_left/pulse_width_us"][: stale[0]].max() > 0.0  # it stimulated before
    for ch in CHANNELS:  # and nothing from the step after the fault on
        assert np.all(log[f"{ch}/pulse_width_us"][stale[0] + 1 :] == 0.0), ch


def test_without_markers_and_without_an_imu_it_refuses() -> None:
    scenario = load_scenario()
    with pytest.raises(UserInputError, match="a run without markers needs the foot IMUs"):
        _without_markers(scenario, print)
    with pytest.raises(UserInputError, match="--markers: missing"):
        hardware_station(scenario, port="/dev/null")
    with pytest.raises(UserInputError, match="!NoMarkers runs on the foot IMUs alone"):
        make_marker_client(NoMarkers())
