"""The real-time run's status line: time, phase, clearance, pulse widths, faults, device."""

from __future__ import annotations

import math
import time
from typing import Any, TextIO

import numpy as np

from systems.channels import CHANNELS


def device_name(status: int, codes: Any) -> str:
    try:
        return codes(status).name
    except ValueError:
        return str(status)


def status_line(
    t: float, duration: float, arrays: dict[str, np.ndarray], fault: int, device: str
) -> str:
    """One terminal line: time, per-leg phase and clearance, pulse widths, faults, device."""
    from systems.gait_codes import Fault, Phase

    def last(key: str) -> float:
        v = arrays.get(key)
        return float(v[-1]) if v is not None and len(v) else math.nan

    parts = [f"t {t:6.1f}/{duration:.0f} s"]
    for leg in ("left", "right"):
        phase = last(f"{leg}/phase")
        name = Phase(int(phase)).name.lower() if phase == phase else "-"
        c = last(f"{leg}/clearance_m")
        valid = last(f"{leg}/clearance_valid") > 0.5
        clearance = f"{c * 1e3:5.0f} mm" if valid and c == c else "   -- mm"
        parts.append(f"{leg[0].upper()} {name:<12} {clearance}")
    pw = " ".join(f"{last(f'{ch}/pulse_width_us'):3.0f}" for ch in CHANNELS)
    parts.append(f"pw [us] {pw}")
    names = "|".join(f.name or "" for f in Fault if f and fault & f) or "none"
    parts.append(f"fault {names}")
    parts.append(f"device {device}")
    return " | ".join(parts)


class StatusLine:
    """Writes :func:`status_line` to ``stream``: redrawn in place on a terminal, else one plain
    line a second (a log file or a pipe is not flooded). ``stream`` None: nothing."""

    def __init__(self, stream: TextIO | None) -> None:
        self.stream = stream
        self.interactive = stream is not None and getattr(stream, "isatty", lambda: False)()
        self._last_plain = -math.inf

    def show(self, line: str) -> None:
        if self.stream is None:
            return
        if self.interactive:
            self.stream.write("\r" + line[:160].ljust(160))
            self.stream.flush()
        elif time.monotonic() - self._last_plain >= 1.0:
            self.stream.write(line + "\n")
            self.stream.flush()
            self._last_plain = time.monotonic()

    def note(self, text: str) -> None:
        """A line of its own (e.g. the side check)."""
        if self.stream is not None:
            self.stream.write(text + "\n")

    def end(self) -> None:
        """Leave the redrawn line on screen."""
        if self.interactive and self.stream is not None:
            self.stream.write("\n")
