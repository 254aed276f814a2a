"""`identify --hardware`'s procedure on the fake RehaMove3 over a pty (typed readings, a
scripted operator): the method's decisions, the discomfort key, an abort during a burst, the
supervisor's hard limits; and the blocks it drives the simulated lab with."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from fesdiagram.cli import main
from fesdiagram.lab.identification import (
    HardwareIdentification,
    IdentificationAborted,
    IdentificationLog,
    identify_on_hardware,
)
from fesdiagram.scenario.participants import load_participant
from systems.hardware.decoded_stimulation import DEFAULT_DEVICE_CHANNELS, stimulation_vector
from systems.hardware.fake_rehamove3 import FakeRehaMove3, FakeRehaMove3Params
from systems.hardware.rehamove3_backend import DEFAULT_CHANNEL_MAP, RehaMove3Backend
from systems.hardware.sciencemode_codec import ChannelConfig, Command, Point
from systems.plant.dynamometer import IsometricMuscle
from systems.plant.identification import IdentificationProtocol
from systems.safety_supervisor import SafetySupervisorConfig

FAST = IdentificationProtocol(burst_s=0.05, rest_s=0.0)
"""Shortened bursts and no rest (the ladder and decisions are the method's)."""


class Operator:
    """Typed readings from a table by pulse width; keys typed at given bursts."""

    def __init__(self, readings: dict[float, str], key_at_burst: dict[int, str] | None = None,
                 log: IdentificationLog | None = None) -> None:
        self.readings, self.key_at, self.log = readings, key_at_burst or {}, log
        self.said: list[str] = []

    def say(self, text: str) -> None:
        self.said.append(text)

    def prompt(self, text: str) -> str:
        pw = float(text.split(" us:")[0].split()[-1])
        return self.readings[pw]

    def key(self) -> str | None:
        n = len(self.log.bursts) if self.log else 0
        return self.key_at.pop(n, None)


def _readings(values: list[float]) -> dict[float, str]:
    return {50.0 * (i + 1): str(v) for i, v in enumerate(values)}


def _identify(fake: FakeRehaMove3, operator: Operator, log: IdentificationLog,
              settings: HardwareIdentification) -> dict:
    backend = RehaMove3Backend(fake.device_path)
    backend.open()
    try:
        return identify_on_hardware(backend, settings, force=None, operator=operator, log=log)
    finally:
        backend.close()


def test_typed_readings_give_the_methods_u_thr_and_u_max() -> None:
    # readings of a saturating muscle: first measurable (>= 0.3) at 150 us, the step after
    # 300 us adds less than 5 %: u_thr 150, u_max 300 (the simulated identification's rule)
    log = IdentificationLog()
    op = Operator(_readings([0.0, 0.1, 1.0, 6.0, 10.0, 12.0, 12.3, 12.4]), log=log)
    with FakeRehaMove3(FakeRehaMove3Params()) as fake:
        res = _identify(fake, op, log, HardwareIdentification(FAST, channels=("ta_left",)))
        delivered = [c for c in fake.commands if c.command == Command.ML_UPDATE and c.message
                     and c.message.channels]
        stop = fake.commands[-1]
    r = res["ta_left"]
    assert (r.u_thr_us, r.u_max_us, r.limited_by) == (150.0, 300.0, "saturation")
    assert [b.pulse_width_us for b in log.bursts] == [50, 100, 150, 200, 250, 300, 350]
    assert [b.reading for b in log.bursts][:3] == [0.0, 0.1, 1.0]
    # each burst went to ta_left (device channel 0) at 25 mA and was the ladder's width
    widths = sorted({c.message.channels[0].points[0].duration_us for c in delivered})
    assert widths == [50, 100, 150, 200, 250, 300, 350]
    assert {c.message.channels[0].channel for c in delivered} == {0}
    assert stop.command == Command.ML_STOP  # stimulation stopped at the end


def test_discomfort_key_ends_the_channel_at_that_step() -> None:
    log = IdentificationLog()
    readings = _readings([0.0, 1.0, 4.0, 8.0])
    readings[200.0] = "d"  # the participant reports discomfort after the 200 us burst
    op = Operator(readings, log=log)
    with FakeRehaMove3(FakeRehaMove3Params()) as fake:
        res = _identify(fake, op, log, HardwareIdentification(FAST, channels=("gs_right",
                                                                              "ta_right")))
    assert (res["gs_right"].u_thr_us, res["gs_right"].u_max_us) == (100.0, 200.0)
    assert res["gs_right"].limited_by == "discomfort"
    assert log.bursts[3].note == "discomfort"
    assert "ta_right" in res  # the next channel is identified after it


def test_any_other_key_during_a_burst_aborts_with_stimulation_stopped() -> None:
    log = IdentificationLog()
    op = Operator(_readings([0.0, 1.0, 4.0, 8.0]), key_at_burst={3: "x"}, log=log)
    with FakeRehaMove3(FakeRehaMove3Params()) as fake:
        with pytest.raises(IdentificationAborted, match="aborted by the operator"):
            _identify(fake, op, log, HardwareIdentification(FAST, channels=("ta_left",)))
        output = fake.core.output
        commands = [c.command for c in fake.commands]
    assert not output.stimulating and output.state == "idle"
    assert Command.ML_STOP in commands
    assert log.bursts[-1].note == "aborted" and log.bursts[-1].pulse_width_us == 150.0
    assert "stimulation stopped" in log.events[-1]


def test_the_supervisors_charge_limit_ends_the_ladder_before_the_burst() -> None:
    # 5 uC per pulse at 25 mA allows 200 us; 250 us would be 6.25 uC: refused, not sent
    limits = SafetySupervisorConfig(max_charge_per_pulse_uc=5.0)
    log = IdentificationLog()
    op = Operator(_readings([0.0, 1.0, 2.0, 4.0, 8.0]), log=log)
    with FakeRehaMove3(FakeRehaMove3Params()) as fake:
        res = _identify(fake, op, log, HardwareIdentification(FAST, limits=limits,
                                                              channels=("ta_left",)))
        widths = {c.message.channels[0].points[0].duration_us for c in fake.commands
                  if c.command == Command.ML_UPDATE and c.message and c.message.channels}
    assert max(widths) == 200
    r = res["ta_left"]
    assert r.limited_by.startswith("supervisor limit (charge per pulse 6.25 uC > 5 uC")
    assert (r.u_thr_us, r.u_max_us) == (100.0, 200.0)


def test_identify_hardware_refuses_without_hardware_or_port(tmp_path: Path, capsys) -> None:
    assert main(["identify", "P01", "--port", "/dev/null"]) == 2
    assert "pass --hardware" in capsys.readouterr().err
    assert main(["identify", "P01", "--hardware"]) == 2
    assert "--port: missing" in capsys.readouterr().err


def test_decoded_stimulation_is_what_the_device_executes() -> None:
    assert DEFAULT_DEVICE_CHANNELS == DEFAULT_CHANNEL_MAP  # the backend's wiring
    configs = (ChannelConfig(1, 40.0, (Point(250, 25.0), Point(250, -25.0))),
               ChannelConfig(2, 40.0, (Point(120, 20.5), Point(120, -20.5))))
    v = stimulation_vector("running", configs)
    # device 1 = ta_right, device 2 = gs_left; pulse widths then currents
    assert v.tolist() == [0, 250, 120, 0, 0, 25.0, 20.5, 0]
    assert not stimulation_vector("paused", configs).any()  # the watchdog stopped the pulses


def test_the_dynamometer_muscle_is_the_identifications_and_saturates() -> None:
    person = load_participant("P01")
    peaks = []
    for pw in (100.0, 150.0, 400.0, 600.0):
        m = IsometricMuscle(person, "ta_left", noise_nm=0.0, seed=0)
        r = m.recruitment(pw, 25.0)
        for _ in range(50):  # 0.5 s burst
            m.step(r)
        peaks.append(m.torque_nm())
    # P01's ta_left: nothing below u_thr (150 us), threshold_torque_nm (1.0) at u_thr, and
    # full recruitment from u_max (400 us) on: the same torque at 400 and 600 us
    assert peaks[0] == 0.0
    assert peaks[1] == pytest.approx(1.0, rel=0.05)
    assert peaks[2] == pytest.approx(peaks[3])
    assert peaks[2] == pytest.approx(18.0 * 1.0, rel=0.05)  # max_torque_nm, unfatigued


def test_sim_lab_walker_walks_as_the_offline_walker() -> None:
    from pydrake.systems.analysis import Simulator

    from fesdiagram.lab.sim_lab import TreadmillWalker
    from systems.plant import Treadmill, WalkerOptions, make_simulated_walker

    person = load_participant("P01")
    lab = TreadmillWalker(person, 1.2, 0.0, seed=11, marker_noise_m=0.0005)
    offline = make_simulated_walker(person, Treadmill(1.2, 0.0), seed=11,
                                    options=WalkerOptions(marker_noise_m=0.0005))
    sim = Simulator(offline)
    ctx = sim.get_mutable_context()
    stim = np.array([0.0, 300.0, 0.0, 0.0, 0.0, 25.0, 0.0, 0.0])
    offline.GetInputPort("stimulation").FixValue(ctx, stim)
    first = lab.step(stim)
    for _ in range(149):
        got = lab.step(stim)
    sim.AdvanceTo(1.5)
    # the same Diagram, seed and stimulation: bit-identical markers after 150 ticks
    assert np.array_equal(got, offline.GetOutputPort("markers").Eval(ctx), equal_nan=True)
    lab.restart()  # walk sync: back to the initial state
    assert np.array_equal(lab.step(stim), first, equal_nan=True)


def test_a_runs_session_muscles_replace_the_participant_files(tmp_path: Path) -> None:
    from fesdiagram.errors import UserInputError
    from fesdiagram.lab.session_file import read_session, session_muscles, write_section

    session = tmp_path / "P01.yaml"
    write_section(session, "muscles", {
        "identified_utc": "2026-12-18T09:00:00Z",
        "ta_left": {"u_thr_us": 200.0, "u_max_us": 450.0, "limited_by": "saturation"},
        "gs_left": {"u_thr_us": None, "u_max_us": None, "limited_by": "no response"},
    })
    person = load_participant("P01")
    found = session_muscles(read_session(session), where=str(session))
    assert found.identified_utc == "2026-12-18T09:00:00Z"
    got = found.apply(person)
    assert (got.ta_left.u_thr_us, got.ta_left.u_max_us) == (200.0, 450.0)
    assert got.gs_left == person.gs_left  # no response: the participant file's values stay
    assert got.ta_right == person.ta_right  # not identified
    # a recording loads its scenario with them: the plan and the log see the identified muscle
    from fesdiagram.scenario.loading import load_scenario
    from fesdiagram.scenario.schema import resolved_participant

    scenario = load_scenario(None, participant="P01", muscles=found)
    assert resolved_participant(scenario).ta_left == got.ta_left
    write_section(session, "muscles", {"ta_left": {"u_thr_us": 400.0, "u_max_us": 300.0}})
    with pytest.raises(UserInputError, match=r"P01.yaml: muscles: ta_left: u_max_us: got 300.0"):
        session_muscles(read_session(session), where=str(session)).apply(person)


class _SilentForce:
    """A force stream that stopped delivering samples."""

    name = "dyno"

    def peak(self, t0: float, t1: float) -> None:
        return None


def test_a_lost_force_stream_aborts_instead_of_climbing() -> None:
    log = IdentificationLog()
    with FakeRehaMove3(FakeRehaMove3Params()) as fake:
        backend = RehaMove3Backend(fake.device_path)
        backend.open()
        try:
            with pytest.raises(IdentificationAborted, match="force stream lsl:dyno lost"):
                identify_on_hardware(backend, HardwareIdentification(FAST), force=_SilentForce(),
                                     operator=Operator({}, log=log), log=log)
        finally:
            backend.close()
        assert not fake.core.output.stimulating
    assert len(log.bursts) == 1 and log.bursts[0].note == "no force reading"


def test_identify_cli_aborts_on_a_key_and_writes_nothing_to_the_session(
        tmp_path: Path, monkeypatch, capsys) -> None:
    import io

    import yaml

    session = tmp_path / "P01.yaml"
    # Enter at the channel's prompt, then a stray line: seen during the first burst
    monkeypatch.setattr("sys.stdin", io.StringIO("\nx\n"))
    with FakeRehaMove3(FakeRehaMove3Params()) as fake:
        rc = main(["identify", "P01", "--hardware", "--port", fake.device_path, "--muscle",
                   "ta_left", "--session", str(session), "--burst-s", "0.2", "--rest-s", "0"])
        assert not fake.core.output.stimulating
    out = capsys.readouterr().out
    assert rc == 1
    assert "identification ABORTED: aborted by the operator (typed 'x')" in out
    assert not session.exists()
    log = yaml.safe_load(next(tmp_path.glob("identify_P01_*.yaml")).read_text())
    assert log["aborted"].startswith("aborted by the operator")
    assert log["bursts"][0]["note"] == "aborted"


def test_a_late_force_sample_counts_for_when_it_was_measured() -> None:
    # On a loaded host the last readings of one muscle's strongest burst arrived 80-130 ms
    # late, after the next channel's first burst had begun, and were taken for that channel's
    # threshold. A reading is placed at its LSL capture time, not its arrival.
    import time
    import uuid

    import pylsl

    from fesdiagram.lab.identification import LslForce

    name = "fesdiagram-test-force-" + uuid.uuid4().hex[:8]
    outlet = pylsl.StreamOutlet(pylsl.StreamInfo(name, "Force", 1, 20, pylsl.cf_float32, name))
    force = LslForce(name)
    try:
        pushed = None
        for i in range(30):
            if i == 20:  # a 25 N*m reading measured 0.3 s ago, delivered only now
                pushed = time.monotonic()
                outlet.push_sample([25.0], pylsl.local_clock() - 0.3)
            else:
                outlet.push_sample([0.1])
            time.sleep(0.05)
        time.sleep(0.3)
        assert pushed is not None
        # while it arrived (its neighbours 50 ms either side): only the small readings
        assert force.peak(pushed - 0.07, pushed + 0.07) == pytest.approx(0.1)
        # when it was measured, 0.3 s before (within a few ms of scheduling)
        assert force.peak(pushed - 0.33, pushed - 0.27) == 25.0
    finally:
        force.close()
