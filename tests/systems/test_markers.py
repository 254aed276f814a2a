"""The marker layout and the mapping of recorded labels onto it."""

from __future__ import annotations

import numpy as np
import pytest

from systems import markers as mk


def test_layout_is_twelve_markers_thirty_six_values() -> None:
    # Per leg MTP1, MTP5, PP2, HEEL, plus both ASIS (issue 2, item 2), then per leg the lateral
    # malleolus (issue 25), after the first ten so that their indices stay what they were.
    assert mk.NUM_MARKERS == 12
    assert mk.MARKER_PORT_SIZE == 36
    assert mk.foot_marker_labels("right") == ("RMTP1", "RMTP5", "RPP2", "RHEEL")
    assert mk.marker_slice("LASI") == slice(24, 27)
    assert mk.MARKER_LABELS[: len(mk.FIRST_LAYOUT_LABELS)] == mk.FIRST_LAYOUT_LABELS
    assert len(mk.FIRST_LAYOUT_LABELS) == 10 and mk.FIRST_LAYOUT_LABELS[-1] == "RASI"
    assert mk.marker_slice("LANK") == slice(30, 33) and mk.marker_slice("RANK") == slice(33, 36)
    assert mk.ANKLE_MARKER_LABELS == ("LANK", "RANK") == tuple(
        mk.ankle_marker_label(leg) for leg in mk.LEGS
    )


def test_matrix_round_trip() -> None:
    v = np.arange(float(mk.MARKER_PORT_SIZE))
    m = mk.as_matrix(v)
    assert m.shape == (mk.NUM_MARKERS, 3)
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
        # the lateral malleolus, as the shipped recordings and the usual marker sets name it
        ("LANK", "LANK", False),  # Plug-in Gait / CGM
        ("Matt:RANK", "RANK", False),  # sub_labels.c3d, subject-prefixed
        ("A22:LANK", "LANK", False),  # gait-pig.c3d
        ("L_FAL", "LANK", False),  # Qualisys / CAST: fibula apex of the lateral malleolus
        ("RLMAL", "RANK", False),  # OpenSim FULLBODY (walking2.c3d)
        ("R_ANK", "RANK", False),
        ("LLM", "LANK", False),  # IOR / Leardini
        ("L.Ankle", "LANK", False),
    ],
)
def test_label_aliases(raw: str, canonical: str, substituted: bool) -> None:
    m = mk.canonical_label(raw)
    assert m.canonical == canonical
    assert bool(m.substitute) == substituted


def test_unknown_label_names_the_label() -> None:
    with pytest.raises(ValueError, match="LKNE"):
        mk.canonical_label("LKNE")


@pytest.mark.parametrize("raw", ["Matt:LMAL", "LMMAL", "L_TAM", "RMED"])
def test_medial_malleolus_is_not_the_ankle_marker(raw: str) -> None:
    # the medial malleolus (the KAD protocol's LMAL, OpenSim's LMMAL, CAST's L_TAM) sits on the
    # other side of the ankle: never mapped onto the lateral-malleolus slot
    with pytest.raises(ValueError):
        mk.canonical_label(raw)


def test_map_labels_prefers_exact_match() -> None:
    got = mk.map_labels(["LTOE", "LPP2", "LKNE", "RHEE"])
    assert got["LPP2"].raw == "LPP2"
    assert got["RHEEL"].raw == "RHEE"
    assert "LKNE" not in got
