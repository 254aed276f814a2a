"""Gap marking and resampling onto the control period: never a marker invented across a gap."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from systems.mocap.resample import fill_short_gaps, mark_gaps, resample


def _line(n: int, rate: float) -> np.ndarray:
    t = np.arange(n) / rate
    return np.stack([1.0 + 2.0 * t, -0.5 * t, 0.1 + 0.0 * t], axis=-1)[:, None, :]  # (n, 1, 3)


@pytest.mark.parametrize("rate", [50.0, 60.0, 200.0, 240.0, 250.0])
def test_linear_trajectory_is_resampled_exactly(rate: float) -> None:
    x = _line(int(rate) + 1, rate)  # one second
    t, y = resample(x, rate, 0.01)
    # linear interpolation reproduces a straight line; 1 s at 10 ms is 101 samples
    assert len(t) == 101
    assert np.allclose(y[:, 0, 0], 1.0 + 2.0 * t)
    assert np.allclose(y[:, 0, 1], -0.5 * t)


def test_zero_triples_are_gaps_but_single_zero_coordinates_are_not() -> None:
    x = np.array([[[0.0, 0.0, 0.0], [0.0, 0.2, 0.3], [np.nan, 1.0, 1.0]]])
    out = mark_gaps(x)
    assert np.isnan(out[0, 0]).all()  # (0, 0, 0): a Qualisys/Vicon gap
    assert np.array_equal(out[0, 1], [0.0, 0.2, 0.3])  # a real position on the X = 0 plane
    assert np.isnan(out[0, 2]).all()  # one NaN coordinate voids the sample


def test_one_frame_gap_is_bridged_two_frames_are_not() -> None:
    x = _line(10, 100.0)
    x[3] = np.nan  # one frame
    x[6:8] = np.nan  # two frames
    filled = fill_short_gaps(x, 1)
    assert np.allclose(filled[3], _line(10, 100.0)[3])  # bridged linearly
    assert np.isnan(filled[6:8]).all()  # left as a gap
    assert np.isnan(fill_short_gaps(x, 0)[3]).all()  # 0 = never bridge


def test_output_on_a_valid_frame_next_to_a_gap_is_kept() -> None:
    x = _line(6, 50.0)  # frames every 20 ms
    x[3:5] = np.nan
    t, y = resample(x, 50.0, 0.01)
    # t = 0.04 s is frame 2 exactly (valid); 0.05 s lies between frames 2 and 3 (a gap)
    assert np.isfinite(y[4]).all()
    assert np.isnan(y[5]).all()
    assert np.isnan(y[6:10]).all()
    assert np.isfinite(y[10]).all()  # frame 5, valid again


@given(
    valid=st.lists(st.booleans(), min_size=2, max_size=60),
    rate=st.sampled_from([50.0, 60.0, 100.0, 200.0, 240.0, 250.0]),
    max_fill=st.integers(0, 2),
)
def test_no_marker_is_invented_across_a_long_gap(valid, rate, max_fill) -> None:
    valid = np.array(valid)
    n = len(valid)
    x = _line(n, rate)
    x[~valid] = np.nan
    t, y = resample(x, rate, 0.01, max_gap_fill_frames=max_fill)
    # run length of the gap each frame belongs to, and whether it is interior
    run = np.zeros(n, dtype=int)
    interior = np.ones(n, dtype=bool)
    i = 0
    while i < n:
        if valid[i]:
            i += 1
            continue
        j = i
        while j < n and not valid[j]:
            j += 1
        run[i:j] = j - i
        interior[i:j] = i > 0 and j < n
        i = j
    bridgeable = valid | ((run <= max_fill) & interior)
    u = t * rate
    i0 = np.floor(u + 1e-9).astype(int)
    on = np.abs(u - i0) < 1e-9
    i1 = np.minimum(i0 + 1, n - 1)
    used_ok = bridgeable[i0] & (on | bridgeable[i1])
    finite = np.isfinite(y[:, 0]).all(axis=1)
    # a finite output only ever comes from valid or bridgeable (short, interior) frames ...
    assert not np.any(finite & ~used_ok)
    # ... and every output whose frames are valid is produced
    assert np.all(finite[valid[i0] & (on | valid[i1])])
    # bridged values lie on the true line (never an extrapolation)
    assert np.allclose(y[finite, 0, 0], 1.0 + 2.0 * t[finite])


def test_bad_rates_raise() -> None:
    with pytest.raises(ValueError, match="rate_hz"):
        resample(np.zeros((3, 1, 3)), 0.0)
    with pytest.raises(ValueError, match="max_gap_fill_frames"):
        fill_short_gaps(np.zeros((3, 1, 3)), -1)
