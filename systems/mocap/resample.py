"""Gaps and resampling of marker trajectories onto the control period.

A marker sample is a gap when any coordinate is NaN or when all three are exactly 0 (Qualisys
2004 and some Vicon exports write (0, 0, 0) for a missing marker). Resampling is linear
interpolation between the two source frames around each output time, and only where both are
valid: a marker is never invented across a gap. Gaps of at most ``max_gap_fill_frames`` source
frames (default 1: one dropped frame) are bridged linearly first, between their two valid
neighbours; longer gaps stay NaN. No low-pass filter is applied when downsampling (250 Hz ->
100 Hz): gait marker trajectories carry little above 10 Hz.
"""

from __future__ import annotations

import numpy as np

from systems.channels import CONTROL_PERIOD_S

_EPS = 1e-9


def mark_gaps(xyz: np.ndarray) -> np.ndarray:
    """Copy of ``xyz`` (..., M, 3) with gap samples (any NaN, or exactly (0, 0, 0)) set to NaN."""
    out = np.array(xyz, dtype=float, copy=True)
    gap = np.isnan(out).any(axis=-1) | (out == 0.0).all(axis=-1)
    out[gap] = np.nan
    return out


def fill_short_gaps(series: np.ndarray, max_frames: int) -> np.ndarray:
    """Bridge interior gaps of at most ``max_frames`` frames linearly, per marker.

    ``series`` (N, M, 3) with NaN gaps. Gaps at the start or end (one valid neighbour only)
    and longer gaps stay NaN. Returns a new array.
    """
    if max_frames < 0:
        raise ValueError(f"max_gap_fill_frames: got {max_frames}, must be >= 0")
    out = np.array(series, dtype=float, copy=True)
    if max_frames == 0 or len(out) < 3:
        return out
    valid = np.isfinite(out).all(axis=-1)  # (N, M)
    n = len(out)
    idx = np.arange(n)
    for j in range(out.shape[1]):
        ok = np.flatnonzero(valid[:, j])
        if len(ok) < 2:
            continue
        gaps = np.diff(ok) - 1  # frames missing between consecutive valid samples
        for k in np.flatnonzero((gaps > 0) & (gaps <= max_frames)):
            a, b = ok[k], ok[k + 1]
            w = ((idx[a + 1 : b] - a) / (b - a))[:, None]
            out[a + 1 : b, j] = (1.0 - w) * out[a, j] + w * out[b, j]
    return out


def resample(
    series: np.ndarray,
    rate_hz: float,
    period_s: float = CONTROL_PERIOD_S,
    *,
    max_gap_fill_frames: int = 1,
) -> tuple[np.ndarray, np.ndarray]:
    """Resample ``series`` (N, M, 3) taken at ``rate_hz`` onto times ``k * period_s``.

    Returns ``(t, resampled)`` with ``t`` from 0 up to the last source frame's time. An output
    time that falls on a source frame (within 1e-9 frames) takes that frame; otherwise the two
    neighbouring frames are interpolated if both are valid, else the output is NaN.
    """
    if not (rate_hz > 0.0 and np.isfinite(rate_hz)):
        raise ValueError(f"rate_hz: got {rate_hz}, must be > 0")
    if not (period_s > 0.0 and np.isfinite(period_s)):
        raise ValueError(f"period_s: got {period_s}, must be > 0")
    x = fill_short_gaps(series, max_gap_fill_frames)
    n = len(x)
    if n == 0:
        return np.zeros(0), np.zeros((0,) + x.shape[1:])
    duration = (n - 1) / rate_hz
    t = np.arange(int(np.floor(duration / period_s + _EPS)) + 1) * period_s
    u = t * rate_hz  # fractional source frame index
    i0 = np.clip(np.floor(u + _EPS).astype(int), 0, n - 1)
    f = u - i0
    on_frame = np.abs(f) < _EPS
    i1 = np.minimum(i0 + 1, n - 1)
    w = np.where(on_frame, 0.0, f)[:, None, None]
    a, b = x[i0], x[i1]
    out = (1.0 - w) * a + w * b
    # where the output is on a frame, NaN in the unused neighbour must not leak in
    out[on_frame] = a[on_frame]
    return t, out
