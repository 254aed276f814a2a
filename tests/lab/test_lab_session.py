"""The session folder's pieces (order, resume bookkeeping, the typed session.yaml), the session
command's refusals, the recording request of the run command's flags, and the identification's
bursts through the supervisor's rules as a property."""

from __future__ import annotations

from pathlib import Path

from hypothesis import given, settings
from hypothesis import strategies as st

from fesdiagram.cli import main
from fesdiagram.lab.identification import FREQUENCY_HZ, HardwareIdentification, refusal
from fesdiagram.lab.session import (
    LabSession,
    RecordingEntry,
    read_lab_session,
    recording_order,
    write_lab_session,
)
from systems.channels import CHANNELS
from systems.plant.identification import IdentificationProtocol
from systems.safety_supervisor import SafetySupervisorConfig

FILES = [Path(f"r{i:02d}.yaml") for i in range(18)]


def test_random_order_is_a_seeded_permutation_and_file_order_is_kept() -> None:
    assert recording_order(FILES, "file", 0) == FILES
    a, b = recording_order(FILES, "random", 3), recording_order(FILES, "random", 3)
    assert a == b and sorted(a) == FILES and a != FILES  # reproducible, every file once
    assert recording_order(FILES, "random", 4) != a


def _session(statuses: list[tuple[str, str]]) -> LabSession:
    return LabSession("P01", "name: P01\n", None, "file", "2026-12-18T08:00:00Z",
                      [RecordingEntry(n, f"/p/{n}.yaml", 1.2, 0.0, status=s) for n, s in statuses])


def test_a_resumed_session_runs_what_is_not_done_or_skipped() -> None:
    session = _session([("a", "done"), ("b", "refused"), ("c", "skipped"), ("d", "interrupted"),
                        ("e", "pending"), ("f", "fault")])
    assert [r.name for r in session.to_run()] == ["b", "d", "e", "f"]


def test_session_yaml_round_trips_and_keeps_what_it_does_not_know(tmp_path: Path) -> None:
    session = _session([("a", "pending"), ("b", "done")])
    session.recordings[1].log, session.recordings[1].missed_deadlines = "b_x.npz", 0
    session.recordings[1].note("electrode moved")
    write_lab_session(tmp_path, session)
    back = read_lab_session(tmp_path)
    assert back == session
    # a key a later version writes is kept through a rewrite (nothing read is lost)
    text = (tmp_path / "session.yaml").read_text().replace("status: pending", "status: pending, "
                                                           "weight_kg: 71")
    (tmp_path / "session.yaml").write_text(text)
    again = read_lab_session(tmp_path)
    assert again is not None and again.recordings[0].extra == {"weight_kg": 71}
    write_lab_session(tmp_path, again)
    assert "weight_kg: 71" in (tmp_path / "session.yaml").read_text()
    # the format's own keys, as docs/hardware.md describes them
    doc = (tmp_path / "session.yaml").read_text()
    assert doc.startswith("fesdiagram_lab_session: 1\nparticipant: P01\n")


def test_session_refuses_without_hardware_or_port_and_a_bad_recording_name(
        tmp_path: Path, capsys) -> None:
    out = ["--participant", "P01", "--out", str(tmp_path / "s")]
    assert main(["session", *out, "--port", "/dev/null"]) == 2
    assert "pass --hardware --port DEV" in capsys.readouterr().err
    assert main(["session", *out, "--hardware"]) == 2
    assert "--port: missing" in capsys.readouterr().err
    assert main(["session", *out, "--hardware", "--port", "/dev/null", "--only", "nope"]) == 2
    assert "--only: got ['nope'], allowed recordings are fd_0.7ms_decline5" in \
        capsys.readouterr().err
    assert not (tmp_path / "s").exists()  # nothing written


@settings(max_examples=200, deadline=None)
@given(pw=st.floats(0.0, 2000.0), ma=st.floats(0.0, 100.0), before=st.integers(0, 400),
       burst=st.floats(0.05, 10.0))
def test_a_burst_the_rules_let_through_never_exceeds_the_limits(pw: float, ma: float,
                                                                 before: int,
                                                                 burst: float) -> None:
    # identify --hardware decides on a burst with the supervisor's own rules: a burst they let
    # through, sent step by step through them, never passes a hard limit, on the same state
    limits = SafetySupervisorConfig()
    settings = HardwareIdentification(IdentificationProtocol(burst_s=burst), limits)
    rules = settings.rules()
    for _ in range(before):  # earlier bursts of this channel: some charge delivered already
        rules.step([300.0, 0, 0, 0, 25.0, 0, 0, 0])
    if refusal(rules, "ta_left", pw, ma, burst):
        return
    i = CHANNELS.index("ta_left")
    for _ in range(max(1, round(burst / 0.01))):
        sent, faults, _ = rules.step([pw, 0, 0, 0, ma, 0, 0, 0])
        assert faults == 0 and sent[i] == pw and sent[4 + i] == ma  # let through, unchanged
    assert ma <= limits.max_current_ma
    assert pw * ma * 1e-3 <= limits.max_charge_per_pulse_uc
    assert rules.delivered_charge_mc()[i] <= limits.max_total_charge_mc + 1e-12
    assert pw <= settings.protocol.max_pulse_width_us
    assert FREQUENCY_HZ == 25.0  # the charge the rules integrate: 25 pulses per second


def test_the_run_commands_flags_are_the_recording_request() -> None:
    # `run` and every recording of `session` are one lab procedure, record(RecordingRequest):
    # every flag of `run` is a field of the request (or one of its two confirmations), so a
    # flag added to one cannot be forgotten by the other
    import dataclasses

    from fesdiagram.cli import build_parser
    from fesdiagram.commands.run import request_of
    from fesdiagram.lab.recording import RecordingRequest

    parser = build_parser()
    args = parser.parse_args(["run", "some.yaml", "--hardware", "--port", "/dev/null",
                              "--normal-priority", "--session", "s.yaml"])
    request = request_of(args)
    assert isinstance(request, RecordingRequest)
    assert (request.scenario, request.port, request.realtime_priority) == (
        Path("some.yaml"), "/dev/null", False)
    fields = {f.name for f in dataclasses.fields(RecordingRequest)}
    renamed = {"normal_priority": "realtime_priority"}
    flags = set(vars(args)) - {"func", "command", "hardware", "yes"}
    assert {renamed.get(f, f) for f in flags} == fields
    # and the session's request carries the same recording settings
    from fesdiagram.commands.session import request_of as session_request

    session = session_request(parser.parse_args(
        ["session", "--participant", "P01", "--out", "x", "--hardware", "--port", "/dev/null",
         "--markers", "lsl:Mocap", "--duration-s", "8"]))
    assert (session.recording.port, session.recording.markers, session.recording.duration_s) == (
        "/dev/null", "lsl:Mocap", 8.0)
