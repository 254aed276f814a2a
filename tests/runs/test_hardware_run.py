"""The real-time hardware runner end to end: a real C3D recording played in real time through the
OL + CL diagram into the fake RehaMove3 over a pty, healthy and with each fault injected.

Every fault run must end with the device told to stop (where the link allows), every channel at
0 within one control step of the fault, the fault in the log, and the log readable. Timing is
only used to bound runs and place faults, never asserted (benchmarks/realtime.py measures it).
"""

from __future__ import annotations

import dataclasses
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from fesdiagram.builders.marker_sources import make_marker_client
from fesdiagram.builders.stations.hardware import make_backend
from fesdiagram.cli import main
from fesdiagram.errors import UserInputError
from fesdiagram.logs import is_complete, load
from fesdiagram.runs.realtime import c3d_session, hardware_station, realtime_setup, run_realtime
from fesdiagram.scenario.loading import load_scenario, load_scenario_text
from fesdiagram.scenario.marker_specs import parse_marker_spec
from fesdiagram.scenario.schema import LiveMarkers, RehaMove3, SimulatedWalker
from systems.channels import CHANNELS
from systems.gait_codes import DeviceStatus, Fault
from systems.hardware.fake_rehamove3 import FakeFault, FakeRehaMove3, FakeRehaMove3Params
from systems.hardware.sciencemode_codec import Command

REPO = Path(__file__).resolve().parents[2]
RECORDING = ("c3d-opensim-walking", "walking2.c3d")  # 250 Hz, both legs' shoes calibratable
FAULT_AT_S = 4.5  # device-side fault time after the fake starts (the run starts ~1 s later)


@pytest.fixture(scope="module")
def c3d(real_data: Path) -> Path:
    return real_data.joinpath(*RECORDING)


def _scenario(port: str, c3d: Path) -> tuple[Any, Any]:
    """The default scenario with every cycle stimulated (the commands are exercised) and the
    station of ``--markers c3d:FILE --c3d-loop --port PORT``."""
    scenario = dataclasses.replace(load_scenario(None), delivery_probability=1.0)
    return scenario, hardware_station(scenario, port=port, markers=f"c3d:{c3d}", c3d_loop=True)


def _run(
    fake: FakeRehaMove3,
    c3d: Path,
    out: Path,
    duration_s: float,
    wrap: Any = None,
    on_fault: str = "stop",
) -> tuple[Any, Any, Any]:
    scenario, station = _scenario(fake.device_path, c3d)
    client = make_marker_client(station.markers)
    geometry, static = c3d_session(client)
    backend = make_backend(scenario, station)
    result = run_realtime(
        scenario,
        out,
        station=station,
        client=wrap(client) if wrap else client,
        backend=backend,
        geometry=geometry,
        duration_s=duration_s,
        static=static,
        status=None,
        on_fault=on_fault,
    )
    return result, backend, load(result.log_path)


def _pulse_widths(log: Any) -> np.ndarray:
    return np.stack([log[f"{ch}/pulse_width_us"] for ch in CHANNELS], axis=1)


def _chunk_samples(path: Path) -> int:
    with np.load(path) as chunk:
        return len(chunk["t"])


def _all_off_at(fake: FakeRehaMove3, after_s: float) -> float | None:
    """Arrival time [s] of the first all-channels-off Ml_update the fake got at or after
    ``after_s`` (the fake's own clock: it includes the pty and its thread's scheduling)."""
    for c in fake.commands:
        if c.t_s >= after_s and c.command == Command.ML_UPDATE and c.message.channels == ():
            return c.t_s
    return None


def _stopped(fake: FakeRehaMove3, after_s: float) -> bool:
    return any(c.command == Command.ML_STOP and c.t_s >= after_s for c in fake.commands)


# ------------------------------------------------------------------------------ healthy 20 s run


@pytest.fixture(scope="module")
def healthy(c3d: Path, tmp_path_factory: pytest.TempPathFactory):
    out = tmp_path_factory.mktemp("hw_healthy") / "healthy.npz"
    with FakeRehaMove3(FakeRehaMove3Params()) as fake:
        result, backend, log = _run(fake, c3d, out, duration_s=20.0)
        return result, log, fake.commands, fake.stimulation, backend


def test_twenty_second_realtime_replay_completes_with_a_full_log(healthy) -> None:
    result, log, commands, stimulation, _ = healthy
    # ran to the end, finalised: one sample per 10 ms step from 0 to 20 s inclusive
    assert result.end_reason == "completed"
    assert is_complete(result.log_path)
    assert log.num_samples == 2001
    np.testing.assert_allclose(np.diff(log.t), 0.01, atol=1e-9)
    assert str(log["run/end_reason"]) == "completed"
    # what the OS granted the control thread is logged: SCHED_FIFO (root, CAP_SYS_NICE) or
    # the refusal, which never stops a run
    assert str(log["run/scheduling"]) == result.scheduling
    assert result.scheduling.startswith(("SCHED_FIFO priority", "normal scheduling"))
    # the live stream kept up: no frame older than the supervisor's 50 ms stale time
    assert np.nanmax(log.marker_age_s) < 0.05
    # the device stayed healthy while the run went on; every sample's step ran, the last
    # included (frame pacing advances through each step's delivery)
    assert (log["device/status"] == DeviceStatus.OK).all()
    assert (log["timing/deadline_met"] >= 0).all()
    # no latched fault: nothing but the per-leg clearance dropouts (which do not latch)
    transient = int(Fault.CLEARANCE_INVALID_LEFT | Fault.CLEARANCE_INVALID_RIGHT)
    assert (log.fault[:-1] & ~transient == 0).all()
    # the runner's stop at the end of the run is on the last sample
    assert log.fault[-1] & Fault.OPERATOR_STOP
    # the scenario in the log is the hardware one and loads back
    scenario = load_scenario_text(log.scenario_yaml)
    assert isinstance(scenario.station, LiveMarkers)
    assert isinstance(scenario.station.stimulator, RehaMove3)


def test_frame_paced_steps_use_the_frame_that_triggered_them(healthy) -> None:
    result, log, *_ = healthy
    # step 0 is the delivery at t = 0, before the first latch: it has no frame-to-bytes
    assert np.isnan(log["timing/frame_to_write_s"][0])
    wrote = np.isfinite(log["timing/frame_to_write_s"])
    frame = log["timing/frame_to_write_s"][wrote]
    trigger = log["timing/trigger_to_write_s"][wrote]
    assert wrote.sum() > 100  # keep-alives and command changes over 20 s
    # the frame a step latched arrived no earlier than what triggered the step (the trigger
    # frame itself, or a newer one): the step never computes from a frame older than its
    # trigger. A 250 Hz stream opens every window, and a newer frame arriving within the
    # microseconds between trigger and latch is rare, so nearly every step runs on its trigger.
    assert (frame <= trigger + 1e-9).all()
    assert np.mean(frame == trigger) > 0.9
    # the diagram is staged: the scenario in the log says so
    assert load_scenario_text(log.scenario_yaml).stage_spacing_s > 0.0


def test_wall_paced_run_completes_with_the_same_log(c3d: Path, tmp_path: Path) -> None:
    with FakeRehaMove3(FakeRehaMove3Params()) as fake:
        scenario, station = _scenario(fake.device_path, c3d)
        client = make_marker_client(station.markers)
        geometry, static = c3d_session(client)
        result = run_realtime(
            scenario,
            tmp_path / "wall.npz",
            station=station,
            client=client,
            backend=make_backend(scenario, station),
            geometry=geometry,
            duration_s=3.0,
            static=static,
            status=None,
            pacing="wall",
        )
    log = load(result.log_path)
    assert result.end_reason == "completed"
    assert log.num_samples == 301  # 0 to 3 s at 10 ms
    # Drake's real-time pacing: the steps ran at their scheduled times, each within 10 ms
    met = log["timing/deadline_met"]
    assert (met[met >= 0] == 1).mean() > 0.95
    assert np.isfinite(log["timing/step_to_write_s"]).any()


def test_healthy_run_stimulates_within_limits_and_stops_the_device(healthy) -> None:
    result, log, commands, stimulation, backend = healthy
    pw = _pulse_widths(log)
    scenario = load_scenario_text(log.scenario_yaml)
    from fesdiagram.scenario.plan import make_plan

    limits = np.array(make_plan(scenario).supervisor.max_pulse_width_us)
    # the OL + CL diagram stimulated (all cycles drawn) and never above a channel's limit
    assert pw.max() > 0.0
    assert (pw <= limits).all()
    # the device executed exactly the commands written: every executed phase is a logged pulse
    # width (quantised to 1 us), never above the limits
    executed = {abs(p.duration_us) for s in stimulation for c in s.channels for p in c.points}
    assert executed, "the fake executed no pulses"
    assert max(executed) <= limits.max()
    assert executed <= {round(x) for x in np.unique(pw) if x > 0}
    # the end: all off, Ml_stop acknowledged, the device idle
    assert stimulation[-1].state == "idle"
    assert commands[-1].command == Command.ML_STOP
    assert backend.stop_acknowledged is True
    # the latencies are logged on every step that wrote, and only there (frame-to-bytes from
    # step 1: step 0 latched no frame)
    written = np.isfinite(log["timing/step_to_write_s"])
    assert written.sum() > 0
    assert (np.isfinite(log["timing/trigger_to_write_s"]) == written).all()
    assert (np.isfinite(log["timing/frame_to_write_s"][1:]) == written[1:]).all()


# ------------------------------------------------------------------------------ injected faults


class PausingClient:
    """A marker client that stops delivering new frames for ``pause_s`` after ``after_s``."""

    def __init__(self, inner: Any, after_s: float, pause_s: float) -> None:
        self.inner = inner
        self.after_s, self.pause_s = after_s, pause_s
        self.t0: float | None = None
        self.paused_at: float | None = None
        self.held_arrival: float | None = None  # arrival of the frame held during the pause
        self._last: Any = None

    def latest(self) -> Any:
        now = time.monotonic()
        if self.t0 is None:
            self.t0 = now
        if self.t0 + self.after_s <= now < self.t0 + self.after_s + self.pause_s:
            if self.paused_at is None:
                self.paused_at = now
                self.held_arrival = None if self._last is None else float(self._last[1])
            return self._last
        self._last = self.inner.latest()
        return self._last

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)


class FailingClient(PausingClient):
    """A marker client whose ``latest()`` raises after ``after_s`` (an exception mid-run)."""

    def latest(self) -> Any:
        now = time.monotonic()
        if self.t0 is None:
            self.t0 = now
        if now >= self.t0 + self.after_s:
            self.paused_at = now
            raise RuntimeError("marker client blew up")
        return self.inner.latest()


DEVICE_FAULTS = [
    ("no_ack", DeviceStatus.NO_ACK),
    ("error_ack", DeviceStatus.ERROR_ACK),
    ("corrupt", DeviceStatus.CORRUPT_REPLY),
    ("disconnect", DeviceStatus.DISCONNECTED),
]


@pytest.mark.parametrize(("kind", "status"), DEVICE_FAULTS)
def test_device_fault_stops_everything_within_one_step(
    kind: str, status: DeviceStatus, c3d: Path, tmp_path: Path
) -> None:
    with FakeRehaMove3(FakeRehaMove3Params(faults=(FakeFault(kind, at_s=FAULT_AT_S),))) as fake:
        result, backend, log = _run(fake, c3d, tmp_path / "run.npz", duration_s=8.0)
        # the run ended on the latched fault, long before its 8 s, and says what the device did
        assert result.end_reason == (f"fault: STIMULATOR (device {status.name}: "
                                     f"{backend.last_error})")
        assert result.simulated_s < 7.0
        assert backend.status == status
        # the fault is in the log: the step's device status, then the supervisor's latch
        dev = log["device/status"]
        first = int(np.argmax(dev != 0))
        assert dev[first] == status
        assert log.fault[first + 1] & Fault.STIMULATOR
        assert str(log["device/last_error"]) == backend.last_error != ""
        # it had been stimulating, so the zeroing below is a real change
        assert _pulse_widths(log)[:first].max() > 0.0
        # all channels at 0 from the step after the fault on (the faulting step sent nothing)
        assert (_pulse_widths(log)[first + 1 :] == 0.0).all()
        assert backend.fault_at_s is not None
        if kind == "disconnect":
            # the link is gone: nothing can be sent; the device's own watchdog ends the pulses
            assert fake.core.disconnected_at_s is not None
        else:
            # told to stop (enable-mask-0 update + Ml_stop) and nothing delivered afterwards
            assert _stopped(fake, backend.fault_at_s)
            off = _all_off_at(fake, backend.fault_at_s)
            assert off is not None
            assert not fake.stimulating_after(off)
        # the log is complete and readable (the run ended under control)
        assert is_complete(result.log_path)


def test_markers_stale_for_100_ms_zero_the_channels_within_one_step(
    c3d: Path, tmp_path: Path
) -> None:
    wrapped: list[PausingClient] = []

    def wrap(client: Any) -> PausingClient:
        wrapped.append(PausingClient(client, after_s=3.0, pause_s=0.1))
        return wrapped[0]

    with FakeRehaMove3(FakeRehaMove3Params()) as fake:
        result, backend, log = _run(fake, c3d, tmp_path / "run.npz", 6.0, wrap=wrap)
        paused_at = wrapped[0].paused_at
        assert paused_at is not None, f"the run ended before the pause: {result.end_reason}"
        stale = int(Fault.MARKERS_STALE)
        # the supervisor's 50 ms rule latched both legs and the run stopped on it
        assert result.end_reason == "fault: MARKERS_STALE"
        first = int(np.argmax(log.marker_age_s > 0.05))
        assert first > 0
        assert log.fault[first] & stale == stale
        assert _pulse_widths(log)[:first].max() > 0.0  # it had been stimulating
        # zero in the very step that saw the stale age, and ever after
        assert (_pulse_widths(log)[first:] == 0.0).all()
        # the device: switched off once the held frame is 50 ms old (not before: the age is
        # counted from that frame's arrival), nothing delivered after, Ml_stop
        held = wrapped[0].held_arrival
        assert held is not None
        off = _all_off_at(fake, held + 0.05)
        assert off is not None
        assert not fake.stimulating_after(off)
        assert _stopped(fake, paused_at)
        assert is_complete(result.log_path)


def test_on_fault_continue_keeps_running_at_zero_stimulation(c3d: Path, tmp_path: Path) -> None:
    def wrap(client: Any) -> PausingClient:
        return PausingClient(client, after_s=3.0, pause_s=0.1)

    with FakeRehaMove3(FakeRehaMove3Params()) as fake:
        result, backend, log = _run(
            fake, c3d, tmp_path / "run.npz", 5.0, wrap=wrap, on_fault="continue"
        )
    # the run went on to its end after the latch, logging every step
    assert result.end_reason == "completed"
    assert log.num_samples == 501
    first = int(np.argmax(log.marker_age_s > 0.05))
    assert first > 0
    pw = _pulse_widths(log)
    assert pw[:first].max() > 0.0  # it had been stimulating
    # latched from the stale step to the end: the stale-stream bit on every later sample, and
    # zero stimulation although the markers came back 100 ms later
    stale = int(Fault.MARKERS_STALE)
    assert (log.fault[first:] & stale == stale).all()
    assert (pw[first:] == 0.0).all()
    assert np.nanmax(log.marker_age_s[first + 20 :]) < 0.05


def test_an_exception_mid_run_stops_the_device_and_keeps_the_log(c3d: Path, tmp_path: Path) -> None:
    wrapped: list[FailingClient] = []

    def wrap(client: Any) -> FailingClient:
        wrapped.append(FailingClient(client, after_s=2.0, pause_s=0.0))
        return wrapped[0]

    out = tmp_path / "run.npz"
    with FakeRehaMove3(FakeRehaMove3Params()) as fake:
        with pytest.raises(RuntimeError, match="blew up"):
            _run(fake, c3d, out, 6.0, wrap=wrap)
        failed_at = wrapped[0].paused_at
        assert failed_at is not None
        # told to stop and nothing delivered afterwards
        assert _stopped(fake, failed_at)
        off = _all_off_at(fake, failed_at)
        assert off is not None
        assert not fake.stimulating_after(off)
    # the log was merged, flagged incomplete (the run did not finish), and is readable
    assert out.is_file() and not is_complete(out)
    log = load(out)
    assert log.num_samples > 100  # about 2 s of samples survived
    assert str(log["run/end_reason"]).startswith("error: RuntimeError")
    # the runner's stop after the exception is on the last sample
    assert log.fault[-1] & Fault.OPERATOR_STOP


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_process_interrupt_stops_the_device_and_finalises_the_log(
    sig: signal.Signals, c3d: Path, tmp_path: Path
) -> None:
    out = tmp_path / "out"
    with FakeRehaMove3(FakeRehaMove3Params()) as fake:
        cmd = [
            sys.executable, "-m", "fesdiagram.cli", "run", "--hardware", "--port",
            fake.device_path, "--markers", f"c3d:{c3d}", "--c3d-loop", "--yes",
            "--duration-s", "60", "--out", str(out),
            # walking2.c3d is overground (feet in view 2 of 5 s): its pre-flight shoe fit FAILs
            "--force-start",
        ]  # fmt: skip
        proc = subprocess.Popen(
            cmd, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
            env={**os.environ, "PYTHONUNBUFFERED": "1"},
        )  # fmt: skip
        try:
            deadline = time.monotonic() + 40.0
            # wait until the run has written two chunks (about 2 s of real-time run)
            while time.monotonic() < deadline and proc.poll() is None:
                chunks = list(out.glob("*.partial/chunk_*.npz"))
                if len(chunks) >= 2:
                    break
                time.sleep(0.1)
            assert proc.poll() is None, proc.stderr.read() if proc.stderr else ""
            seen = sum(_chunk_samples(c) for c in chunks)  # samples on disk already
            sent_at = time.monotonic()
            proc.send_signal(sig)
            stdout, stderr = proc.communicate(timeout=20)
        finally:
            if proc.poll() is None:
                proc.kill()
        assert proc.returncode == 0, stderr
        # told to stop after the signal, nothing delivered after the stop
        assert _stopped(fake, sent_at)
        stop_t = max(c.t_s for c in fake.commands if c.command == Command.ML_STOP)
        assert not fake.stimulating_after(stop_t)
    logs = list(out.glob("*.npz"))
    assert len(logs) == 1 and not list(out.glob("*.partial"))
    assert is_complete(logs[0])
    log = load(logs[0])
    assert str(log["run/end_reason"]) == f"stopped by {sig.name}"
    # the signal's stop is in the fault bits too: OPERATOR_STOP on the last sample only
    assert np.flatnonzero(log.fault & Fault.OPERATOR_STOP).tolist() == [log.num_samples - 1]
    # nothing on disk before the signal was lost, and the steps after it were added
    assert seen > 0
    assert log.num_samples > seen
    assert f"log:  {logs[0]}" in stdout


# ------------------------------------------------------------------------------ command line


def test_run_without_hardware_flag_refuses_with_exit_2(capsys: pytest.CaptureFixture) -> None:
    code = main(["run", "--port", "/dev/null", "--markers", "c3d:x.c3d"])
    # a real stimulator never starts by accident: exit 2 and a message naming --hardware
    assert code == 2
    assert "--hardware" in capsys.readouterr().err


def test_run_without_markers_names_the_option(capsys: pytest.CaptureFixture) -> None:
    code = main(["run", "--hardware", "--port", "/dev/null", "--yes"])
    # the default scenario's station is simulated, so the stream must be named
    assert code == 2
    assert "--markers" in capsys.readouterr().err


def test_marker_specs_parse_into_tagged_sources_and_old_host_files_still_load() -> None:
    from fesdiagram.scenario.schema import C3dStream, Lsl, Vicon

    # the one parser of --markers: each form gives its tagged config
    assert parse_marker_spec("lsl:Mocap") == Lsl(name="Mocap")
    assert parse_marker_spec("vicon:10.0.0.2:801/P01") == Vicon(host="10.0.0.2:801", subject="P01")
    assert parse_marker_spec("c3d:walk.c3d", loop=True) == C3dStream(path="walk.c3d", loop=True)
    # in the old ``host`` field a host without a prefix is a Vicon DataStream server; the
    # flag needs the prefix (a bare "walk.c3d" is a mistake, not a host)
    assert parse_marker_spec("localhost:801", bare_host=True) == Vicon(host="localhost:801")
    for bad in ("qtm:host", "lsl:", "walk.c3d", "localhost:801"):
        with pytest.raises(UserInputError, match=f"--markers: got '{bad}'"):
            parse_marker_spec(bad)
    # the flags build the run's station beside the scenario: the loaded file is not edited
    scenario = load_scenario(None)
    station = hardware_station(scenario, port="/dev/null", markers="lsl:Mocap")
    assert station.markers == Lsl(name="Mocap") and station.stimulator.port == "/dev/null"
    assert isinstance(scenario.station, SimulatedWalker) and scenario.stage_spacing_s == 0.0
    setup = realtime_setup(scenario, station)  # a real-time run stages its steps
    assert setup.station is station and setup.stage_spacing_s > 0.0
    # a file (or an old log's scenario_yaml) with the old ``host`` spec loads into the config
    old = "name: old\nrunner: hardware\nstation: !LiveMarkers {host: 'lsl:Qualisys'}\n"
    loaded = load_scenario_text(old)
    assert loaded.station.markers == Lsl(name="Qualisys") and loaded.station.host is None


def test_station_built_outside_the_runner_has_the_station_ports(c3d: Path) -> None:
    from fesdiagram.builders.station import STATION_OUTPUTS, make_station
    from fesdiagram.builders.stations.hardware import TimedBackend, TimedMarkerClient
    from fesdiagram.scenario.schema import RecordingStimulator

    scenario = load_scenario(None)
    live = hardware_station(scenario, port="/dev/null", markers=f"c3d:{c3d}")
    live = dataclasses.replace(live, stimulator=RecordingStimulator())  # a dry run: no device
    station = make_station(scenario, setup=realtime_setup(scenario, live))
    # the ports of docs/ports.md ("Station"), and only those
    outputs = {station.get_output_port(i).get_name() for i in range(station.num_output_ports())}
    assert outputs == set(STATION_OUTPUTS)
    assert station.get_input_port(0).get_name() == "stimulation"
    # devices made from the scenario, wrapped for timing, neither started nor opened
    sink = station.GetSubsystemByName("stimulator_sink")
    source = station.GetSubsystemByName("live_marker_source")
    assert isinstance(sink.backend, TimedBackend)
    assert sink.backend.inner.is_open is False
    assert isinstance(source.client, TimedMarkerClient)
    assert source.client.inner.running is False
