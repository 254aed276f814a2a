"""ViconMarkerClient against a fake pyvicon-datastream client object."""

from __future__ import annotations

import enum
import importlib.util

import numpy as np
import pytest

from systems.markers import marker_slice
from systems.mocap.vicon_client import ViconMarkerClient


class Result(enum.Enum):  # the names pyvicon_datastream.Result uses
    Success = 2
    ClientConnectionFailed = 6
    NoFrame = 10


class FakeVicon:
    """pyvicon_datastream.PyVicon look-alike: one subject, frames given as dicts (mm)."""

    def __init__(self, frames: list[dict[str, object]], subject: str = "P01", connect_ok=True):
        self.frames = frames
        self.subject = subject
        self.names = list(frames[0])
        self.index = -1
        self.connect_ok = connect_ok
        self.calls: list[str] = []

    def connect(self, host: str):
        self.calls.append(f"connect {host}")
        return Result.Success if self.connect_ok else Result.ClientConnectionFailed

    def enable_marker_data(self):
        self.calls.append("enable_marker_data")
        return Result.Success

    def get_frame(self):
        if self.index + 1 < len(self.frames):
            self.index += 1
            return Result.Success
        return Result.NoFrame

    def get_frame_number(self) -> int:
        return 1000 + self.index

    def get_subject_count(self) -> int:
        return 1

    def get_subject_name(self, i: int) -> str:
        return self.subject

    def get_marker_count(self, subject: str) -> int:
        return len(self.names)

    def get_marker_name(self, subject: str, i: int) -> str:
        return self.names[i]

    def get_marker_global_translation(self, subject: str, marker: str):
        return self.frames[self.index][marker]

    def disconnect(self):
        self.calls.append("disconnect")
        return Result.Success


def _frame(dx: float) -> dict[str, object]:
    return {
        "LASI": np.array([100.0 + dx, 120.0, 900.0]),
        "RASI": np.array([100.0 + dx, -120.0, 900.0]),
        "LTOE": np.array([300.0 + dx, 90.0, 40.0]),
        "RTOE": None,  # occluded (the wrapper returns None)
        "LHEE": np.array([0.0, 0.0, 0.0]),  # occluded (the SDK's zeros)
        "RHEE": ((10.0 + dx, -90.0, 50.0), False),  # official-SDK style (xyz, occluded)
        "SACR": np.array([-50.0, 0.0, 950.0]),  # not a layout marker
    }


def test_frames_map_mm_to_layout_metres_with_occlusions() -> None:
    fake = FakeVicon([_frame(0.0), _frame(10.0), _frame(20.0)])
    client = ViconMarkerClient("10.0.0.1:801", client=fake)
    with client:
        assert client.wait_for_frame(5.0)
        for _ in range(2000):  # the fake has 3 frames; wait until the last was read
            if client.last_frame_number == 1002:
                break
            client._stop.wait(0.001)
        markers, _ = client.latest()
    assert fake.calls[:2] == ["connect 10.0.0.1:801", "enable_marker_data"]
    assert fake.calls[-1] == "disconnect"
    assert client.subject == "P01"
    # frame 0 was consumed while connecting (it names the markers); frames 1, 2 are streamed
    assert client.frames_received == 2
    assert np.allclose(markers[marker_slice("LASI")], [0.12, 0.12, 0.9])  # mm -> m
    assert np.allclose(markers[marker_slice("LPP2")], [0.32, 0.09, 0.04])  # LTOE stands in
    assert np.allclose(markers[marker_slice("RHEEL")], [0.03, -0.09, 0.05])
    assert np.isnan(markers[marker_slice("RPP2")]).all()  # None: occluded
    assert np.isnan(markers[marker_slice("LHEEL")]).all()  # (0, 0, 0): occluded
    assert np.isnan(markers[marker_slice("LMTP1")]).all()  # not in the marker set


def test_lab_axes_are_rotated_into_the_layout() -> None:
    fake = FakeVicon([_frame(0.0), _frame(0.0)])
    client = ViconMarkerClient("host", client=fake, progression="-X")
    with client:
        assert client.wait_for_frame(5.0)
        markers, _ = client.latest()
    # walking towards lab -X: half turn about Z
    assert np.allclose(markers[marker_slice("LASI")], [-0.1, -0.12, 0.9])


def test_connection_and_subject_errors() -> None:
    with pytest.raises(ConnectionError, match="connect"):
        ViconMarkerClient("host", client=FakeVicon([_frame(0)], connect_ok=False)).start()
    with pytest.raises(ValueError, match="subject"):
        ViconMarkerClient("host", client=FakeVicon([_frame(0)]), subject="P02").start()


@pytest.mark.skipif(
    importlib.util.find_spec("pyvicon_datastream") is not None,
    reason="pyvicon-datastream installed",
)
def test_missing_optional_extra_names_it() -> None:
    with pytest.raises(ImportError, match=r"fesdiagram\[vicon\]"):
        ViconMarkerClient("host").start()


def test_sides_are_verified_before_walking() -> None:
    with ViconMarkerClient("host", client=FakeVicon([_frame(0.0), _frame(0.0)])) as client:
        # LASI at y = +120 mm, RASI at -120 mm: 0.24 m apart, left is left
        assert client.verify_sides(5.0) == pytest.approx(0.24)
    # a wrong progression option (-X for a lab walking +X) turns the frame by half a turn:
    # LASI lands on the right and the check refuses it
    with ViconMarkerClient("host", client=FakeVicon([_frame(0.0)] * 2), progression="-X") as c:
        with pytest.raises(ValueError, match="RIGHT of RASI"):
            c.verify_sides(5.0)
