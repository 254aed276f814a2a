"""FakeRehaMove3: the device model (deterministic, on the core) and the CLI."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from systems.hardware.fake_rehamove3 import (
    FakeFault,
    FakeRehaMove3Core,
    FakeRehaMove3Params,
    parse_fault,
)
from systems.hardware.sciencemode_codec import (
    ChannelConfig,
    Command,
    CurrentDataAck,
    MlGetCurrentData,
    MlInit,
    MlStop,
    MlUpdate,
    Point,
    Result,
    ResultAck,
    StreamDecoder,
    decode_message,
    encode,
    encode_packet,
)

T0 = 50.0
UPDATE = MlUpdate((ChannelConfig(0, 40.0, (Point(300, 25.0), Point(300, -25.0))),))


def core(*faults: FakeFault, **kwargs) -> FakeRehaMove3Core:
    params = FakeRehaMove3Params(init_ack_delay_s=0.0, stop_ack_delay_s=0.0, faults=faults,
                                 **kwargs)  # fmt: skip
    return FakeRehaMove3Core(params, start_s=T0)


def answers(data: bytes) -> list:
    return [(p.packet_number, decode_message(p)) for p in StreamDecoder().feed(data)]


def test_update_before_init_is_not_initialized() -> None:
    c = core()
    # the device must be initialised (Ml_init) before it stimulates: result 7
    assert answers(c.receive(encode(UPDATE, 4), T0)) == [
        (4, ResultAck(Command.ML_UPDATE_ACK, Result.NOT_INITIALIZED))
    ]
    assert not c.stimulating_after(T0 - 1.0)


def test_init_update_stop_cycle() -> None:
    c = core()
    assert answers(c.receive(encode(MlInit(), 0), T0)) == [(0, ResultAck(Command.ML_INIT_ACK))]
    assert answers(c.receive(encode(UPDATE, 1), T0 + 0.1)) == [
        (1, ResultAck(Command.ML_UPDATE_ACK))
    ]
    assert answers(c.receive(encode(MlGetCurrentData(), 2), T0 + 0.2)) == [
        (2, CurrentDataAck(Result.OK, stimulation_running=True))
    ]
    assert answers(c.receive(encode(MlStop(), 3), T0 + 0.3)) == [
        (3, ResultAck(Command.ML_STOP_ACK))
    ]
    # the record holds every command with its time, packet number and decoded message
    assert [(r.t_s, r.command, r.packet_number, r.message) for r in c.commands] == [
        (T0, 30, 0, MlInit()), (T0 + 0.1, 32, 1, UPDATE),
        (T0 + 0.2, 36, 2, MlGetCurrentData()), (T0 + 0.3, 34, 3, MlStop()),
    ]  # fmt: skip
    # the output: stimulating from the update to the stop, and not after
    assert [(s.t_s, s.state, s.stimulating) for s in c.stimulation] == [
        (T0, "idle", False), (T0, "initialized", False),
        (T0 + 0.1, "running", True), (T0 + 0.3, "idle", False),
    ]  # fmt: skip
    assert c.stimulating_after(T0 + 0.2) and not c.stimulating_after(T0 + 0.3)


def test_watchdog_pauses_and_update_resumes() -> None:
    c = core()
    c.receive(encode(MlInit(), 0), T0)
    c.receive(encode(UPDATE, 1), T0)
    c.receive(encode(MlGetCurrentData(), 2), T0 + 1.5)  # keep-alive renews the 2 s
    c.poll(T0 + 3.4)
    assert c.state == "running"  # 1.9 s since the keep-alive: still running
    c.poll(T0 + 3.6)
    # 2 s after the last keep-alive the device paused, timestamped at the lapse
    assert (c.stimulation[-1].t_s, c.stimulation[-1].state) == (T0 + 3.5, "paused")
    assert answers(c.receive(encode(MlGetCurrentData(), 3), T0 + 3.7)) == [
        (3, CurrentDataAck(Result.OK, stimulation_running=False))
    ]
    c.receive(encode(UPDATE, 4), T0 + 3.8)
    assert c.state == "running"  # Ml_update resumes (no new Ml_init needed)


def test_unknown_command_and_bad_crc() -> None:
    c = core()
    assert answers(c.receive(encode_packet(62, 5), T0)) == [
        (5, ResultAck(Command.UNKNOWN_COMMAND, Result.UNKNOWN_COMMAND))
    ]  # Get_stim_status is not modelled: Unknown_cmd, result 11
    bad = bytearray(encode(MlInit(), 6))
    bad[10] ^= 0xFF
    assert c.receive(bytes(bad), T0) == b""  # a frame with a bad CRC is ignored
    assert c.garbage_frames == 1


def test_too_much_pulse_is_a_parameter_error() -> None:
    c = core()
    c.receive(encode(MlInit(), 0), T0)
    long = ChannelConfig(0, 5.0, (Point(4000, 25.0), Point(4000, -25.0)))
    # 8 ms of pulse in a 5 ms period cannot be executed: parameter error, not executed
    assert answers(c.receive(encode(MlUpdate((long,)), 1), T0)) == [
        (1, ResultAck(Command.ML_UPDATE_ACK, Result.PARAMETER_ERROR))
    ]
    assert c.state == "initialized"


def test_faults_from_a_command_count() -> None:
    c = core(FakeFault("no_ack", after_commands=1))
    # command 1 answered, command 2 (and later) not
    assert answers(c.receive(encode(MlInit(), 0), T0)) != []
    assert c.receive(encode(UPDATE, 1), T0) == b""
    assert c.state == "running"  # executed, only the answer is missing

    c = core(FakeFault("error_ack", after_commands=1, result=10))
    c.receive(encode(MlInit(), 0), T0)
    assert answers(c.receive(encode(UPDATE, 1), T0)) == [
        (1, ResultAck(Command.ML_UPDATE_ACK, Result.ELECTRODE_ERROR))
    ]
    assert c.state == "initialized"  # refused updates are not executed

    c = core(FakeFault("corrupt"))
    out = c.receive(encode(MlInit(), 0), T0)
    decoder = StreamDecoder()
    assert decoder.feed(out) == [] and decoder.errors >= 1  # the answer fails its CRC

    c = core(FakeFault("slow_ack", delay_s=0.3))
    assert c.receive(encode(MlInit(), 0), T0) == b""
    assert c.poll(T0 + 0.29) == b""
    assert answers(c.poll(T0 + 0.3)) == [(0, ResultAck(Command.ML_INIT_ACK))]  # 0.3 s late


def test_disconnect_at_a_time() -> None:
    c = core(FakeFault("disconnect", at_s=1.0))
    c.receive(encode(MlInit(), 0), T0)
    c.receive(encode(UPDATE, 1), T0 + 0.5)
    c.poll(T0 + 1.0)
    assert c.disconnected_at_s == T0 + 1.0
    assert c.receive(encode(MlStop(), 2), T0 + 1.1) == b""  # nothing arrives any more
    c.poll(T0 + 2.6)
    # the unplugged device keeps stimulating until its watchdog (2 s after the update)
    assert c.state == "paused" and c.stimulation[-1].t_s == T0 + 2.5


def test_faults_injected_while_it_runs_and_cleared() -> None:
    c = core()
    c.receive(encode(MlInit(), 0), T0)
    assert answers(c.receive(encode(UPDATE, 1), T0 + 0.1)) != []
    c.inject(FakeFault("slow_ack", delay_s=0.3))  # sim-lab's 'fault ack-late 300'
    assert c.receive(encode(UPDATE, 2), T0 + 0.2) == b""
    assert answers(c.poll(T0 + 0.5)) == [(2, ResultAck(Command.ML_UPDATE_ACK))]
    c.clear_faults()  # 'fault clear': answered at once again
    assert answers(c.receive(encode(UPDATE, 3), T0 + 0.6)) != []
    c.inject(FakeFault("disconnect"))  # 'fault unplug': the next poll cuts the link
    c.poll(T0 + 0.7)
    assert c.disconnected_at_s == T0 + 0.7
    c.clear_faults()
    assert c.disconnected_at_s is not None  # a cut link stays cut (replug: a new device)


def test_replug_serves_a_new_port() -> None:
    from systems.hardware.fake_rehamove3 import FakeRehaMove3

    with FakeRehaMove3(FakeRehaMove3Params()) as fake:
        fake.core.inject(FakeFault("disconnect"))
        deadline = time.monotonic() + 2.0
        while fake.core.disconnected_at_s is None and time.monotonic() < deadline:
            time.sleep(0.01)
        assert fake.core.disconnected_at_s is not None
        first = fake.device_path
        second = fake.replug()
        assert second == fake.device_path and os.path.exists(second)
        assert fake.core.disconnected_at_s is None and fake.commands == []  # a new core
        assert first  # the unplugged one had a path too


@pytest.mark.parametrize(
    ("spec", "fault"),
    [
        ("no_ack", FakeFault("no_ack")),
        ("no_ack:after=20", FakeFault("no_ack", after_commands=20)),
        ("disconnect:at=5", FakeFault("disconnect", at_s=5.0)),
        ("error_ack:after=3,result=10", FakeFault("error_ack", after_commands=3, result=10)),
        ("slow_ack:delay=0.5,command=36", FakeFault("slow_ack", delay_s=0.5, command=36)),
    ],
)
def test_parse_fault(spec: str, fault: FakeFault) -> None:
    assert parse_fault(spec) == fault


@pytest.mark.parametrize("spec", ["bogus", "no_ack:after", "no_ack:when=3", "no_ack:after=x",
                                  "error_ack:result=0"])  # fmt: skip
def test_parse_fault_rejects_bad_specs(spec: str) -> None:
    with pytest.raises(ValueError):
        parse_fault(spec)


def test_record_is_json() -> None:
    c = core()
    c.receive(encode(MlInit(), 0), T0 + 0.5)
    c.receive(encode(UPDATE, 1), T0 + 0.75)
    record = json.loads(json.dumps(c.record_dict()))
    # times relative to the device start; messages with their fields
    assert [(x["t_s"], x["name"]) for x in record["commands"]] == [
        (0.5, "ML_INIT"), (0.75, "ML_UPDATE"),
    ]  # fmt: skip
    assert record["commands"][1]["message"]["channels"][0]["points"][0] == {
        "duration_us": 300, "current_ma": 25.0,
    }  # fmt: skip
    assert record["stimulation"][-1]["stimulating"] is True


def test_cli_serves_until_interrupted_and_writes_the_record(tmp_path: Path) -> None:
    from systems.hardware.rehamove3_backend import RehaMove3Backend

    record = tmp_path / "record.json"
    proc = subprocess.Popen(
        [sys.executable, "-m", "fesdiagram.cli", "fake-stimulator", "--record", str(record),
         "--init-delay-s", "0", "--duration-s", "30"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )  # fmt: skip
    try:
        path = proc.stdout.readline().strip()
        assert path.startswith("/dev/pts/")  # the device path is the first stdout line
        with RehaMove3Backend(path) as backend:
            for k in range(5):
                backend.apply(k * 0.01, [300.0, 0.0, 0.0, 0.0], [25.0] * 4)
                time.sleep(0.01)
        time.sleep(0.1)
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=10) == 0  # Ctrl-C is a normal end
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    names = [c["name"] for c in json.loads(record.read_text())["commands"]]
    # the record written on exit holds the session: init, the update, the closing stop
    assert names[0] == "ML_INIT" and "ML_UPDATE" in names and names[-1] == "ML_STOP"


def test_cli_rejects_a_bad_fault_spec() -> None:
    from fesdiagram.cli import main

    assert main(["fake-stimulator", "--faults", "bogus"]) == 2  # user error, no traceback
