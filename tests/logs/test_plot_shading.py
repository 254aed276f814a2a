"""The plot's swing shading: one span per run of swing samples."""

from __future__ import annotations

import numpy as np

from fesdiagram.logs.plot import swing_spans


def test_each_run_of_swing_samples_is_one_span_from_its_first_to_its_last_sample() -> None:
    t = np.arange(8) * 0.01
    phase = np.array([0, 2, 2, 2, 1, 0, 2, 2])
    spans = swing_spans(t, phase)
    # two swings: samples 1-3 (0.01 to 0.03 s) and 6-7, which runs to the log's end (0.07 s)
    assert len(spans) == 2
    np.testing.assert_allclose(spans, [(0.01, 0.02), (0.06, 0.01)], atol=1e-15)


def test_no_swing_no_span() -> None:
    assert swing_spans(np.arange(3) * 0.01, np.array([0, 1, 0])) == []
