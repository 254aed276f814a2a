"""LslMarkerClient: markers from a Lab Streaming Layer stream (Vicon and Qualisys publish to LSL).

The stream is resolved by name (with a timeout) when the client starts. Its channels are
mapped onto the layout from the stream description when it has one
(``desc/channels/channel/label``: ``"<marker>_X"``, ``"<marker>_Y"``, ``"<marker>_Z"`` as the
Qualisys LSL app writes them, or ``<marker>`` + ``<type>PositionX</type>``; ``<unit>`` meters,
millimeters or centimetres), from an explicit ``channel_labels`` list, or, without either,
a stream of ``MARKER_PORT_SIZE`` channels is taken to be the layout itself in metres (one of
``3 * len(FIRST_LAYOUT_LABELS)`` channels: the layout before the ankle markers). The thread
pulls chunks and keeps only the newest sample.
"""

from __future__ import annotations

import threading
from collections.abc import Sequence

import numpy as np

from systems.markers import FIRST_LAYOUT_LABELS, MARKER_LABELS, MARKER_PORT_SIZE
from systems.mocap.frame_mapping import FrameMapper
from systems.mocap.lsl_library import check_inlet_args
from systems.mocap.marker_client import BackgroundMarkerClient

_UNITS = {
    "m": 1.0,
    "meter": 1.0,
    "meters": 1.0,
    "metre": 1.0,
    "metres": 1.0,
    "mm": 1e-3,
    "millimeter": 1e-3,
    "millimeters": 1e-3,
    "millimetre": 1e-3,
    "millimetres": 1e-3,
    "cm": 1e-2,
    "centimeters": 1e-2,
    "centimetres": 1e-2,
}
_AXES = {"X": 0, "Y": 1, "Z": 2}


def layout_channel_labels(labels: Sequence[str] = MARKER_LABELS) -> list[str]:
    """Channel labels of a stream that carries the layout itself (``labels``, default today's:
    ``LMTP1_X ... RANK_Z``)."""
    return [f"{label}_{axis}" for label in labels for axis in "XYZ"]


def parse_channel_labels(labels: Sequence[str]) -> tuple[list[str], np.ndarray]:
    """Marker names and a (K, 3) channel-index table from ``"<marker>_<X|Y|Z>"`` labels.

    Accepts the separators ``_``, ``.``, ``:`` (last one wins: ``"A22:LTOE_X"``) and a space,
    any case for the axis letter. ``ValueError`` if a marker lacks an axis.
    """
    names: list[str] = []
    table: dict[str, list[int]] = {}
    for ch, label in enumerate(labels):
        text = str(label).strip()
        cut = max(text.rfind(s) for s in ("_", ".", " ", "-"))
        if cut <= 0 or text[cut + 1 :].upper() not in _AXES:
            continue
        marker, axis = text[:cut], _AXES[text[cut + 1 :].upper()]
        if marker not in table:
            table[marker] = [-1, -1, -1]
            names.append(marker)
        table[marker][axis] = ch
    incomplete = [m for m in names if -1 in table[m]]
    if incomplete:
        raise ValueError(f"channel_labels: markers without all of X, Y, Z: {incomplete}")
    return names, np.array([table[m] for m in names], dtype=int).reshape(-1, 3)


def _desc_channels(info) -> tuple[list[str], float | None]:
    """Channel labels (``<marker>_<axis>``) and metres per unit from an LSL stream's desc."""
    labels: list[str] = []
    units: set[str] = set()
    ch = info.desc().child("channels").child("channel")
    while not ch.empty():
        label = ch.child_value("label")
        marker, kind = ch.child_value("marker"), ch.child_value("type")
        if marker and kind.lower().startswith("position") and kind[-1:].upper() in _AXES:
            label = f"{marker}_{kind[-1].upper()}"
        labels.append(label)
        unit = ch.child_value("unit").strip().lower()
        if unit:
            units.add(unit)
        ch = ch.next_sibling()
    if len(units) > 1:
        raise ValueError(f"LSL stream: channels use mixed units {sorted(units)}")
    if units:
        unit = units.pop()
        if unit not in _UNITS:
            raise ValueError(f"LSL stream: unknown channel unit {unit!r}")
        return labels, _UNITS[unit]
    return labels, None


class LslMarkerClient(BackgroundMarkerClient):
    """Newest marker frame of the LSL stream named ``stream_name``.

    channel_labels: overrides the stream's own labels (one per channel). units_m: metres per
    stream unit (None = the channels' ``<unit>``, or metres when they give none, as the LSL
    MoCap convention and the Qualisys app use). progression: lab walking direction (+X, -X, +Y, -Y).
    resolve_timeout_s: how long ``start()`` looks for the stream before raising
    ``TimeoutError``. poll_timeout_s: longest wait of one ``pull_chunk`` in the thread.
    """

    thread_name = "lsl_marker_client"

    def __init__(
        self,
        stream_name: str,
        *,
        channel_labels: Sequence[str] | None = None,
        units_m: float | None = None,
        progression: str = "+X",
        pp2_stand_in: str = "shoe_geometry",
        resolve_timeout_s: float = 5.0,
        poll_timeout_s: float = 0.02,
    ) -> None:
        super().__init__()
        check_inlet_args(stream_name, resolve_timeout_s)
        self.stream_name = stream_name
        self._labels_override = list(channel_labels) if channel_labels is not None else None
        self._units_m = units_m
        self._progression = progression
        self._pp2_stand_in = pp2_stand_in
        self._resolve_timeout = resolve_timeout_s
        self._poll_timeout = poll_timeout_s
        self._inlet = None
        self.mapper: FrameMapper | None = None
        self._table: np.ndarray | None = None

    def _connect(self) -> None:
        from systems.mocap.lsl_library import open_inlet

        # liblsl's log kept off the terminal (lsl_library.py)
        self._inlet, info = open_inlet(self.stream_name, self._resolve_timeout)
        n = info.channel_count()
        labels, desc_scale = _desc_channels(info)
        if self._labels_override is not None:
            labels = self._labels_override
        elif not any(labels):
            labels = []
        if labels:
            if len(labels) != n:
                raise ValueError(f"channel_labels: got {len(labels)} labels for {n} channels")
            names, table = parse_channel_labels(labels)
        elif n in (MARKER_PORT_SIZE, 3 * len(FIRST_LAYOUT_LABELS)):
            layout = MARKER_LABELS if n == MARKER_PORT_SIZE else FIRST_LAYOUT_LABELS
            names, table = parse_channel_labels(layout_channel_labels(layout))
        else:
            raise ValueError(
                f"LSL stream {self.stream_name!r}: {n} channels and no channel labels; give "
                f"channel_labels or publish the {MARKER_PORT_SIZE}-channel layout (or the "
                f"{3 * len(FIRST_LAYOUT_LABELS)}-channel one without the ankle markers)"
            )
        scale = self._units_m if self._units_m is not None else (desc_scale or 1.0)
        self.mapper = FrameMapper(
            names, scale=scale, progression=self._progression, pp2_stand_in=self._pp2_stand_in
        )
        self._table = table

    def _disconnect(self) -> None:
        if self._inlet is not None:
            self._inlet.close_stream()
            self._inlet = None

    def _run(self, stop_event: threading.Event) -> None:
        inlet, mapper, table = self._inlet, self.mapper, self._table
        assert inlet is not None and mapper is not None and table is not None
        while not stop_event.is_set():
            # Block for one sample, then take whatever else is already there (no wait): a
            # pull_chunk with a timeout waits out the whole timeout to fill its buffer, which
            # capped the frames published at 1 / poll_timeout_s (50 Hz) for a 100 Hz stream.
            first, _ = inlet.pull_sample(timeout=self._poll_timeout)
            if first is None:
                continue
            rest, _ = inlet.pull_chunk(timeout=0.0)
            newest = np.asarray(rest[-1] if rest else first, dtype=float)
            self._publish(mapper.to_layout(newest[table]))
