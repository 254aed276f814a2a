"""Issue 23's mechanisms switched off give the walker before them, sample for sample.

``tests/data/walker-base/walker_base.npz`` holds the outputs of three walks stepped by the code
of commit 9b87adb (before issue 23) with one fix since applied to it, the toe's on-belt test
taking a rounding of the bent toe's height as on the belt (``walker_kernel.ON_BELT_M``, issue
25; ``make_walker_base.py`` in the same folder wrote it with that code): FES OFF, TA and GS
stimulated, GS on an incline. With every new amount at 0 (``ResponseParams.none()`` and
``stance.belt_contact = 0``) the walker must write the same outputs: bit for bit on the tested
stack (Drake 1.51.1 / numpy 2.4, Python 3.11), within 1e-9 on other stacks, whose last bits
differ (``docs/logs.md``). The markers the layout gained since (the ankle markers, issue 25)
are left out of the comparison: every output the walker had then must stay as it was.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib.util
from pathlib import Path

import numpy as np
import pytest

from systems.markers import FIRST_LAYOUT_LABELS, MARKER_PORT_SIZE
from systems.plant import load_participant
from systems.plant.participant import Participant, ResponseParams, StanceParams
from systems.plant.walker_core import O_MARKERS

BASE = Path(__file__).resolve().parents[2] / "data" / "walker-base"


def _maker():
    spec = importlib.util.spec_from_file_location("make_walker_base", BASE / "make_walker_base.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def ablated(name: str) -> Participant:
    """The participant with every amount of issue 23 at 0, and the per-stride hip and ankle
    perturbation SDs it retuned (1.2 -> 0.6 and 0.8 -> 0.6 deg, docs/plant.md) at their old
    values."""
    person = load_participant(name)
    return person.replace(
        response=ResponseParams.none(), stance=StanceParams(belt_contact=0.0),
        variability=dataclasses.replace(person.variability, hip_sd_deg=1.2, ankle_sd_deg=0.8),
    )


def first_layout(outputs: np.ndarray) -> np.ndarray:
    """The walker's output rows without the marker slots added after the first layout."""
    added = np.arange(O_MARKERS + 3 * len(FIRST_LAYOUT_LABELS), O_MARKERS + MARKER_PORT_SIZE)
    return np.ascontiguousarray(np.delete(outputs, added, axis=1))


def _tested_stack() -> bool:
    from importlib.metadata import version

    return version("drake") == "1.51.1" and version("numpy").startswith("2.4")


@pytest.mark.parametrize("case", ["off_p01_1.2_level", "ta_gs_p01_1.2_level",
                                  "gs_p03_0.7_incline5"])
def test_all_new_amounts_zero_is_the_walker_before_issue_23(case, monkeypatch):
    maker = _maker()
    monkeypatch.setattr(maker, "load_participant", ablated)
    base = np.load(BASE / "walker_base.npz")
    outputs = first_layout(maker.walk_outputs(*maker.CASES[case]))
    if _tested_stack():
        # every tick's whole output vector, bit for bit
        assert hashlib.sha256(outputs.tobytes()).hexdigest() == str(base[f"{case}/sha256"])
    np.testing.assert_allclose(
        outputs[maker.EVERY - 1 :: maker.EVERY], base[f"{case}/every_{maker.EVERY}"],
        rtol=0.0, atol=1e-9,
    )


def test_the_new_walker_differs_from_the_old():
    # the reference is not trivially met: with the default amounts the stance is held to the
    # belt (another thigh in stance, another cadence) and the walks differ
    maker = _maker()
    base = np.load(BASE / "walker_base.npz")
    outputs = first_layout(maker.walk_outputs(*maker.CASES["off_p01_1.2_level"]))
    every = outputs[maker.EVERY - 1 :: maker.EVERY]
    assert np.nanmax(np.abs(every - base[f"off_p01_1.2_level/every_{maker.EVERY}"])) > 0.01


@pytest.mark.parametrize("name", ["P01", "P04"])
def test_response_mechanisms_leave_an_unstimulated_walk_unchanged(name):
    # Items 1-3 answer stimulation: a walk that was never stimulated keeps their states at rest,
    # so FES OFF with and without them is the same walk, sample for sample (every output),
    # with the stance on the belt (item 4) in both.
    from tests.systems.plant.walk_helpers import walk

    person = load_participant(name)
    without = person.replace(response=ResponseParams.none())
    a = walk(person, 1.2, 15.0, slope=5.0)
    b = walk(without, 1.2, 15.0, slope=5.0)
    for field in ("clearance", "angles", "markers", "events", "activation", "fatigue"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field), field)
