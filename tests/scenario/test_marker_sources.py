"""Marker sources: the one spec parser (fesdiagram/scenario/marker_specs.py) and the one client
factory (fesdiagram/builders/marker_sources.py)."""

from __future__ import annotations

from pathlib import Path

import pytest

from fesdiagram.builders.marker_sources import make_marker_client
from fesdiagram.errors import UserInputError
from fesdiagram.scenario.marker_specs import describe, parse_marker_spec
from fesdiagram.scenario.schema import C3dStream
from systems.mocap import C3dStreamClient, LslMarkerClient, ViconMarkerClient


def test_each_spec_makes_its_client(real_data: Path) -> None:
    path = real_data / "c3d-ktk-cgm21-walk/walk.c3d"
    client = make_marker_client(parse_marker_spec(f"c3d:{path}"))
    assert isinstance(client, C3dStreamClient)
    assert client.recording.progression.direction == "+Y"  # detected from the file
    assert isinstance(make_marker_client(parse_marker_spec("lsl:Qualisys")), LslMarkerClient)
    vicon = make_marker_client(parse_marker_spec("vicon:10.0.0.2:801/P01"))
    assert isinstance(vicon, ViconMarkerClient)
    assert (vicon.host, vicon.subject) == ("10.0.0.2:801", "P01")
    # the banner's text gives the spec back
    assert describe(parse_marker_spec("vicon:10.0.0.2:801/P01")) == "vicon:10.0.0.2:801/P01"


def test_a_missing_c3d_file_is_named_before_anything_starts(tmp_path: Path) -> None:
    with pytest.raises(UserInputError, match="nowhere.c3d"):
        make_marker_client(C3dStream(path=str(tmp_path / "nowhere.c3d")))
