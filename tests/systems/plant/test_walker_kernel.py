"""The compiled tick (``walker_kernel``) against its own source run as plain Python.

The same walks run compiled (this process) and with ``NUMBA_DISABLE_JIT=1`` (a subprocess,
:mod:`tests.interpreted`, as for the other kernels). The compiled code must give the same state
vectors bit for bit: numba compiles without fast-math (no reassociation, no fused
multiply-add), and both call the same C library for ``exp``, ``sin``, ``cos`` and ``asin``.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numba
import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from systems.markers import MARKER_PORT_SIZE
from systems.plant import Treadmill, WalkerOptions, load_participant, make_simulated_walker
from systems.plant import walker_kernel as kernel
from systems.plant.walker import WalkerPlant, make_walker_core
from systems.plant.walker_core import I_PHI, O_EVENTS, O_MARKERS, STATE_SIZE, WalkerCore
from tests.interpreted import interpreted_results

OFF = np.array([0, 0, 0, 0, 25, 25, 25, 25], dtype=float)
TICKS = 300


def _core(name: str, speed: float, slope: float, seed: int, strength: float = 1.0) -> WalkerCore:
    p = load_participant(name)
    if strength != 1.0:
        p = p.replace(ankle=dataclasses.replace(p.ankle, dorsiflexor_strength=strength))
    opts = WalkerOptions(marker_noise_m=0.0005, occlusion_rate_hz=3.0, occlusion_burst_s=0.05)
    return make_walker_core(p, Treadmill(speed, slope), seed=seed, options=opts)


def _stimulation(core: WalkerCore, x: np.ndarray, k: int, rng: np.random.Generator) -> np.ndarray:
    """TA in swing and GS from mid-stance at random pulse widths; all channels at a high pulse
    width for 50 ticks (saturated recruitment), currents sometimes off."""
    phi = x[I_PHI]
    stim = OFF.copy()
    for leg, phase in enumerate(((phi + 0.5) % 1.0, phi)):
        if phase >= core.ref.foot_off:
            stim[leg] = rng.uniform(0.0, 450.0)
        if phase >= 0.3:
            stim[2 + leg] = rng.uniform(0.0, 300.0)
    if 150 <= k < 200:
        stim[:4] = 600.0
    if k % 37 == 0:
        stim[4 + k % 4] = 0.0
    return stim


def _run(core: WalkerCore, ticks: int, seed: int) -> np.ndarray:
    """State vectors of ``ticks`` ticks from the initial state (row 0), through
    ``walker_kernel`` (compiled, or plain Python under ``NUMBA_DISABLE_JIT=1``)."""
    rng = np.random.default_rng(seed)
    x = np.zeros(STATE_SIZE)
    kernel.initial_state(x, *core.kernel_args)
    out = [x.copy()]
    for k in range(ticks):
        kernel.step(x, _stimulation(core, x, k, rng), *core.kernel_args)
        out.append(x.copy())
    return np.array(out)


CASES = [
    ("P01", 1.2, 0.0, 1, 1.0),
    ("P02", 0.7, 5.0, 3, 1.0),
    ("P03", 1.2, 3.0, 7, 1.0),
    ("P04", 0.9, -3.0, 2, 1.0),
    ("P01", 1.2, 0.0, 4, 0.02),  # weak dorsiflexors: the voluntary torque clips (mode 1)
]


def case_results() -> dict[str, np.ndarray]:
    """The state vectors of every case's walk (one key per case)."""
    return {f"case{i}": _run(_core(*case), TICKS, case[3]) for i, case in enumerate(CASES)}


@pytest.fixture(scope="module")
def interpreted(tmp_path_factory: pytest.TempPathFactory) -> dict[str, np.ndarray]:
    """Every case run with the JIT off (one subprocess for all of them)."""
    return interpreted_results(f"{__name__}:case_results", Path(tmp_path_factory.mktemp("jit")))


@pytest.mark.skipif(numba.config.DISABLE_JIT, reason="NUMBA_DISABLE_JIT: nothing is compiled")
@pytest.mark.parametrize("index", range(len(CASES)))
def test_compiled_tick_equals_its_python_source(index, interpreted):
    name, speed, slope, seed, strength = CASES[index]
    compiled = _run(_core(name, speed, slope, seed, strength), TICKS, seed)
    assert kernel.step.signatures  # this process ran the compiled tick
    # The run covers what the tick can do: both legs swing, heel strikes, noise, occlusions.
    events = compiled[1:, O_EVENTS : O_EVENTS + 6]
    assert events[:, 2].any() and events[:, 5].any()
    assert events[:, 0].any() and events[:, 3].any()
    markers = compiled[:, O_MARKERS : O_MARKERS + MARKER_PORT_SIZE]
    assert np.isnan(markers).any() and not np.isnan(markers).all()
    # Bit for bit, NaNs in the same places (compare the bit patterns).
    python = interpreted[f"case{index}"]
    assert np.array_equal(compiled.view(np.int64), python.view(np.int64))


def test_kernel_arguments_are_few_contiguous_arrays():
    core = _core("P01", 1.2, 0.0, 1)
    args = core.kernel_args
    # Each array argument costs dispatch time: one float and one int parameter vector plus
    # the big tables, all contiguous so that one compiled signature serves every walker.
    assert len(args) == 8
    assert all(isinstance(a, np.ndarray) and a.flags.c_contiguous for a in args)
    fp, ip = args[0], args[1]
    assert fp.dtype == np.float64 and fp.shape == (kernel.F_SIZE,)
    assert ip.dtype == np.int64 and ip.shape == (kernel.P_SIZE,)
    assert fp[kernel.F_H] == core.h and fp[kernel.F_FO] == core.ref.foot_off
    kernel.check_compiled_layout()


def test_core_step_and_the_drake_update_are_the_same_tick():
    p = load_participant("P02")
    opts = WalkerOptions(occlusion_rate_hz=1.0)
    stim = np.array([300, 0, 0, 150, 25, 25, 25, 25], dtype=float)
    diagram = make_simulated_walker(p, Treadmill(0.7, 5.0), seed=5, options=opts)
    plant = diagram.GetSubsystemByName("walker_plant")
    assert isinstance(plant, WalkerPlant)
    context = diagram.CreateDefaultContext()
    diagram.GetInputPort("stimulation").FixValue(context, stim)
    sim = Simulator(diagram, context)
    sim.Initialize()
    sim.AdvanceTo(1.5)
    got = plant.GetMyContextFromRoot(context).get_discrete_state(0).get_value()
    # The LeafSystem's update (kernel called directly) == WalkerCore.step, 150 ticks.
    core = make_walker_core(p, Treadmill(0.7, 5.0), seed=5, options=opts)
    x = core.initial_state()
    for _ in range(150):
        core.step(x, stim)
    assert np.array_equal(np.asarray(got).view(np.int64), x.view(np.int64))
