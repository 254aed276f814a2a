"""The set-up checks in every run (issue 26): no false alarm over the protocol's simulated slopes
with the right ground, nor in any shipped recording; the ground monitor's tolerance sourced
from its own foot-flat noise on those walks; a plane one protocol step off caught on each."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from fesdiagram.runs.replay import load_replay, run_replay
from fesdiagram.runs.simulate import simulate_arrays
from fesdiagram.scenario.loading import load_scenario
from fesdiagram.scenario.schema import protocol_files, resolved_participant
from systems.gait_codes import Fault
from systems.ground_monitor import GroundMonitor, GroundMonitorConfig
from systems.ground_plane import GroundPlane
from systems.shoe import participant_shoes

SET_UP = int(Fault.GROUND_MISMATCH | Fault.MARKER_SWAP | Fault.MARKER_SLIP)
WALK_S = 14.0  # about 12 strides per walk at 1.2 m/s, 10 at 0.7 m/s
WALKS = [(speed, slope) for speed in ("0.7", "1.2") for slope in ("decline5", "level",
                                                                  "incline5")]


@pytest.fixture(scope="module")
def walks() -> dict[tuple[str, str], tuple[object, dict]]:
    """The protocol's six speeds x slopes (ol_cl, P01) simulated with their own slope plane."""
    files = {p.stem: p for p in protocol_files()}
    out = {}
    for speed, slope in WALKS:
        scenario = load_scenario(files[f"ol_cl_{speed}ms_{slope}"])
        scenario = dataclasses.replace(scenario, duration_s=WALK_S)
        arrays, _ = simulate_arrays(scenario)
        out[speed, slope] = (scenario, arrays)
    return out


def _errors(arrays: dict) -> np.ndarray:
    """Every decided stance's foot-flat slope error [deg] of a log (the held value changes at
    each decision)."""
    out = []
    for leg in ("left", "right"):
        e = arrays[f"{leg}/ground_slope_error_deg"]
        changed = np.flatnonzero(np.isfinite(e) & ~np.isclose(e, np.roll(e, 1), equal_nan=True))
        out.append(e[changed])
    return np.concatenate(out)


def test_no_false_alarm_over_the_protocols_slopes_and_the_tolerance_is_from_the_noise(
    walks, capsys
) -> None:
    tolerance = GroundMonitorConfig().max_slope_error_deg
    all_errors = []
    for (speed, slope), (_, arrays) in walks.items():
        faults = int(np.bitwise_or.reduce(arrays["supervisor/fault"].astype(np.int64)))
        assert faults & SET_UP == 0, (speed, slope, Fault(faults & SET_UP))
        codes = np.concatenate([arrays["left/marker_check"], arrays["right/marker_check"]])
        assert not codes.any(), (speed, slope)
        errors = _errors(arrays)
        assert len(errors) >= 14, (speed, slope)  # both feet's stances decided
        all_errors.append(errors)
    errors = np.concatenate(all_errors)
    sd, worst = float(np.std(errors)), float(np.max(np.abs(errors)))
    with capsys.disabled():
        print(f"\nfoot-flat slope error of the walker on the right plane, {len(errors)} stances "
              f"over the protocol's 6 walks: mean {np.mean(errors):+.2f} deg, SD {sd:.2f} deg, "
              f"largest {worst:.2f} deg; tolerance {tolerance:g} deg")
    # the tolerance is the estimator's foot-flat noise times four or more, above every stance
    # of the walker, and a protocol step (5 deg) minus it still leaves two SDs or more
    assert tolerance >= 4.0 * sd
    assert worst < tolerance
    assert 5.0 - tolerance >= 2.0 * sd


@pytest.mark.parametrize("off", [-5.0, 5.0])
def test_a_plane_one_protocol_step_off_is_caught_on_every_walk(walks, off: float) -> None:
    for (speed, slope), (scenario, arrays) in walks.items():
        person = resolved_participant(scenario)
        shoes = participant_shoes(person.shoe_mesh, person.shoe_markers)
        plane = GroundPlane.from_slope(scenario.slope_deg + off)
        gait = np.column_stack([arrays["left/phase"], arrays["right/phase"],
                                arrays["left/cycle_index"], arrays["right/cycle_index"]])
        found = GroundMonitor(shoes, plane).run(np.ascontiguousarray(arrays["markers"]),
                                                gait.astype(float))
        assert found.mismatch, (speed, slope, off)
        # caught at the second decided stance, and the belt read within 1.5 deg of the truth
        assert found.decided[1][0] < 400, (speed, slope)
        assert abs(found.belt_slope_deg() - scenario.slope_deg) < 1.5


def test_no_set_up_fault_in_any_shipped_recording(real_data: Path, tmp_path: Path) -> None:
    """The twelve shipped recordings replayed with their session calibration (overground: the
    ground monitor decides nothing, the foot does not travel; the marker monitor sees skin
    markers with 1-3.7 mm residuals and finds nothing)."""
    from fesdiagram import logs

    recordings = sorted(real_data.rglob("*.c3d"))
    assert len(recordings) == 12
    for c3d in recordings:
        scenario, setup = load_replay(c3d)
        result = run_replay(scenario, tmp_path / f"{c3d.stem}.npz", setup=setup)
        assert result.fault_flags & SET_UP == 0, (c3d.name, Fault(result.fault_flags & SET_UP))
        log = logs.load(result.log_path)
        for leg in ("left", "right"):
            assert not np.asarray(log[f"{leg}/marker_check"]).any(), (c3d.name, leg)
