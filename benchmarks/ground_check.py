"""The set-up checks' figures: the ground monitor's foot-flat noise on the right plane, its
detection of a plane one protocol step off, and both monitors' cost per control step.

    python benchmarks/ground_check.py [--participants P01 P03 P05] [--seconds 40]

Per participant and protocol walk (0.7 and 1.2 m/s at -5, 0, +5 deg, ol_cl), simulated with
its own slope plane: the foot-flat slope error of every decided stance (mean, SD, largest) and
any set-up fault; then the same frames against planes 5 deg below and above: the stance that
latched the mismatch and its time. Then the twelve shipped recordings (overground) replayed:
stances decided and marker findings. Last, the compiled steps' cost (median of 2000 calls) and
the two blocks' update in a Drake Simulator (median per step). The tolerance of
``GroundMonitorConfig`` (3 deg) is read against these figures (``docs/blocks/ground_monitor.md``).
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
WALKS = [(speed, slope) for speed in ("0.7", "1.2") for slope in ("decline5", "level",
                                                                  "incline5")]


def _errors(arrays: dict) -> np.ndarray:
    out = []
    for leg in ("left", "right"):
        e = arrays[f"{leg}/ground_slope_error_deg"]
        changed = np.flatnonzero(np.isfinite(e) & ~np.isclose(e, np.roll(e, 1), equal_nan=True))
        out.append(e[changed])
    return np.concatenate(out)


def walks(participants: list[str], seconds: float) -> None:
    from fesdiagram.runs.simulate import simulate_arrays
    from fesdiagram.scenario.loading import load_scenario
    from fesdiagram.scenario.schema import protocol_files, resolved_participant
    from systems.gait_codes import Fault
    from systems.ground_monitor import GroundMonitor
    from systems.ground_plane import GroundPlane
    from systems.shoe import participant_shoes

    files = {p.stem: p for p in protocol_files()}
    set_up = int(Fault.GROUND_MISMATCH | Fault.MARKER_SWAP | Fault.MARKER_SLIP)
    print("participant walk              stances  mean    SD   largest  set-up  | plane -5: "
          "latched at | plane +5: latched at")
    every = []
    for person in participants:
        for speed, slope in WALKS:
            scenario = load_scenario(files[f"ol_cl_{speed}ms_{slope}"], participant=person)
            scenario = dataclasses.replace(scenario, duration_s=seconds)
            arrays, _ = simulate_arrays(scenario)
            errors = _errors(arrays)
            every.append(errors)
            faults = int(np.bitwise_or.reduce(arrays["supervisor/fault"].astype(np.int64)))
            p = resolved_participant(scenario)
            shoes = participant_shoes(p.shoe_mesh, p.shoe_markers)
            gait = np.column_stack([arrays["left/phase"], arrays["right/phase"],
                                    arrays["left/cycle_index"], arrays["right/cycle_index"]])
            caught = []
            for off in (-5.0, 5.0):
                found = GroundMonitor(shoes, GroundPlane.from_slope(scenario.slope_deg + off)).run(
                    np.ascontiguousarray(arrays["markers"]), gait.astype(float))
                k = next((i for i, (s, _, e) in enumerate(found.decided)
                          if found.mismatch and i >= 1), None)
                caught.append(f"stance {k + 1} at {found.decided[k][0] * 0.01:5.2f} s"
                              if k is not None else "not latched")
            print(f"{person:<11} {speed} m/s {slope:<9} {len(errors):5d}  {np.mean(errors):+.2f}"
                  f"  {np.std(errors):.2f}  {np.max(np.abs(errors)):6.2f}   "
                  f"{'none' if not faults & set_up else Fault(faults & set_up).name:<6}  | "
                  f"{caught[0]:<20} | {caught[1]}")
    errors = np.concatenate(every)
    print(f"all: {len(errors)} stances, mean {np.mean(errors):+.2f} deg, SD {np.std(errors):.2f} "
          f"deg, largest {np.max(np.abs(errors)):.2f} deg, 99th percentile "
          f"{np.percentile(np.abs(errors), 99):.2f} deg")


def recordings() -> None:
    from fesdiagram.runs.replay import load_replay, run_replay

    print("\nshipped recordings (replayed, session calibration):")
    out = Path("/tmp") / "fesdiagram-ground-check"
    for c3d in sorted((REPO / "tests" / "data").rglob("*.c3d")):
        scenario, setup = load_replay(c3d)
        result = run_replay(scenario, out / f"{c3d.stem}.npz", setup=setup)
        arrays = np.load(result.log_path)
        decided = len(_errors(arrays))
        codes = int(np.abs(arrays["left/marker_check"]).sum() + np.abs(
            arrays["right/marker_check"]).sum())
        print(f"  {c3d.name:<26} stances decided {decided}, marker findings "
              f"{'none' if not codes else codes}, set-up faults "
              f"{result.fault_flags & 0xE00 or 'none'}")


def cost() -> None:
    from pydrake.systems.analysis import Simulator

    from systems.ground_monitor import GroundMonitor
    from systems.ground_plane import GroundPlane
    from systems.marker_monitor import MarkerMonitor
    from systems.shoe import ShoeModel

    sys_path = str(REPO)
    import sys

    if sys_path not in sys.path:
        sys.path.insert(0, sys_path)
    from tests.systems.treadmill_walk import treadmill_walk

    shoes = {leg: ShoeModel.default(leg) for leg in ("left", "right")}
    walk = treadmill_walk(0.0, noise_m=0.0005, seconds=20.0)
    ground, markers = GroundMonitor(shoes, GroundPlane.from_slope(0.0)), MarkerMonitor(shoes)
    gx = np.array(ground.CreateDefaultContext().get_discrete_state(0).value())
    mx = np.array(markers.CreateDefaultContext().get_discrete_state(0).value())
    for name, call in (("ground step", lambda k: ground.step(gx, walk.frames[k], walk.gait[k])),
                       ("marker step", lambda k: markers.step(mx, walk.frames[k]))):
        times = []
        for k in range(2000):
            t0 = time.perf_counter()
            call(k)
            times.append(time.perf_counter() - t0)
        print(f"{name}: median {np.median(times) * 1e6:.2f} us per control step (compiled, "
              "both legs)")
    for system in (ground, markers):
        sim = Simulator(system)
        ctx = sim.get_mutable_context()
        times = []
        for k in range(2000):
            system.GetInputPort("markers").FixValue(ctx, walk.frames[k])
            if system is ground:
                system.GetInputPort("gait").FixValue(ctx, walk.gait[k])
            t0 = time.perf_counter()
            sim.AdvanceTo(k * 0.01 + 1e-9)
            times.append(time.perf_counter() - t0)
        print(f"{system.get_name()} block: median {np.median(times[10:]) * 1e6:.1f} us per step "
              "(port reads, kernel, output writes, Drake's step)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--participants", nargs="+", default=["P01", "P03", "P05"])
    parser.add_argument("--seconds", type=float, default=40.0)
    args = parser.parse_args()
    walks(args.participants, args.seconds)
    recordings()
    cost()


if __name__ == "__main__":
    main()
