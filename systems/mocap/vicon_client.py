"""ViconMarkerClient: labelled markers from Vicon DataStream (Nexus, Tracker), pyvicon-datastream.

Optional extra: ``pip install fesdiagram[vicon]`` (package ``pyvicon-datastream``, imported only
when a client is created without an injected one). API used (pyvicon_datastream
``PyVicon``/``PyViconDatastream``): ``connect(host)``, ``enable_marker_data()``,
``set_stream_mode(StreamMode.ServerPush)``, ``get_frame()`` (``Result.Success`` when a frame is
ready), ``get_subject_count()``, ``get_subject_name(i)``, ``get_marker_count(subject)``,
``get_marker_name(subject, i)``, ``get_marker_global_translation(subject, marker)`` (mm;
None or (0, 0, 0) when occluded; an ``((x, y, z), occluded)`` pair is also accepted, as the
official Vicon SDK returns), ``disconnect()``. Tests inject a fake object with these methods.
"""

from __future__ import annotations

import threading
from typing import Any

import numpy as np

from systems.mocap.frame_mapping import FrameMapper
from systems.mocap.marker_client import BackgroundMarkerClient


def _ok(result: Any) -> bool:
    """True for a pyvicon ``Result.Success`` (or True)."""
    return result is True or getattr(result, "name", None) == "Success"


def _make_pyvicon_client() -> tuple[Any, Any]:
    try:
        import pyvicon_datastream as pv
    except ImportError as e:
        raise ImportError(
            "Vicon DataStream needs the optional extra: pip install 'fesdiagram[vicon]' "
            "(package pyvicon-datastream)"
        ) from e
    cls = getattr(pv, "PyVicon", None) or pv.PyViconDatastream
    return cls(), pv


class ViconMarkerClient(BackgroundMarkerClient):
    """Newest labelled-marker frame of one Vicon subject.

    host: DataStream server ``"ip[:port]"`` (port 801). subject: subject name (None = the
    first subject). client: an already made pyvicon-like object (tests: a fake). progression:
    lab walking direction. poll_interval_s: sleep between ``get_frame`` calls that found no
    new frame.
    """

    thread_name = "vicon_marker_client"

    def __init__(
        self,
        host: str,
        *,
        subject: str | None = None,
        client: Any | None = None,
        progression: str = "+X",
        pp2_stand_in: str = "shoe_geometry",
        poll_interval_s: float = 0.001,
    ) -> None:
        super().__init__()
        self.host = host
        self.subject = subject
        self._client = client
        self._module = None
        self._progression = progression
        self._pp2_stand_in = pp2_stand_in
        self._poll = poll_interval_s
        self.mapper: FrameMapper | None = None
        self._markers: tuple[str, ...] = ()
        self.last_frame_number: int | None = None

    def _connect(self) -> None:
        if self._client is None:
            self._client, self._module = _make_pyvicon_client()
        c = self._client
        result = c.connect(self.host)
        if not _ok(result):
            raise ConnectionError(f"Vicon DataStream: connect({self.host!r}) returned {result}")
        c.enable_marker_data()
        if self._module is not None:
            c.set_stream_mode(self._module.StreamMode.ServerPush)
        # the first frame tells the subject and its markers
        for _ in range(1000):
            if _ok(c.get_frame()):
                break
        else:
            raise ConnectionError("Vicon DataStream: no frame received after connecting")
        subjects = [c.get_subject_name(i) for i in range(c.get_subject_count())]
        if not subjects:
            raise ValueError("Vicon DataStream: no subject in the stream")
        if self.subject is None:
            self.subject = subjects[0]
        elif self.subject not in subjects:
            raise ValueError(f"subject: got {self.subject!r}, the stream has {subjects}")
        self._markers = tuple(
            c.get_marker_name(self.subject, i) for i in range(c.get_marker_count(self.subject))
        )
        self.mapper = FrameMapper(
            self._markers,
            scale=1e-3,
            progression=self._progression,
            pp2_stand_in=self._pp2_stand_in,
        )

    def _disconnect(self) -> None:
        if self._client is not None and hasattr(self._client, "disconnect"):
            self._client.disconnect()

    def read_frame(self) -> np.ndarray:
        """(K, 3) marker translations [mm] of the current frame, NaN where occluded."""
        c, subject = self._client, self.subject
        raw = np.full((len(self._markers), 3), np.nan)
        for i, name in enumerate(self._markers):
            value = c.get_marker_global_translation(subject, name)
            if value is None:
                continue
            if len(value) == 2 and isinstance(value[1], bool | np.bool_):
                value, occluded = value
                if occluded:
                    continue
            raw[i] = value
        return raw

    def _run(self, stop_event: threading.Event) -> None:
        c, mapper = self._client, self.mapper
        assert mapper is not None
        while not stop_event.is_set():
            if _ok(c.get_frame()):
                number = c.get_frame_number() if hasattr(c, "get_frame_number") else None
                if number is None or number != self.last_frame_number:
                    self._publish(mapper.to_layout(self.read_frame()))
                    self.last_frame_number = number  # after publishing: readers wait on it
                    continue
            stop_event.wait(self._poll)
