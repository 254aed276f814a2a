"""The IMU gait-event detector alone (``systems/imu/gait_events.py``): its events on the analytic
walk's known toe-offs and heel strikes, causality, a batch equal to its solo runs, a dropout
that invents nothing, bad parameters, and the compiled kernel equal to its source."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from systems.gait_codes import Phase
from systems.imu.analytic_walk import AnalyticWalkParams
from systems.imu.gait_events import OUTPUTS, ImuGaitEventParams, ImuGaitEvents
from systems.imu.spec import BMI270, MTW_AWINDA, SensorMount
from systems.shoe import ShoeModel
from tests.interpreted import interpreted_results
from tests.systems.imu.stepping import step_block
from tests.systems.imu.synthetic import SyntheticWalk, synthetic_walk

SLOW = {"speed_m_s": 0.7, "stride_s": 1.55, "foot_flat_s": 0.35}
PERIOD_S = 0.01
TOE_OFF, HEEL_STRIKE, MID_STANCE, SEEN = (OUTPUTS.index(p) for p in (
    "toe_off", "heel_strike", "mid_stance", "imu_seen"))


def _detector(sw: SyntheticWalk) -> ImuGaitEvents:
    return ImuGaitEvents("right", sw.mount, ImuGaitEventParams(rate_hz=sw.spec.rate_hz))


def _shown(rows: np.ndarray, col: int) -> np.ndarray:
    """Times [s] at which the port shows the event of column ``col`` (one period after the
    tick that decided it)."""
    return (np.flatnonzero(rows[:, col] > 0) + 1) * PERIOD_S


@pytest.mark.parametrize(("spec", "params"), [
    (MTW_AWINDA, AnalyticWalkParams()),
    (MTW_AWINDA, AnalyticWalkParams(slope_deg=5.0, treadmill=True, **SLOW)),
    (BMI270.with_rate(200.0), AnalyticWalkParams(slope_deg=-5.0, treadmill=True)),
])
def test_events_land_on_the_analytic_walks_toe_offs_and_heel_strikes(spec, params) -> None:
    sw = synthetic_walk(spec, params, strides=12)
    rows = _detector(sw).run(sw.imu)
    for col, true in ((TOE_OFF, sw.walk.toe_off_s), (HEEL_STRIKE, sw.walk.heel_strike_s)):
        shown = _shown(rows, col)
        # lock-on: the first toe-off comes before the first heel strike and is not shown
        expected = true[1:] if col == TOE_OFF else true
        assert len(shown) == len(expected)  # none missed, none extra
        error = shown - expected
        # Within 15 ms, bias within 10 ms: the thresholds are precursors read off this
        # walk's template (toe-off's 0.9 of the push-off peak is crossed 6-9 ms before it, the
        # heel strike's 0.3 of the swing peak 8-11 ms before), then up to one sample until
        # the tick that decides and one period until the port shows it (docs/blocks/
        # imu_gait_events.md, "Latency").
        assert np.abs(error).max() <= 0.015, (col, error)
        assert abs(error.mean()) <= 0.010
    # foot flat (mid-stance) once after each heel strike, before the next toe-off
    mid = _shown(rows, MID_STANCE)
    for strike, toe_off in zip(sw.walk.heel_strike_s[:-1], sw.walk.toe_off_s[1:], strict=True):
        assert np.sum((mid > strike) & (mid < toe_off)) == 1
    # the phase: swing between each shown toe-off and heel strike, EARLY_STANCE before lock-on
    phase = rows[:, OUTPUTS.index("phase")]
    assert np.all(phase[: int(round(sw.walk.heel_strike_s[0] / PERIOD_S)) - 2]
                  == Phase.EARLY_STANCE)
    k = int(round(_shown(rows, TOE_OFF)[2] / PERIOD_S))
    assert phase[k] == Phase.SWING and phase[k - 2] == Phase.LATE_STANCE


def test_appending_samples_never_changes_an_emitted_event() -> None:
    sw = synthetic_walk(MTW_AWINDA, strides=6)
    detector = _detector(sw)
    full = detector.run(sw.imu)
    for ticks in (137, 250, 401):
        np.testing.assert_array_equal(detector.run(sw.imu[:ticks]), full[:ticks])
        # a different future (a stumble, noise) changes nothing before it either
        future = sw.imu.copy()
        future[ticks:] += np.random.default_rng(ticks).normal(0.0, 3.0, future[ticks:].shape)
        np.testing.assert_array_equal(detector.run(future)[:ticks], full[:ticks])


def test_a_batch_is_its_solo_runs_bit_for_bit() -> None:
    walks = [synthetic_walk(MTW_AWINDA, strides=4, seed=s) for s in (1, 2)]
    walks.append(synthetic_walk(MTW_AWINDA, AnalyticWalkParams(**SLOW), strides=3, seed=3))
    ticks = min(len(w.tick_t) for w in walks)
    mounts = [w.mount for w in walks[:2]] + [SensorMount.from_rpy_deg(
        walks[2].mount.position_m, 0.0, 0.0, 0.0)]
    params = [ImuGaitEventParams(), ImuGaitEventParams(toe_off_drop=0.8), ImuGaitEventParams()]
    batch = ImuGaitEvents("left", mounts, params, batch=3)
    samples = np.concatenate([w.imu[:ticks] for w in walks], axis=1)  # (ticks, 3 * 6)
    stepped = step_block(batch, {"imu": samples}, OUTPUTS)
    for i, walk in enumerate(walks):
        solo = ImuGaitEvents("left", mounts[i], params[i])
        alone = step_block(solo, {"imu": walk.imu[:ticks]}, OUTPUTS)
        offline = solo.run(walk.imu[:ticks])
        for j, port in enumerate(OUTPUTS):
            np.testing.assert_array_equal(stepped[port][:, i], alone[port][:, 0], err_msg=port)
            np.testing.assert_array_equal(alone[port][:, 0], offline[:, j], err_msg=port)
        assert offline[:, HEEL_STRIKE].sum() >= 2  # it did detect something


def test_a_dropout_invents_no_event() -> None:
    sw = synthetic_walk(MTW_AWINDA, strides=10)
    detector = _detector(sw)
    clean = detector.run(sw.imu)
    lost = sw.imu.copy()
    gaps = []
    # 150 ms lost over a toe-off, a heel strike and a mid-swing, and single lost samples
    for centre in (sw.walk.toe_off_s[3], sw.walk.heel_strike_s[5],
                   0.5 * (sw.walk.toe_off_s[7] + sw.walk.heel_strike_s[7])):
        k = int(round(centre / PERIOD_S))
        lost[k - 7 : k + 8] = np.nan
        gaps.append((k - 7, k + 8))
    lost[::37] = np.nan
    rows = detector.run(lost)
    for col in (TOE_OFF, HEEL_STRIKE, MID_STANCE):
        events = np.flatnonzero(rows[:, col] > 0)
        # nothing is decided inside a gap ...
        assert not any(a <= e < b for e in events for a, b in gaps)
        # ... and every event is one of the clean run's, at most one gap late (or 20 ms early:
        # a swing whose toe-up peak was lost is seen with a smaller peak, so its heel-strike
        # threshold is lower): none invented
        reference = np.flatnonzero(clean[:, col] > 0)
        assert all(np.any((e - reference >= -2) & (e - reference <= 16)) for e in events), col
    # the sensor's absence is an output: 0 once more than max_gap_s (50 ms) is lost
    assert np.all(rows[gaps[0][0] + 6 : gaps[0][1], SEEN] == 0.0)
    assert rows[gaps[0][1], SEEN] == 1.0 and rows[gaps[0][0] + 2, SEEN] == 1.0
    # a stride with nothing lost still gets its events (the detector recovers at once)
    assert rows[:, HEEL_STRIKE].sum() >= clean[:, HEEL_STRIKE].sum() - 1


def test_a_sensor_that_is_never_there_stays_unlocked() -> None:
    mount = SensorMount.on_instep(ShoeModel.default("right"))
    rows = ImuGaitEvents("right", mount).run(np.full((300, 6), np.nan))
    assert np.all(rows[:, :5] == [Phase.EARLY_STANCE, 0, 0, 0, 0]) and np.all(rows[6:, SEEN] == 0)


@pytest.mark.parametrize(("field", "value", "message"), [
    ("toe_off_drop", 1.5, "toe_off_drop: got 1.5, must be in [0.1, 1]"),
    ("rate_hz", 120.0, "rate_hz: got 120.0, must give a whole number of samples"),
    ("swing_rate_rad_s", float("nan"), "swing_rate_rad_s: got nan"),
])
def test_bad_parameters_name_the_field(field: str, value: float, message: str) -> None:
    with pytest.raises(ValueError, match=message.replace("[", r"\[").replace("]", r"\]")):
        ImuGaitEventParams(**{field: value})


def gait_event_results() -> dict[str, np.ndarray]:
    """A 200 Hz walk with lost samples through the detector (compiled or not)."""
    sw = synthetic_walk(BMI270.with_rate(200.0), strides=4, seed=2)
    samples = sw.imu.copy()
    samples[300:330] = np.nan
    return {"rows": ImuGaitEvents("right", sw.mount, ImuGaitEventParams(rate_hz=200.0)).run(
        samples)}


def test_compiled_equals_interpreted(tmp_path: Path) -> None:
    compiled = gait_event_results()
    assert compiled["rows"][:, HEEL_STRIKE].sum() >= 2
    interpreted = interpreted_results(f"{__name__}:gait_event_results", tmp_path)
    np.testing.assert_array_equal(compiled["rows"], interpreted["rows"])


def test_a_swing_with_no_heel_strike_does_not_stay_open() -> None:
    sw = synthetic_walk(MTW_AWINDA, strides=6)
    detector = _detector(sw)
    weak = sw.imu.copy()
    # after the fourth toe-off the foot swings with a tenth of its rotation (a dropped foot that
    # barely turns): the swing's toe-up rate never reaches swing_rate_rad_s (1 rad/s)
    start = int(round(sw.walk.toe_off_s[3] / PERIOD_S)) + 2
    stop = int(round(sw.walk.heel_strike_s[3] / PERIOD_S)) + 30
    weak[start:stop, 3:] *= 0.1
    phase = detector.run(weak)[:, OUTPUTS.index("phase")]
    swing = np.flatnonzero(phase[start:] == Phase.SWING)
    # the swing ends, with no heel strike, within max_swing_s (1.0 s) of its toe-off ...
    first_out = start + int(np.flatnonzero(phase[start:] != Phase.SWING)[0])
    assert first_out - start <= 100
    rows = detector.run(weak)
    assert rows[start:first_out + 1, HEEL_STRIKE].sum() == 0
    # ... and the next strides are found again
    assert rows[first_out:, HEEL_STRIKE].sum() >= 1 and len(swing) > 0


def test_a_start_up_transient_is_no_push_off() -> None:
    # the sensor's first samples after switch-on: lost, then a rate decaying from 3 rad/s (the
    # walker's foot kinematics start like this, in the loop). Taken for a push-off it made a
    # toe-off, then a swing that timed out just before each heel strike, and the slap's tail
    # the next "push-off": the leg never locked on. A push-off must rise from a slower foot.
    sw = synthetic_walk(MTW_AWINDA, strides=6)
    detector = _detector(sw)
    start = sw.imu.copy()
    start[:3] = np.nan
    axis = np.asarray(sw.mount.rotation).reshape(3, 3)[1]
    start[3:6, 3:] = np.outer([3.0, 2.2, 1.4], axis)  # toe-down, decaying
    clean, rows = detector.run(sw.imu), detector.run(start)
    np.testing.assert_array_equal(_shown(rows, HEEL_STRIKE), _shown(clean, HEEL_STRIKE))
    np.testing.assert_array_equal(_shown(rows, TOE_OFF), _shown(clean, TOE_OFF))
