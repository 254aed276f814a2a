"""A log replayed into Meshcat's recording and saved as one self-contained HTML file.

``Meshcat.StartRecording(fps, set_visualizations_while_recording=False)``, one
:meth:`WalkScene.show` per frame with its time in the recording, ``StopRecording``,
``PublishRecording`` (the animation and its time slider), then ``StaticHtml()``: the viewer's
JavaScript, the scene and the animation inlined in one page that opens offline.

Size: the page is about 2.6 MB (the viewer, 2.2 MB, and the shoe meshes) plus about 2.3 kB per
frame (each moving object's position, and orientation where it shows, as doubles), so the frame
rate and the time window set it (``docs/view.md`` gives the figures).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fesdiagram.errors import UserInputError
from systems.channels import CHANNELS
from systems.markers import LEGS

DEFAULT_FPS = 20.0
"""Frames per second of the recording (the log has 100 samples per second)."""
MAX_FPS = 100.0


@dataclass(frozen=True)
class WalkHtml:
    """What :func:`write_walk_html` wrote."""

    path: Path
    frames: int
    start_s: float
    end_s: float
    size_bytes: int
    shoe_drawn: dict[str, float]
    """Per leg, the fraction of frames whose shoe was fitted (>= 3 shoe markers)."""


def frame_samples(t: np.ndarray, fps: float, start_s: float | None, end_s: float | None,
                  where: str) -> tuple[np.ndarray, float, float]:
    """The sample index of each frame (nearest sample at ``start + k / fps``) and the window
    ``(start, end)`` [s] actually drawn (clipped to the log)."""
    if not (0.0 < fps <= MAX_FPS):
        raise UserInputError(f"--fps: got {fps:g}, must be in (0, {MAX_FPS:g}] frames per second")
    t0, t1 = float(t[0]), float(t[-1])
    start = t0 if start_s is None else float(start_s)
    end = t1 if end_s is None else float(end_s)
    if not (t0 <= start < t1):
        raise UserInputError(
            f"--start: got {start:g} s, must be in [{t0:g}, {t1:g}) s, the span of {where}"
        )
    end = min(end, t1)
    if end <= start:
        raise UserInputError(
            f"--end: got {end:g} s, must be after --start {start:g} s and at most {t1:g} s"
        )
    times = start + np.arange(int(np.floor((end - start) * fps + 1e-9)) + 1) / fps
    idx = np.clip(np.searchsorted(t, times), 0, len(t) - 1)
    before = np.clip(idx - 1, 0, len(t) - 1)  # the nearest sample: this one or the one before
    idx = np.where(np.abs(t[before] - times) <= np.abs(t[idx] - times), before, idx)
    return idx, start, end


def leg_angles(log: Any) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per leg the logged (knee_deg, ankle_deg) where present (simulated logs)."""
    out = {}
    for leg in LEGS:
        k, a = log.get(f"{leg}/knee_deg"), log.get(f"{leg}/ankle_deg")
        if k is not None and a is not None:
            out[leg] = (np.asarray(k, dtype=float), np.asarray(a, dtype=float))
    return out


@dataclass(frozen=True)
class Replay:
    """A log made ready to draw: its scene set-up, the frames' samples and their poses."""

    setup: Any
    samples: np.ndarray
    start_s: float
    end_s: float
    fps: float
    markers: np.ndarray
    poses: dict[str, Any]
    pulse_width_us: dict[str, np.ndarray]


def prepare_replay(log: Any, fps: float = DEFAULT_FPS, start_s: float | None = None,
                   end_s: float | None = None) -> Replay:
    """Check ``log`` (``fesdiagram.logs.load``) and the window, and compute every frame's pose
    (``UserInputError`` naming the file for a log that cannot be drawn)."""
    from fesdiagram.view.poses import walk_poses
    from fesdiagram.view.setup import setup_from_log

    setup = setup_from_log(log)
    t = np.asarray(log.t, dtype=float)
    idx, start, end = frame_samples(t, fps, start_s, end_s, str(log.path))
    markers = np.asarray(log["markers"], dtype=float)[idx]
    angles = {leg: (k[idx], a[idx]) for leg, (k, a) in leg_angles(log).items()}
    pulses = {
        ch: np.asarray(log.get(f"{ch}/pulse_width_us", np.zeros(len(t))), dtype=float)[idx]
        for ch in CHANNELS
    }
    poses = walk_poses(markers, setup, angles)
    return Replay(setup, idx, start, end, fps, markers, poses, pulses)


def walk_area(replay: Replay) -> tuple[np.ndarray | None, tuple[float, float] | None]:
    """The camera's target (mid-leg height above the centre of the hips' path) and the (x, y)
    extent of that path [m]; (None, None) when no hip is known (the treadmill's defaults). An
    overground recording walks metres away from the lab origin; a treadmill barely moves."""
    mid = 0.5 * (replay.poses["left"].hip + replay.poses["right"].hip)
    mid = mid[np.isfinite(mid).all(axis=1)]
    if len(mid) == 0:
        return None, None
    low, high = mid.min(axis=0), mid.max(axis=0)
    centre = 0.5 * (low + high)
    span = (float(high[0] - low[0]), float(high[1] - low[1]))
    return np.array([centre[0], centre[1], 0.5 * float(np.median(mid[:, 2]))]), span


def record_replay(meshcat: Any, replay: Replay, *, play: bool = False) -> None:
    """Draw ``replay`` into ``meshcat``'s recording and publish it (the time slider);
    ``play``: the animation starts when the page opens (else at the first frame, paused)."""
    from fesdiagram.view.scene import WalkScene

    scene = WalkScene(meshcat, replay.setup)
    scene.add_objects(*walk_area(replay))

    def pulses(k: int) -> dict[str, float]:
        return {ch: float(v[k]) for ch, v in replay.pulse_width_us.items()}

    # The page's still scene is the first frame (the animation moves it once played).
    scene.show(replay.markers[0], replay.poses, 0, pulses(0))
    scene.forget_sent()
    meshcat.StartRecording(frames_per_second=replay.fps, set_visualizations_while_recording=False)
    for k in range(len(replay.samples)):
        scene.show(replay.markers[k], replay.poses, k, pulses(k), k / replay.fps)
    meshcat.StopRecording()
    meshcat.get_mutable_recording().set_autoplay(play)
    meshcat.PublishRecording()


def write_walk_html(log_path: str | Path, out: str | Path, *, fps: float = DEFAULT_FPS,
                    start_s: float | None = None, end_s: float | None = None,
                    play: bool = False) -> WalkHtml:
    """Replay the log at ``log_path`` into a Meshcat recording and write ``out`` (HTML);
    ``play``: the page starts playing when opened."""
    from pydrake.geometry import Meshcat, MeshcatParams

    from fesdiagram import logs

    replay = prepare_replay(logs.load(log_path), fps, start_s, end_s)
    logging.getLogger("drake").setLevel(logging.WARNING)  # no "listening" line: nobody connects
    meshcat = Meshcat(MeshcatParams(host="localhost"))  # a server on localhost, for StaticHtml
    record_replay(meshcat, replay, play=play)
    html = meshcat.StaticHtml()
    path = Path(out)
    if path.parent and not path.parent.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(html, encoding="utf-8")
    tmp.replace(path)
    drawn = {leg: float(np.mean(p.shoe_ok)) for leg, p in replay.poses.items()}
    return WalkHtml(
        path, len(replay.samples), replay.start_s, replay.end_s, path.stat().st_size, drawn
    )
