"""PP2 stand-in from the shoe geometry, and progression detection/rotation."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from systems.markers import MARKER_PORT_SIZE, NUM_MARKERS, marker_slice
from systems.mocap.progression import (
    DIRECTIONS,
    detect_progression,
    foot_swing_direction,
    rotation_for,
)
from systems.mocap.stand_ins import default_shoe_markers, pp2_from_shoe


@given(seed=st.integers(0, 2**31 - 1))
def test_pp2_follows_the_shoe_under_any_rigid_motion(seed: int) -> None:
    rng = np.random.default_rng(seed)
    shoe = default_shoe_markers("right")
    r = Rotation.random(random_state=seed).as_matrix()
    t = rng.normal(scale=2.0, size=3)
    measured = shoe @ r.T + t
    pp2 = pp2_from_shoe(measured[None, 0], measured[None, 1], measured[None, 3], shoe)
    # markers that move rigidly with the model shoe give back the model's PP2 exactly
    assert np.allclose(pp2[0], measured[2], atol=1e-9)


def test_missing_marker_gives_nan_pp2() -> None:
    shoe = default_shoe_markers("left")
    m = np.tile(shoe, (2, 1, 1))
    m[1, 1] = np.nan  # MTP5 occluded in frame 1
    pp2 = pp2_from_shoe(m[:, 0], m[:, 1], m[:, 3], shoe)
    assert np.allclose(pp2[0], shoe[2])
    assert np.isnan(pp2[1]).all()


def test_left_shoe_is_the_mirror_of_the_right() -> None:
    left, right = default_shoe_markers("left"), default_shoe_markers("right")
    assert np.allclose(left, right * [1.0, -1.0, 1.0])
    # MTP1 is medial: to the left (+y) of the right shoe's axis, to the right of the left's
    assert right[0, 1] > 0 > left[0, 1]


@pytest.mark.parametrize("direction", DIRECTIONS)
def test_rotations_are_proper_and_map_walking_to_plus_x(direction: str) -> None:
    r = rotation_for(direction)
    axis = {"X": 0, "Y": 1}[direction[1]]
    walk = np.zeros(3)
    walk[axis] = 1.0 if direction[0] == "+" else -1.0
    assert np.allclose(r @ walk, [1.0, 0.0, 0.0])
    assert np.linalg.det(r) == pytest.approx(1.0)  # no mirroring: left stays left
    assert np.allclose(r @ [0.0, 0.0, 1.0], [0.0, 0.0, 1.0])  # Z stays up


def _walker(n: int, rate: float, speed: float, belt: bool) -> np.ndarray:
    """Toy gait (N, MARKER_PORT_SIZE) along +X: feet alternate swing (fast forward) and stance."""
    t = np.arange(n) / rate
    m = np.full((n, MARKER_PORT_SIZE), np.nan)
    pelvis = 0.0 if belt else speed * t
    for label, y in (("LASI", 0.12), ("RASI", -0.12)):
        m[:, marker_slice(label)] = np.stack([pelvis + 0 * t, y + 0 * t, 0.9 + 0 * t], axis=1)
    for label, phase in (("LHEEL", 0.0), ("RHEEL", 0.5)):
        c = (t / 1.0 + phase) % 1.0  # 1 s cycles, swing in the last 40 %
        rel = np.where(c < 0.6, 0.3 - speed * c, -0.3 + speed * 1.5 * (c - 0.6))
        x = rel + (speed * t if not belt else 0.0)
        m[:, marker_slice(label)] = np.stack([x, 0 * t, 0.05 + 0 * t], axis=1)
    return m


def test_detection_by_pelvis_then_by_foot_swing() -> None:
    over = _walker(400, 100.0, 1.0, belt=False)
    p = detect_progression(over, 100.0)
    assert (p.direction, p.method) == ("+X", "pelvis")
    assert p.travel_m == pytest.approx(3.99)  # 1 m/s for 3.99 s
    belt = _walker(400, 100.0, 1.0, belt=True)
    p = detect_progression(belt, 100.0)
    assert (p.direction, p.method) == ("+X", "foot_swing")
    # the same treadmill walk mirrored to -X is detected as such
    flipped = (belt.reshape(400, NUM_MARKERS, 3) * [-1.0, -1.0, 1.0]).reshape(400, MARKER_PORT_SIZE)
    assert foot_swing_direction(flipped, 100.0) == "-X"
    assert detect_progression(belt, 100.0, given="-Y").method == "given"


def test_undetectable_progression_asks_for_the_option() -> None:
    with pytest.raises(ValueError, match="give it as an option"):
        detect_progression(np.full((5, MARKER_PORT_SIZE), np.nan), 100.0)
