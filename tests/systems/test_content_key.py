"""Exact input keys and the per-process memos built on them (``systems/content_key.py``): a
protocol worker reuses the shoe's hulls, tables and files across its recordings, and must get
exactly what a fresh build would compute, never a result another caller changed."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from systems.clearance_estimator import anterior_sole_hull
from systems.content_key import Memo, clear_memos, digest, encode, freeze_arrays
from systems.plant import leg_geometry
from systems.plant.leg_geometry import lower_hull_2d, shoe_points
from systems.plant.reference_gait import fourier_basis
from systems.plant.walker_core import shoe_tables
from systems.shoe import DEFAULT_MESH, DEFAULT_SIDECAR, ShoeModel


def test_keys_differ_in_the_last_bit_and_by_type() -> None:
    x = 0.1
    # one ulp apart: different keys (a fit or hull of x is not one of nextafter(x))
    assert digest(np.array([x])) != digest(np.array([math.nextafter(x, 1.0)]))
    # same values, other dtype or shape: other keys
    assert digest(np.zeros(2)) != digest(np.zeros(2, dtype=np.float32))
    assert digest(np.zeros(2)) != digest(np.zeros((2, 1)))
    # an int is not a float, a string is not bytes, a bool is not an int
    assert encode(1) != encode(1.0) and encode("a") != encode(b"a") and encode(True) != encode(1)
    # the tuple's length is part of the key: ("ab",) is not ("a", "b")
    assert digest("ab") != digest("a", "b")
    assert digest(np.arange(3.0)) == digest(np.arange(3.0))
    with pytest.raises(TypeError, match="cannot key on a dict"):
        encode({"a": 1})


def test_a_memo_makes_once_freezes_and_evicts_the_oldest() -> None:
    memo: Memo[np.ndarray] = Memo(maxsize=2)
    calls: list[int] = []

    def make(i: int) -> np.ndarray:
        calls.append(i)
        return np.full(3, float(i))

    a = memo.get((1,), lambda: make(1))
    assert memo.get((1,), lambda: make(1)) is a and calls == [1]  # made once
    with pytest.raises(ValueError, match="read-only"):
        a[0] = 5.0  # shared: a caller cannot change it for the others
    memo.get((2,), lambda: make(2))
    memo.get((3,), lambda: make(3))  # evicts (1,), the oldest
    assert len(memo) == 2
    memo.get((1,), lambda: make(1))
    assert calls == [1, 2, 3, 1]
    clear_memos()  # every memo of the process, this one included
    assert len(memo) == 0


def test_clear_memos_also_forgets_the_parsed_shoe_files() -> None:
    from systems import shoe

    ShoeModel.default("right")  # parses the packaged mesh and sidecar (or finds them kept)
    assert shoe._read_mesh.cache_info().currsize >= 1
    assert shoe._parse_sidecar.cache_info().currsize >= 1
    clear_memos()  # registered with cleared_with_memos: a fresh build reads them again
    assert shoe._read_mesh.cache_info().currsize == 0
    assert shoe._parse_sidecar.cache_info().currsize == 0


def test_freeze_reaches_tuples_and_dataclass_fields() -> None:
    pts = shoe_points(ShoeModel.default("right"))
    assert all(not getattr(pts, f).flags.writeable for f in pts.__dataclass_fields__)
    pair = freeze_arrays((np.zeros(2), (np.ones(1),)))
    assert not pair[0].flags.writeable and not pair[1][0].flags.writeable


def _reference_hull(points: np.ndarray) -> np.ndarray:
    """The monotone chain as first written (numpy indexing point by point): the reference the
    faster chain on Python floats must match bit for bit."""
    pts = np.unique(np.asarray(points, dtype=float), axis=0)
    if len(pts) <= 2:
        return pts

    def cross(o: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
        return float((a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]))

    lower: list[np.ndarray] = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list[np.ndarray] = []
    for p in pts[::-1]:
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])


def test_the_hull_is_the_reference_chain_bit_for_bit() -> None:
    rng = np.random.default_rng(7)
    for trial in range(200):
        pts = rng.normal(size=(int(rng.integers(1, 200)), 2))
        if trial % 3 == 0:
            pts = np.round(pts, 1)  # duplicates and collinear runs
        if trial % 5 == 0:
            pts[0] = np.nan  # NaN compares false in both chains alike
        assert np.array_equal(lower_hull_2d(pts), _reference_hull(pts), equal_nan=True)
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [0.5, 0.0]])
    # counter-clockwise from the lowest-leftmost corner; the collinear (0.5, 0) is dropped
    assert lower_hull_2d(square).tolist() == [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]


def test_shoe_points_are_kept_per_shoe_and_equal_a_fresh_computation() -> None:
    right, left = ShoeModel.default("right"), ShoeModel.default("left")
    first = shoe_points(right)
    assert shoe_points(ShoeModel.default("right")) is first  # same bytes: the kept result
    assert shoe_points(left) is not first  # the mirror image is another shoe
    fresh = leg_geometry._shoe_points(right)
    for name in first.__dataclass_fields__:
        assert np.array_equal(getattr(first, name), getattr(fresh, name)), name


def test_walker_tables_and_bases_are_shared_but_handed_out_unchanged() -> None:
    shoes = (shoe_points(ShoeModel.default("left")), shoe_points(ShoeModel.default("right")))
    support, toe, counts = shoe_tables(shoes)
    assert shoe_tables(shoes)[0] is support and not support.flags.writeable
    assert support.shape[:3] == (2, 4, 2048) and counts.dtype == np.int64
    # every toe cell past a leg's count is padding (zeros), every one before it is a point
    for leg in (0, 1):
        assert np.all(toe[leg, counts[leg]:] == 0.0) and np.all(toe[leg, : counts[leg], :, 0] > 0)
    phi = np.arange(11) / 10
    basis = fourier_basis(phi)
    assert fourier_basis(phi.copy()) is basis
    # the basis's constant column and first cosine at phi = 0: 1 and 1
    assert basis[0, 0, 0] == 1.0 and basis[0, 0, 1] == 1.0


def test_the_clearance_hull_is_a_private_copy() -> None:
    sole = ShoeModel.default("right").anterior_sole_points
    hull = anterior_sole_hull(sole)
    assert anterior_sole_hull(sole.copy()) is hull and not hull.flags.writeable
    # the hull's lowest point is the sole's lowest point (what clearance is measured from)
    assert hull[:, 2].min() == sole[:, 2].min()
    assert len(hull) < len(sole)


def test_an_edited_sidecar_is_read_again(tmp_path: Path) -> None:
    mesh, sidecar = tmp_path / "shoe.obj", tmp_path / "shoe.yaml"
    shutil.copy(DEFAULT_MESH, mesh)
    shutil.copy(DEFAULT_SIDECAR, sidecar)
    first = ShoeModel.load(mesh, sidecar)
    original = float(first.marker_positions[0, 0])
    first.marker_positions[0, 0] += 1.0  # a caller's change stays in its own copy
    assert ShoeModel.load(mesh, sidecar).marker_positions[0, 0] == original
    text = sidecar.read_text()
    sidecar.write_text(text.replace("side: right", "side: left"))
    assert ShoeModel.load(mesh, sidecar).leg == "left"  # a changed file is parsed again
