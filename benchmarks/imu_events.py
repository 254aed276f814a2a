"""Gait events from a foot-worn IMU (``systems/imu/gait_events.py``) against the true events:
the share within 10 / 20 / 30 ms, bias, worst error, missed and extra events, per event kind.

Run: ``.venv/bin/python benchmarks/imu_events.py [--seconds 40] [--loop] [--no-recordings]``.
Four sources, each read by the Xsens MTw Awinda and the Bosch BMI270 presets at their datasheet
noise (1x), through the same detector with its default (not fitted) thresholds:

1. **analytic walks** (``systems/imu/analytic_walk.py``: exact motion and derivatives; the
   template's toe-off and heel strike as truth): 0.7 and 1.2 m/s on a treadmill at -5, 0,
   +5 deg, 20 strides;
2. **the simulated walker** (P01 unstimulated, the walk and truth of ``benchmarks/events.py``:
   ``walker_run``, its true events and its dragged toe-offs left out), 0.7 and 1.2 m/s at -5,
   0, +5 deg: the IMU synthesised from its markers (``imu_from_markers``: the rigid fit, the
   10 Hz zero-lag differentiating filter, the sensor model), as ``benchmarks/imu_clearance.py``
   does;
3. **in the loop** (``--loop``): the protocol's FES OFF scenarios with ``gait_phase_source:
   imu`` simulated whole (``fesdiagram simulate``'s diagram: the walker's foot kinematics, whose
   motion is 20 ms older than its markers, docs/imu.md "In the loop", into the sensors and the
   detector), the log's phase events against its true events;
4. **real recordings** with three shoe markers on a leg (the legs of
   ``benchmarks/imu_clearance.py``'s ``recorded_legs``): the synthetic IMU of the session shoe,
   after 3 s of synthetic standing; the annotated events as truth where the recording has them
   (Qualisys.c3d), else the marker detector's events (labelled so: an agreement, not an
   accuracy).

Detected time = the sample at which the port shows the event (one period after the tick that
decided it), as ``benchmarks/events.py``. Events before each leg's first detected heel strike
are lock-on and left out; an extra detection counts within the span of the true events.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from events import walker_dragged_toe_offs, walker_run  # noqa: E402

from fesdiagram.analysis.events import (  # noqa: E402
    Accuracy,
    EventMatch,
    accuracy,
    evaluated,
    match_times,
)
from fesdiagram.studies.event_validation import ANNOTATED_RECORDINGS, lock_on_s  # noqa: E402
from systems.imu.analytic_walk import AnalyticWalk, AnalyticWalkParams  # noqa: E402
from systems.imu.from_markers import imu_from_markers  # noqa: E402
from systems.imu.gait_events import ImuGaitEventParams, ImuGaitEvents  # noqa: E402
from systems.imu.sensor import simulate_imu  # noqa: E402
from systems.imu.spec import BMI270, MTW_AWINDA, ImuSpec, SensorMount  # noqa: E402
from systems.markers import LEGS  # noqa: E402
from systems.shoe import ShoeModel  # noqa: E402

PERIOD_S = 0.01
PRESETS: tuple[ImuSpec, ...] = (MTW_AWINDA, BMI270)
PRESET_NAMES = {MTW_AWINDA: "mtw_awinda", BMI270: "bmi270"}
"""The scenario's ``imu.preset`` of each."""
KINDS: tuple[tuple[str, int], ...] = (("heel_strike", 3), ("toe_off", 2))
SLOW = {"speed_m_s": 0.7, "stride_s": 1.55, "foot_flat_s": 0.35}
"""The analytic walk at 0.7 m/s (``benchmarks/imu_clearance.py``'s)."""
STANDING_S = 3.0
WINDOW_S = 0.020


def detected_times(imu: np.ndarray, tick_t: np.ndarray, mount: SensorMount, spec: ImuSpec,
                   leg: str = "right") -> dict[str, np.ndarray]:
    """Times [s] at which the detector's ports show each event, for ``imu`` (S, 6) whose tick
    ``j`` ends at ``tick_t[j]``."""
    rows = ImuGaitEvents(leg, mount, ImuGaitEventParams(rate_hz=spec.rate_hz)).run(imu)
    shown = tick_t + PERIOD_S
    return {kind: shown[rows[:, col] > 0] for kind, col in KINDS}


def matches(det: dict[str, np.ndarray], truth: dict[str, np.ndarray],
            skip: dict[str, tuple[float, ...]] | None = None) -> dict[str, EventMatch]:
    """Detected vs true events per kind, lock-on (before the first detected heel strike) and
    ``skip`` left out."""
    start = lock_on_s(det["heel_strike"])
    skip = skip or {}
    return {kind: evaluated(match_times(det[kind], truth[kind]), lock_on_s=start,
                            excluded_s=skip.get(kind, ())) for kind, _ in KINDS}


def analytic(spec: ImuSpec, speed: float, slope: float, seed: int) -> dict[str, EventMatch]:
    extra = SLOW if speed < 1.0 else {}
    walk = AnalyticWalk(AnalyticWalkParams(slope_deg=slope, treadmill=True, **extra),
                        strides=20, seed=seed)
    k = spec.samples_per_tick(PERIOD_S)
    tick_t = np.arange(int(walk.duration_s / PERIOD_S)) * PERIOD_S
    t = (tick_t[:, None] + (np.arange(k) - (k - 1)) / spec.rate_hz).ravel()
    mount = SensorMount.on_instep(ShoeModel.default("right"))
    imu = simulate_imu(walk.trajectory(t).port_rows(), spec, mount, seed)
    det = detected_times(imu, tick_t, mount, spec)
    return matches(det, {"heel_strike": walk.heel_strike_s, "toe_off": walk.toe_off_s})


def synthetic_leg(t: np.ndarray, markers: np.ndarray, shoe: ShoeModel, leg: str, spec: ImuSpec,
                  seed: int, *, standing: tuple[int, float] | None = None,
                  ground_velocity=(0.0, 0.0, 0.0)) -> dict[str, np.ndarray]:
    """The detector on the synthetic IMU of ``leg``'s shoe made from ``markers``."""
    mount = SensorMount.on_instep(shoe)
    synth = imu_from_markers(t, markers, shoe, leg, mount, spec, seed, standing=standing,
                             ground_velocity_m_s=ground_velocity)
    return detected_times(synth.imu, synth.tick_t, mount, spec, leg)


def walker(markers: np.ndarray, events: np.ndarray, spec: ImuSpec, seed: int
           ) -> list[dict[str, EventMatch]]:
    t = np.arange(len(markers)) * PERIOD_S
    out = []
    for j, leg in enumerate(LEGS):
        det = synthetic_leg(t, markers, ShoeModel.default(leg), leg, spec, seed + j)
        truth = {"heel_strike": t[events[:, 3 * j] > 0.5], "toe_off": t[events[:, 3 * j + 1] > 0.5]}
        skip = {"toe_off": walker_dragged_toe_offs(markers, events, leg)}
        out.append(matches(det, truth, skip))
    return out


def recordings(spec: ImuSpec, seed: int) -> list[tuple[str, dict[str, EventMatch]]]:
    """Every recorded leg with a session shoe and annotated events (``recorded_legs``)."""
    from fesdiagram.studies.imu_accuracy import recorded_legs

    out = []
    for i, leg in enumerate(recorded_legs(ROOT / "tests" / "data")):
        if not leg.swings:
            continue
        det = synthetic_leg(leg.t, leg.markers, leg.shoe, leg.leg, spec, seed + i,
                            standing=(leg.frame, STANDING_S))
        truth = {"toe_off": np.array([a for a, _ in leg.swings]),
                 "heel_strike": np.array([b for _, b in leg.swings])}
        annotated = Path(leg.source).name in {r.file for r in ANNOTATED_RECORDINGS
                                               if r.events_from == "annotations"}
        what = "annotated" if annotated else "vs the marker detector"
        out.append((f"{leg.source} {leg.leg} ({what})", matches(det, truth)))
    return out


def in_the_loop(spec_name: str, speed: float, slope: float, seconds: float
                ) -> list[dict[str, EventMatch]]:
    """The protocol's FES OFF scenario at ``speed`` and ``slope`` with the gait phase from the
    IMU (preset ``spec_name``), simulated: each leg's logged events against its true ones."""
    from fesdiagram.runs.core import run_to_end
    from fesdiagram.scenario.loading import load_scenario
    from fesdiagram.scenario.schema import PROTOCOL_DIR

    slopes = {-5.0: "decline5", 0.0: "level", 5.0: "incline5"}
    text = (PROTOCOL_DIR / f"off_{speed}ms_{slopes[slope]}.yaml").read_text()
    scenario = load_scenario(text=text + f"gait_phase_source: imu\nimu: {{preset: {spec_name}}}\n")
    scenario.duration_s = seconds
    log, _ = run_to_end(scenario)
    t = log["t"]
    return [matches({k: t[log[f"{leg}/{k}"] > 0] for k, _ in KINDS},
                    {k: t[log[f"true/{leg}/{k}"] > 0] for k, _ in KINDS}) for leg in LEGS]


def row(label: str, kind: str, a: Accuracy) -> str:
    within = " ".join(f"{w:5.0%}" if np.isfinite(w) else "    -" for w in a.within)
    bias = f"{a.bias_s * 1e3:+6.1f}" if a.count else "     -"
    worst = f"{a.worst_s * 1e3:6.1f}" if a.count else "     -"
    return (f"  {label:<62} {kind:<11} {a.count:>3} {within}   {bias} {worst}  "
            f"{a.missed:>2} {a.extra:>2}")


def header() -> str:
    return (f"  {'':<62} {'event':<11} {'n':>3} {'10ms':>5} {'20ms':>5} {'30ms':>5}   "
            f"{'bias':>6} {'worst':>6}  mi ex")


def pooled(parts: list[dict[str, EventMatch]], kind: str) -> Accuracy:
    return accuracy([p[kind] for p in parts], WINDOW_S)


def cost(ticks: int = 20000) -> dict[str, float]:
    """Median [us] over 5 runs of: the compiled kernel's call per tick (one foot, 100 Hz), and
    the block's whole update through Drake (its discrete update event)."""
    import time

    from systems.imu import gait_events_kernel as kernel

    walk = AnalyticWalk(AnalyticWalkParams(), strides=20, seed=1)
    mount = SensorMount.on_instep(ShoeModel.default("right"))
    t = np.arange(ticks) * PERIOD_S % walk.duration_s
    imu = simulate_imu(walk.trajectory(t).port_rows(), MTW_AWINDA, mount, 1)
    block = ImuGaitEvents("right", mount)
    config = block._config
    kernel_us, update_us = [], []
    for _ in range(5):
        x = np.array(kernel.initial_state())
        start = time.perf_counter()
        for j in range(ticks):
            kernel.events_tick(x, imu[j], config)
        kernel_us.append((time.perf_counter() - start) / ticks * 1e6)
        context = block.CreateDefaultContext()
        port = block.GetInputPort("imu")
        start = time.perf_counter()
        for j in range(2000):
            port.FixValue(context, imu[j])
            context.SetDiscreteState(block.EvalUniquePeriodicDiscreteUpdate(context))
        update_us.append((time.perf_counter() - start) / 2000 * 1e6)
    return {"kernel call per tick": float(np.median(kernel_us)),
            "block update (FixValue + discrete update)": float(np.median(update_us))}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=40.0, help="walker seconds (40)")
    parser.add_argument("--no-recordings", action="store_true", help="skip the real recordings")
    parser.add_argument("--loop", action="store_true",
                        help="also the closed diagram (FES OFF, both speeds, three slopes)")
    args = parser.parse_args()
    print("share within 10 / 20 / 30 ms, bias and worst [ms], missed / extra; "
          "target: >= 95 % within 20 ms, |bias| <= 10 ms, 0 missed, 0 extra")
    cases = [(speed, slope) for speed in (0.7, 1.2) for slope in (-5.0, 0.0, 5.0)]
    walks = {case: walker_run(*case, args.seconds) for case in cases}
    for spec in PRESETS:
        print(f"\n{spec.name}, 1x noise")
        print(header())
        for title, runs in (
            ("analytic", [(f"analytic {s} m/s {a:+.0f} deg", [analytic(spec, s, a, i)])
                          for i, (s, a) in enumerate(cases)]),
            ("walker", [(f"walker {s} m/s {a:+.0f} deg", walker(*walks[(s, a)], spec, 20 + i))
                        for i, (s, a) in enumerate(cases)]),
            ("in the loop", [] if not args.loop else
             [(f"loop {s} m/s {a:+.0f} deg", in_the_loop(PRESET_NAMES[spec], s, a, args.seconds))
              for s, a in cases]),
            ("recordings", [] if args.no_recordings else
             [(label, [m]) for label, m in recordings(spec, 40)]),
        ):
            everything = []
            for label, parts in runs:
                everything.extend(parts)
                for kind, _ in KINDS:
                    print(row(label, kind, pooled(parts, kind)))
            if everything:
                for kind, _ in KINDS:
                    print(row(f"pooled ({title})", kind, pooled(everything, kind)))
    print("\ndetector cost per tick and foot [us] (median of 5):")
    for label, us in cost().items():
        print(f"  {label:<45} {us:.2f}")


if __name__ == "__main__":
    main()
