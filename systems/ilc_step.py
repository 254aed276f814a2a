"""The iterative learning controller's learning law and control step, compiled (``N`` instances).

:func:`learn` is the stride-to-stride update of the profile (Seel et al. 2016; the law is
stated in :func:`systems.ilc.learn_profile`, its Python entry point) and :func:`ilc_step` one
10 ms step of every instance: the bin of the swing, the per-bin lowest clearance, the learning
at the end of a stimulated, plausible swing, the slew limit (``systems/slew.py``). A batched
block gives each instance exactly what a block of one gives: the loop steps each with its own
parameters. ``NUMBA_DISABLE_JIT=1`` runs the same source as plain Python
(``tests/interpreted.py``).

Array layouts (built once per block; ``n`` bins, the same for every instance):

* ``memory`` (N * (:data:`HEAD` + n),) float64, instance-major: per instance ``[output_us,
  ticks_in_swing, predicted_swing_ticks, prev_swing, stimulated, strides_learned]``
  (``systems.ilc.MEMORY_FIELDS``), then the n per-bin lowest clearances of the current swing
  [mm] (+inf where no valid sample);
* ``profile`` (N * n,) float64, instance-major: the learnt profiles [us];
* ``clearance`` [m, NaN invalid], ``valid`` (0/1), ``phase`` (``Phase`` code),
  ``stimulated_cycle`` (0/1): (N,) each;
* ``params`` (N, :data:`PARAMS_SIZE`) float64 at the offsets ``P_*`` below: u_thr, u_max [us],
  slew step [us], plausible swing range [steps], smallest share of bins with a valid clearance,
  c_ref [mm], learning gain [us/mm], error clip [mm], lead [bins], Q-filter width [bins],
  forgetting, the ``Phase`` code of swing (passed in: numba's on-disk cache keeps no stale code).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from systems.slew import slew_limit

HEAD = 6
M_OUTPUT, M_TICKS, M_PREDICTED, M_PREV_SWING, M_STIMULATED, M_LEARNED = range(HEAD)

(
    P_U_THR,
    P_U_MAX,
    P_SLEW,
    P_MIN_TICKS,
    P_MAX_TICKS,
    P_MIN_VALID,
    P_C_REF,
    P_GAIN,
    P_CLIP,
    P_LEAD,
    P_Q_WIDTH,
    P_FORGETTING,
    P_SWING_CODE,
) = range(13)
PARAMS_SIZE = 13

MAX_CLEARANCE_M = 10.0
"""A clearance at or beyond +/- this [m] is no toe clearance (and would overflow in mm)."""


@njit("void(float64[::1], float64[::1], float64[::1], float64[::1])", cache=True)
def learn(profile: np.ndarray, lowest: np.ndarray, p: np.ndarray, out: np.ndarray) -> None:
    """One stride's learning update of ``profile`` [us] into ``out`` (the law of
    :func:`systems.ilc.learn_profile`; ``p``: one instance's parameters).

    With ``e_j = clip(c_ref - c_j, -clip, clip)`` [mm] (0 where bin j saw no valid clearance)
    and ``s`` = lead: ``v_j = u_thr + (1 - lambda) (u_j - u_thr) + L e_{min(j + s, n - 1)}``,
    then ``u_j = clip((Q v)_j, u_thr, u_max)`` with Q the centred moving average of the
    Q-filter's width (edges use the bins that exist; a running sum in bin order)."""
    n = profile.shape[0]
    lead = int(p[P_LEAD])
    half = int(p[P_Q_WIDTH]) // 2
    u_thr, u_max = p[P_U_THR], p[P_U_MAX]
    clip = p[P_CLIP]
    keep = 1.0 - p[P_FORGETTING]
    v = np.empty(n)
    for j in range(n):
        k = j + lead if j + lead < n - 1 else n - 1
        c = lowest[k]
        e = p[P_C_REF] - c if math.isfinite(c) else 0.0
        e = -clip if e < -clip else e  # np.clip: max(e, -clip), then min(., clip)
        e = clip if e > clip else e
        v[j] = u_thr + keep * (profile[j] - u_thr)
        v[j] = v[j] + p[P_GAIN] * e
    if half:
        total = np.empty(n + 1)
        total[0] = 0.0
        for j in range(n):
            total[j + 1] = total[j] + v[j]
        for j in range(n):
            lo = j - half if j - half > 0 else 0
            hi = j + half + 1 if j + half + 1 < n else n
            v[j] = (total[hi] - total[lo]) / (hi - lo)
    for j in range(n):
        x = u_thr if v[j] < u_thr else v[j]
        out[j] = u_max if x > u_max else x


@njit(
    "int64(float64[::1], float64[::1], float64[::1], float64[::1], float64[::1], "
    "float64[::1], float64[:, ::1])",
    cache=True,
)
def ilc_step(
    clearance: np.ndarray, valid: np.ndarray, phase: np.ndarray, stimulated_cycle: np.ndarray,
    memory: np.ndarray, profile: np.ndarray, params: np.ndarray,
) -> int:
    """Advance every instance's ``memory`` and ``profile`` by one control step; return how many
    instances' output (``memory[M_OUTPUT]``) changed.

    Long: the controller's whole step for every instance in one compiled loop (the swing's bin
    and lowest clearances, the end-of-swing learning, the slew limit), the one copy of these
    rules (module docstring).
    """
    batch = clearance.shape[0]
    n = profile.shape[0] // batch
    size = HEAD + n
    changed = 0
    for i in range(batch):
        p = params[i]
        m = i * size
        lowest = memory[m + HEAD : m + size]
        prof = profile[i * n : i * n + n]
        previous = memory[m + M_OUTPUT]
        ticks = memory[m + M_TICKS]
        predicted = memory[m + M_PREDICTED]
        prev_swing = memory[m + M_PREV_SWING]
        stimulated = memory[m + M_STIMULATED]
        learned = memory[m + M_LEARNED]
        c_m = clearance[i]
        ok = valid[i] > 0.5 and -MAX_CLEARANCE_M < c_m < MAX_CLEARANCE_M
        swing = phase[i] == p[P_SWING_CODE]  # NaN phase -> not swing
        if swing:
            if prev_swing < 0.5:  # toe-off: a new swing
                ticks, stimulated = 0.0, 0.0
                for j in range(n):
                    lowest[j] = np.inf
            j = int(n * ticks / predicted)
            if j > n - 1:
                j = n - 1
            target = prof[j]
            if ok:
                c_mm = 1000.0 * c_m
                if c_mm < lowest[j]:
                    lowest[j] = c_mm
            if stimulated_cycle[i] >= 0.5:
                stimulated = 1.0
            ticks += 1.0
        else:
            target = 0.0
            if prev_swing > 0.5:  # heel strike: the swing just ended; learn from it
                plausible = p[P_MIN_TICKS] <= ticks <= p[P_MAX_TICKS]
                seen_bins = 0
                for j in range(n):
                    if math.isfinite(lowest[j]):
                        seen_bins += 1
                seen = seen_bins / n
                if plausible:
                    predicted = ticks
                if plausible and stimulated > 0.5 and seen >= p[P_MIN_VALID]:
                    learn(prof.copy(), lowest, p, prof)
                    learned += 1.0
        output = slew_limit(previous, target, p[P_SLEW])
        if output != previous:
            changed += 1
        memory[m + M_OUTPUT] = output
        memory[m + M_TICKS] = ticks
        memory[m + M_PREDICTED] = predicted
        memory[m + M_PREV_SWING] = 1.0 if swing else 0.0
        memory[m + M_STIMULATED] = stimulated
        memory[m + M_LEARNED] = learned
    return changed
