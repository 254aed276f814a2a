"""Synthetic logs with known answers, in the format of docs/logs.md, for the analysis tests.

Every cycle is built from closed-form curves, so the answers are known exactly:

- cycles last ``cycle_s`` (1.0 s at 1.2 m/s, 1.2 s at 0.7 m/s), toe-off at 60 %;
- the true swing clearance of a cycle is ``sin(pi u) * (h - k cos(4 pi u)) + delta sin(pi u)``
  (u = 0..1 over swing) whose mid-swing local minimum is at u = 0.5 (80 % of the cycle) with
  value ``mtc + delta``; ``h - k = mtc`` and ``h + k = PEAK_SUM``;
- a "no-MTC" cycle has a single hump ``NO_MTC_PEAK_M * sin(pi u)`` (no local minimum);
- the estimated clearance is the true one plus ``ESTIMATOR_BIAS_M``;
- stimulated cycles drive the TA with a plateau (OL: u_thr + (u_max - u_thr)/2; CL:
  ``CL_FRACTION`` of the way from u_thr to u_max) over swing and the GS with ``GS_PW_US`` from
  mid-stance (30 %) to heel strike; 25 mA; charge = pulse width x current x pulses.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fesdiagram import logs
from systems.markers import MARKER_LABELS, MARKER_PORT_SIZE

DT = 0.01
FREQ_HZ = 25.0
CURRENT_MA = 25.0
TOE_OFF = 0.6
MID_STANCE = 0.3
PEAK_SUM = 0.07
NO_MTC_PEAK_M = 0.01
ESTIMATOR_BIAS_M = 0.0005
GS_PW_US = 170.0
U_THR_US = 150.0
CL_FRACTION = 0.3

SPEEDS = (0.7, 1.2)
SLOPES = (-5.0, 0.0, 5.0)
RUN_CONDITIONS = ("off", "fd", "ol_cl")

# group -> MTC [m] of the true clearance at 0 deg (slope shifts it, see group_mtc)
GROUP_MTC = {
    "OFF": 0.015,
    "FD": 0.004,
    "OL": 0.022,
    "CL": 0.012,
    "FD-catch": 0.015,
    "OL-catch": 0.015,
    "CL-catch": 0.015,
}
# group -> extra ankle dorsiflexion in swing [deg]
GROUP_ANKLE = {"OFF": 0.0, "FD": -6.0, "OL": 4.0, "CL": 1.5}

PARTICIPANTS = {
    "p01": {"ta_left": 300.0, "ta_right": 320.0, "gs_left": 260.0, "gs_right": 260.0},
    "p02": {"ta_left": 350.0, "ta_right": 360.0, "gs_left": 280.0, "gs_right": 280.0},
}


def cycle_s_for(speed_m_s: float) -> float:
    return 1.2 if speed_m_s < 1.0 else 1.0


def group_mtc(group: str, slope_deg: float) -> float:
    """Known MTC [m] of a group's cycles (before the per-cycle delta): -0.2 mm per deg uphill."""
    return GROUP_MTC[group] - 0.0002 * slope_deg


def group_of(condition: str, leg: str, stimulated: bool) -> str:
    if condition == "off":
        return "OFF"
    base = "FD" if condition == "fd" else ("OL" if leg == "left" else "CL")
    return base if stimulated else f"{base}-catch"


def participant_yaml(name: str) -> str:
    lines = [f"name: {name}", "seed: 1", "muscles:"]
    for ch, u_max in PARTICIPANTS[name].items():
        lines.append(f"  {ch}: {{u_thr_us: {U_THR_US}, u_max_us: {u_max}}}")
    return "\n".join(lines) + "\n"


def scenario_yaml(condition: str, speed: float, slope: float, participant: str, seed: int) -> str:
    return (
        f"condition: {condition}\nspeed_m_s: {speed}\nslope_deg: {slope}\n"
        f"participant: {participant}\nseed: {seed}\n"
    )


@dataclass
class LegTruth:
    """What the generator put into one leg of one log."""

    starts: list[int] = field(default_factory=list)
    """Heel-strike sample of every complete cycle."""
    groups: list[str] = field(default_factory=list)
    stimulated: list[bool] = field(default_factory=list)
    mtc_true_m: list[float] = field(default_factory=list)
    """Known true MTC of each complete cycle (NaN for a no-MTC cycle)."""
    delta_m: list[float] = field(default_factory=list)
    ta_charge_mc: list[float] = field(default_factory=list)
    gs_charge_mc: list[float] = field(default_factory=list)
    dropped_at: dict[int, str] = field(default_factory=dict)
    """Cycle number -> drop reason the generator forced on it."""


@dataclass
class LogTruth:
    condition: str
    speed_m_s: float
    slope_deg: float
    participant: str
    legs: dict[str, LegTruth]
    charge_total_mc: dict[str, float]
    """Total charge per channel [mC], from pulse width x current x pulses."""


def _cycle_charge(pw_us: np.ndarray, start: int, period: int) -> float:
    """Charge [mC] of one cycle: sum of pulse width x current x pulses per sample."""
    return float((pw_us[start : start + period] * CURRENT_MA * 1e-6 * FREQ_HZ * DT).sum())


def make_log(
    condition: str,
    speed_m_s: float,
    slope_deg: float,
    participant: str = "p01",
    *,
    duration_s: float = 30.0,
    seed: int = 0,
    stim_probability: float = 0.25,
    delta_sd_m: float = 0.002,
    no_mtc_cycles: Iterable[int] = (),
    occlude_cycles: Iterable[int] = (),
    extra_toe_off_cycles: Iterable[int] = (),
    missed_heel_strikes: Iterable[int] = (),
    fault_cycles: Iterable[int] = (),
) -> tuple[dict[str, np.ndarray], LogTruth]:
    """Arrays of one run and what is known about them.

    The ``*_cycles`` arguments name complete-cycle numbers (0 = the first complete cycle of a
    leg) that are made a no-MTC cycle, occluded for half their samples, given a second toe-off,
    merged with the next cycle (its closing heel strike removed) or marked with a supervisor
    fault; they apply to both legs.
    """
    rng = np.random.default_rng(seed)
    n = int(round(duration_s / DT))
    t = np.arange(n) * DT
    period = int(round(cycle_s_for(speed_m_s) / DT))
    u_max = PARTICIPANTS[participant]
    no_mtc, occl = set(no_mtc_cycles), set(occlude_cycles)
    extra_to, missed = set(extra_toe_off_cycles), set(missed_heel_strikes)
    faults = set(fault_cycles)
    arrays: dict[str, np.ndarray] = {
        "t": t,
        "marker_labels": np.array(MARKER_LABELS),
        "markers": np.zeros((n, MARKER_PORT_SIZE)),
        "marker_age_s": np.zeros(n),
    }
    fault = np.zeros(n, dtype=np.int32)
    truths: dict[str, LegTruth] = {}
    pw = {ch: np.zeros(n) for ch in logs.CHANNELS}
    for leg_i, leg in enumerate(logs.LEGS):
        truth = LegTruth()
        h0 = 37 + leg_i * (period // 2)
        cyc = np.floor((np.arange(n) - h0) / period).astype(int)  # -1 before the first HS
        s = ((np.arange(n) - h0) % period) / period
        n_cycles_started = int(cyc.max()) + 1
        stim = rng.random(n_cycles_started + 1) < stim_probability
        stim[:3] = [True, False, True][: min(3, stim.size)]  # at least some of each, early
        if condition == "off":
            stim[:] = False
        delta = rng.normal(0.0, delta_sd_m, n_cycles_started + 1)
        clear = np.zeros(n)
        ankle = 5.0 * np.sin(2 * np.pi * s)
        hip = 10.0 + 20.0 * np.cos(2 * np.pi * s)
        knee = 5.0 + 55.0 * np.exp(-(((s - 0.72) / 0.12) ** 2))
        stance = s < TOE_OFF
        clear[stance] = -0.002 * np.sin(np.pi * s[stance] / TOE_OFF)
        u = np.clip((s - TOE_OFF) / (1 - TOE_OFF), 0.0, 1.0)
        stimulated_sample = np.zeros(n, dtype=np.int8)
        ta = f"ta_{leg}"
        gs = f"gs_{leg}"
        for k in range(-1, n_cycles_started):
            m = cyc == k
            st = bool(stim[k + 1]) if k >= 0 else False
            group = group_of(condition, leg, st)
            stimulated_sample[m] = st
            sw = m & ~stance
            mtc = group_mtc(group, slope_deg)
            if k in no_mtc:
                clear[sw] = NO_MTC_PEAK_M * np.sin(np.pi * u[sw])
                mtc_known = np.nan
            else:
                h, kk = (mtc + PEAK_SUM) / 2, (PEAK_SUM - mtc) / 2
                d = float(delta[k + 1]) if k >= 0 else 0.0
                clear[sw] = np.sin(np.pi * u[sw]) * (h - kk * np.cos(4 * np.pi * u[sw]) + d)
                mtc_known = mtc + d
            ankle[sw] += GROUP_ANKLE.get(group, 0.0) * np.sin(np.pi * u[sw])
            if st and condition in ("fd", "ol_cl"):
                pw[gs][m & (s >= MID_STANCE)] = GS_PW_US
            if st and condition == "ol_cl":
                if leg == "left":
                    peak = U_THR_US + (u_max[ta] - U_THR_US) / 2
                else:
                    peak = U_THR_US + CL_FRACTION * (u_max[ta] - U_THR_US)
                pw[ta][sw] = peak
            if k >= 0 and (k + 1) * period + h0 < n:  # complete cycle (closing HS in the log)
                start = h0 + k * period
                truth.starts.append(start)
                truth.groups.append(group)
                truth.stimulated.append(st)
                truth.mtc_true_m.append(mtc_known)
                truth.delta_m.append(float(delta[k + 1]))
                truth.ta_charge_mc.append(_cycle_charge(pw[ta], start, period))
                truth.gs_charge_mc.append(_cycle_charge(pw[gs], start, period))
        hs = np.zeros(n, dtype=np.int8)
        hs_idx = np.arange(h0, n, period)
        hs[hs_idx] = 1
        to = np.zeros(n, dtype=np.int8)
        to_idx = hs_idx + int(round(TOE_OFF * period))
        to[to_idx[to_idx < n]] = 1
        ms = np.zeros(n, dtype=np.int8)
        ms_idx = hs_idx + int(round(MID_STANCE * period))
        ms[ms_idx[ms_idx < n]] = 1
        valid = np.ones(n, dtype=np.int8)
        true_hs = hs.copy()
        true_to = to.copy()
        for k in occl:
            a = h0 + k * period
            valid[a : a + period // 2] = 0
            truth.dropped_at[k] = "invalid_clearance"
        for k in extra_to:
            to[h0 + k * period + period // 5] = 1
            truth.dropped_at[k] = "toe_off"
        for k in faults:
            fault[h0 + k * period + 10] = 1
            truth.dropped_at[k] = "fault"
        for k in missed:
            hs[h0 + (k + 1) * period] = 0
            truth.dropped_at[k] = "too_long_or_irregular"
            truth.dropped_at[k + 1] = "merged"
        estimated = clear + ESTIMATOR_BIAS_M
        estimated[valid == 0] = np.nan
        arrays[f"{leg}/clearance_m"] = estimated
        arrays[f"{leg}/clearance_true_m"] = clear
        arrays[f"{leg}/clearance_valid"] = valid
        arrays[f"{leg}/phase"] = np.where(s < MID_STANCE, 0, np.where(stance, 1, 2)).astype(
            np.int8
        )
        arrays[f"{leg}/cycle_index"] = np.cumsum(hs).astype(np.int32)
        arrays[f"{leg}/heel_strike"] = hs
        arrays[f"{leg}/toe_off"] = to
        arrays[f"{leg}/mid_stance"] = ms
        arrays[f"{leg}/stimulated_cycle"] = stimulated_sample
        arrays[f"{leg}/hip_deg"] = hip
        arrays[f"{leg}/knee_deg"] = knee
        arrays[f"{leg}/ankle_deg"] = ankle
        arrays[f"true/{leg}/heel_strike"] = true_hs
        arrays[f"true/{leg}/toe_off"] = true_to
        arrays[f"true/{leg}/swing"] = (~stance).astype(np.int8)
        truths[leg] = truth
    totals = {}
    for ch in logs.CHANNELS:
        current = np.full(n, CURRENT_MA)
        per_sample = pw[ch] * current * 1e-6 * FREQ_HZ * DT
        arrays[f"{ch}/pulse_width_us"] = pw[ch]
        arrays[f"{ch}/current_ma"] = current
        arrays[f"{ch}/charge_mc"] = np.cumsum(per_sample)
        totals[ch] = float(per_sample.sum())
    arrays["supervisor/fault"] = fault
    return arrays, LogTruth(condition, speed_m_s, slope_deg, participant, truths, totals)


def write_log(folder: Path, arrays: dict[str, np.ndarray], truth: LogTruth, seed: int) -> Path:
    name = (
        f"{truth.participant}_{truth.condition}_v{truth.speed_m_s:.1f}_"
        f"s{truth.slope_deg:+.0f}.npz"
    )
    return logs.save(
        folder / name,
        arrays,
        scenario_yaml=scenario_yaml(
            truth.condition, truth.speed_m_s, truth.slope_deg, truth.participant, seed
        ),
        participant_yaml=participant_yaml(truth.participant),
    )


def write_protocol(
    folder: Path,
    *,
    participants: Iterable[str] = ("p01", "p02"),
    durations_s: dict[str, float] | None = None,
    seed: int = 0,
) -> dict[Path, LogTruth]:
    """All 18 scenarios (3 conditions x 2 speeds x 3 slopes) for each participant."""
    durations = durations_s or {"off": 12.0, "fd": 24.0, "ol_cl": 24.0}
    folder.mkdir(parents=True, exist_ok=True)
    out: dict[Path, LogTruth] = {}
    i = 0
    for p in participants:
        for condition in RUN_CONDITIONS:
            for speed in SPEEDS:
                for slope in SLOPES:
                    i += 1
                    arrays, truth = make_log(
                        condition, speed, slope, p, duration_s=durations[condition],
                        seed=seed + i,
                    )
                    out[write_log(folder, arrays, truth, seed + i)] = truth
    return out
