"""The real-time run (``fesdiagram run --hardware``): the loop and its named parts.

``runner.py`` (:class:`RealtimeRun`, :func:`run_realtime`), ``pacer.py``, ``timing.py``,
``status_line.py``, ``log_thread.py`` and ``session.py`` (the hardware scenario, a C3D
stream's session geometry, the confirmation banner). ``docs/hardware.md`` is the user guide.
"""

from fesdiagram.runs.realtime.runner import (
    ON_FAULT_CHOICES,
    PACING_CHOICES,
    RealtimeResult,
    RealtimeRun,
    run_realtime,
    staged_for_hardware,
)
from fesdiagram.runs.realtime.session import (
    HardwareConfig,
    banner,
    c3d_session,
    hardware_config,
    hardware_scenario,
    run_scenario,
)
from fesdiagram.runs.realtime.status_line import status_line

__all__ = [
    "HardwareConfig",
    "ON_FAULT_CHOICES",
    "PACING_CHOICES",
    "RealtimeResult",
    "RealtimeRun",
    "banner",
    "c3d_session",
    "hardware_config",
    "hardware_scenario",
    "run_scenario",
    "run_realtime",
    "staged_for_hardware",
    "status_line",
]
