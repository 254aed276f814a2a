"""The Meshcat scene of a short log: objects, animation frames, belt slope, muscle colours."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from fesdiagram.logs import load
from fesdiagram.view.recording import prepare_replay, record_replay
from fesdiagram.view.scene import MUSCLE_LEVELS, muscle_level
from systems.channels import CHANNELS
from systems.markers import LEGS, MARKER_LABELS
from tests.view.meshcat_page import animation_tracks, page_commands, step_values


@pytest.fixture(scope="module")
def page(sloped_log: Path) -> tuple[list[dict], object]:
    """The commands of the page of the 3.6 s log at 10 fps, and the replay drawn."""
    from pydrake.geometry import Meshcat, MeshcatParams

    replay = prepare_replay(load(sloped_log), fps=10.0)
    meshcat = Meshcat(MeshcatParams(host="localhost"))
    record_replay(meshcat, replay)
    return page_commands(meshcat.StaticHtml()), replay


def test_every_object_is_in_the_page(page: tuple[list[dict], object]) -> None:
    commands, _ = page
    objects = {c["path"] for c in commands if c["type"] == "set_object"}
    expected = {"/walk/belt", "/walk/pelvis"}
    for leg in LEGS:
        expected |= {f"/walk/{leg}/{p}" for p in ("thigh/bone", "shank/bone", "shoe", "lowest")}
        expected |= {f"/walk/{leg}/clearance/{k}/bar" for k in ("ok", "low")}
        for muscle in ("ta", "gs"):
            expected |= {f"/walk/{leg}/shank/{muscle}/level{k}" for k in range(len(MUSCLE_LEVELS))}
    expected |= {f"/walk/markers/{label}" for label in MARKER_LABELS}
    assert expected <= objects, sorted(expected - objects)
    # The shoe is the mesh itself (its 4 000-odd vertices), not a stand-in box.
    (shoe,) = [c for c in commands if c["type"] == "set_object" and c["path"] == "/walk/left/shoe"]
    assert "BufferGeometry" in str(shoe["object"]["geometries"][0]["type"])


def test_one_animation_frame_per_tenth_of_a_second(
    page: tuple[list[dict], object], sloped_log: Path
) -> None:
    commands, replay = page
    tracks = animation_tracks(commands)
    # 3.6 s at 10 fps: frames at 0, 0.1, ..., 3.6 s = 37; the log's t ends at 3.6 s.
    assert len(replay.samples) == 37
    keys = tracks[("/walk/markers/RHEEL", ".position")]
    assert [k["time"] for k in keys] == list(range(37))
    # The key at frame 10 is the marker logged at t = 1.0 s (sample 100 of the 100 Hz log).
    log = load(sloped_log)
    assert keys[10]["value"] == pytest.approx(list(log["markers"][100, 21:24]))
    # The shoe moves every frame (position and orientation).
    assert len(tracks[("/walk/right/shoe", ".quaternion")]) == 37


def test_belt_plane_at_the_scenarios_slope(page: tuple[list[dict], object]) -> None:
    commands, _ = page
    (belt,) = [c for c in commands if c["type"] == "set_transform" and c["path"] == "/walk/belt"]
    m = np.array(belt["matrix"]).reshape(4, 4).T  # three.js matrices are column-major
    normal = m[:3, 2]
    # 5 degrees uphill: the belt's top faces (-sin 5, 0, cos 5) (rises along +x).
    a = math.radians(5.0)
    np.testing.assert_allclose(normal, [-math.sin(a), 0.0, math.cos(a)], atol=1e-12)


def test_muscle_levels_follow_the_pulse_widths(page: tuple[list[dict], object]) -> None:
    commands, replay = page
    tracks = animation_tracks(commands)
    frames = len(replay.samples)
    stimulated = 0
    for ch in CHANNELS:
        muscle, leg = ch.split("_")
        expected = muscle_level(replay.pulse_width_us[ch], replay.setup.u_max_us[ch])
        stimulated += int(np.count_nonzero(expected))
        for k in range(len(MUSCLE_LEVELS)):
            keys = tracks.get((f"/walk/{leg}/shank/{muscle}/level{k}", ".visible"), [])
            shown = step_values(keys, frames)
            # Exactly the level of that frame's pulse width is visible.
            assert shown == [bool(level == k) for level in expected], (ch, k)
    assert stimulated > 0  # the incline's left GS is stimulated in late stance here


def test_muscle_level_bins() -> None:
    # 0 and NaN: off; (0, 20 %] of u_max: level 1; above 80 %: level 5; above u_max: capped.
    assert muscle_level(np.array([0.0, np.nan, 1.0, 80.0, 81.0, 400.0, 900.0]), 400.0).tolist() == [
        0, 0, 1, 1, 2, 5, 5
    ]
