"""Gait-event accuracy of the phase estimator: real recordings and the simulated walker.

Run: ``.venv/bin/python benchmarks/events.py [--seconds 40]``. Prints, per recording in
tests/data that carries annotated events (``fesdiagram/studies/event_validation.py`` lists
them) and per walker condition (0.7 and 1.2 m/s, slopes -5, 0, +5 deg, against the walker's
``true_events``), for each method (``pp2_velocity``, the paper's, the "before" column;
``adaptive_velocity``, the default, "after"): the share of heel strikes and toe-offs within
10 / 20 / 30 ms (20 ms replaced by 1.5 source frames below 75 Hz), bias (mean error, + =
detected late), worst error, missed and extra events; then the detector's cost per step (one
compiled kernel call, the block's update minus its Drake overhead).

``--late-toe-offs`` prints the walker's toe-offs outside 20 ms with PP2's motion around them.
``--cross-validate`` prints instead the leave-one-recording-out table of the parameters the
detector fits: per recording, the accuracy with them chosen on all recordings beside the accuracy
with them chosen without that recording (docs/blocks/gait_phase.md, "Cross-validated accuracy").

Detected time = the sample at which the port shows the event (one period after the frame that
decided it), the convention of ``fesdiagram replay``'s event table. Reference events in the
first 0.3 s or before the leg's first detected heel strike are left out (lock-on), as are the
annotations shown wrong (``AnnotatedRecording.wrong``) and the walker's dragged toe-offs
(:func:`walker_dragged_toe_offs`); docs/blocks/gait_phase.md gives the evidence.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fesdiagram.analysis.events import (  # noqa: E402
    Accuracy,
    EventMatch,
    accuracy,
    evaluated,
    match_times,
    moving_forward_before,
)
from fesdiagram.studies.event_validation import (  # noqa: E402
    ANNOTATED_RECORDINGS,
    FITTED,
    KINDS,
    cross_validate,
    detected_times,
    load_walk,
    lock_on_s,
    plate_checks,
    walk_accuracy,
)
from systems.channels import CONTROL_PERIOD_S  # noqa: E402
from systems.gait_phase import GaitPhaseEstimator, GaitPhaseParams  # noqa: E402
from systems.markers import LEGS, MARKER_PORT_SIZE  # noqa: E402

DATA = ROOT / "tests" / "data"
WALKER_DRAGGED_FRAMES = 3
"""A walker true toe-off preceded by this many samples of PP2 moving forward relative to the
pelvis is left out: the walker kept its toe part "on the belt" while the shoe already swung
forward (docs/blocks/gait_phase.md, "The walker's true events")."""
METHODS = {
    "before (pp2_velocity)": "pp2_velocity",
    "after (adaptive_velocity)": "adaptive_velocity",
}


def walker_run(speed: float, slope: float, seconds: float, seed: int = 1):
    """(markers (N, MARKER_PORT_SIZE), true_events (N, 6)) of P01 unstimulated, one row per
    period."""
    from systems.plant import Treadmill, load_participant, record_unstimulated_walk

    return record_unstimulated_walk(
        load_participant("P01"), Treadmill(speed, slope), seconds, seed=seed
    )


def walker_dragged_toe_offs(markers: np.ndarray, events: np.ndarray, leg: str) -> tuple[float, ...]:
    """The leg's true toe-offs [s] that the walker declared after its shoe had already moved
    forward relative to the pelvis for :data:`WALKER_DRAGGED_FRAMES` samples."""
    from systems.markers import marker_slice

    j = LEGS.index(leg)
    t = np.arange(len(markers)) * CONTROL_PERIOD_S
    prefix = "L" if leg == "left" else "R"
    pelvis = 0.5 * (markers[:, marker_slice("LASI").start] + markers[:, marker_slice("RASI").start])
    toe = markers[:, marker_slice(prefix + "PP2").start] - pelvis
    return moving_forward_before(
        toe, t[events[:, 3 * j + 1] > 0.5], CONTROL_PERIOD_S, WALKER_DRAGGED_FRAMES
    )


def walker_matches(
    markers: np.ndarray, events: np.ndarray, params: GaitPhaseParams
) -> dict[str, EventMatch]:
    """Detected vs the walker's true events (flag sample times), from each leg's first detected
    heel strike on (lock-on, as for the recordings), dragged toe-offs left out."""
    t = np.arange(len(markers)) * CONTROL_PERIOD_S
    out = {}
    for j, leg in enumerate(LEGS):
        det = detected_times(markers, leg, params)
        lock_on = lock_on_s(det["heel_strike"])
        for kind, offset in (("heel_strike", 0), ("toe_off", 1)):
            true = t[events[:, 3 * j + offset] > 0.5]
            m = match_times(det[kind], true)
            skip = walker_dragged_toe_offs(markers, events, leg) if kind == "toe_off" else ()
            out[f"{leg}/{kind}"] = evaluated(m, lock_on_s=lock_on, excluded_s=skip)
    return out


def _row(name: str, kind: str, a: Accuracy, tol: float) -> str:
    within = " ".join(f"{w:5.0%}" if np.isfinite(w) else "    -" for w in a.within)
    return (
        f"  {name:<30} {kind:<11} {a.count:>3} {within}   {a.bias_s * 1e3:+6.1f} "
        f"{a.worst_s * 1e3:6.1f}  {a.missed:>2} {a.extra:>2}   (window {tol * 1e3:.0f} ms)"
    )


def _header() -> str:
    return (
        f"  {'':<30} {'event':<11} {'n':>3} {'10ms':>5} {'20ms*':>5} {'30ms':>5}   "
        f"{'bias':>6} {'worst':>6}  mi ex"
    )


def cost_per_step(steps: int = 20000) -> dict[str, float]:
    """Mean wall time [us] of one compiled kernel call, per method, over walker-like frames."""
    markers, _ = walker_run(1.2, 0.0, 4.0)
    out = {}
    for label, method in METHODS.items():
        est = GaitPhaseEstimator("right", GaitPhaseParams(method=method))
        x = np.array(est.CreateDefaultContext().get_discrete_state(0).value())
        step, config, layout = est._gait_step, est._config, est._layout
        frames = np.ascontiguousarray(np.resize(markers, (steps, MARKER_PORT_SIZE)))
        step(x, frames[0], config, layout)  # compiled already; warm the caches
        start = time.perf_counter()
        for k in range(steps):
            step(x, frames[k], config, layout)
        out[label] = (time.perf_counter() - start) / steps * 1e6
        # the block's update callback as the diagram calls it (input port read, state view,
        # kernel, output group writes), the input fixed to one frame per batch of 50 steps
        ctx = est.CreateDefaultContext()
        port = est.GetInputPort("markers")
        xd = ctx.get_discrete_state().Clone()
        n = steps // 4
        start = time.perf_counter()
        for k in range(0, n, 50):
            port.FixValue(ctx, frames[k])
            for _ in range(50):
                est._update(ctx, xd)
        # minus the FixValue calls, timed alone
        middle = time.perf_counter()
        for k in range(0, n, 50):
            port.FixValue(ctx, frames[k])
        fix = time.perf_counter() - middle
        out[label + ", block update"] = (middle - start - fix) / n * 1e6
    return out


def _cv_cell(a: Accuracy) -> str:
    return (f"{a.count:>2} {a.within[1]:4.0%} {a.bias_s * 1e3:+6.1f} {a.worst_s * 1e3:5.1f} "
            f"{a.missed}/{a.extra}")


def print_cross_validation() -> None:
    """The leave-one-recording-out table: per recording and event kind, the accuracy with the
    fitted parameters chosen on every recording ("all-in") and chosen without it ("held out"),
    the gap, and whether the held-out figure meets the target."""
    start = time.perf_counter()
    all_in, validations = cross_validate(DATA)
    names = ", ".join(p.name for p in FITTED)
    shipped = GaitPhaseParams()
    print(f"leave-one-recording-out cross-validation of the fitted parameters ({names})")
    def fmt(values: dict) -> str:
        return "(" + ", ".join(f"{values[p.name]:g}" for p in FITTED) + ")"

    print(f"shipped defaults {fmt({p.name: getattr(shipped, p.name) for p in FITTED})}, all-in "
          f"fit {fmt(all_in)}; per event kind: n, share within the window, bias and worst [ms], "
          "missed/extra")
    print(f"  {'recording':<38} {'event':<11} {'shipped defaults':<26} {'all-in':<26} "
          f"{'held out':<26} gap   target  held-out fit")
    for v in validations:
        w = v.walk
        label = f"{w.spec.name} ({w.rate_hz:g} Hz{'' if w.heel else ', no heel'})"
        default = walk_accuracy(w, shipped)
        for kind, _ in KINDS:
            a, b = v.all_in_accuracy[kind], v.held_out_accuracy[kind]
            if not v.referenced()[kind]:
                print(f"  {label:<38} {kind:<11} (no reference event: {_no_reference(w)})")
                continue
            gap = (b.within[1] - a.within[1]) * 100
            ok = "ok" if v.meets_target()[kind] else "MISSED"
            print(f"  {label:<38} {kind:<11} {_cv_cell(default[kind]):<26} {_cv_cell(a):<26} "
                  f"{_cv_cell(b):<26} {gap:+4.0f}%  {ok:<7} {fmt(v.held_out)}")
    print(f"  (windows: 20 ms, 1.5 frames below 75 Hz; target share {0.95:.0%} with a heel "
          f"marker, {0.90:.0%} without; {time.perf_counter() - start:.0f} s)")
    print_plate_checks(validations)


def _no_reference(walk) -> str:
    if walk.spec.events_from == "force_plates":
        return "no plate's event of this kind made wholly on the plate; see the reader's notes"
    return "none annotated"


def print_plate_checks(validations) -> None:
    """The same detector (each recording's held-out fit) scored against the force plates'
    events where the file has plates, and how far each annotation is from its plate event."""
    print("against the force plates (systems/mocap/force_plates.py: Fz through 20 N, one foot's "
          "heel end on the plate at a strike, its toe end at a foot off), held-out fit; "
          "annotated - plate [ms] per plate event")
    for check in plate_checks(DATA, validations):
        w = check.walk
        label = f"{w.spec.name} ({w.rate_hz:g} Hz{'' if w.heel else ', no heel'})"
        for kind, _ in KINDS:
            a = check.accuracy[kind]
            diffs = " ".join(
                "-" if annotated is None else f"{(annotated - plate) * 1e3:+.0f}"
                for leg, k, plate, annotated in check.agreement if k == kind
            )
            if a.count + a.missed == 0:
                print(f"  {label:<38} {kind:<11} (no plate event)")
                continue
            if not check.annotated:
                diffs = "(no annotations: the plates are its reference)"
            print(f"  {label:<38} {kind:<11} {_cv_cell(a):<26} annotated - plate: {diffs or '-'}")


def print_late_toe_offs(seconds: float, window_s: float = 0.020) -> None:
    """Every walker toe-off detected more than ``window_s`` from the true one, with PP2's lab
    x velocity [m/s] (the pelvis is held at X = 0) on the eight samples from three before the
    true toe-off and its height [mm]: what the shoe does there (docs/blocks/gait_phase.md,
    "Why, toe-off by toe-off")."""
    from systems.markers import marker_slice

    params = GaitPhaseParams()
    for speed in (0.7, 1.2):
        for slope in (-5.0, 0.0, 5.0):
            markers, events = walker_run(speed, slope, seconds)
            t = np.arange(len(markers)) * CONTROL_PERIOD_S
            for j, leg in enumerate(LEGS):
                det = detected_times(markers, leg, params)
                skip = walker_dragged_toe_offs(markers, events, leg)
                pp2 = markers[:, marker_slice(("L" if leg == "left" else "R") + "PP2")]
                for true in t[events[:, 3 * j + 1] > 0.5]:
                    if true < lock_on_s(det["heel_strike"]) or np.any(np.isclose(skip, true)):
                        continue
                    error = det["toe_off"][np.argmin(abs(det["toe_off"] - true))] - true
                    if abs(error) <= window_s + 1e-9:
                        continue
                    i = int(round(true / CONTROL_PERIOD_S))
                    vx = np.diff(pp2[i - 4:i + 5, 0]) / CONTROL_PERIOD_S
                    print(f"  {speed} m/s {slope:+.0f} deg {leg:<5} true {true:6.2f} s "
                          f"error {error * 1e3:+4.0f} ms  PP2 vx {np.round(vx, 2)}  "
                          f"z {np.round(pp2[i - 3:i + 5, 2] * 1e3, 1)}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=40.0, help="walker seconds (40)")
    parser.add_argument("--cross-validate", action="store_true",
                        help="leave-one-recording-out table of the fitted parameters only")
    parser.add_argument("--late-toe-offs", action="store_true",
                        help="the walker's toe-offs detected > 20 ms late, with PP2's motion")
    args = parser.parse_args()
    if args.late_toe_offs:
        print_late_toe_offs(args.seconds)
        return
    if args.cross_validate:
        print_cross_validation()
        return
    print("share within 10 / 20* / 30 ms (*: 1.5 frames below 75 Hz), bias and worst [ms], "
          "missed / extra")
    for label, method in METHODS.items():
        params = GaitPhaseParams(method=method)
        print(f"\n{label}")
        print(_header())
        for spec in ANNOTATED_RECORDINGS:
            walk = load_walk(spec, DATA)
            for kind, a in walk_accuracy(walk, params).items():
                print(_row(f"{spec.file} ({walk.rate_hz:g} Hz)", kind, a, walk.window_s))
        for speed in (0.7, 1.2):
            for slope in (-5.0, 0.0, 5.0):
                markers, events = walker_run(speed, slope, args.seconds)
                matches = walker_matches(markers, events, params)
                for kind, _ in KINDS:
                    a = accuracy([m for k, m in matches.items() if k.endswith(kind)], 0.020)
                    print(_row(f"walker {speed} m/s {slope:+.0f} deg", kind, a, 0.020))
    print("\ndetector cost per step [us] (the compiled kernel call; the block's whole update):")
    for label, us in cost_per_step().items():
        print(f"  {label:<45} {us:.2f}")


if __name__ == "__main__":
    main()
