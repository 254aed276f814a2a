"""The replay runner: a recorded walk through any controller, as fast as possible, one log.

``fesdiagram replay WALK.c3d [SCENARIO]`` answers "what would the closed loop have commanded on
this walk?". The markers come from the recording (``fesdiagram/builders/stations/replay.py``), the
controller is the scenario's (default: the built-in ``scenarios/default.yaml``, OL left + CL
right), and the log has the keys of ``docs/logs.md`` with the simulation-only truths NaN, plus
the recording's own events beside the detected ones:

- ``recording/<leg>/heel_strike``, ``recording/<leg>/toe_off``: the C3D's events as one-sample
  flags on ``t`` (:meth:`MarkerRecording.event_flags`);
- ``recording/label_map``: YAML of recorded label -> layout label, substitutions and notes;
- ``recording/calibration``: YAML of the session calibration (floor, per-leg shoe, residuals).

The recording cannot respond to stimulation: the replay shows the commands, not their effect.

**Geometry.** With ``shoe="session"`` (default) the clearance estimator uses the recording's
session calibration (``systems/shoe_calibration.py``: the session's own marker template over
the default shoe's mesh, and the floor from foot-flat stance), because public recordings have no
shoe scan and the default shoe does not fit their markers (residual 8-29 mm vs the 5 mm limit).
It is an approximation: see ``docs/markers.md``, "Replaying recordings". A leg with fewer than
three shoe markers (Plug-in Gait TOE + HEE) cannot be calibrated: its clearance stays invalid,
the safety supervisor keeps that leg's TA and GS at zero, and the phase is still estimated.
``shoe="participant"`` uses the participant's scanned shoe and the scenario's slope plane, as a
simulation does (for recordings made with that shoe).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fesdiagram.analysis.events import (  # noqa: F401  (EVENT_MATCH_S, EventMatch: re-exported)
    EVENT_MATCH_S,
    EventMatch,
    LegReport,
    evaluated,
    event_log_arrays,
    match_events,
    minimum_swing_clearance,
    write_events_csv,
)
from fesdiagram.builders.geometry import SessionGeometry
from fesdiagram.errors import UserInputError
from fesdiagram.logs.recording import FloorCalibration, LegShoeCalibration, RecordingCalibration
from fesdiagram.runs.core import RunResult, run_to_end, save_run
from fesdiagram.scenario.loading import load_scenario
from fesdiagram.scenario.run_setup import RunSetup
from fesdiagram.scenario.schema import C3dReplay, Scenario
from systems.channels import CHANNELS, CONTROL_PERIOD_S
from systems.markers import FOOT_MARKERS, LEGS

SHOE_CHOICES: tuple[str, ...] = ("session", "participant")

EXAMPLE_C3D: Path = Path(__file__).resolve().parents[1] / "data" / "example" / "test_small.c3d"
"""The real recording ``fesdiagram replay --example`` replays (package data; provenance and
MIT licence in ``fesdiagram/data/example/PROVENANCE.md``): 3.4 s of overground walking, Plug-in
Gait markers at 100 Hz, 13 Vicon Nexus gait events."""
@dataclass(frozen=True)
class ReplayResult(RunResult):
    """What one replay produced: the run (log, simulated and wall time) and its report."""

    recording: Any
    calibration: Any
    legs: dict[str, LegReport]
    fault_flags: int


# ------------------------------------------------------------------------------ scenario


def replay_setup(scenario: Scenario, c3d: str | Path, events: str | None = None) -> RunSetup:
    """What a replay of ``c3d`` sets beside ``scenario`` (which is not touched): the station
    ``!C3dReplay {path: c3d}`` (an existing ``!C3dReplay``'s other fields kept; ``events``, if
    given, where its reference events come from: ``annotations`` or ``force_plates``), the
    duration of the recording's length at the control period and the name ``<scenario
    name>_<c3d stem>``."""
    from fesdiagram.builders.stations.replay import load_recording

    path = Path(c3d).expanduser()
    if not path.is_file():
        raise UserInputError(f"{c3d}: no such C3D file")
    station = scenario.station
    replayed = C3dReplay() if not isinstance(station, C3dReplay) else station
    if events is not None:  # checked by the reader (C3dReadOptions), its error names the file
        replayed = dataclasses.replace(replayed, events=events)
    recording = load_recording(path, replayed.events)
    steps = math.floor(recording.duration_s / CONTROL_PERIOD_S + 1e-9)
    if steps < 1:
        raise UserInputError(
            f"{c3d}: the recording lasts {recording.duration_s:.3f} s, shorter than one control "
            f"period ({CONTROL_PERIOD_S} s)"
        )
    replayed = dataclasses.replace(replayed, path=str(path.resolve()))
    try:
        return RunSetup(station=replayed, duration_s=steps * CONTROL_PERIOD_S,
                        name=f"{scenario.name}_{path.stem}")
    except ValueError as exc:
        raise UserInputError(f"{c3d}: {exc}") from None


def load_replay(
    c3d: str | Path, scenario_path: str | Path | None = None, *, participant: str | None = None,
    events: str | None = None,
) -> tuple[Scenario, RunSetup]:
    """The scenario of a replay (``scenario_path``, default: the built-in default scenario,
    loaded once) and what the replay of ``c3d`` sets beside it (:func:`replay_setup`;
    ``events``: where the reference events come from, None = the scenario's station's)."""
    path = Path(c3d).expanduser()
    if not path.is_file():
        raise UserInputError(f"{c3d}: no such C3D file")
    scenario = load_scenario(scenario_path, participant=participant)
    return scenario, replay_setup(scenario, path, events)


# ------------------------------------------------------------------------------ running


def session_geometry(recording: Any, params: Any = None) -> tuple[SessionGeometry, Any]:
    """``(SessionGeometry, SessionCalibration)`` of a resampled recording: the recording's own
    session calibration (``systems/shoe_calibration.py``).

    A leg without a session shoe gets the default shoe over the estimated floor; with fewer than
    three shoe markers its clearance is invalid whatever the shoe.
    """
    from systems.shoe import ShoeModel
    from systems.shoe_calibration import SessionCalibrationParams, calibrate_session

    calibration = calibrate_session(recording, params or SessionCalibrationParams())
    shoes = {leg: calibration.shoe(leg) or ShoeModel.default(leg) for leg in LEGS}
    return SessionGeometry(shoes, calibration.floor.plane), calibration


def run_replay(
    scenario: Scenario,
    out: str | Path,
    *,
    setup: RunSetup | None = None,
    shoe: str = "session",
    calibration_params: Any = None,
    events_csv: str | Path | None = None,
) -> ReplayResult:
    """Replay ``scenario`` against the ``!C3dReplay`` station of ``setup``
    (:func:`replay_setup`; None: the scenario's own, e.g. a replay log's scenario) and write
    its log to ``out`` (``.npz``).

    ``shoe``: ``"session"`` (calibrate from the recording) or ``"participant"`` (the
    participant's shoe and the scenario's slope plane). ``calibration_params``: a
    :class:`systems.shoe_calibration.SessionCalibrationParams` (default values when None).
    ``events_csv``: also write the detected-vs-recorded event table there (one row per event,
    :func:`fesdiagram.analysis.events.write_events_csv`). The log gets the per-event errors
    as ``events/<leg>/<kind>/...`` keys either way (docs/logs.md).
    """
    from fesdiagram.builders.stations.replay import load_recording, recording_path

    if shoe not in SHOE_CHOICES:
        raise UserInputError(f"--shoe: got {shoe!r}, allowed values are {SHOE_CHOICES}")
    setup = setup if setup is not None else RunSetup()
    station = setup.station_of(scenario)
    path = recording_path(station)  # a clear error for a station that is not !C3dReplay
    recording = load_recording(path, station.events)
    resampled = recording.resampled(CONTROL_PERIOD_S)
    if shoe == "session":
        geometry, calibration = session_geometry(resampled, calibration_params)
    else:
        geometry, calibration = None, None

    arrays, wall = run_to_end(scenario, setup=setup, geometry=geometry, slice_s=None)
    t = arrays["t"]
    extra: dict[str, Any] = {
        f"recording/{key}": flags for key, flags in resampled.event_flags(t).items()
    }
    extra["recording/label_map"] = recording.label_map_yaml()
    extra["recording/calibration"] = recording_calibration(calibration, shoe).to_yaml()
    matches = {
        f"{leg}/{kind}": match_events(arrays[f"{leg}/{kind}"], extra[f"recording/{leg}/{kind}"], t)
        for leg in LEGS
        for kind in ("heel_strike", "toe_off")
    }
    if station.events == "force_plates":  # plate events of a few strides: extras near them only
        matches = {key: evaluated(m, sparse=True) for key, m in matches.items()}
    extra.update(event_log_arrays(t, matches))
    if events_csv is not None:
        write_events_csv(events_csv, matches)
    path = save_run(out, scenario, arrays, setup=setup, extra=extra)
    legs = {
        leg: _leg_report(leg, arrays, extra, matches, recording, calibration, shoe)
        for leg in LEGS
    }
    faults = int(np.bitwise_or.reduce(arrays["supervisor/fault"].astype(np.int64)))
    return ReplayResult(
        path, setup.duration_of(scenario), wall, recording, calibration, legs, faults
    )


def recording_calibration(calibration: Any, shoe: str) -> RecordingCalibration:
    """The log's ``recording/calibration`` (``fesdiagram/logs/recording.py``) of a session
    calibration (``systems.shoe_calibration.SessionCalibration``; None with the participant's
    shoe)."""
    if calibration is None:
        return RecordingCalibration(shoe)
    floor = calibration.floor
    legs: dict[str, LegShoeCalibration] = {}
    for leg in LEGS:
        cal = calibration.shoes[leg]
        if cal is None:
            legs[leg] = LegShoeCalibration(False, reason=calibration.reasons[leg])
            continue
        legs[leg] = LegShoeCalibration(
            True,
            markers=tuple(cal.markers_used),
            marker_positions_m={
                name: tuple(float(x) for x in row)
                for name, row in zip(FOOT_MARKERS, cal.template_m, strict=True)
                if np.isfinite(row).all()
            },
            length_scale=float(cal.length_scale),
            residual_median_m=float(np.nanmedian(cal.residual_m)),
            fraction_within_5mm=cal.fraction_within(0.005),
            notes=tuple(cal.notes),
        )
    return RecordingCalibration(
        shoe,
        FloorCalibration(
            tuple(float(x) for x in floor.plane.point),
            tuple(float(x) for x in floor.plane.normal),
            tuple(floor.notes),
        ),
        legs,
    )


# ------------------------------------------------------------------------------ report


def _leg_report(
    leg: str,
    arrays: dict[str, np.ndarray],
    extra: dict[str, Any],
    matches: dict[str, EventMatch],
    recording: Any,
    calibration: Any,
    shoe: str,
) -> LegReport:
    valid = arrays[f"{leg}/clearance_valid"] > 0
    clearance = np.where(valid, arrays[f"{leg}/clearance_m"], np.nan)
    rec_hs = extra[f"recording/{leg}/heel_strike"]
    rec_to = extra[f"recording/{leg}/toe_off"]
    mtc = minimum_swing_clearance(clearance, rec_to, rec_hs)
    calibrated = calibration is not None and calibration.shoes[leg] is not None
    if calibration is None:
        reason = "participant's shoe"
    elif calibrated:
        reason = ""
    else:
        reason = calibration.reasons[leg]
    if calibration is not None:
        flat = calibration.floor.flat_frames[leg]
        n = min(len(flat), len(clearance))
        with np.errstate(all="ignore"):
            values = clearance[:n][flat[:n]]
        flat_mm = float(np.nanmedian(values) * 1e3) if np.isfinite(values).any() else math.nan
    else:
        flat_mm = math.nan
    channels = [ch for ch in CHANNELS if ch.endswith(leg)]
    return LegReport(
        leg=leg,
        clearance_possible=recording.clearance_possible(leg),
        calibrated=calibrated,
        reason=reason,
        valid_fraction=float(np.mean(valid)) if len(valid) else 0.0,
        minimum_swing_clearance_mm=tuple(m * 1e3 for m in mtc),
        foot_flat_clearance_mm=flat_mm,
        heel_strike=matches[f"{leg}/heel_strike"],
        toe_off=matches[f"{leg}/toe_off"],
        max_pulse_width_us={
            ch: float(np.max(arrays[f"{ch}/pulse_width_us"], initial=0.0)) for ch in channels
        },
    )
