"""Record a static pose from a marker source: every frame of a C3D file, or ``duration_s`` of a
live stream (LSL, Vicon), in the marker layout's lab frame with no rotation.

A C3D pose is read whole from the file (it is one static trial; ``progression`` fixed at +X, no
PP2 stand-in, so a missing marker stays missing). A live pose is the frames the client delivers
in ``duration_s`` after its first frame; the same client class the run uses, so the frame is the
run's frame.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from fesdiagram.builders.marker_sources import make_marker_client
from fesdiagram.errors import UserInputError
from fesdiagram.scenario.marker_specs import describe
from fesdiagram.scenario.schema import C3dStream
from systems.markers import MARKER_PORT_SIZE

FIRST_FRAME_TIMEOUT_S = 5.0


def record_pose(source: Any, duration_s: float, *, client: Any | None = None) -> np.ndarray:
    """The frames (N, 3M) [m] of one static pose from ``source`` (a marker source config)."""
    if isinstance(source, C3dStream):
        from systems.mocap.c3d_recording import C3dReadOptions, read_c3d

        try:
            rec = read_c3d(
                source.path,
                C3dReadOptions(
                    progression="+X", pp2_stand_in="none", require_left_of_right=False
                ),
            )
        except (OSError, ValueError) as exc:
            raise UserInputError(f"{describe(source)}: cannot read the pose: {exc}") from None
        return np.asarray(rec.markers, dtype=float)
    if not (0.1 <= duration_s <= 60.0):
        raise UserInputError(f"--pose-s: got {duration_s}, must be in [0.1, 60] s")
    client = client or make_marker_client(source)
    client.start()
    try:
        if not client.wait_for_frame(FIRST_FRAME_TIMEOUT_S):
            raise UserInputError(
                f"{describe(source)}: no marker frame within {FIRST_FRAME_TIMEOUT_S:g} s"
            )
        frames, _ = collect_window(client, duration_s)
    finally:
        client.stop()
    return frames


def collect_window(client: Any, window_s: float) -> tuple[np.ndarray, float]:
    """``(frames (N, 3M), span_s)``: the frames a started client delivers in ``window_s``
    (after its first frame); ``span_s`` is the window actually waited [s]."""
    frames: list[np.ndarray] = []
    last = -np.inf
    start = time.monotonic()
    end = start + window_s
    while True:
        arrival = client.wait_for_arrival(last + 1e-9, end)
        if arrival is None:
            break
        newest = client.latest()
        if newest is not None and newest[1] > last:
            frames.append(newest[0])
            last = newest[1]
    return np.array(frames, dtype=float).reshape(-1, MARKER_PORT_SIZE), time.monotonic() - start
