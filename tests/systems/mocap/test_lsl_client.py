"""LslMarkerClient against an in-process pylsl StreamOutlet."""

from __future__ import annotations

import time
import uuid

import numpy as np
import pylsl
import pytest

from systems.markers import FIRST_LAYOUT_LABELS, MARKER_PORT_SIZE, marker_slice
from systems.mocap.lsl_client import LslMarkerClient, layout_channel_labels, parse_channel_labels


def _outlet(name: str, labels: list[str] | None, n: int, unit: str = "", qualisys: bool = False):
    info = pylsl.StreamInfo(name, "Mocap", n, 100.0, pylsl.cf_float32, f"test-{name}")
    if labels is not None:
        channels = info.desc().append_child("channels")
        for label in labels:
            ch = channels.append_child("channel")
            if qualisys:  # as the Qualisys LSL app writes them
                ch.append_child_value("label", label)
                ch.append_child_value("marker", label[:-2])
                ch.append_child_value("type", "Position" + label[-1])
            else:
                ch.append_child_value("label", label)
            if unit:
                ch.append_child_value("unit", unit)
    return pylsl.StreamOutlet(info)


def _feed_until(client: LslMarkerClient, outlet, sample: np.ndarray, timeout_s: float = 10.0):
    """Push ``sample`` until the client's newest frame came from it (bounded wait)."""
    end = time.monotonic() + timeout_s
    before = client.frames_received
    while time.monotonic() < end:
        outlet.push_sample(sample.astype(np.float32).tolist())
        time.sleep(0.01)
        if client.frames_received > before:
            # the newest frame is the last sample pushed; push nothing more and read it
            time.sleep(0.05)
            return client.latest()
    raise AssertionError("no LSL sample arrived")


def _name() -> str:
    return "fesdiagram-test-" + uuid.uuid4().hex[:8]


def test_layout_stream_without_desc_is_taken_as_the_layout_in_metres() -> None:
    name = _name()
    outlet = _outlet(name, None, MARKER_PORT_SIZE)
    sample = np.linspace(-1.0, 1.0, MARKER_PORT_SIZE)
    with LslMarkerClient(name, resolve_timeout_s=5.0) as client:
        frame, arrival = _feed_until(client, outlet, sample)
    assert np.allclose(frame, sample, atol=1e-6)  # float32 channels
    assert arrival <= time.monotonic()
    assert not client.running


def test_a_stream_of_the_layout_before_the_ankle_markers_is_still_read() -> None:
    # 30 channels without a description: the ten markers of the first layout, in metres; the
    # ankle markers it does not carry are NaN (missing, as for any marker set without them)
    name = _name()
    n = 3 * len(FIRST_LAYOUT_LABELS)
    outlet = _outlet(name, None, n)
    sample = np.linspace(-1.0, 1.0, n)
    with LslMarkerClient(name, resolve_timeout_s=5.0) as client:
        frame, _ = _feed_until(client, outlet, sample)
    assert np.allclose(frame[:n], sample, atol=1e-6)
    for label in ("LANK", "RANK"):
        assert np.isnan(frame[marker_slice(label)]).all()


def test_qualisys_style_desc_in_millimetres_maps_labels() -> None:
    name = _name()
    markers = ["L_FM1", "L_FM5", "L_FCC", "L_IAS", "R_IAS", "CV7"]
    labels = [f"{m}_{a}" for m in markers for a in "XYZ"]
    outlet = _outlet(name, labels, len(labels), unit="millimeters", qualisys=True)
    xyz = {
        "L_FM1": (200.0, 120.0, 60.0),
        "L_FM5": (175.0, 190.0, 55.0),
        "L_FCC": (0.0 + 1.0, 150.0, 45.0),
        "L_IAS": (50.0, 120.0, 900.0),
        "R_IAS": (50.0, -120.0, 900.0),
        "CV7": (0.0, 0.0, 1400.0),
    }
    sample = np.array([v for m in markers for v in xyz[m]])
    with LslMarkerClient(name) as client:
        frame, _ = _feed_until(client, outlet, sample)
        label_map = client.mapper.label_map
    assert np.allclose(frame[marker_slice("LMTP1")], [0.2, 0.12, 0.06], atol=1e-6)  # mm -> m
    assert np.allclose(frame[marker_slice("RASI")], [0.05, -0.12, 0.9], atol=1e-6)
    assert np.isnan(frame[marker_slice("RMTP1")]).all()  # not streamed
    # PP2 placed from MTP1/MTP5/HEEL, and the choice is recorded
    assert np.isfinite(frame[marker_slice("LPP2")]).all()
    assert label_map["LPP2"]["kind"] == "derived"
    assert label_map["LPP2"]["raw"] == "(L_FM1, L_FM5, L_FCC)"


def test_explicit_channel_labels_override_the_stream() -> None:
    name = _name()
    outlet = _outlet(name, None, 6)
    with LslMarkerClient(
        name, channel_labels=["LASI_X", "LASI_Y", "LASI_Z", "RASI_X", "RASI_Y", "RASI_Z"]
    ) as client:
        frame, _ = _feed_until(client, outlet, np.array([1.0, 0.1, 0.9, 1.0, -0.1, 0.9]))
    assert np.allclose(frame[marker_slice("RASI")], [1.0, -0.1, 0.9], atol=1e-6)


def test_missing_stream_times_out() -> None:
    with pytest.raises(TimeoutError, match="not found"):
        LslMarkerClient(_name(), resolve_timeout_s=0.3).start()


def test_channel_label_parsing() -> None:
    names, table = parse_channel_labels(layout_channel_labels())
    assert names[0] == "LMTP1" and names[-1] == "RANK"
    assert table[9].tolist() == [27, 28, 29]  # RASI is the 10th marker
    assert table[11].tolist() == [33, 34, 35]  # RANK the 12th
    names, table = parse_channel_labels(["A22:LTOE.z", "A22:LTOE.x", "A22:LTOE.y"])
    assert names == ["A22:LTOE"] and table[0].tolist() == [1, 2, 0]
    with pytest.raises(ValueError, match="without all of X, Y, Z"):
        parse_channel_labels(["LASI_X", "LASI_Y"])


def test_a_100_hz_stream_is_published_at_100_hz() -> None:
    """Every sample of a 100 Hz stream becomes a frame (the control loop's rate). A
    ``pull_chunk`` with a timeout waits out the whole timeout, which once capped the client at
    1 / poll_timeout_s = 50 frames/s; the pre-flight rate check found it."""
    import threading

    name = _name()
    outlet = _outlet(name, None, 30)
    stop = threading.Event()

    def push() -> None:
        k, start = 0, time.monotonic()
        while not stop.is_set():
            outlet.push_sample([float(k)] * 30)
            k += 1
            stop.wait(max(0.0, start + k * 0.01 - time.monotonic()))

    pusher = threading.Thread(target=push, daemon=True)
    pusher.start()
    try:
        with LslMarkerClient(name) as client:
            assert client.wait_for_frame(5.0)
            before = client.frames_received
            time.sleep(1.0)
            published = client.frames_received - before
    finally:
        stop.set()
        pusher.join(2.0)
    # about 100 in 1 s; >= 85 leaves room for a loaded machine, and is far above the 50 of
    # the old client
    assert published >= 85, published
