"""RecordingMarkerSource: one resampled recording frame per control period, from a state counter."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput

from systems.markers import MARKER_PORT_SIZE
from systems.mocap.c3d_recording import read_c3d
from systems.mocap.recording_marker_source import (
    RecordingMarkerSource,
    RecordingMarkerSourceParams,
)
from tests.systems.mocap.c3d_helpers import synthetic_recording as _recording


def test_initial_state_is_the_first_sample_and_each_update_loads_the_next() -> None:
    rec = _recording()
    src = RecordingMarkerSource(rec)
    ctx = src.CreateDefaultContext()
    assert src.num_input_ports() == 0
    # before any update the outputs show sample 0 (what events at t = 0 see)
    assert np.array_equal(src.GetOutputPort("markers").Eval(ctx), rec.markers[0])
    assert src.GetOutputPort("marker_age").Eval(ctx)[0] == 0.0
    for k in (1, 2, 3, 4):
        values = src.EvalUniquePeriodicDiscreteUpdate(ctx)
        ctx.SetDiscreteState(values)
        ctx.SetTime(k * 0.01)
        assert np.array_equal(src.GetOutputPort("markers").Eval(ctx), rec.markers[k])


def test_logged_markers_equal_the_recording_then_nan_with_growing_age() -> None:
    rec = _recording(5)
    builder = DiagramBuilder()
    src = builder.AddSystem(RecordingMarkerSource(rec))
    mlog = LogVectorOutput(src.GetOutputPort("markers"), builder, 0.01)
    alog = LogVectorOutput(src.GetOutputPort("marker_age"), builder, 0.01)
    diagram = builder.Build()
    sim = Simulator(diagram)
    sim.AdvanceTo(0.08)
    m = mlog.FindLog(sim.get_context()).data().T
    age = alog.FindLog(sim.get_context()).data()[0]
    assert m.shape == (9, MARKER_PORT_SIZE)  # t = 0 ... 0.08
    # the log at t = k * 10 ms holds recording sample k (no one-step delay) ...
    assert np.array_equal(m[:5], rec.markers)
    assert np.all(age[:5] == 0.0)
    # ... and after the last sample (0.04 s) the markers are gone and the age grows
    assert np.isnan(m[5:]).all()
    assert np.allclose(age[5:], [0.01, 0.02, 0.03, 0.04])


def test_state_counter_makes_a_cloned_context_replay_the_same() -> None:
    src = RecordingMarkerSource(_recording(8))
    sim = Simulator(src)
    sim.AdvanceTo(0.025)
    copy = sim.get_context().Clone()
    sim.AdvanceTo(0.055)
    a = src.GetOutputPort("markers").Eval(sim.get_context()).copy()
    sim2 = Simulator(src, copy)
    sim2.AdvanceTo(0.055)
    assert np.array_equal(src.GetOutputPort("markers").Eval(sim2.get_context()), a)


def test_recording_is_resampled_to_the_period(real_data) -> None:
    rec = read_c3d(real_data / "c3d-qualisys-fm1fm5/Qualisys.c3d")  # 200 Hz, 340 frames
    src = RecordingMarkerSource(rec)
    assert src.recording.rate_hz == 100.0
    assert src.recording.num_frames == 170  # 1.695 s at 10 ms -> samples 0 ... 1.69 s
    assert src.duration_s == pytest.approx(1.69)
    # every other 200 Hz frame is a 100 Hz sample
    assert np.array_equal(src.recording.markers[10], rec.markers[20], equal_nan=True)


def test_params_are_validated() -> None:
    with pytest.raises(ValueError, match="period_s"):
        RecordingMarkerSourceParams(period_s=0.0)
    with pytest.raises(ValueError, match="max_gap_fill_frames"):
        RecordingMarkerSourceParams(max_gap_fill_frames=-1)
    assert math.isclose(RecordingMarkerSourceParams().period_s, 0.01)
