"""The session folder's pieces (order, resume bookkeeping), the session command's refusals, and
the identification's hard limits as a property."""

from __future__ import annotations

from pathlib import Path

from hypothesis import given, settings
from hypothesis import strategies as st

from fesdiagram.cli import main
from fesdiagram.lab.identification import FREQUENCY_HZ, _limit_reason
from fesdiagram.lab.session import recording_order, to_run
from systems.safety_supervisor import SafetySupervisorConfig

FILES = [Path(f"r{i:02d}.yaml") for i in range(18)]


def test_random_order_is_a_seeded_permutation_and_file_order_is_kept() -> None:
    assert recording_order(FILES, "file", 0) == FILES
    a, b = recording_order(FILES, "random", 3), recording_order(FILES, "random", 3)
    assert a == b and sorted(a) == FILES and a != FILES  # reproducible, every file once
    assert recording_order(FILES, "random", 4) != a


def test_a_resumed_session_runs_what_is_not_done_or_skipped() -> None:
    doc = {"recordings": [{"name": n, "status": s} for n, s in (
        ("a", "done"), ("b", "refused"), ("c", "skipped"), ("d", "interrupted"),
        ("e", "pending"), ("f", "fault"))]}
    assert [r["name"] for r in to_run(doc)] == ["b", "d", "e", "f"]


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
@given(pw=st.floats(0.0, 2000.0), ma=st.floats(0.0, 100.0), delivered=st.floats(0.0, 40.0),
       burst=st.floats(0.05, 10.0))
def test_a_burst_the_limits_let_through_never_exceeds_them(pw: float, ma: float,
                                                           delivered: float,
                                                           burst: float) -> None:
    limits = SafetySupervisorConfig()
    if _limit_reason(pw, ma, delivered, burst, limits):
        return
    assert ma <= limits.max_current_ma
    assert pw * ma * 1e-3 <= limits.max_charge_per_pulse_uc
    assert delivered + pw * ma * 1e-6 * FREQUENCY_HZ * burst <= limits.max_total_charge_mc


def test_session_passes_every_flag_the_run_command_reads() -> None:
    # `session` runs each recording through `fesdiagram run`'s own code with a Namespace it
    # builds itself; a flag added to `run` and not to that Namespace crashed the session at
    # its first recording (found when --normal-priority was added). Every dest of the run
    # parser must be in it.
    import argparse

    from fesdiagram.cli import build_parser
    from fesdiagram.commands.session import _run_args

    parser = build_parser()
    run_args = vars(parser.parse_args(["run", "some.yaml"]))
    session = parser.parse_args(["session", "--participant", "P01", "--out", "x"])
    made = vars(_run_args(session, "some.yaml"))
    assert isinstance(_run_args(session, "some.yaml"), argparse.Namespace)
    missing = set(run_args) - set(made) - {"func", "command"}
    assert not missing, missing
