"""The one rigid fit: the batched SVD reference and the compiled Horn fast path agree."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from systems.rigid_fit import horn_pose, rigid_fit, rigid_fit_batch
from systems.shoe import ShoeModel

quaternions = st.lists(st.floats(-1.0, 1.0), min_size=4, max_size=4).filter(
    lambda q: sum(x * x for x in q) > 0.01
)


@pytest.fixture(scope="module")
def markers() -> np.ndarray:
    """The default right shoe's four marker centres [m] (a real, non-planar constellation)."""
    return ShoeModel.default("right").marker_positions


@given(quat=quaternions, noise_mm=st.floats(0.0, 5.0), seed=st.integers(0, 1000))
def test_fast_path_equals_the_svd_reference(markers, quat, noise_mm, seed) -> None:
    # Horn's quaternion fit (the clearance estimator's) and the SVD fit solve the same
    # problem: same rotation, translation and residual for any rotation (half turns too).
    rot = Rotation.from_quat(quat).as_matrix()
    rng = np.random.default_rng(seed)
    meas = markers @ rot.T + np.array([0.5, -0.2, 0.1])
    meas += rng.normal(scale=noise_mm * 1e-3, size=meas.shape)
    pose = horn_pose([tuple(p) for p in markers.tolist()], [tuple(p) for p in meas.tolist()])
    assert pose is not None
    r_fast, t_fast, sum_sq = pose
    r, t, rms = rigid_fit(markers, meas)
    np.testing.assert_allclose(np.reshape(r_fast, (3, 3)), r, atol=1e-7)
    np.testing.assert_allclose(t_fast, t, atol=1e-7)
    assert math.sqrt(max(sum_sq, 0.0) / 4) == pytest.approx(rms, abs=1e-8)


def test_batch_recovers_known_poses_and_one_fit_is_one_row(markers) -> None:
    rng = np.random.default_rng(4)
    rots = Rotation.random(20, random_state=5).as_matrix()
    shifts = rng.normal(size=(20, 3))
    measured = np.einsum("kj,nij->nki", markers, rots) + shifts[:, None, :]
    r, t = rigid_fit_batch(markers, measured)
    # noise-free: the exact poses come back, each a proper rotation (det +1)
    np.testing.assert_allclose(r, rots, atol=1e-12)
    np.testing.assert_allclose(t, shifts, atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(r), 1.0, atol=1e-12)
    # rigid_fit is one row of the batch, residual 0
    r1, t1, rms = rigid_fit(markers, measured[7])
    np.testing.assert_array_equal(r1, r[7])
    np.testing.assert_array_equal(t1, t[7])
    assert rms == pytest.approx(0.0, abs=1e-12)


def test_a_mirror_image_is_fitted_by_a_rotation_not_a_reflection(markers) -> None:
    # the best proper rotation onto a mirrored constellation: det +1 and a residual > 0
    mirrored = markers * np.array([1.0, 1.0, -1.0])
    r, _, rms = rigid_fit(markers, mirrored)
    assert np.linalg.det(r) == pytest.approx(1.0)
    assert rms > 1e-3


def test_the_fast_path_refuses_a_degenerate_set() -> None:
    # every marker at one point: no unique rotation
    point = [(0.1, 0.2, 0.3)] * 4
    assert horn_pose(point, point) is None
