"""The real-time run (``fesdiagram run --hardware``): the loop and its named parts.

``runner.py`` (:class:`RealtimeRun`, :func:`run_realtime`, :func:`realtime_setup`),
``pacer.py``, ``timing.py``, ``status_line.py``, ``log_thread.py``, ``scheduling.py`` and
``session.py`` (the hardware station of the flags, a C3D stream's session geometry, the
confirmation banner). The lab procedure around a run (pre-flight, confirmation, the session
file's calibrations) is ``fesdiagram/lab/recording.py``; ``docs/hardware.md`` is the user
guide.
"""

from fesdiagram.runs.realtime.runner import (
    ON_FAULT_CHOICES,
    PACING_CHOICES,
    RealtimeResult,
    RealtimeRun,
    realtime_setup,
    run_realtime,
)
from fesdiagram.runs.realtime.session import banner, c3d_session, hardware_station
from fesdiagram.runs.realtime.status_line import status_line

__all__ = [
    "ON_FAULT_CHOICES",
    "PACING_CHOICES",
    "RealtimeResult",
    "RealtimeRun",
    "banner",
    "c3d_session",
    "hardware_station",
    "realtime_setup",
    "run_realtime",
    "status_line",
]
