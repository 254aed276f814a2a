"""The live IMU path: LslImuClient against an in-process pylsl outlet (labels, units, queue,
backlog) and LiveImuSource's latch (every sample in order, NaN for the missing, the age)."""

from __future__ import annotations

import math
import time
import uuid

import numpy as np
import pylsl
import pytest

from systems.imu.live_source import LiveImuSource
from systems.mocap.lsl_imu import IMU_CHANNEL_LABELS, LslImuClient, channel_map


def _name() -> str:
    return "fesdiagram-imu-test-" + uuid.uuid4().hex[:8]


def _outlet(name: str, labels: list[str] | None, units: list[str] | None = None):
    info = pylsl.StreamInfo(name, "IMU", 12, 100.0, pylsl.cf_float32, f"test-{name}")
    if labels is not None:
        channels = info.desc().append_child("channels")
        for i, label in enumerate(labels):
            ch = channels.append_child("channel")
            ch.append_child_value("label", label)
            if units is not None:
                ch.append_child_value("unit", units[i])
    return pylsl.StreamOutlet(info)


def _wait(client: LslImuClient, count: int, timeout_s: float = 10.0) -> None:
    end = time.monotonic() + timeout_s
    while client.frames_received < count:
        assert time.monotonic() < end, f"only {client.frames_received} of {count} samples"
        time.sleep(0.005)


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


def test_every_sample_is_queued_in_order_and_taken_k_at_a_time() -> None:
    name = _name()
    outlet = _outlet(name, list(IMU_CHANNEL_LABELS),
                     ["m/s^2" if "accel" in lab else "rad/s" for lab in IMU_CHANNEL_LABELS])
    with LslImuClient(name, resolve_timeout_s=5.0, max_backlog_s=1.0) as client:
        time.sleep(0.2)  # the inlet is open before the first push
        for k in range(6):
            outlet.push_sample([float(k) + 0.01 * c for c in range(12)])
        _wait(client, 6)
        first, arrival = client.take(2)
        rest, _ = client.take(5)
    # the two oldest, then the four left and one NaN row (a sample not arrived)
    np.testing.assert_allclose(first[:, 0], [0.0, 1.0], atol=1e-6)
    np.testing.assert_allclose(first[1], 1.0 + 0.01 * np.arange(12), atol=1e-5)
    np.testing.assert_allclose(rest[:4, 0], [2.0, 3.0, 4.0, 5.0], atol=1e-6)
    assert np.isnan(rest[4]).all()
    assert arrival <= time.monotonic()


def test_a_backlog_longer_than_its_bound_drops_the_oldest() -> None:
    name = _name()
    outlet = _outlet(name, None)  # no labels: 12 channels in the layout's order, SI
    with LslImuClient(name, resolve_timeout_s=5.0, max_backlog_s=0.03) as client:
        time.sleep(0.2)
        outlet.push_chunk([[float(k)] * 12 for k in range(10)])
        _wait(client, 10)
        samples, _ = client.take(4)
    # 0.03 s at the stream's 100 Hz keeps 3 samples: the newest, 7, 8, 9; 7 dropped
    np.testing.assert_allclose(samples[:3, 0], [7.0, 8.0, 9.0], atol=1e-6)
    assert np.isnan(samples[3]).all() and client.dropped == 7


def test_a_stream_of_the_wrong_width_without_labels_is_refused() -> None:
    name = _name()
    info = pylsl.StreamInfo(name, "IMU", 6, 100.0, pylsl.cf_float32, f"test-{name}")
    outlet = pylsl.StreamOutlet(info)  # noqa: F841 (kept open while resolving)
    with pytest.raises(ValueError, match="6 channels and no channel labels"):
        LslImuClient(name, resolve_timeout_s=5.0).start()


class _FakeClient:
    def __init__(self) -> None:
        self.queue: list[np.ndarray] = []
        self.arrival = float("nan")

    def take(self, k: int) -> tuple[np.ndarray, float]:
        out = np.full((k, 12), np.nan)
        for j in range(min(k, len(self.queue))):
            out[j] = self.queue.pop(0)
        return out, self.arrival


def test_live_source_latches_each_foot_samples_and_the_age() -> None:
    client = _FakeClient()
    now = [100.0]
    source = LiveImuSource(client, 2, clock=lambda: now[0])
    context = source.CreateDefaultContext()
    imu, age = source.GetOutputPort("imu"), source.GetOutputPort("imu_age")
    assert np.isnan(imu.Eval(context)).all() and age.Eval(context)[0] == math.inf
    client.queue = [np.arange(12.0), np.arange(12.0) + 100.0]
    client.arrival = 99.99
    source.ExecuteForcedEvents(context)
    out = imu.Eval(context).reshape(2, 2, 6)  # (leg, sample, value)
    np.testing.assert_array_equal(out[0, 0], np.arange(6.0))  # left foot, oldest sample
    np.testing.assert_array_equal(out[1, 1], np.arange(6.0, 12.0) + 100.0)  # right, newest
    assert age.Eval(context)[0] == pytest.approx(0.01)
    now[0] = 100.2  # nothing arrives: NaN samples, the age grows (the markers' rule)
    source.ExecuteForcedEvents(context)
    assert np.isnan(imu.Eval(context)).all()
    assert age.Eval(context)[0] == pytest.approx(0.21)
    with pytest.raises(ValueError, match="batch: got 2"):
        LiveImuSource(client, 1, batch=2)
