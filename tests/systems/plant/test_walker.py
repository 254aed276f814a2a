"""The walker Diagram: ports, seeding, reproducibility, measurement noise and occlusions."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from systems.markers import MARKER_PORT_SIZE, marker_index
from systems.plant import (
    Participant,
    Treadmill,
    WalkerOptions,
    load_participant,
    make_simulated_walker,
)
from systems.plant.walker_core import OUTPUT_SIZE, STATE_SIZE
from tests.systems.plant.walk_helpers import NO_STIM, walk

PORTS = {
    "markers": MARKER_PORT_SIZE,
    "true_clearance_m": 2,
    "joint_angles_deg": 6,
    "true_events": 6,
    "toe_contact": 2,
    "muscle_activation": 4,
    "fatigue": 4,
    "walker_state": STATE_SIZE,  # the whole state, for systems/plant/foot_kinematics.py
}


@pytest.fixture(scope="module")
def p01() -> Participant:
    return load_participant("P01")


def simulate(diagram, seconds: float, stim: np.ndarray = NO_STIM):
    context = diagram.CreateDefaultContext()
    diagram.GetInputPort("stimulation").FixValue(context, stim)
    sim = Simulator(diagram, context)
    sim.Initialize()
    sim.AdvanceTo(seconds)
    return sim, context


def record_markers(diagram, seconds: float, context=None) -> np.ndarray:
    """Markers sampled after every 10 ms step."""
    if context is None:
        context = diagram.CreateDefaultContext()
        diagram.GetInputPort("stimulation").FixValue(context, NO_STIM)
    sim = Simulator(diagram, context)
    sim.Initialize()
    out = []
    t0 = context.get_time()
    port = diagram.GetOutputPort("markers")
    for k in range(1, round(seconds / 0.01) + 1):
        sim.AdvanceTo(t0 + k * 0.01)
        out.append(port.Eval(context).copy())
    return np.array(out)


def test_ports_names_and_sizes(p01):
    d = make_simulated_walker(p01, Treadmill(1.2, 0.0), seed=1)
    # Contract (block-contracts.md, docs/ports.md): a Diagram named "walker", input
    # "stimulation" (8), the seven outputs with their sizes.
    assert d.get_name() == "walker"
    assert d.num_input_ports() == 1
    assert d.get_input_port(0).get_name() == "stimulation"
    assert d.get_input_port(0).size() == 8
    assert {
        d.get_output_port(i).get_name(): d.get_output_port(i).size()
        for i in range(d.num_output_ports())
    } == PORTS
    # One named Python LeafSystem plus a C++ demultiplexer.
    names = sorted(s.get_name() for s in d.GetSystems())
    assert names == ["walker_outputs", "walker_plant"]


def test_no_direct_feedthrough(p01):
    d = make_simulated_walker(p01, Treadmill(1.2, 0.0), seed=1)
    # Outputs are discrete state: a controller can close the loop without an algebraic loop.
    for i in range(d.num_output_ports()):
        assert not d.HasDirectFeedthrough(0, i)


def test_outputs_at_time_zero_are_sensible(p01):
    d = make_simulated_walker(p01, Treadmill(1.2, 0.0), seed=1)
    ctx = d.CreateDefaultContext()
    markers = d.GetOutputPort("markers").Eval(ctx)
    assert markers.shape == (MARKER_PORT_SIZE,)
    assert np.all(np.isfinite(markers))
    # Right heel strike at t = 0: the ASIS are about a leg length above the belt (0.8-1.1 m),
    # the left foot markers are left of the right ones (y > 0 = left, markers.py).
    lasi = markers[3 * marker_index("LASI") : 3 * marker_index("LASI") + 3]
    assert 0.8 < lasi[2] < 1.15
    assert markers[3 * marker_index("LHEEL") + 1] > markers[3 * marker_index("RHEEL") + 1]
    # Fresh muscles, no activation, right leg just struck (stance), left in stance.
    np.testing.assert_array_equal(d.GetOutputPort("fatigue").Eval(ctx), np.ones(4))
    np.testing.assert_array_equal(d.GetOutputPort("muscle_activation").Eval(ctx), np.zeros(4))


def test_same_seed_same_markers_bit_for_bit(p01):
    opts = WalkerOptions(occlusion_rate_hz=0.5, occlusion_burst_s=0.05)
    a = record_markers(make_simulated_walker(p01, Treadmill(1.2, 0.0), seed=7, options=opts), 3)
    b = record_markers(make_simulated_walker(p01, Treadmill(1.2, 0.0), seed=7, options=opts), 3)
    # Reproducible: same participant and seed -> identical markers, NaNs in the same places.
    np.testing.assert_array_equal(a, b)
    c = record_markers(make_simulated_walker(p01, Treadmill(1.2, 0.0), seed=8, options=opts), 3)
    # Another seed: another walk (different noise and strides).
    assert not np.array_equal(np.nan_to_num(a), np.nan_to_num(c))


def test_cloned_context_replays_bit_for_bit(p01):
    d = make_simulated_walker(p01, Treadmill(0.7, 5.0), seed=3)
    sim, ctx = simulate(d, 2.0)
    clone = ctx.Clone()
    a = record_markers(d, 2.0, context=ctx)
    b = record_markers(d, 2.0, context=clone)
    # All memory is in the context: continuing from a clone gives the same markers.
    np.testing.assert_array_equal(a, b)


def test_internal_state_is_one_vector(p01):
    d = make_simulated_walker(p01, Treadmill(1.2, 0.0), seed=1)
    plant = d.GetSubsystemByName("walker_plant")
    ctx = plant.CreateDefaultContext()
    # Everything (outputs + gait clock + ankle + muscles) lives in one discrete-state group.
    assert ctx.num_discrete_state_groups() == 1
    assert ctx.get_discrete_state(0).size() == STATE_SIZE > OUTPUT_SIZE


def test_marker_noise_has_requested_sd(p01):
    clean = walk(p01, 1.2, 5.0, options=WalkerOptions(marker_noise_m=0.0), seed=2)
    noisy = walk(p01, 1.2, 5.0, options=WalkerOptions(marker_noise_m=0.0005), seed=2)
    diff = noisy.markers - clean.markers
    # Vicon-class noise, SD 0.5 mm per coordinate (WalkerOptions default), zero mean.
    assert np.std(diff) == pytest.approx(0.0005, rel=0.05)
    assert abs(np.mean(diff)) < 0.00003


def test_occlusions_rate_and_burst_length(p01):
    rate, burst = 0.5, 0.1
    w = walk(p01, 1.2, 60.0, options=WalkerOptions(occlusion_rate_hz=rate, occlusion_burst_s=burst))
    occluded = np.isnan(w.markers[:, ::3])  # (n, 10)
    # All three coordinates of an occluded marker are NaN (markers.py layout).
    np.testing.assert_array_equal(np.isnan(w.markers[:, 1::3]), occluded)
    # Bursts start at about `rate` per marker per second and last about `burst` s: the
    # occluded fraction is rate * burst / (1 + rate * burst) = 4.8 %.
    expected = rate * burst / (1.0 + rate * burst)
    assert occluded.mean() == pytest.approx(expected, rel=0.3)
    starts = np.sum(np.diff(occluded.astype(int), axis=0) == 1)
    mean_len = occluded.sum() / max(starts, 1) * 0.01
    assert mean_len == pytest.approx(burst, rel=0.3)


def test_true_events_alternate(p01):
    w = walk(p01, 1.2, 10.0)
    for leg in (0, 1):
        hs = np.flatnonzero(w.events[:, 3 * leg] > 0)
        to = np.flatnonzero(w.events[:, 3 * leg + 1] > 0)
        # Heel strike and toe off alternate; the swing flag is on from toe off to heel strike.
        merged = sorted([(i, "hs") for i in hs] + [(i, "to") for i in to])
        kinds = [k for _, k in merged]
        assert all(a != b for a, b in zip(kinds[:-1], kinds[1:], strict=False))
        for i in to:
            assert w.events[i, 3 * leg + 2] == 1.0
        for i in hs:
            assert w.events[i, 3 * leg + 2] == 0.0


def test_treadmill_and_options_validation():
    with pytest.raises(ValueError, match="speed_m_s: got 2.0"):
        Treadmill(2.0, 0.0)
    with pytest.raises(ValueError, match="slope_deg: got -12"):
        Treadmill(1.0, -12.0)
    with pytest.raises(ValueError, match="marker_noise_m"):
        WalkerOptions(marker_noise_m=-1.0)
    with pytest.raises(ValueError, match="stimulation_frequency_hz"):
        WalkerOptions(stimulation_frequency_hz=40.0)


@pytest.mark.parametrize("slope", [-10.0, -5.0, 5.0, 10.0])
def test_slopes_walk_and_clearance_follows_the_belt(p01, slope):
    w = walk(p01, 0.7, 8.0, slope=slope)
    stance = w.events[:, 2] == 0
    # The stance foot stays on the sloped belt: its lowest anterior point is near or through
    # the plane (flexible outsole: slightly negative in stance, paper "Toe clearance").
    assert np.median(w.clearance[stance, 0]) < 0.01
    assert np.all(np.isfinite(w.markers))
