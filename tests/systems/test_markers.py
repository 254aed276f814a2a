"""The marker layout and the mapping of recorded labels onto it."""

from __future__ import annotations

import numpy as np
import pytest

from systems import markers as mk


def test_layout_is_ten_markers_thirty_values() -> None:
    # Per leg MTP1, MTP5, PP2, HEEL, plus both ASIS (issue 2, item 2).
    assert mk.NUM_MARKERS == 10
    assert mk.MARKER_PORT_SIZE == 30
    assert mk.foot_marker_labels("right") == ("RMTP1", "RMTP5", "RPP2", "RHEEL")
    assert mk.marker_slice("LASI") == slice(24, 27)


def test_matrix_round_trip() -> None:
    v = np.arange(30.0)
    m = mk.as_matrix(v)
    assert m.shape == (10, 3)
    # marker-major: marker 2 (LPP2) is elements 6..8
    assert list(m[2]) == [6.0, 7.0, 8.0]
    assert np.array_equal(mk.as_vector(m), v)


@pytest.mark.parametrize(
    "raw, canonical, substituted",
    [
        ("LTOE", "LPP2", True),  # PiG toe marker sits on the 2nd metatarsal head
        ("LHEE", "LHEEL", False),
        ("LFMH", "LMTP1", True),
        ("LVMH", "LMTP5", True),
        ("LMT2", "LPP2", True),
        ("RMT5", "RMTP5", True),
        ("LASIS", "LASI", False),
        ("A22:RASI", "RASI", False),  # c3d.org subject prefix is stripped
        ("L_FM1", "LMTP1", True),  # Qualisys
        ("R_MT_5", "RMTP5", True),  # c3d.org Qualisys
        ("r_ias", "RASI", False),
        ("RPP2", "RPP2", False),
    ],
)
def test_label_aliases(raw: str, canonical: str, substituted: bool) -> None:
    m = mk.canonical_label(raw)
    assert m.canonical == canonical
    assert bool(m.substitute) == substituted


def test_unknown_label_names_the_label() -> None:
    with pytest.raises(ValueError, match="LKNE"):
        mk.canonical_label("LKNE")


def test_map_labels_prefers_exact_match() -> None:
    got = mk.map_labels(["LTOE", "LPP2", "LKNE", "RHEE"])
    assert got["LPP2"].raw == "LPP2"
    assert got["RHEEL"].raw == "RHEE"
    assert "LKNE" not in got
