"""The plot title names the supervisor's interventions, not the runner's end-of-run stop."""

from __future__ import annotations

import numpy as np

from fesdiagram.logs.plot import fault_banner
from systems.gait_codes import Fault


def test_end_of_run_stop_is_no_intervention() -> None:
    # Every run ends with OPERATOR_STOP on its last sample (the stimulator switched off): a
    # healthy run's plot must not say "fault".
    fault = np.zeros(100, dtype=np.int32)
    fault[-1] = int(Fault.OPERATOR_STOP)
    assert fault_banner(fault) == ""
    assert fault_banner(None) == ""


def test_interventions_are_named() -> None:
    fault = np.zeros(100, dtype=np.int32)
    fault[40:45] = int(Fault.MARKERS_STALE)
    fault[60] = int(Fault.CLEARANCE_INVALID_LEFT)
    fault[-1] = int(Fault.OPERATOR_STOP)
    assert fault_banner(fault) == "  |  SUPERVISOR: CLEARANCE_INVALID_LEFT, MARKERS_STALE"
