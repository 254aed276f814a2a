"""Pre-flight checks of a hardware run, before the operator types 'start'.

``fesdiagram run --hardware`` runs them after the scenario is loaded and before the banner's
question (``docs/hardware.md``, "Pre-flight checks"); any FAIL refuses to start (exit 2) unless
``--force-start``. They use their own marker client and stimulator backend (made from the same
station config, started and stopped here), so the run itself starts as it always did:

1. **marker rate**: frames arriving over a ``window_s`` (2 s) window at ``min_rate_hz`` or more;
2. **layout markers**: every marker of the layout (``systems/markers.py``) seen in the window
   (for a ``c3d:`` stream, markers the recording never carries are named but do not fail);
3. **shoe fit** per leg: the run's shoe model registered to every frame of the window with at
   least 3 shoe markers; the 95th percentile of its RMS residual below the clearance
   estimator's ``residual_threshold_m`` (5 mm), and at least 3 markers in 95 % of the frames;
4. **marker labels**: the run's marker monitor (``systems/marker_monitor.py``) over the window:
   no marker slipped on its shoe, no labels exchanged (toe and heel, across the shoes, the two
   shoes); a finding names the markers;
5. **ground plane**: a belt plane for the scenario's slope (the session file's ground
   calibration, or for a ``c3d:`` stream the recording's own session calibration);
6. **ground slope**: that plane checked against the walk, by the run's ground monitor
   (``systems/ground_monitor.py``: the slope of the feet's foot-flat path along the belt, each
   stance of the window) or, for a participant standing still, the soles' tilt against it; the
   message names the measured and the expected slope. A window with neither (too short, an
   overground walk) says so and passes: the run's monitor checks every stance;
7. **stimulator**: the device answers Ml_init on its port (opened, stopped, closed again).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from fesdiagram.errors import UserInputError
from fesdiagram.lab.static_pose import collect_window
from systems.channels import CONTROL_PERIOD_S
from systems.markers import (
    ANKLE_MARKER_LABELS,
    LEGS,
    MARKER_LABELS,
    NUM_MARKERS,
    foot_marker_indices,
)

FIRST_FRAME_TIMEOUT_S = 5.0


@dataclass(frozen=True)
class PreflightLimits:
    """Thresholds of the pre-flight checks (the paper gives none; each is named here).

    window_s: length of the marker window [s] (2 s). min_rate_hz: slowest acceptable marker
    rate [Hz]; 90 Hz = 90 % of the 100 Hz control rate (a step without a new frame reuses the
    previous one). shoe_residual_m: 95th-percentile RMS rigid-fit residual [m] a shoe may have,
    the clearance estimator's 5 mm. fit_fraction: fraction of the window's frames in which a
    shoe must have the 3 markers a fit needs (0.95).
    """

    window_s: float = 2.0
    min_rate_hz: float = 90.0
    shoe_residual_m: float = 0.005
    fit_fraction: float = 0.95
    still_m: float = 0.003
    """Standing still: every shoe marker within this of its mean over the window [m] (the
    ground calibration's limit for a still pose, ``GroundCalibrationLimits``)."""

    def __post_init__(self) -> None:
        if not (0.2 <= self.window_s <= 30.0):
            raise ValueError(f"window_s: got {self.window_s}, must be in [0.2, 30] s")
        if not (1.0 <= self.min_rate_hz <= 1000.0):
            raise ValueError(f"min_rate_hz: got {self.min_rate_hz}, must be in [1, 1000] Hz")
        if not (0.0 < self.shoe_residual_m <= 0.05):
            raise ValueError(
                f"shoe_residual_m: got {self.shoe_residual_m}, must be in (0, 0.05] m"
            )
        if not (0.0 < self.fit_fraction <= 1.0):
            raise ValueError(f"fit_fraction: got {self.fit_fraction}, must be in (0, 1]")


@dataclass(frozen=True)
class Check:
    """One line of the list: its name, PASS or not, and what was measured against what."""

    name: str
    passed: bool
    detail: str

    def line(self) -> str:
        return f"  {'PASS' if self.passed else 'FAIL'}  {self.name:<15} {self.detail}"


def marker_checks(
    frames: np.ndarray,
    span_s: float,
    shoes: dict[str, Any],
    limits: PreflightLimits,
    *,
    not_recorded: tuple[str, ...] = (),
) -> list[Check]:
    """Checks 1-3 on a window of frames (``shoes``: the run's ``{leg: ShoeModel}``).

    ``not_recorded``: layout markers a ``c3d:`` recording never carries (a public recording
    without MTP5, say); their absence is reported but does not fail the check, since no
    labelling in the lab can fix a file. A live stream has none: every marker must be seen."""
    n = len(frames)
    rate = n / span_s if span_s > 0 else 0.0
    checks = [Check(
        "marker rate", rate >= limits.min_rate_hz,
        f"{rate:.1f} Hz over {span_s:.1f} s (need >= {limits.min_rate_hz:g} Hz)",
    )]
    seen = np.isfinite(frames.reshape(n, NUM_MARKERS, 3)).all(axis=2).any(axis=0) if n else (
        np.zeros(NUM_MARKERS, dtype=bool)
    )
    missing = [MARKER_LABELS[i] for i in range(NUM_MARKERS) if not seen[i]]
    failing = [m for m in missing if m not in not_recorded and m not in ANKLE_MARKER_LABELS]
    if not missing:
        detail = f"all {NUM_MARKERS} mapped"
    elif failing:
        detail = f"never seen: {', '.join(failing)}"
    else:
        absent = [m for m in missing if m in not_recorded]
        optional = [m for m in missing if m not in not_recorded]  # the ankle markers
        detail = f"{NUM_MARKERS - len(missing)} of {NUM_MARKERS} mapped" + "".join(
            f"; {what}: {', '.join(labels)}"
            for what, labels in (("not in the recording", absent),
                                 ("optional, not seen", optional)) if labels
        )
    checks.append(Check("layout markers", not failing, detail))
    for leg in LEGS:
        shoe = shoes[leg]
        pts = frames.reshape(n, NUM_MARKERS, 3)[:, list(foot_marker_indices(leg)), :]
        residuals = []
        for frame in pts:
            try:
                residuals.append(shoe.register(frame).residual_m)
            except ValueError:  # fewer than 3 markers in this frame
                continue
        fitted = len(residuals) / n if n else 0.0
        if not residuals:
            checks.append(Check(f"shoe fit {leg}", False, "no frame with 3 shoe markers"))
            continue
        p95 = float(np.percentile(residuals, 95))
        ok = p95 < limits.shoe_residual_m and fitted >= limits.fit_fraction
        checks.append(Check(
            f"shoe fit {leg}", ok,
            f"p95 residual {p95 * 1e3:.1f} mm (need < {limits.shoe_residual_m * 1e3:g} mm), "
            f"fitted in {fitted:.0%} of frames (need >= {limits.fit_fraction:.0%})",
        ))
    return checks


def at_control_rate(frames: np.ndarray, span_s: float) -> np.ndarray:
    """The window's frames at the control period (the rate the run's monitors step at): the
    newest frame at each 10 ms over ``span_s`` (a faster stream thinned, a slower one
    repeated, as the run's steps see them)."""
    n = len(frames)
    steps = max(1, int(round(span_s / CONTROL_PERIOD_S)))
    if n == 0:
        return frames
    index = np.minimum(n - 1, (np.arange(steps) * n) // steps)
    return np.ascontiguousarray(frames[index], dtype=float)


def marker_label_check(frames: np.ndarray, span_s: float, shoes: dict[str, Any],
                       params: Any) -> Check:
    """Check 4: the marker monitor (its :class:`~systems.marker_monitor.MarkerMonitorParams`
    ``params``) over the window at the control rate."""
    from systems.marker_monitor import MarkerMonitor

    found = MarkerMonitor(shoes, params).run(at_control_rate(frames, span_s))
    residual = ", ".join(
        f"{leg} {v * 1e3:.1f} mm" if np.isfinite(v) else f"{leg} -"
        for leg, v in found.median_residual_m.items()
    )
    texts = found.texts()
    if texts:
        return Check("marker labels", False,
                     f"{'; '.join(texts)} (median shoe fit residual {residual})")
    return Check("marker labels", True,
                 f"no slipped or exchanged marker (median shoe fit residual {residual})")


def ground_walk_check(frames: np.ndarray, span_s: float, shoes: dict[str, Any], plane: Any,
                      where: str, *, gait: Any, params: Any,
                      limits: PreflightLimits = PreflightLimits()) -> Check:  # noqa: B008
    """Check 6: the run's ``plane`` (a :class:`~systems.ground_plane.GroundPlane`, from
    ``where``) against the walk in the window: the ground monitor (its
    :class:`~systems.ground_monitor.GroundMonitorParams` ``params``) over the window with the
    gait phase of the run's detector (:class:`~systems.gait_phase.GaitPhaseParams` ``gait``),
    else, for shoes standing still, their soles' tilt."""
    from systems.gait_phase import GaitPhaseEstimator
    from systems.ground_monitor import GroundMonitor

    steps = at_control_rate(frames, span_s)
    if not len(steps):
        return Check("ground slope", False, "no marker frame to check the belt with")
    phases = [GaitPhaseEstimator(leg, gait).detect(steps) for leg in LEGS]
    columns = [phases[0][:, 0], phases[1][:, 0], phases[0][:, 1], phases[1][:, 1]]
    found = GroundMonitor(shoes, plane, params).run(steps, np.column_stack(columns))
    expected = f"the run's ground plane ({where}) is at {plane.slope_deg():+.1f} deg"
    tolerance = params.max_slope_error_deg
    if found.decided:
        error = found.median_error_deg()
        n = len(found.decided)
        detail = (f"the feet in foot flat ({n} stance{'s' if n != 1 else ''}) show the belt at "
                  f"{found.belt_slope_deg():+.1f} deg; {expected} (need within "
                  f"{tolerance:g} deg)")
        ok = abs(error) <= tolerance and not found.mismatch
        return Check("ground slope", ok, detail + ("" if ok else "; set the treadmill to the "
                                                   "scenario's slope, or calibrate the ground"))
    standing = _standing_slope(frames, shoes, limits)
    if standing is not None:
        error = standing - plane.slope_deg()
        ok = abs(error) <= tolerance
        return Check("ground slope", ok, (
            f"the shoes standing still show the belt at {standing:+.1f} deg; {expected} (need "
            f"within {tolerance:g} deg)" + ("" if ok else "; set the treadmill to the "
                                            "scenario's slope, or calibrate the ground")))
    return Check("ground slope", True, (
        f"not measured: no foot-flat stance on a moving belt and no still pose in the window "
        f"({span_s:.1f} s); the run checks every stance ({expected})"))


def _standing_slope(frames: np.ndarray, shoes: dict[str, Any],
                    limits: PreflightLimits) -> float | None:
    """The belt's slope [deg] the shoes' soles show when both stand still through the window
    (every marker within ``limits.still_m`` of its mean, seen in 90 % of the frames), as the
    ground calibration measures a pose (the registered shoes' up axes); None otherwise."""
    import math

    if len(frames) < 10:
        return None
    pts = frames.reshape(len(frames), NUM_MARKERS, 3)
    slopes = []
    for leg in LEGS:
        foot = pts[:, list(foot_marker_indices(leg)), :]
        seen = np.isfinite(foot).all(axis=2)
        if (seen.mean(axis=0) < 0.9).any():
            return None
        with np.errstate(all="ignore"):
            mean = np.nanmean(foot, axis=0)
            motion = np.nanmax(np.linalg.norm(foot - mean, axis=2))
        if not motion <= limits.still_m:
            return None
        try:
            up = shoes[leg].register(mean).rotation[:, 2]
        except ValueError:
            return None
        slopes.append(math.degrees(math.atan2(-up[0], up[2])))
    return float(np.mean(slopes))


def ground_check(slope_deg: float, session: dict[str, Any] | None, *, c3d: bool,
                 where: str) -> Check:
    """Check 4: a ground plane for ``slope_deg`` (see the module docstring)."""
    from fesdiagram.lab.session_file import ground_plane

    if c3d:
        return Check("ground plane", True, "the recording's own session calibration (c3d:)")
    if session is None:
        return Check(
            "ground plane", False,
            f"no session file (--session) with a ground calibration for {slope_deg:+g} deg; "
            "run 'fesdiagram calibrate ground'",
        )
    try:
        ground_plane(session, slope_deg, where=where)
    except UserInputError as exc:
        return Check("ground plane", False, str(exc))
    return Check("ground plane", True, f"slope {slope_deg:+g} deg from {where}")


def stimulator_check(backend: Any, port: str) -> Check:
    """Check 5: open the (unopened) backend, i.e. Ml_init and its ack, then stop and close."""
    try:
        backend.open()
    except (RuntimeError, OSError) as exc:
        return Check("stimulator", False, f"no answer on {port}: {exc}")
    try:
        backend.stop()
    finally:
        backend.close()
    return Check("stimulator", True, f"answered Ml_init on {port}")


@dataclass(frozen=True)
class GroundSetUp:
    """What the pre-flight checks the walk against: the run's ground ``plane``
    (:class:`~systems.ground_plane.GroundPlane`) and where it comes from (``source``, for the
    messages), and the run's gait-phase, ground-monitor and marker-monitor parameters."""

    plane: Any
    source: str
    gait: Any
    ground: Any
    markers: Any


def run_preflight(
    client: Any,
    backend: Any,
    *,
    shoes: dict[str, Any],
    slope_deg: float,
    session: dict[str, Any] | None,
    session_name: str,
    c3d: bool,
    port: str,
    set_up: GroundSetUp,
    limits: PreflightLimits = PreflightLimits(),  # noqa: B008 (frozen)
    not_recorded: tuple[str, ...] = (),
) -> list[Check]:
    """Every check, in order; the client is started and stopped here, the backend opened and
    closed (both unstarted/unopened on entry, as the run wants them). ``not_recorded``: see
    :func:`marker_checks`."""
    try:
        client.start()
    except (OSError, RuntimeError, ValueError) as exc:
        frames, span = np.zeros((0, 3 * NUM_MARKERS)), 0.0
        checks = [Check("marker rate", False, f"cannot start the marker client: {exc}")]
    else:
        try:
            if client.wait_for_frame(FIRST_FRAME_TIMEOUT_S):
                frames, span = collect_window(client, limits.window_s)
            else:
                frames, span = np.zeros((0, 3 * NUM_MARKERS)), FIRST_FRAME_TIMEOUT_S
        finally:
            client.stop()
        checks = []
    if not checks:
        checks = marker_checks(frames, span, shoes, limits, not_recorded=not_recorded)
    else:
        checks += marker_checks(frames, 1.0, shoes, limits, not_recorded=not_recorded)[1:]
    checks.append(marker_label_check(frames, span, shoes, set_up.markers))
    checks.append(ground_check(slope_deg, session, c3d=c3d, where=session_name))
    checks.append(ground_walk_check(frames, span, shoes, set_up.plane, set_up.source,
                                    gait=set_up.gait, params=set_up.ground, limits=limits))
    checks.append(stimulator_check(backend, port))
    return checks


def report(checks: list[Check]) -> str:
    """The PASS/FAIL list as printed."""
    return "\n".join(["pre-flight checks:", *(c.line() for c in checks)])
