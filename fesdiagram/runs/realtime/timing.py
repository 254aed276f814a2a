"""Per-step latency and deadline of a real-time run: the log's ``timing/*`` and ``device/status``.

Definitions: ``docs/hardware.md``, "Latency and deadlines".
"""

from __future__ import annotations

import numpy as np

from systems.channels import CONTROL_PERIOD_S

DEADLINE_S: float = CONTROL_PERIOD_S
"""A step meets its deadline when its stimulator command is done within this of its start."""

TIMING_KEYS: tuple[str, ...] = (
    "timing/trigger_to_write_s",
    "timing/frame_to_write_s",
    "timing/step_to_write_s",
    "timing/step_lateness_s",
    "timing/deadline_met",
    "device/status",
)


def timing_for_steps(
    backend_rows: np.ndarray,
    client_rows: np.ndarray,
    triggers: np.ndarray,
    steps: np.ndarray,
    ref: list[float],
    latch_lead_s: float,
) -> dict[str, np.ndarray]:
    """The ``timing/*`` and ``device/status`` values of control steps ``steps`` (indices k).

    backend_rows: TimedBackend records (t, entry, exit, wrote_at, status), one per step, in
    order (the delivery at ``t = k * period``); client_rows: TimedMarkerClient records (called,
    arrival): row 0 is the runner's priming call and row k (k >= 1) the live source's latch of
    step k, ``latch_lead_s`` of simulated time before its delivery (the staged step), so row k
    holds the frame every output of step k was computed from. triggers: per step, the
    monotonic time that triggered it (frame-paced: the frame's arrival or the window's end;
    NaN: wall-paced, the step's scheduled time ``latch time + ref`` is used, ``ref`` = [min
    over steps of start - latch time], updated here).
    """
    n = len(steps)
    out = {key: np.full(n, np.nan) for key in TIMING_KEYS}
    out["timing/deadline_met"] = np.full(n, -1, dtype=np.int8)  # -1: no step ran (run ended)
    out["device/status"] = np.zeros(n, dtype=np.int8)
    have = (steps >= 0) & (steps < len(backend_rows)) & (steps < len(client_rows))
    k = steps[have]
    if not len(k):
        return out
    b = backend_rows[k]
    t, entry, exit_, wrote, status = b[:, 0], b[:, 1], b[:, 2], b[:, 3], b[:, 4]
    latched = k >= 1  # step 0 is the delivery at t = 0, before any latch
    start = np.where(latched, client_rows[k, 0], entry)
    arrival = client_rows[k, 1]
    latch_t = np.where(latched, t - latch_lead_s, t)
    ref[0] = min(ref[0], float(np.min(start - latch_t)))
    trigger = np.full(len(k), np.nan)
    in_range = k < len(triggers)
    trigger[in_range] = triggers[k[in_range]]
    trigger = np.where(np.isnan(trigger), latch_t + ref[0], trigger)
    done = np.where(np.isnan(wrote), exit_, wrote)
    out["timing/trigger_to_write_s"][have] = wrote - trigger
    # step 0 latched no frame (its command is the initial zeros): no frame-to-bytes
    out["timing/frame_to_write_s"][have] = np.where(latched, wrote - arrival, np.nan)
    out["timing/step_to_write_s"][have] = wrote - start
    out["timing/step_lateness_s"][have] = start - trigger
    out["timing/deadline_met"][have] = (done - trigger <= DEADLINE_S).astype(np.int8)
    out["device/status"][have] = status.astype(np.int8)
    return out
