"""The live IMU path: the resampler (exact on a linear signal at 120 and 128 Hz, NaN in a gap),
LslImuClient against fake inlets (LSL time stamps and the clock offset, jittered arrival),
an in-process pylsl outlet (labels, units), and LiveImuSource's grid (contiguous windows, the
latency bound, a stall put back, NaN for what has not arrived, the age)."""

from __future__ import annotations

import math
import threading
import time
import uuid

import numpy as np
import pylsl
import pytest

from systems.imu.live_source import LATENCY_MARGIN_S, REGRID_S, LiveImuSource
from systems.imu.spec import GRAVITY_M_S2
from systems.mocap.lsl_imu import (
    IMU_CHANNEL_LABELS,
    ImuResampler,
    LslImuClient,
    ResampleStats,
    channel_map,
)

SLOPES = np.linspace(-3.0, 3.0, 12)  # per channel [unit/s]: a signal linear in time
BASE = np.array([0.5, 0.5, 0.5, 4.0, 4.0, 4.0] * 2)  # the feet turning at about 7 rad/s


def _linear(t: np.ndarray) -> np.ndarray:
    return BASE + np.outer(t - 1000.0, SLOPES)


def test_channel_map_reads_labels_in_any_order_and_converts_units() -> None:
    labels = list(reversed(IMU_CHANNEL_LABELS))
    units = ["deg/s" if "gyro" in lab else "g" for lab in labels]
    index, scale = channel_map(labels, units)
    assert index[0] == 11 and index[11] == 0  # left_accel_x is the stream's last channel
    assert scale[0] == pytest.approx(9.80665)  # g -> m/s^2
    assert scale[3] == pytest.approx(math.pi / 180.0)  # deg/s -> rad/s
    with pytest.raises(ValueError, match="no channel labelled 'right_gyro_z'"):
        channel_map(labels[1:], units[1:])
    with pytest.raises(ValueError, match="unit 'furlong/s'"):
        channel_map(labels, ["furlong/s"] * 12)


@pytest.mark.parametrize("rate_in", [120.0, 128.0])
@pytest.mark.parametrize("rate_out", [100.0, 200.0])
def test_resampled_values_are_exact_for_a_linear_signal(rate_in: float, rate_out: float) -> None:
    t_in = 1000.0 + np.arange(300) / rate_in
    resampler = ImuResampler(rate_in)
    for chunk in np.array_split(np.arange(300), 37):  # arrivals in chunks of 8-9
        resampler.add(t_in[chunk], _linear(t_in[chunk]))
    grid = 1000.01 + np.arange(int(2.0 * rate_out)) / rate_out  # inside the stream
    values = resampler.at(grid)
    # linear interpolation reproduces a linear signal to rounding
    np.testing.assert_allclose(values, _linear(grid), rtol=0, atol=1e-9)
    assert resampler.stats.gap == 0 and resampler.stats.not_arrived == 0


def test_a_gap_gives_nan_never_an_invented_sample() -> None:
    rate = 120.0
    t_in = 1000.0 + np.arange(120) / rate
    kept = np.ones(120, dtype=bool)
    kept[60] = False  # one sample lost: its neighbours 16.7 ms apart > 1.5 periods (12.5 ms)
    resampler = ImuResampler(rate)
    resampler.add(t_in[kept], _linear(t_in[kept]))
    grid = np.array([t_in[59] - 0.004, t_in[59] + 0.002, t_in[60], t_in[61] - 0.001,
                     t_in[61] + 0.003, t_in[-1] + 0.004])
    values = resampler.at(grid)
    np.testing.assert_allclose(values[0], _linear(grid[:1])[0], atol=1e-9)
    assert np.isnan(values[1:4]).all()  # between samples 59 and 61: the gap
    np.testing.assert_allclose(values[4], _linear(grid[4:5])[0], atol=1e-9)
    assert np.isnan(values[5]).all()  # after the newest: not arrived yet
    assert resampler.stats.gap == 3 and resampler.stats.not_arrived == 1
    # the sample after it arrives later: counted late, and serves the times after it only
    resampler.add(np.array([t_in[-1] + 1 / rate]), _linear(np.array([t_in[-1] + 1 / rate])))
    assert resampler.stats.late == 1
    # stamps that go backwards are dropped
    resampler.add(np.array([t_in[5]]), _linear(np.array([t_in[5]])))
    assert resampler.stats.out_of_order == 1
    with pytest.raises(ValueError, match="rate 30.0 Hz, allowed 50-400 Hz"):
        ImuResampler(30.0)


class _Info:
    def __init__(self, rate: float) -> None:
        self.rate = rate

    def channel_count(self) -> int:
        return 12

    def nominal_srate(self) -> float:
        return self.rate

    def desc(self):  # no channel labels: the layout's order, SI
        class _Empty:
            def child(self, _name):
                return self

            def empty(self) -> bool:
                return True

        return _Empty()


class _FakeInlet:
    """Samples stamped on the sender's clock, released in bursts (jittered arrival)."""

    def __init__(self, offset_s: float) -> None:
        self.offset_s = offset_s
        self.ready: list[tuple[list[float], float]] = []
        self.lock = threading.Lock()

    def time_correction(self, timeout: float) -> float:
        return self.offset_s

    def pull_sample(self, timeout: float):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            with self.lock:
                if self.ready:
                    return self.ready.pop(0)
            time.sleep(0.001)
        return None, None

    def pull_chunk(self, timeout: float):
        with self.lock:
            rows, self.ready = self.ready, []
        return [r for r, _ in rows], [s for _, s in rows]

    def close_stream(self) -> None:
        pass


def test_client_places_samples_by_their_lsl_stamps_and_the_clock_offset() -> None:
    # LSL's clock runs 50 s ahead of time.monotonic(); the sender's 7 s behind LSL's here
    lsl_ahead, offset = 50.0, 7.0
    last = [0.0]

    def clock() -> float:
        last[0] = time.monotonic()
        return last[0]

    inlet = _FakeInlet(offset)
    client = LslImuClient("fake", inlet=(inlet, _Info(128.0)), clock=clock,
                          lsl_clock=lambda: last[0] + lsl_ahead)
    rng = np.random.default_rng(3)
    with client:
        t0 = time.monotonic() + 0.05
        captured = t0 + np.arange(64) / 128.0  # 0.5 s at 128 Hz
        k = 0
        while k < len(captured):  # bursts of 1-6 samples, 0-30 ms apart
            burst = int(rng.integers(1, 7))
            # released 0-30 ms after the burst's newest sample was captured
            newest = captured[min(k + burst, len(captured)) - 1]
            time.sleep(max(0.0, newest + float(rng.uniform(0.0, 0.03)) - time.monotonic()))
            with inlet.lock:
                for j in range(k, min(k + burst, len(captured))):
                    stamp = captured[j] + lsl_ahead - offset  # the sender's clock
                    inlet.ready.append((_linear(captured[j:j + 1] - t0 + 1000.0)[0].tolist(),
                                        stamp))
            k += burst
        time.sleep(0.1)
        grid = t0 + 0.003 + np.arange(45) / 100.0
        values, arrival, stats = client.resample(grid)
    assert client.rate_hz == 128.0 and stats.samples == 64
    # at the capture times the stamps say, whatever the arrival: exact for a linear signal
    np.testing.assert_allclose(values, _linear(grid - t0 + 1000.0), atol=1e-6)
    assert arrival <= time.monotonic() and stats.gap == 0


_GRID = 3
"""The source's discrete-state group holding each foot's window start (grid index)."""


class _GridClient:
    """A client whose samples (a linear signal at ``rate`` Hz) have arrived up to
    ``now - transport_s`` of a fake clock."""

    def __init__(self, rate: float, now: list[float], transport_s: float = 0.001,
                 still: bool = False, moves_at: float = math.inf) -> None:
        self.still = still
        self.moves_at = moves_at  # a still foot's first moving sample [fake clock s]
        self.rate_hz = rate
        self.now = now
        self.transport_s = transport_s
        self.resampler = ImuResampler(rate)
        self.next_n = int(math.ceil((now[0] - 1.0) * rate))  # streaming for 1 s already
        self.asked: list[np.ndarray] = []
        self.stalled = False

    def resample(self, times: np.ndarray) -> tuple[np.ndarray, float, ResampleStats]:
        while not self.stalled and self.next_n / self.rate_hz <= self.now[0] - self.transport_s:
            t = np.array([self.next_n / self.rate_hz])
            values = _linear(t)
            if self.still and t[0] < self.moves_at:  # at rest: g up, the gyroscopes 0
                values[:, [0, 1, 3, 4, 5, 6, 7, 9, 10, 11]] = 0.0
                values[:, [2, 8]] = GRAVITY_M_S2
            self.resampler.add(t, values)
            self.next_n += 1
        self.asked.append(np.array(times))
        arrival = self.resampler.newest_t + self.transport_s
        return self.resampler.at(times), arrival, self.resampler.stats


@pytest.mark.parametrize(("rate_in", "k"), [(120.0, 1), (128.0, 2), (100.0, 2)])
def test_live_source_windows_tile_the_grid_within_the_latency_bound(rate_in: float,
                                                                    k: int) -> None:
    now = [1000.0]
    client = _GridClient(rate_in, now)
    source = LiveImuSource(client, k, clock=lambda: now[0])
    context = source.CreateDefaultContext()
    latency = 1.0 / rate_in + LATENCY_MARGIN_S
    assert source.latency_s() == pytest.approx(latency)
    rng = np.random.default_rng(1)
    imu, timing = source.GetOutputPort("imu"), source.GetOutputPort("imu_timing")
    for tick in range(300):  # ticks 10 ms apart with +-3 ms of jitter
        now[0] = 1000.0 + 0.01 * tick + float(rng.uniform(-0.003, 0.003))
        context.SetTime(0.01 * tick)
        source.ExecuteForcedEvents(context)
        out = imu.Eval(context).reshape(2, k, 6)
        for leg in (0, 1):  # each foot's window: exact, none missing
            times = client.asked[leg - 2]
            np.testing.assert_allclose(out[leg], _linear(times)[:, 6 * leg:6 * leg + 6],
                                       atol=1e-9)
        lat, missing, late, regrids, moves = timing.Eval(context)
        # the newest point's age: latency_s +- REGRID_S, plus one grid step
        assert latency - REGRID_S - 0.01 / k <= lat <= latency + REGRID_S + 0.01 / k + 1e-9
    # a moving foot's windows are contiguous: nothing skipped or repeated
    steps = np.diff(np.concatenate(client.asked[::2]))
    np.testing.assert_allclose(steps, 0.01 / k, atol=1e-9)
    assert missing == 0 and late == 0 and regrids == 0 and moves == 0


@pytest.mark.parametrize("still", [False, True])
def test_a_late_window_catches_up_only_while_its_foot_is_still(still: bool) -> None:
    now = [1000.0]
    client = _GridClient(100.0, now, still=still)
    source = LiveImuSource(client, 1, clock=lambda: now[0])
    context = source.CreateDefaultContext()
    timing = source.GetOutputPort("imu_timing")
    emitted = []  # the left foot's window, its first grid index (the block's state)
    for tick in range(40):
        # the ticks stall for 60 ms at tick 10 (then keep the late schedule)
        now[0] = 1000.0 + 0.01 * tick + (0.06 if tick >= 10 else 0.0)
        context.SetTime(0.01 * tick)
        source.ExecuteForcedEvents(context)
        emitted.append(context.get_discrete_state(_GRID).value()[0])
        if tick == 10:
            assert timing.Eval(context)[0] > source.latency_s() + 0.05  # behind its time
    steps = np.diff(emitted) * 0.01
    lat = timing.Eval(context)[0]
    if still:  # one still sample skipped per tick until it is within REGRID_S again
        assert lat <= source.latency_s() + REGRID_S + 0.01
        assert 4 <= np.sum(steps > 0.015) <= 6
        assert timing.Eval(context)[4] == 2 * np.sum(steps > 0.015)  # both feet's skips
    else:  # a moving foot's samples stay contiguous: the latency waits for a foot flat
        np.testing.assert_allclose(steps, 0.01, atol=1e-9)
        assert lat > source.latency_s() + 0.05
        assert timing.Eval(context)[4] == 0
    assert timing.Eval(context)[3] == 0  # no jump


def test_a_late_window_never_skips_the_sample_a_foot_starts_moving_in() -> None:
    # the foot is still up to the stall and pushes off in the very sample a catch-up would
    # skip: still in the last window is not enough, the skipped sample must be still too
    # (a push-off sample lost to the strapdown is 0.1-0.3 m/s of velocity)
    now = [1000.0]
    client = _GridClient(100.0, now, still=True)
    source = LiveImuSource(client, 1, clock=lambda: now[0])
    context = source.CreateDefaultContext()
    timing = source.GetOutputPort("imu_timing")
    emitted = []
    for tick in range(40):
        now[0] = 1000.0 + 0.01 * tick + (0.06 if tick >= 10 else 0.0)
        context.SetTime(0.01 * tick)
        source.ExecuteForcedEvents(context)
        if tick == 5:  # the first sample after tick 9's window moves (not yet streamed)
            client.moves_at = client.asked[-2][-1] + 0.05 - 1e-9
            assert client.next_n / 100.0 < client.moves_at
        emitted.append(context.get_discrete_state(_GRID).value()[0])
    # the catch-up asked for the candidate (k + 1 points) and kept it: contiguous windows
    assert len(client.asked[20]) == 2
    np.testing.assert_array_equal(np.diff(emitted), 1.0)
    assert timing.Eval(context)[4] == 0  # nothing skipped or repeated
    assert timing.Eval(context)[0] > source.latency_s() + 0.05  # still behind: it waits


def test_live_source_puts_a_stalled_window_back_and_says_so() -> None:
    now = [1000.0]
    client = _GridClient(100.0, now)
    source = LiveImuSource(client, 1, clock=lambda: now[0])
    context = source.CreateDefaultContext()
    imu, age = source.GetOutputPort("imu"), source.GetOutputPort("imu_age")
    timing = source.GetOutputPort("imu_timing")
    assert np.isnan(imu.Eval(context)).all() and age.Eval(context)[0] == math.inf
    for tick in range(10):
        now[0] = 1000.0 + 0.01 * tick
        context.SetTime(0.01 * tick)
        source.ExecuteForcedEvents(context)
    window = client.asked[-1].copy()
    source.ExecuteForcedEvents(context)  # latched again at the same instant: the same window
    np.testing.assert_array_equal(client.asked[-1], window)
    client.stalled = True  # nothing arrives for 0.2 s: NaN, the age grows (markers' rule)
    for tick in range(10, 30):
        now[0] = 1000.0 + 0.01 * tick
        context.SetTime(0.01 * tick)
        source.ExecuteForcedEvents(context)
    assert np.isnan(imu.Eval(context)).all()
    assert age.Eval(context)[0] == pytest.approx(0.2 + 0.01 - 0.01 * 10 / 10, abs=0.011)
    client.stalled = False
    now[0] += 0.5  # the loop stalled for half a second: the window is put back, not queued
    context.SetTime(0.3)
    source.ExecuteForcedEvents(context)
    lat, missing, _late, regrids, _moves = timing.Eval(context)
    # both feet's windows jumped (more than MAX_BEHIND_S behind)
    assert regrids == 2 and lat == pytest.approx(source.latency_s(), abs=0.011)
    assert missing >= 15 and np.isfinite(imu.Eval(context)).all()
    with pytest.raises(ValueError, match="batch: got 2"):
        LiveImuSource(client, 1, batch=2)


def _outlet(name: str, labels: list[str], units: list[str]):
    info = pylsl.StreamInfo(name, "IMU", 12, 120.0, pylsl.cf_float32, f"test-{name}")
    channels = info.desc().append_child("channels")
    for label, unit in zip(labels, units, strict=True):
        ch = channels.append_child("channel")
        ch.append_child_value("label", label)
        ch.append_child_value("unit", unit)
    return pylsl.StreamOutlet(info)


def test_a_real_lsl_stream_at_120_hz_is_read_by_its_labels_and_stamps() -> None:
    name = "fesdiagram-imu-test-" + uuid.uuid4().hex[:8]
    labels = list(reversed(IMU_CHANNEL_LABELS))
    outlet = _outlet(name, labels, ["deg/s" if "gyro" in lab else "g" for lab in labels])
    with LslImuClient(name, resolve_timeout_s=5.0) as client:
        # the inlet is connected before the first push (samples pushed before it are lost)
        assert outlet.wait_for_consumers(5.0)
        stamp0 = pylsl.local_clock() - 0.5  # measured over the last half second
        for k in range(24):  # stamped 1/120 s apart, pushed at once
            outlet.push_sample([float(k)] * 12, stamp0 + k / 120.0)
        end = time.monotonic() + 5.0
        while client.frames_received < 24:
            assert time.monotonic() < end
            time.sleep(0.005)
        newest = client.newest_capture()
        times = newest - np.array([10.0, 5.0, 0.0]) / 120.0
        values, _, stats = client.resample(times)
    assert client.rate_hz == 120.0 and stats.samples == 24
    # channel 0 (left_accel_x) is the stream's last, in g; the value k at stamp k / 120 s.
    # Samples pulled in different chunks are placed through separate reads of the two clocks,
    # a few us apart: the tolerance is 100 us of placement (the signal rises one unit per
    # 1/120 s), 1 % of a period; placing them by arrival (all pushed at once) would be off
    # by whole periods
    slope = 120.0 * 1e-4  # units per 100 us
    np.testing.assert_allclose(values[:, 0], np.array([13.0, 18.0, 23.0]) * 9.80665,
                               rtol=0, atol=slope * 9.80665)
    np.testing.assert_allclose(values[:, 3], np.array([13.0, 18.0, 23.0]) * math.pi / 180,
                               rtol=0, atol=slope * math.pi / 180)


def test_a_stream_of_the_wrong_width_without_labels_is_refused() -> None:
    name = "fesdiagram-imu-test-" + uuid.uuid4().hex[:8]
    info = pylsl.StreamInfo(name, "IMU", 6, 100.0, pylsl.cf_float32, f"test-{name}")
    outlet = pylsl.StreamOutlet(info)  # noqa: F841 (kept open while resolving)
    with pytest.raises(ValueError, match="6 channels and no channel labels"):
        LslImuClient(name, resolve_timeout_s=5.0).start()
