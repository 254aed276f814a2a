"""The simulated walker's per-tick arithmetic, compiled with numba: the state layout and one tick.

:class:`~systems.plant.walker_core.WalkerCore` builds the constants of a walk (reference
tables, exact update matrices, seeded tables) and packs them once into a few contiguous numpy
arrays (:meth:`~systems.plant.walker_core.WalkerCore.kernel_args`). :func:`step` advances the
state vector in place by one 10 ms tick from those arrays. It is the only copy of the tick's
equations (``docs/plant.md``; the model is summarised in ``walker_core.py``'s docstring).

Why compiled: the tick is a few hundred scalar operations. As plain Python it cost about
70 us per tick, the largest single cost of the whole diagram; compiled it costs a few
microseconds, most of it the call's dispatch (about 0.1 us per array argument, hence few
arguments). ``@njit(cache=True)`` keeps the machine code in ``__pycache__`` so compilation
(seconds) happens once per machine. ``NUMBA_DISABLE_JIT=1`` runs this same source as plain
Python (slow, for debugging); the tests check that the two agree bit for bit
(``tests/interpreted.py``).

Arguments of the kernels (built by ``WalkerCore._build_fast_tables``):

* ``fp`` (float64, :data:`F_SIZE`): scalars and small matrices, offsets ``F_*`` below.
* ``ip`` (int64, :data:`P_SIZE`): flags, counts and delays, offsets ``P_*`` below.
* ``table`` (2 legs, ``TABLE_SIZE + 1`` phases, 3 time derivatives, 7 columns): reference
  thigh, knee, ankle, pelvis tilt, nominal pelvis height, perturbation shapes w1, w2.
* ``strides`` (``NUM_STRIDES_TABLE``, 14): the cycle duration at which the step from right heel
  strike runs [s], then per leg (left, right) the perturbation amplitudes (shape w1: thigh,
  knee, ankle; shape w2: the same) [rad], then the cycle duration of the step from left heel
  strike [s] (each step has its own duration, so both legs' strides vary alike).
* ``support`` (2 legs, 4 hulls, ``SUPPORT_STEPS``, 3 vertices, (x, z)) [m]: per direction the
  hull vertex lowest along the belt normal and its two neighbours. Hulls: 0 sole, 1 anterior
  sole, 2 rear part of the anterior sole, 3 toe part.
* ``toe`` (2 legs, cells, 2 points, (r [m], angle [rad])): per hinge-height cell of
  ``TOE_HINGE_STEP_M`` the toe points (polar about the MTP hinge) that can bind; cells with one
  point repeat it (a repeated point changes no maximum).
* ``noise`` (``NOISE_PERIODS[0] + NOISE_PERIODS[1]``, ``MARKER_PORT_SIZE``) [m]: the two
  marker noise tables.
* ``occ`` (bool, rows, ``MARKER_PORT_SIZE``): occlusion pattern per marker coordinate (one row
  when off).

Compiled-in constants: numba freezes module globals at compile time, and its cache is keyed on
this file only. The layout constants taken from other modules (``MARKER_PORT_SIZE``, the
pelvis and ankle markers' offsets, ``MAX_DELAY_TICKS``) are checked against the cached code by
:func:`check_compiled_layout`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from systems.channels import CHANNELS
from systems.markers import MARKER_PORT_SIZE, marker_index
from systems.plant.muscle import MAX_DELAY_TICKS

LEFT, RIGHT = 0, 1
TA_L, TA_R, GS_L, GS_R = (CHANNELS.index(c) for c in ("ta_left", "ta_right", "gs_left", "gs_right"))
LEG_CHANNELS = ((TA_L, GS_L), (TA_R, GS_R))
assert LEG_CHANNELS == ((0, 2), (1, 3)), "step() passes the channels of each leg by position"

OUTPUT_LAYOUT: tuple[tuple[str, int], ...] = (
    ("markers", MARKER_PORT_SIZE),
    ("true_clearance_m", 2),
    ("joint_angles_deg", 6),
    ("true_events", 6),
    ("toe_contact", 2),
    ("muscle_activation", 4),
    ("fatigue", 4),
)
OUTPUT_SIZE = sum(n for _, n in OUTPUT_LAYOUT)
O_MARKERS, O_CLEAR, O_ANGLES, O_EVENTS, O_CONTACT, O_ACT, O_FAT = (
    int(i) for i in np.cumsum([0] + [n for _, n in OUTPUT_LAYOUT])[:-1]
)  # plain ints: numba compiles them in as constants

O_LASI = O_MARKERS + 3 * marker_index("LASI")
O_RASI = O_MARKERS + 3 * marker_index("RASI")
O_ANKLE = O_MARKERS + 3 * marker_index("LANK")
"""The left lateral-malleolus marker's x; the right one's is ``ANKLE_STRIDE`` further."""
ANKLE_STRIDE = 3 * (marker_index("RANK") - marker_index("LANK"))
SHOE_STRIDE = 3 * (marker_index("RMTP1") - marker_index("LMTP1"))
"""Offset between the two legs' shoe markers (each leg's four are consecutive, MTP1 first)."""
assert SHOE_STRIDE == 12 and marker_index("LMTP1") == 0, "_leg_pose writes 4 shoe markers per leg"

NUM_STRIDES_TABLE = 2048
"""Per-stride variability table length; the pattern repeats after this many strides."""
NOISE_PERIODS = (4093, 4099)
"""Marker noise = sum of two Gaussian tables of these prime lengths indexed by the tick: a
Gaussian of the requested SD whose pattern repeats after 4093 * 4099 ticks (46 h at 100 Hz)."""
OCCLUSION_PERIOD = 30011
"""Occlusion pattern length [ticks] (5 min at 100 Hz), per marker."""
TABLE_SIZE = 4096
"""Phase samples of the reference tables (linear interpolation; error < 1e-3 deg)."""
SUPPORT_STEPS = 2048
"""Direction samples of the hull support-vertex tables (see ``WalkerCore._build_fast_tables``)."""
TOE_HINGE_STEP_M = 0.00025
"""Hinge-height cell [m] of the toe hinge's binding-point table (see :func:`stance_clearance`)."""
ON_BELT_M = 1e-9
"""How far below the belt [m] a bent toe that the hinge put on it may read and still count as
on it: the bend is solved for a height of exactly 0, which rounds to +-1e-17 m. Without it a
toe read -7e-18 m below counted as passing through, and the belt turned the whole foot up by
the rigid sole's depth (5-12 deg) in one tick (:func:`_contact`)."""

# Internal state, after the outputs.
_I = OUTPUT_SIZE
I_TICK, I_PHI, I_STRIDE_R, I_STRIDE_L, I_T = _I, _I + 1, _I + 2, _I + 3, _I + 4
I_E = _I + 5  # e_L, edot_L, e_R, edot_R
I_LAND = _I + 9  # landing deviation L, R
I_ACT = _I + 11  # 4 x (a, adot)
I_HIST = _I + 19  # 4 x MAX_DELAY_TICKS recruitment ring buffer (slot = tick mod length)
I_KIN = I_HIST + 4 * MAX_DELAY_TICKS  # 2 legs x 15: last tick-end reference kinematics
"""Kinematics block per leg: [deriv][row] flattened, deriv 0-2 (position, velocity,
acceleration), rows thigh, knee, ankle, pelvis tilt, pelvis height [rad, m and per s, s^2].
In swing the thigh and knee rows include the clearance strategy's flexion."""
I_LIFT = I_KIN + 30
"""Per leg 1 once the toe has left the belt in the current swing (0 in stance and while the
toe is still on the belt after foot off)."""
I_FF = I_LIFT + 2
"""Per leg the feed-forward flexion command of the next swings [rad] (stride-to-stride)."""
I_MTC_RUN = I_FF + 2
"""Per leg the lowest clearance so far in the MTC window of the current swing [m] (1 = none)."""
I_RFX = I_MTC_RUN + 2
"""Per leg the reflex flexion command [rad]."""
MAX_REFLEX_TICKS = 24
"""Length of the reflex drive ring buffers [ticks] (latency up to 0.2 s at 100 Hz)."""
I_DRIVE = I_RFX + 2
"""Per leg a ring buffer of ``MAX_REFLEX_TICKS`` reflex drives [rad] (slot = tick mod length)."""
I_REG = I_DRIVE + 2 * MAX_REFLEX_TICKS
"""Per leg the participant's own contribution to clearance ``x`` [m of MTC] (regulation of
clearance in both directions, :func:`_regulate`; < 0 slacking, > 0 extra effort)."""
I_PHAT = I_REG + 2
"""Per leg the expected perturbation: the memory of the evoked plantarflexing ankle torque the
last swings brought [N m] (anticipation; dorsiflexing < 0)."""
I_SURP = I_PHAT + 2
"""Per leg the expected surprise: the memory of how far the felt torque was from the expected
[N m] (what the participant's impedance and safety margin answer)."""
I_SIG = I_SURP + 2
"""Per leg the change of the voluntary TA drive from the regulation (fraction of the own)."""
I_HSLK = I_SIG + 2
"""Per leg the change of the hip flexion command from the regulation [rad]."""
I_LEVEL = I_HSLK + 2
"""Per leg the index of the swing ankle's impedance level (0 = the participant's own)."""
I_FELT = I_LEVEL + 2
"""Per leg 1 once stimulation recruited one of the leg's muscles in the current cycle."""
I_PSUM = I_FELT + 2
"""Per leg the sum over the current swing's ticks of the felt evoked plantarflexing ankle
torque (GS minus TA) [N m]."""
I_PCNT = I_PSUM + 2
"""Per leg the number of those ticks."""
I_VOL = I_PCNT + 2
"""Per channel the voluntary activation of the muscle in the last tick (0..1 of its maximal
voluntary torque; 0 in stance, where the model has no voluntary ankle torque)."""
I_ANCHOR = I_VOL + 4
"""Per leg the lab x of the stance foot's contact point, carried by the belt [m]."""
I_PIVOT = I_ANCHOR + 2
"""Per leg the contact point (x, z) relative to the ankle in the foot frame [m]: the rear
sole's vertex the foot rolls on."""
I_DELTA = I_PIVOT + 4
"""Per leg the stance thigh correction and its rate [rad, rad/s] that hold the contact."""
I_BLEND = I_DELTA + 4
"""Per leg the correction at the end of the hold (opposite heel strike) and its slope per
unit fraction of pre-swing [rad], faded out by foot off."""
I_TOE_X = I_BLEND + 4
"""Per leg the x relative to the hip of the toe's contact point (the bent toe part's lowest
vertex) at the last tick its toe waited on the belt after foot off [m], and whether it is set
(1) or the toe is leaving the belt (:data:`LEAVING`: it was pulled forward; until the rigid
toe clears, the toe part still bends and a touch is not a scuff)."""
LEAVING = 2.0
STATE_SIZE = I_TOE_X + 4
NUM_LEVELS = 5
"""Impedance levels of the swing ankle's voluntary feedback (scale 1 .. max_impedance_scale,
evenly spaced); one more mode is the saturated voluntary torque (feedback off)."""
NUM_MODES = NUM_LEVELS + 1
HOLD_END = 0.5
"""Leg phase until which the stance foot's contact is held to the belt: the opposite heel
strike (then pre-swing, where the model's trailing foot rolls on its bent toe)."""
MTC_SEARCH = (0.2, 0.8)
"""Fractions of swing in which the strategy looks for the swing's MTC (as ``analyze``)."""

# Float parameter vector ``fp``: scalars.
(
    F_H,  # tick [s]
    F_FO,  # foot-off phase of the reference
    F_KV,  # voluntary ankle stiffness [N m/rad]
    F_BV,  # voluntary ankle damping [N m s/rad]
    F_KP,  # passive ankle stiffness [N m/rad]
    F_BP,  # passive ankle damping [N m s/rad]
    F_TAU_LO,  # voluntary ankle torque limits [N m]
    F_TAU_HI,
    F_KPUSH,  # stance push-off stiffness k_p + k_v [N m/rad]
    F_LAND_DECAY,  # per-tick decay of the landing deviation
    F_NX,  # belt normal (x, z)
    F_NZ,
    F_SLOPE,  # belt slope [rad]
    F_LT,  # thigh and shank length [m]
    F_LS,
    F_ASIS_X,  # ASIS relative to the hip joint centre at tilt 0 (x, z) [m]
    F_ASIS_Z,
    F_G,  # gravity [m/s^2]
    F_KNEE_PER_HIP,  # strategy: knee flexion per hip flexion [rad/rad]
    F_RFX_GAIN,  # reflex drive per rad of swing ankle plantarflexion deviation [rad/rad]
    F_RFX_DECAY,  # per-tick decay of the reflex lag, exp(-h / tau)
    F_RFX_INV_TAU,  # 1 / tau [1/s]
    F_SCUFF,  # reflex drive of a toe contact [rad]
    F_ADAPT_RATE,  # fraction of the MTC shortfall corrected per stride
    F_ADAPT_DECAY,  # fraction of the feed-forward given up per stride
    F_ADAPT_TARGET,  # MTC below which the shortfall counts: target - deadband [m]
    F_ADAPT_INV_SENS,  # flexion command per metre of MTC [rad/m]
    F_MAX_FLEX,  # cap of the flexion command [rad]
    F_OVERLAP,  # share of the voluntarily active units stimulation recruits again
    F_INV_TDF,  # 1 / maximal voluntary dorsiflexion torque [1/(N m)]
    F_INV_TPF,  # 1 / maximal voluntary plantarflexion torque [1/(N m)]
    F_TDF_PER_TPF,  # maximal voluntary dorsiflexion / plantarflexion torque
    F_REG_GAIN,  # Emken g: own contribution per m of MTC error, per stride
    F_REG_KEEP,  # Emken f = 1 - forgetting
    F_REG_TARGET,  # preferred MTC [m]
    F_ANK_SHARE,  # share of a contribution change the TA drive takes first
    F_ANK_SENS,  # MTC per unit of TA drive change [m]
    F_SIG_MIN,  # TA drive change bounds (fractions of the own drive)
    F_SIG_MAX,
    F_HK_MIN,  # hip flexion change bounds [rad]
    F_HK_MAX,
    F_HK_SENS,  # MTC per rad of hip flexion command [m/rad]
    F_MEM,  # weight of the last swing in the perturbation memory
    F_P_NORM,  # 1 / (passive + voluntary stiffness) [rad/(N m)]
    F_IMP_GAIN,  # impedance scale per rad of expected surprise
    F_IMP_MAX,  # largest impedance scale
    F_MARGIN_GAIN,  # safety margin per rad of expected surprise [m/rad]
    F_MARGIN_MAX,  # largest safety margin [m]
    F_BELT,  # share of the stance thigh correction that holds the contact on the belt
    F_BELT_DX,  # lab x the belt carries a point per tick [m]
) = range(50)
F_KV_LEV = 50
"""Per impedance level the voluntary ankle stiffness [N m/rad]."""
F_BV_LEV = F_KV_LEV + NUM_LEVELS
"""... the voluntary ankle damping [N m s/rad]."""
F_CC_LEV = F_BV_LEV + NUM_LEVELS
"""... the co-contraction: voluntary activation of TA (and the GS's that balances it) [0..1]."""
F_FOOT = F_CC_LEV + NUM_LEVELS
"""Per leg (m * rho [kg m], CoM angle [rad], inertia about the ankle [kg m^2]) of the foot."""
F_MARKER = F_FOOT + 6
"""Per leg the 4 shoe markers (x, z) relative to the ankle in the foot frame [m]."""
F_MTP = F_MARKER + 16
"""Per leg the toe hinge (MTP line) point (x, z) relative to the ankle [m]."""
F_TEMPLATE = F_MTP + 4
"""Marker port template (``MARKER_PORT_SIZE``): the constant lateral (y) coordinates; x and z
are 0."""
F_CHAN = F_TEMPLATE + MARKER_PORT_SIZE
"""Per channel ``CHAN_SIZE`` muscle constants, offsets ``C_*``."""
(
    C_PW0,  # recruitment threshold [us]
    C_INV_TAU,  # 1 / recruitment pulse-width scale [1/us]
    C_NORM,  # recruitment normalisation
    C_INV_CAL,  # 1 / calibration current [1/mA]
    C_TMAX,  # maximum torque [N m]
) = range(5)
C_TRANS = 5
"""Activation transition (2 x 4: [a, a'] from [a, a', r_old, r_new])."""
C_MEAN = 13
"""Tick-mean activation (4) from [a, a', r_old, r_new]."""
C_MU_MIN, C_INV_TF, C_INV_TR, C_REST = 17, 18, 19, 20  # fatigue: min, 1/T_fat, 1/T_rec, decay
CHAN_SIZE = 21
F_PHI = F_CHAN + 4 * CHAN_SIZE
"""Ankle deviation transition Phi per (leg, mode): 2 x 2, row-major. Modes 0 ..
``NUM_LEVELS - 1`` are the impedance levels, mode ``NUM_LEVELS`` the saturated voluntary
torque."""
F_G0 = F_PHI + 2 * NUM_MODES * 4
"""First-order-hold input gains per (leg, mode): G0 (2) on u at the tick start."""
F_G1 = F_G0 + 2 * NUM_MODES * 2
"""... and G1 (2) on u at the tick end."""
F_HM = F_G1 + 2 * NUM_MODES * 2
"""Exact response per (leg, mode, channel) of [e, e'] (2 rows) to [a, a', r_old, r_new] (4)
per unit torque."""
F_SIZE = F_HM + 2 * NUM_MODES * 4 * 8

# Int parameter vector ``ip``.
P_NOISE_ON, P_OCC_ON = 0, 1  # 0/1
P_TOE_CELLS = 2
"""Per leg the number of toe-hinge cells in ``toe``."""
P_DELAY = 4
"""Per channel the electromechanical delay [whole ticks]."""
P_REFLEX_DELAY = 8
"""Reflex latency [whole ticks, 1 .. MAX_REFLEX_TICKS - 1]."""
P_SIZE = 9


@njit(cache=True)
def compiled_layout() -> tuple[int, int, int, int, int, int, int]:
    """(STATE_SIZE, MARKER_PORT_SIZE, MAX_DELAY_TICKS, F_SIZE, O_LASI, O_RASI, O_ANKLE) as
    compiled into the cached code."""
    return STATE_SIZE, MARKER_PORT_SIZE, MAX_DELAY_TICKS, F_SIZE, O_LASI, O_RASI, O_ANKLE


def check_compiled_layout() -> None:
    """Raise if the cached machine code was compiled with another state layout (a constant of
    another module changed since: numba's cache only watches this file)."""
    got = compiled_layout()
    want = (STATE_SIZE, MARKER_PORT_SIZE, MAX_DELAY_TICKS, F_SIZE, O_LASI, O_RASI, O_ANKLE)
    if tuple(got) != want:
        raise RuntimeError(
            f"walker_kernel: the numba cache was compiled for layout {tuple(got)}, the code "
            f"now has {want}; delete systems/plant/__pycache__/walker_kernel.*.nb[ic]"
        )


@njit(cache=True)
def _min3(a: float, b: float, c: float) -> float:
    """``min(a, b, c)`` with Python's tie rule (the first of equal values)."""
    m = a
    if b < m:
        m = b
    if c < m:
        m = c
    return m


@njit(cache=True)
def _smooth(x: float) -> float:
    """Smoothstep on [0, 1] (clamped)."""
    x = 0.0 if x < 0.0 else (1.0 if x > 1.0 else x)
    return x * x * (3.0 - 2.0 * x)


@njit(cache=True)
def lookup(
    out: np.ndarray,
    ko: int,
    table: np.ndarray,
    strides: np.ndarray,
    leg: int,
    phase: float,
    stride: int,
    t_stride: float,
    full: bool,
) -> None:
    """Reference (thigh, knee, ankle, tilt, pelvis z) of one leg at ``phase`` with its stride's
    perturbation, into ``out[ko : ko + 15]`` as ``[deriv][row]`` (time derivatives 0-2 in
    rad, m and per s, s^2). With ``full=False`` only the positions (derivatives set to 0)."""
    f = phase * TABLE_SIZE
    i = int(f)
    fr = f - i
    s = stride % NUM_STRIDES_TABLE
    zb = 1 + 6 * leg
    z0 = strides[s, zb]
    z1 = strides[s, zb + 1]
    z2 = strides[s, zb + 2]
    z3 = strides[s, zb + 3]
    z4 = strides[s, zb + 4]
    z5 = strides[s, zb + 5]
    inv = 1.0 / t_stride
    scale = 1.0
    nd = 3 if full else 1
    for d in range(nd):
        a0, b0 = table[leg, i, d, 0], table[leg, i + 1, d, 0]
        a1, b1 = table[leg, i, d, 1], table[leg, i + 1, d, 1]
        a2, b2 = table[leg, i, d, 2], table[leg, i + 1, d, 2]
        a3, b3 = table[leg, i, d, 3], table[leg, i + 1, d, 3]
        a4, b4 = table[leg, i, d, 4], table[leg, i + 1, d, 4]
        a5, b5 = table[leg, i, d, 5], table[leg, i + 1, d, 5]
        a6, b6 = table[leg, i, d, 6], table[leg, i + 1, d, 6]
        w1 = a5 + (b5 - a5) * fr
        w2 = a6 + (b6 - a6) * fr
        o = ko + 5 * d
        out[o] = (a0 + (b0 - a0) * fr + w1 * z0 + w2 * z3) * scale
        out[o + 1] = (a1 + (b1 - a1) * fr + w1 * z1 + w2 * z4) * scale
        out[o + 2] = (a2 + (b2 - a2) * fr + w1 * z2 + w2 * z5) * scale
        out[o + 3] = (a3 + (b3 - a3) * fr) * scale
        out[o + 4] = (a4 + (b4 - a4) * fr) * scale
        scale *= inv
    for j in range(5 * nd, 15):
        out[ko + j] = 0.0


@njit(cache=True)
def swing_inputs(k: np.ndarray, ko: int, e0: float, fp: np.ndarray, leg: int) -> tuple:
    """Gravity/inertia difference torque [N m] at deviation ``e0`` [rad] and the voluntary
    feed-forward torque [N m], from one time point's reference kinematics ``k[ko : ko + 15]``
    (layout of :func:`lookup`)."""
    th_t, th_k, th_a = k[ko], k[ko + 1], k[ko + 2]
    al_s = th_t - th_k
    w_t, w_s = k[ko + 5], k[ko + 5] - k[ko + 6]
    dw_t, dw_s = k[ko + 10], k[ko + 10] - k[ko + 11]
    lt, ls = fp[F_LT], fp[F_LS]
    ct, stt, cs, ss = math.cos(th_t), math.sin(th_t), math.cos(al_s), math.sin(al_s)
    ax = lt * (dw_t * ct - w_t * w_t * stt) + ls * (dw_s * cs - w_s * w_s * ss)
    az = (
        k[ko + 14]
        + lt * (dw_t * stt + w_t * w_t * ct)
        + ls * (dw_s * ss + w_s * w_s * cs)
        + fp[F_G]
    )
    fo = F_FOOT + 3 * leg
    m_rho, com_angle, inertia = fp[fo], fp[fo + 1], fp[fo + 2]
    ang = al_s + th_a + com_angle
    tau_ref = -m_rho * (math.cos(ang) * az - math.sin(ang) * ax)
    tau_act = -m_rho * (math.cos(ang + e0) * az - math.sin(ang + e0) * ax)
    tff = inertia * (k[ko + 12] + dw_s) + fp[F_KP] * th_a + fp[F_BP] * k[ko + 7] - tau_ref
    return tau_act - tau_ref, tff


@njit(cache=True)
def _channel(x: np.ndarray, stim: np.ndarray, fp: np.ndarray, ip: np.ndarray, c: int) -> tuple:
    """One muscle channel's tick: recruitment into the ring buffer, exact activation, exact
    fatigue. Returns the activation inputs ``(a0, a'0, r_old, r_new)`` of the tick, the torque
    scale ``max torque * fitness`` at its start and the torque at its end [N m]."""
    tick = int(x[I_TICK])
    base = I_HIST + c * MAX_DELAY_TICKS
    ia = I_ACT + 2 * c
    p = F_CHAN + c * CHAN_SIZE
    m = ip[P_DELAY + c]
    cur = stim[4 + c]
    pw_eff = stim[c] * cur * fp[p + C_INV_CAL] if cur > 0.0 else 0.0
    pw0 = fp[p + C_PW0]
    if pw_eff > pw0:
        r = (1.0 - math.exp(-(pw_eff - pw0) * fp[p + C_INV_TAU])) * fp[p + C_NORM]
        r = 1.0 if r > 1.0 else r
    else:
        r = 0.0
    x[base + tick % MAX_DELAY_TICKS] = r
    r_new = x[base + (tick - m) % MAX_DELAY_TICKS]
    r_old = x[base + (tick - m - 1) % MAX_DELAY_TICKS]
    a0 = x[ia]
    ad0 = x[ia + 1]
    mu0 = x[O_FAT + c]
    tmax = fp[p + C_TMAX]
    scale = tmax * mu0
    if a0 == 0.0 and ad0 == 0.0 and r_old == 0.0 and r_new == 0.0:
        # Resting muscle: activation stays 0, fitness recovers (exact, a = 0).
        x[O_FAT + c] = 1.0 - (1.0 - mu0) * fp[p + C_REST]
        x[O_ACT + c] = 0.0
        return a0, ad0, r_old, r_new, scale, 0.0
    t = p + C_TRANS
    a1 = fp[t] * a0 + fp[t + 1] * ad0 + fp[t + 2] * r_old + fp[t + 3] * r_new
    ad1 = fp[t + 4] * a0 + fp[t + 5] * ad0 + fp[t + 6] * r_old + fp[t + 7] * r_new
    t = p + C_MEAN
    am = fp[t] * a0 + fp[t + 1] * ad0 + fp[t + 2] * r_old + fp[t + 3] * r_new
    am = 0.0 if am < 0.0 else (1.0 if am > 1.0 else am)
    inv_tf, inv_tr = fp[p + C_INV_TF], fp[p + C_INV_TR]
    rate = am * inv_tf + (1.0 - am) * inv_tr
    target = (fp[p + C_MU_MIN] * am * inv_tf + (1.0 - am) * inv_tr) / rate
    mu1 = target + (mu0 - target) * math.exp(-rate * fp[F_H])
    x[ia] = a1
    x[ia + 1] = ad1
    x[O_FAT + c] = mu1
    a1c = 0.0 if a1 < 0.0 else a1
    x[O_ACT + c] = 1.0 if a1c > 1.0 else a1c
    return a0, ad0, r_old, r_new, scale, tmax * mu1 * a1c


@njit(cache=True)
def _add_fes(e1: float, ed1: float, fp: np.ndarray, hb: int, ch: tuple, scale: float) -> tuple:
    """Add one channel's exact FES response (``F_HM`` block at ``hb``) to ``(e1, e'1)``."""
    if scale == 0.0 or (ch[0] == 0.0 and ch[1] == 0.0 and ch[2] == 0.0 and ch[3] == 0.0):
        return e1, ed1
    e1 += scale * (fp[hb] * ch[0] + fp[hb + 1] * ch[1] + fp[hb + 2] * ch[2] + fp[hb + 3] * ch[3])
    ed1 += scale * (
        fp[hb + 4] * ch[0] + fp[hb + 5] * ch[1] + fp[hb + 6] * ch[2] + fp[hb + 7] * ch[3]
    )
    return e1, ed1


@njit(cache=True)
def fes_share(overlap: float, voluntary_activation: float) -> float:
    """Share of a stimulated muscle's evoked torque that adds to its voluntary torque:
    ``1 - overlap a_v``. Stimulation recruits motor units whatever the voluntary drive, so the
    units already active voluntarily (the share ``a_v`` of the muscle, independent of which
    ones the electrodes reach) give no extra torque: the whole muscle's activation is
    ``a_v + a_s' - a_v a_s'`` with ``a_s'`` the evoked share, and the superimposed torque falls
    linearly with voluntary effort (Langzam et al. 2007; Kooistra et al. 2007). Never above the
    muscle's maximum: ``T_vol a_v + T_FES a_s (1 - a_v) <= T_vol`` when ``T_FES <= T_vol``."""
    return 1.0 - overlap * voluntary_activation


@njit(cache=True)
def voluntary_activations(fp: np.ndarray, tau_vol: float, level: int) -> tuple:
    """Voluntary activation (0..1) of the dorsiflexors (TA) and plantarflexors (GS) for the net
    voluntary ankle torque ``tau_vol`` [N m] (dorsiflexion > 0) and the co-contraction of
    impedance ``level``: the torque's own muscle plus the co-contraction, whose TA and GS
    torques cancel."""
    cc = fp[F_CC_LEV + level]
    a_ta = cc + (tau_vol * fp[F_INV_TDF] if tau_vol > 0.0 else 0.0)
    a_gs = cc * fp[F_TDF_PER_TPF] + (-tau_vol * fp[F_INV_TPF] if tau_vol < 0.0 else 0.0)
    return (1.0 if a_ta > 1.0 else a_ta), (1.0 if a_gs > 1.0 else a_gs)


@njit(cache=True)
def _swing_update(
    x: np.ndarray,
    fp: np.ndarray,
    leg: int,
    e0: float,
    ed0: float,
    u0: float,
    tff0: float,
    ta: tuple,
    gs: tuple,
) -> tuple:
    """Exact one-tick update of a swing ankle's deviation ``(e, e')`` [rad, rad/s] (module
    docstring of ``walker_core``); ``u0, tff0`` = :func:`swing_inputs` at the tick start, the
    tick end's kinematics are in ``x``; ``ta, gs`` = the leg's channels (:func:`_channel`).

    The voluntary torque is the feedback of the leg's impedance level plus the regulation's
    change of the TA drive (``sigma`` times its dorsiflexing part), with the deviation frozen
    at the tick start as for the gravity term, clipped to the participant's strength (decided
    at the tick start); each channel's evoked torque is scaled by the mean of
    :func:`fes_share` of that muscle's voluntary activation at the tick's two ends. The felt
    evoked torque is added to the swing's sum."""
    u1, tff1 = swing_inputs(x, I_KIN + 15 * leg, e0, fp, leg)
    lev = int(x[I_LEVEL + leg])
    fb = fp[F_KV_LEV + lev] * e0 + fp[F_BV_LEV + lev] * ed0
    tau_v0 = tff0 - fb
    tau_v1 = tff1 - fb
    sig = x[I_SIG + leg]
    d0 = d1 = 0.0
    if sig != 0.0:
        if tau_v0 > 0.0:
            d0 = sig * tau_v0
        if tau_v1 > 0.0:
            d1 = sig * tau_v1
        tau_v0 += d0
        tau_v1 += d1
    tau_lo, tau_hi = fp[F_TAU_LO], fp[F_TAU_HI]
    if tau_lo <= tau_v0 <= tau_hi:
        mode = lev
        if sig != 0.0:
            u0 += d0
            u1 += d1
    else:
        mode = NUM_LEVELS
        tau_sat = tau_hi if tau_v0 > tau_hi else tau_lo
        u0 += tau_sat - tff0
        u1 += tau_sat - tff1
        tau_v0 = tau_v1 = tau_sat
    lm = NUM_MODES * leg + mode
    ph = F_PHI + 4 * lm
    g0 = F_G0 + 2 * lm
    g1 = F_G1 + 2 * lm
    e1 = fp[ph] * e0 + fp[ph + 1] * ed0 + fp[g0] * u0 + fp[g1] * u1
    ed1 = fp[ph + 2] * e0 + fp[ph + 3] * ed0 + fp[g0 + 1] * u0 + fp[g1 + 1] * u1
    hm = F_HM + 32 * lm
    c_ta, c_gs = (TA_L, GS_L) if leg == LEFT else (TA_R, GS_R)
    a_ta, a_gs = voluntary_activations(fp, tau_v1, lev)
    x[I_VOL + c_ta] = a_ta
    x[I_VOL + c_gs] = a_gs
    s_ta, s_gs = ta[4], gs[4]
    t_ta, t_gs = ta[5], gs[5]
    ov = fp[F_OVERLAP]
    if ov != 0.0:
        # each muscle's share over the tick: the mean of its tick-start and tick-end shares
        # (the deviation frozen at the tick start, as the gravity term)
        a_ta0, a_gs0 = voluntary_activations(fp, tau_v0, lev)
        f_ta = 0.5 * (fes_share(ov, a_ta0) + fes_share(ov, a_ta))
        f_gs = 0.5 * (fes_share(ov, a_gs0) + fes_share(ov, a_gs))
        s_ta *= f_ta
        s_gs *= f_gs
        t_ta *= f_ta
        t_gs *= f_gs
    e1, ed1 = _add_fes(e1, ed1, fp, hm + 8 * c_ta, ta, s_ta)
    e1, ed1 = _add_fes(e1, ed1, fp, hm + 8 * c_gs, gs, -s_gs)
    x[I_PSUM + leg] += t_gs - t_ta
    x[I_PCNT + leg] += 1.0
    return e1, ed1


@njit(cache=True)
def _ankle(
    x: np.ndarray,
    fp: np.ndarray,
    leg: int,
    swing0: bool,
    u0: float,
    tff0: float,
    heel_strike: bool,
    p1: float,
    ta: tuple,
    gs: tuple,
) -> None:
    """One leg's ankle deviation over the tick: exact swing update if the leg swung at the
    tick start, then at the tick end in stance the landing transient and push-off."""
    ie = I_E + 2 * leg
    e0, ed0 = x[ie], x[ie + 1]
    if swing0:
        e1, ed1 = _swing_update(x, fp, leg, e0, ed0, u0, tff0, ta, gs)
    else:
        e1, ed1 = e0, ed0
        x[I_VOL + leg] = 0.0  # TA of the leg (channels TA_L, TA_R = 0, 1)
        x[I_VOL + 2 + leg] = 0.0  # GS of the leg (GS_L, GS_R = 2, 3)
    fo = fp[F_FO]
    land = x[I_LAND + leg]
    if heel_strike:
        land = e1
    if p1 < fo:  # stance at the tick end: landing transient + push-off
        if not heel_strike:
            land *= fp[F_LAND_DECAY]
        w_push = _smooth((p1 - 0.5) / (fo - 0.5)) if p1 > 0.5 else 0.0
        e_st = land + w_push * (ta[5] - gs[5]) / fp[F_KPUSH]
        ed1 = (e_st - e0) / fp[F_H]
        e1 = e_st
    x[I_LAND + leg] = land
    x[ie] = e1
    x[ie + 1] = ed1


@njit(cache=True)
def lowest(support: np.ndarray, leg: int, which: int, gamma: float, px: float) -> float:
    """``px`` + the lowest height along the belt normal [m] of a shoe hull (``support``
    index ``which``) turned by ``gamma`` = belt slope - foot pitch [rad]."""
    k = int((gamma + math.pi) * (SUPPORT_STEPS / (2.0 * math.pi))) % SUPPORT_STEPS
    cg, sg = math.cos(gamma), math.sin(gamma)
    q = support[leg, which, k]
    return px + _min3(
        cg * q[0, 1] - sg * q[0, 0], cg * q[1, 1] - sg * q[1, 0], cg * q[2, 1] - sg * q[2, 0]
    )


@njit(cache=True)
def _hull_min(support: np.ndarray, leg: int, which: int, k: int, cg: float, sg: float) -> float:
    """Lowest height along the belt normal of hull ``which`` in direction cell ``k``."""
    q = support[leg, which, k]
    return _min3(
        cg * q[0, 1] - sg * q[0, 0], cg * q[1, 1] - sg * q[1, 0], cg * q[2, 1] - sg * q[2, 0]
    )


@njit(cache=True)
def _toe_bend(
    fp: np.ndarray,
    ip: np.ndarray,
    support: np.ndarray,
    toe: np.ndarray,
    leg: int,
    k: int,
    cg: float,
    sg: float,
    gamma: float,
    ankle_h: float,
) -> tuple:
    """The toe hinge of a stance foot (:func:`stance_clearance`): ``(rear, toe_h, beta,
    h_hinge)``, the rear anterior sole's and the toe part's heights above the belt [m], the
    bend [rad] (0 unbent) and the hinge's height [m]."""
    rear = ankle_h + _hull_min(support, leg, 2, k, cg, sg)
    hx, hzz = fp[F_MTP + 2 * leg], fp[F_MTP + 2 * leg + 1]
    h_hinge = ankle_h + cg * hzz - sg * hx
    toe_h = h_hinge + _hull_min(support, leg, 3, k, cg, sg)
    beta = 0.0
    if toe_h < 0.0:
        hh = h_hinge if h_hinge > 0.0 else 0.0  # hinge below the belt: toe lies flat
        i = int(hh * (1.0 / TOE_HINGE_STEP_M))
        need = -math.pi
        if i < ip[P_TOE_CELLS + leg]:
            for j in range(2):
                r, a = toe[leg, i, j, 0], toe[leg, i, j, 1]
                v = hh / r
                if v < 1.0:  # else the point cannot reach the belt
                    v = -a - math.asin(v)
                    if v > need:
                        need = v
        b = need + gamma
        if b > 0.0:
            beta = b
            toe_h = lowest(support, leg, 3, gamma - beta, h_hinge)
    return rear, toe_h, beta, h_hinge


@njit(cache=True)
def stance_clearance(
    fp: np.ndarray,
    ip: np.ndarray,
    support: np.ndarray,
    toe: np.ndarray,
    leg: int,
    k: int,
    cg: float,
    sg: float,
    gamma: float,
    ankle_h: float,
) -> float:
    """Anterior-sole clearance [m] of a stance foot with the toe hinge (docs/plant.md).

    ``gamma`` = belt slope - foot pitch [rad] (``k`` its support-table index, ``cg, sg`` its
    cosine and sine); ``ankle_h`` = the ankle's height above the belt along its normal [m].
    The toe part turns up about the hinge by the smallest angle ``beta >= 0`` that keeps every
    toe point ``q = r (cos a, sin a)`` (about the hinge) on or above the belt:
    ``h_H + r sin(psi + beta + a) >= 0`` with ``psi = -gamma``, i.e.
    ``beta = max(0, max_q(-a - asin(h_H / r)) - psi)`` (:func:`_toe_bend`)."""
    rear, toe_h, _, _ = _toe_bend(fp, ip, support, toe, leg, k, cg, sg, gamma, ankle_h)
    return rear if rear < toe_h else toe_h


@njit(cache=True)
def _leg_pose(x: np.ndarray, fp: np.ndarray, support: np.ndarray, leg: int) -> tuple:
    """First pass of :func:`write_outputs` for one leg: its joint angles [deg], shoe marker x
    and lateral-malleolus marker x [m] into ``x``. Returns (support cell, cos, sin of gamma =
    belt slope - foot pitch, gamma, ankle height along the belt normal, ankle z, cos and sin of
    the pitch, the hip height above the belt its rear sole needs) for the second pass."""
    lt, ls = fp[F_LT], fp[F_LS]
    ko = I_KIN + 15 * leg
    th_t, th_k = x[ko], x[ko + 1]
    ankle = x[ko + 2] + x[I_E + 2 * leg]
    al_s = th_t - th_k
    pitch = al_s + ankle
    axp = lt * math.sin(th_t) + ls * math.sin(al_s)
    azp = -lt * math.cos(th_t) - ls * math.cos(al_s)
    # Height of the ankle along the belt normal, then of the rear sole's lowest point.
    base = fp[F_NX] * axp + fp[F_NZ] * azp
    gamma = fp[F_SLOPE] - pitch
    k = int((gamma + math.pi) * (SUPPORT_STEPS / (2.0 * math.pi))) % SUPPORT_STEPS
    cg, sg = math.cos(gamma), math.sin(gamma)
    low = -base - _hull_min(support, leg, 0, k, cg, sg)
    c, s = math.cos(pitch), math.sin(pitch)
    # Shoe marker x now; z once the pelvis height is known (second pass).
    mo = F_MARKER + 8 * leg
    j = O_MARKERS + SHOE_STRIDE * leg
    x[j] = axp + c * fp[mo] - s * fp[mo + 1]
    x[j + 3] = axp + c * fp[mo + 2] - s * fp[mo + 3]
    x[j + 6] = axp + c * fp[mo + 4] - s * fp[mo + 5]
    x[j + 9] = axp + c * fp[mo + 6] - s * fp[mo + 7]
    # The lateral malleolus: on the shank's distal end, the ankle joint centre in the sagittal
    # plane (docs/plant.md, "Markers"; its lateral offset is in the template).
    x[O_ANKLE + ANKLE_STRIDE * leg] = axp
    deg = 180.0 / math.pi
    io = O_ANGLES + 3 * leg
    x[io] = (th_t + x[ko + 3]) * deg
    x[io + 1] = th_k * deg
    x[io + 2] = ankle * deg
    return k, cg, sg, gamma, base, azp, c, s, low


@njit(cache=True)
def _leg_finish(
    x: np.ndarray,
    fp: np.ndarray,
    ip: np.ndarray,
    support: np.ndarray,
    toe: np.ndarray,
    leg: int,
    pose: tuple,
    hinge: bool,
    hn: float,
) -> float:
    """Second pass of :func:`write_outputs` for one leg: clearance [m], shoe marker and
    lateral-malleolus marker z [m] with the hip at height ``hn`` above the belt along its
    normal [m]. ``hinge``: the toe is on the belt (stance, or after foot off until it lifts),
    so the toe part may bend. Returns
    the rigid shoe's anterior-sole clearance [m] (toe hinge at 0)."""
    k, cg, sg, gamma, base, azp, c, s, _ = pose
    # The rigid anterior sole (toe hinge at 0): the clearance in swing, and with the toe on
    # the belt while it is not below it (then the hinge stays at 0).
    c_rigid = base + hn + _hull_min(support, leg, 1, k, cg, sg)
    clear = c_rigid
    if c_rigid < 0.0 and hinge:
        clear = stance_clearance(fp, ip, support, toe, leg, k, cg, sg, gamma, base + hn)
    x[O_CLEAR + leg] = clear
    # Shoe marker z: (ankle z + rotated point) + pelvis height, in that order.
    hz = hn / fp[F_NZ]
    mo = F_MARKER + 8 * leg
    j = O_MARKERS + SHOE_STRIDE * leg + 2
    x[j] = azp + s * fp[mo] + c * fp[mo + 1] + hz
    x[j + 3] = azp + s * fp[mo + 2] + c * fp[mo + 3] + hz
    x[j + 6] = azp + s * fp[mo + 4] + c * fp[mo + 5] + hz
    x[j + 9] = azp + s * fp[mo + 6] + c * fp[mo + 7] + hz
    x[O_ANKLE + ANKLE_STRIDE * leg + 2] = azp + hz
    return c_rigid


@njit(cache=True)
def write_outputs(
    x: np.ndarray,
    fp: np.ndarray,
    ip: np.ndarray,
    support: np.ndarray,
    toe: np.ndarray,
    phase_l: float,
    phase_r: float,
) -> tuple:
    """Markers (noise-free), clearance and joint angles [m, m, deg] of the pose in ``x``: the
    leg phases given, the reference kinematics at ``I_KIN``, the ankle deviations at ``I_E``
    and the lift-off flags at ``I_LIFT`` (a toe not yet lifted may bend). Returns the hip
    height above the belt along its normal [m] and each leg's rigid anterior-sole clearance
    [m] (left, right)."""
    for j in range(MARKER_PORT_SIZE):
        x[O_MARKERS + j] = fp[F_TEMPLATE + j]
    pose_l = _leg_pose(x, fp, support, LEFT)
    pose_r = _leg_pose(x, fp, support, RIGHT)
    # Pelvis height: the stance foot that needs the highest hip touches the belt; any other
    # stance foot is on or above it (docs/plant.md, "Pelvis and stance contact").
    low_l, low_r = pose_l[8], pose_r[8]
    fo = fp[F_FO]
    st_l, st_r = phase_l < fo, phase_r < fo
    if st_l and st_r:
        hn = low_l if low_l > low_r else low_r
    else:
        hn = low_l if st_l else low_r
    hinge_l = st_l or x[I_LIFT + LEFT] == 0.0 or x[I_TOE_X + 1] == LEAVING
    hinge_r = st_r or x[I_LIFT + RIGHT] == 0.0 or x[I_TOE_X + 3] == LEAVING
    cr_l = _leg_finish(x, fp, ip, support, toe, LEFT, pose_l, hinge_l, hn)
    cr_r = _leg_finish(x, fp, ip, support, toe, RIGHT, pose_r, hinge_r, hn)
    hz = hn / fp[F_NZ]
    tilt = x[I_KIN + 15 * RIGHT + 3]
    ct, st = math.cos(tilt), math.sin(tilt)
    fx, fz = fp[F_ASIS_X], fp[F_ASIS_Z]
    # Anterior tilt turns the pelvis forward-down (clockwise seen from the left).
    ax = ct * fx + st * fz
    az = hz - st * fx + ct * fz
    x[O_LASI] = ax
    x[O_RASI] = ax
    x[O_LASI + 2] = az
    x[O_RASI + 2] = az
    return hn, cr_l, cr_r


FOOT_POSE_SIZE = 6
"""Per leg (left, right) the ankle joint centre's lab x, z [m] and the shoe's pitch [rad]
(toe up positive): :func:`foot_pose`."""


@njit("void(float64[::1], float64[::1], int64[::1], float64[:, :, :, :, ::1], "
      "float64[:, :, :, ::1], float64[::1], float64[::1])", cache=True)
def foot_pose(
    x: np.ndarray,
    fp: np.ndarray,
    ip: np.ndarray,
    support: np.ndarray,
    toe: np.ndarray,
    scratch: np.ndarray,
    out: np.ndarray,
) -> None:
    """The noise-free pose of both shoes in the walker state ``x`` (after a tick) into ``out``
    (:data:`FOOT_POSE_SIZE`): :func:`write_outputs` on a copy (``scratch``, ``STATE_SIZE``)
    at the state's own phases, so the pose is the one its markers were made from, before
    their measurement noise (``systems/plant/foot_kinematics.py`` differentiates it)."""
    for j in range(x.shape[0]):
        scratch[j] = x[j]
    phi = x[I_PHI]
    write_outputs(scratch, fp, ip, support, toe, (phi + 0.5) % 1.0, phi)
    for leg in range(2):
        ko = I_KIN + 15 * leg
        out[3 * leg] = scratch[O_ANKLE + ANKLE_STRIDE * leg]
        out[3 * leg + 1] = scratch[O_ANKLE + ANKLE_STRIDE * leg + 2]
        out[3 * leg + 2] = x[ko] - x[ko + 1] + x[ko + 2] + x[I_E + 2 * leg]


@njit(cache=True)
def _strategy_shapes(sw: float) -> tuple:
    """Shapes of the clearance strategy over the swing fraction ``sw`` and their first two
    derivatives in ``sw``: the feed-forward bump ``sin^2(pi sw)`` (largest at mid-swing, where
    MTC falls) and the reflex envelope (rises over the first 15 % of swing, 1 to 70 %, falls
    to 0 at heel strike, so the foot lands on its own reference)."""
    w = math.pi
    ff = math.sin(w * sw) ** 2
    ff1 = w * math.sin(2.0 * w * sw)
    ff2 = 2.0 * w * w * math.cos(2.0 * w * sw)
    if sw < 0.15:
        a = 0.5 * math.pi / 0.15
        env = math.sin(a * sw) ** 2
        env1 = a * math.sin(2.0 * a * sw)
        env2 = 2.0 * a * a * math.cos(2.0 * a * sw)
    elif sw <= 0.7:
        env, env1, env2 = 1.0, 0.0, 0.0
    else:
        b = 0.5 * math.pi / 0.3
        d = sw - 0.7
        env = math.cos(b * d) ** 2
        env1 = -b * math.sin(2.0 * b * d)
        env2 = -2.0 * b * b * math.cos(2.0 * b * d)
    return ff, ff1, ff2, env, env1, env2


@njit(cache=True)
def _strategy(x: np.ndarray, fp: np.ndarray, ip: np.ndarray, leg: int, phase: float, t1: float,
              tick: int) -> None:
    """The voluntary clearance strategy of one leg over the tick (``docs/plant.md``): advance
    the reflex command (first-order lag on the drive of ``P_REFLEX_DELAY`` ticks ago), then in
    swing add the flexion command ``u = A ff(s) + r env(s)`` (capped) to the hip (thigh row)
    and ``knee_per_hip * u`` to the knee of the tick end's kinematics, with its derivatives."""
    slot = (tick - ip[P_REFLEX_DELAY]) % MAX_REFLEX_TICKS
    target = x[I_DRIVE + MAX_REFLEX_TICKS * leg + slot]
    r0 = x[I_RFX + leg]
    r1 = target + (r0 - target) * fp[F_RFX_DECAY]
    rd = (target - r1) * fp[F_RFX_INV_TAU]
    x[I_RFX + leg] = r1
    fo = fp[F_FO]
    if phase < fo:
        return
    amp = x[I_FF + leg] + x[I_HSLK + leg]
    if amp == 0.0 and r1 == 0.0 and rd == 0.0:
        return
    sw = (phase - fo) / (1.0 - fo)
    sd = 1.0 / ((1.0 - fo) * t1)  # d sw / dt
    ff, ff1, ff2, env, env1, env2 = _strategy_shapes(sw)
    u = amp * ff + r1 * env
    du = (amp * ff1 + r1 * env1) * sd + rd * env
    ddu = (amp * ff2 + r1 * env2) * sd * sd + 2.0 * rd * env1 * sd
    if u > fp[F_MAX_FLEX]:
        u, du, ddu = fp[F_MAX_FLEX], 0.0, 0.0
    kr = fp[F_KNEE_PER_HIP]
    ko = I_KIN + 15 * leg
    x[ko] += u
    x[ko + 5] += du
    x[ko + 10] += ddu
    x[ko + 1] += kr * u
    x[ko + 6] += kr * du
    x[ko + 11] += kr * ddu


@njit(cache=True)
def _adapt(x: np.ndarray, fp: np.ndarray, leg: int) -> None:
    """Stride-to-stride feed-forward at heel strike: ``A <- (1 - decay) A + rate *
    max(0, target - MTC) / sensitivity``, clipped to ``[0, max_flexion]``."""
    mtc = x[I_MTC_RUN + leg]
    if mtc < 1.0:
        short = fp[F_ADAPT_TARGET] - mtc
        short = short if short > 0.0 else 0.0
        amp = (1.0 - fp[F_ADAPT_DECAY]) * x[I_FF + leg]
        amp += fp[F_ADAPT_RATE] * short * fp[F_ADAPT_INV_SENS]
        amp = 0.0 if amp < 0.0 else amp
        x[I_FF + leg] = fp[F_MAX_FLEX] if amp > fp[F_MAX_FLEX] else amp
    x[I_MTC_RUN + leg] = 1.0


@njit(cache=True)
def _split_contribution(fp: np.ndarray, reg: float) -> tuple:
    """The own contribution ``reg`` [m of MTC] as (change of the TA drive [fraction], change
    of the hip flexion command [rad]): the ankle takes ``ankle_share`` of it first, hip and
    knee the rest, and each takes over what the other cannot within its bounds."""
    sa, sh = fp[F_ANK_SENS], fp[F_HK_SENS]
    if reg < 0.0:
        s_lim, h_lim = fp[F_SIG_MIN], fp[F_HK_MIN]
    else:
        s_lim, h_lim = fp[F_SIG_MAX], fp[F_HK_MAX]
    sig = 0.0
    if sa > 0.0:
        sig = fp[F_ANK_SHARE] * reg / sa
        sig = (s_lim if sig < s_lim else sig) if reg < 0.0 else (s_lim if sig > s_lim else sig)
    rest = reg - sig * sa
    hk = rest / sh
    hk = (h_lim if hk < h_lim else hk) if reg < 0.0 else (h_lim if hk > h_lim else hk)
    rest -= hk * sh
    if sa > 0.0 and rest != 0.0:
        sig += rest / sa
        sig = (s_lim if sig < s_lim else sig) if reg < 0.0 else (s_lim if sig > s_lim else sig)
    return sig, hk


@njit(cache=True)
def _regulate(x: np.ndarray, fp: np.ndarray, leg: int) -> None:
    """The participant's answer to assistance and perturbation, at heel strike (before the
    swing's MTC is cleared): once the leg has felt stimulation (and from then on),

    * the memories of the perturbation and of its surprise, each weighting the last swing by
      ``memory`` (Scheidt et al. 2001: the last one or two strides): with ``f`` the swing's
      mean evoked plantarflexing torque, ``S <- S + memory (|f - P| - S)``, then
      ``P <- P + memory (f - P)``;
    * the own contribution ``x <- f x + g (MTC_pref + margin - MTC)`` (Emken et al. 2007),
      bounded by what ankle and hip can give or add, then split by :func:`_split_contribution`;
      ``margin = min(margin_max, margin_gain S / k)``;
    * the impedance level from ``1 + gain S / k`` (capped), ``k`` the passive plus voluntary
      ankle stiffness (``S / k`` is the deviation the unexpected part would cause): people
      stiffen against what they cannot predict and learn the rest (Takahashi et al. 2001).
    A leg never stimulated keeps every state at rest, so FES OFF is the walker without them."""
    reg, ph, su = x[I_REG + leg], x[I_PHAT + leg], x[I_SURP + leg]
    if x[I_FELT + leg] != 0.0 or reg != 0.0 or ph != 0.0 or su != 0.0:
        n = x[I_PCNT + leg]
        felt = x[I_PSUM + leg] / n if n > 0.0 else 0.0
        su += fp[F_MEM] * (abs(felt - ph) - su)
        ph += fp[F_MEM] * (felt - ph)
        unexpected = su * fp[F_P_NORM]
        margin = fp[F_MARGIN_GAIN] * unexpected
        margin = fp[F_MARGIN_MAX] if margin > fp[F_MARGIN_MAX] else margin
        reg *= fp[F_REG_KEEP]
        mtc = x[I_MTC_RUN + leg]
        if mtc < 1.0:
            reg += fp[F_REG_GAIN] * (fp[F_REG_TARGET] + margin - mtc)
        lo = fp[F_SIG_MIN] * fp[F_ANK_SENS] + fp[F_HK_MIN] * fp[F_HK_SENS]
        hi = fp[F_SIG_MAX] * fp[F_ANK_SENS] + fp[F_HK_MAX] * fp[F_HK_SENS]
        reg = lo if reg < lo else (hi if reg > hi else reg)
        sig, hk = _split_contribution(fp, reg)
        level = 0
        if fp[F_IMP_MAX] > 1.0:
            scale = 1.0 + fp[F_IMP_GAIN] * unexpected
            scale = fp[F_IMP_MAX] if scale > fp[F_IMP_MAX] else scale
            level = int((scale - 1.0) / (fp[F_IMP_MAX] - 1.0) * (NUM_LEVELS - 1) + 0.5)
        x[I_REG + leg] = reg
        x[I_PHAT + leg] = ph
        x[I_SURP + leg] = su
        x[I_SIG + leg] = sig
        x[I_HSLK + leg] = hk
        x[I_LEVEL + leg] = float(level)
    x[I_FELT + leg] = 0.0
    x[I_PSUM + leg] = 0.0
    x[I_PCNT + leg] = 0.0


@njit(cache=True)
def _lowest_vertex(support: np.ndarray, leg: int, which: int, gamma: float) -> tuple:
    """(x, z) [m] of hull ``which``'s vertex lowest along the belt normal, the hull turned by
    ``gamma`` = belt slope - its pitch [rad] (its own frame: relative to the ankle, or to the
    MTP hinge for the toe part)."""
    k = int((gamma + math.pi) * (SUPPORT_STEPS / (2.0 * math.pi))) % SUPPORT_STEPS
    cg, sg = math.cos(gamma), math.sin(gamma)
    q = support[leg, which, k]
    best, bx, bz = 1e9, 0.0, 0.0
    for j in range(3):
        hgt = cg * q[j, 1] - sg * q[j, 0]
        if hgt < best:
            best, bx, bz = hgt, q[j, 0], q[j, 1]
    return bx, bz


@njit(cache=True)
def _rear_pivot(support: np.ndarray, leg: int, pitch: float, slope: float) -> tuple:
    """(x, z) relative to the ankle (foot frame) [m] of the rear sole's vertex lowest along the
    belt normal at foot ``pitch`` [rad]: the point the stance foot rolls on."""
    return _lowest_vertex(support, leg, 0, slope - pitch)


@njit(cache=True)
def _hip_to_ankle_x(fp: np.ndarray, thigh: float, knee: float) -> float:
    """Lab x of the ankle relative to the hip [m] with the thigh and knee angles given [rad]."""
    return fp[F_LT] * math.sin(thigh) + fp[F_LS] * math.sin(thigh - knee)


@njit(cache=True)
def _foot_x(pitch: float, qx: float, qz: float) -> float:
    """Lab x relative to the ankle [m] of the foot point (qx, qz) (foot frame) at ``pitch``."""
    return qx * math.cos(pitch) - qz * math.sin(pitch)


@njit(cache=True)
def _thigh_for(fp: np.ndarray, target: float, knee: float, near: float) -> float:
    """The thigh angle [rad] nearest ``near`` that puts the ankle at lab x ``target``
    relative to the hip with the knee held: :func:`_hip_to_ankle_x` is
    ``A sin(theta) + B cos(theta) = R sin(theta + beta)``."""
    a = fp[F_LT] + fp[F_LS] * math.cos(knee)
    b = -fp[F_LS] * math.sin(knee)
    r = math.hypot(a, b)
    beta = math.atan2(b, a)
    v = target / r
    v = 1.0 if v > 1.0 else (-1.0 if v < -1.0 else v)
    t1 = math.asin(v) - beta
    t2 = math.pi - math.asin(v) - beta
    d1 = (t1 - near + math.pi) % (2.0 * math.pi) - math.pi
    d2 = (t2 - near + math.pi) % (2.0 * math.pi) - math.pi
    return near + d1 if abs(d1) <= abs(d2) else near + d2


@njit(cache=True)
def _belt_stance(x: np.ndarray, fp: np.ndarray, support: np.ndarray, leg: int, start: bool,
                 p0: float, p1: float) -> None:
    """Stance on the belt, at the tick end (``docs/plant.md``, "Stance on the belt").

    From heel strike to the opposite heel strike (phase :data:`HOLD_END`) the foot keeps the
    pitch its course gives (reference and ankle deviation), its contact point stays where the
    belt has carried it, the hip stays at X = 0 and the knee on its course: the thigh angle
    that satisfies this is solved, and the ankle angle changes by the opposite amount (the
    shank turns over the planted foot). The contact point is the rear sole's lowest vertex at
    that pitch; when the foot rolls onto another vertex, that one is held from where it
    touches. ``start``: the stance begins (heel strike), the contact is taken where the
    reference puts it. In pre-swing the correction fades to 0 at foot off (a cubic from its
    value and rate), so the swing starts on its own course."""
    ko = I_KIN + 15 * leg
    th_ref, knee = x[ko], x[ko + 1]
    pitch = th_ref - knee + x[ko + 2] + x[I_E + 2 * leg]
    iq = I_PIVOT + 2 * leg
    idl = I_DELTA + 2 * leg
    ib = I_BLEND + 2 * leg
    if start:
        qx, qz = _rear_pivot(support, leg, pitch, fp[F_SLOPE])
        x[iq], x[iq + 1] = qx, qz
        x[I_ANCHOR + leg] = _hip_to_ankle_x(fp, th_ref, knee) + _foot_x(pitch, qx, qz)
        x[idl], x[idl + 1] = 0.0, 0.0
        x[ib], x[ib + 1] = 0.0, 0.0
        return
    if p1 >= HOLD_END:  # pre-swing: fade the correction out by foot off
        fo = fp[F_FO]
        span = fo - HOLD_END
        if p0 < HOLD_END:  # the first pre-swing tick: its value and slope per unit fraction
            x[ib] = x[idl]
            x[ib + 1] = x[idl + 1] * x[I_T] * span
        u = (p1 - HOLD_END) / span
        u2 = u * u  # products, not powers: the same roundings compiled and interpreted
        u3 = u2 * u
        delta = (2.0 * u3 - 3.0 * u2 + 1.0) * x[ib] + (u3 - 2.0 * u2 + u) * x[ib + 1]
        x[idl + 1] = (delta - x[idl]) / fp[F_H]
        x[idl] = delta
        x[ko] = th_ref + delta
        x[ko + 2] -= delta
        return
    anchor = x[I_ANCHOR + leg] - fp[F_BELT_DX]
    qx, qz = x[iq], x[iq + 1]
    th = _thigh_for(fp, anchor - _foot_x(pitch, qx, qz), knee, th_ref + x[idl])
    nx, nz = _rear_pivot(support, leg, pitch, fp[F_SLOPE])
    if nx != qx or nz != qz:  # rolled onto the next vertex: hold it from where it touches
        x[iq], x[iq + 1] = nx, nz
        anchor = _hip_to_ankle_x(fp, th, knee) + _foot_x(pitch, nx, nz)
    x[I_ANCHOR + leg] = anchor
    delta = fp[F_BELT] * (th - th_ref)
    x[idl + 1] = (delta - x[idl]) / fp[F_H]
    x[idl] = delta
    x[ko] = th_ref + delta
    x[ko + 2] -= delta


@njit(cache=True)
def _dorsiflex_to_belt(support: np.ndarray, leg: int, gamma: float, ankle_h: float) -> float:
    """Smallest dorsiflexion ``d >= 0`` [rad] that lifts the rigid anterior sole onto the belt:
    ``ankle_h + lowest(gamma - d) >= 0`` (bisection; turning the foot up raises every
    anterior-sole point, which all lie ahead of the ankle)."""
    if ankle_h + lowest(support, leg, 1, gamma, 0.0) >= 0.0:
        return 0.0
    lo, hi = 0.0, 0.05
    while ankle_h + lowest(support, leg, 1, gamma - hi, 0.0) < 0.0 and hi < 1.5:
        lo, hi = hi, 2.0 * hi
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if ankle_h + lowest(support, leg, 1, gamma - mid, 0.0) < 0.0:
            lo = mid
        else:
            hi = mid
    return hi


@njit(cache=True)
def _toe_slides(x: np.ndarray, fp: np.ndarray, ip: np.ndarray, support: np.ndarray,
                toe: np.ndarray, leg: int, hn: float) -> bool:
    """Whether the toe of a foot waiting on the belt after foot off moved forward relative to
    the belt since the last tick (the belt carries a point back by ``F_BELT_DX`` per tick):
    its contact point, the bent toe part's lowest vertex (:func:`_toe_bend`); records its lab
    x for the next tick."""
    pose = _leg_pose(x, fp, support, leg)
    k, cg, sg, gamma = pose[0], pose[1], pose[2], pose[3]
    beta = _toe_bend(fp, ip, support, toe, leg, k, cg, sg, gamma, pose[4] + hn)[2]
    ko = I_KIN + 15 * leg
    th, kn = x[ko], x[ko + 1]
    pitch = fp[F_SLOPE] - gamma
    qx, qz = _lowest_vertex(support, leg, 3, gamma - beta)
    hinge = _foot_x(pitch, fp[F_MTP + 2 * leg], fp[F_MTP + 2 * leg + 1])
    tip = _hip_to_ankle_x(fp, th, kn) + hinge + _foot_x(pitch + beta, qx, qz)
    it = I_TOE_X + 2 * leg
    slides = x[it + 1] != 0.0 and tip - x[it] > 0.0
    x[it] = tip
    x[it + 1] = 1.0
    return slides


@njit(cache=True)
def _contact(
    x: np.ndarray,
    fp: np.ndarray,
    ip: np.ndarray,
    support: np.ndarray,
    toe: np.ndarray,
    leg: int,
    phase: float,
    c_rigid: float,
    hn: float,
) -> bool:
    """Foot and belt after foot off, at the tick end. Until the rigid toe clears the belt the
    toe stays on it (bent about the hinge, the leg still in stance): the first tick it clears
    is the toe-off; with the stance held to the belt also the first tick the toe is pulled
    forward (:func:`_toe_slides`: its contact moves forward relative to the hip while the belt
    carries it back, so it has left the belt), the toe part then still bending until the rigid
    toe clears (leaving, no contact). After lift-off a rigid toe that would pass
    through the belt touches it instead (a scuff): the belt turns the foot up about the ankle
    just enough (the ankle's deviation and its plantarflexing velocity change), and the tick
    is a toe contact. Returns
    whether the toe lifted off in this tick."""
    if phase < fp[F_FO]:
        return False
    lifted = x[I_LIFT + leg] != 0.0
    lift_now = False
    leaving = x[I_TOE_X + 2 * leg + 1] == LEAVING
    if not lifted:
        if c_rigid >= 0.0:
            x[I_LIFT + leg] = 1.0
            lift_now = True
        else:
            if fp[F_BELT] > 0.0 and _toe_slides(x, fp, ip, support, toe, leg, hn):
                # The toe is pulled forward (relative to the hip, while the belt carries it
                # back): it has left the belt, the toe-off. Until the rigid toe clears the belt
                # by itself the toe part still bends (no contact: the toe leaving, not a scuff).
                x[I_LIFT + leg] = 1.0
                x[I_TOE_X + 2 * leg + 1] = LEAVING
                lift_now = True
            if x[O_CLEAR + leg] >= -ON_BELT_M:
                return lift_now  # the toe part, bent, is still on (or just off) the belt
    elif c_rigid >= 0.0:
        if leaving:
            x[I_TOE_X + 2 * leg + 1] = 0.0  # clear of the belt: from now on a touch is a scuff
        return False
    elif leaving and x[O_CLEAR + leg] >= -ON_BELT_M:
        return False  # leaving: the bent toe part is on the belt
    # A rigid part of the shoe is below the belt: the belt turns the foot up.
    ie = I_E + 2 * leg
    pose = _leg_pose(x, fp, support, leg)
    turn = _dorsiflex_to_belt(support, leg, pose[3], pose[4] + hn)
    x[ie] += turn
    if x[ie + 1] < 0.0:
        x[ie + 1] = 0.0
    pose = _leg_pose(x, fp, support, leg)
    _leg_finish(x, fp, ip, support, toe, leg, pose, not lifted or leaving, hn)
    if lifted and not leaving:
        x[O_CONTACT + leg] = 1.0
    return lift_now


@njit(cache=True)
def _after_tick(x: np.ndarray, fp: np.ndarray, leg: int, phase: float, tick: int) -> None:
    """The reflex drive of this tick into the ring buffer (swing ankle plantarflexion below its
    reference, and toe contacts) and the MTC search of the current swing."""
    drive = 0.0
    if x[I_LIFT + leg] != 0.0:
        e = x[I_E + 2 * leg]
        if e < 0.0:
            drive = -e * fp[F_RFX_GAIN]
        if x[O_CONTACT + leg] != 0.0:
            drive += fp[F_SCUFF]
        sw = (phase - fp[F_FO]) / (1.0 - fp[F_FO])
        c = x[O_CLEAR + leg]
        if MTC_SEARCH[0] <= sw <= MTC_SEARCH[1] and c < x[I_MTC_RUN + leg]:
            x[I_MTC_RUN + leg] = c
    x[I_DRIVE + MAX_REFLEX_TICKS * leg + tick % MAX_REFLEX_TICKS] = drive


@njit(cache=True)
def measure_markers(x: np.ndarray, ip: np.ndarray, noise: np.ndarray, occ: np.ndarray) -> None:
    """Add the seeded measurement noise of tick ``x[I_TICK]`` to the markers (``(m + a) + b``
    per coordinate) and set its occluded coordinates to NaN."""
    t = int(x[I_TICK])
    if ip[P_NOISE_ON]:
        ra = t % NOISE_PERIODS[0]
        rb = NOISE_PERIODS[0] + t % NOISE_PERIODS[1]
        for j in range(MARKER_PORT_SIZE):
            x[O_MARKERS + j] = x[O_MARKERS + j] + noise[ra, j] + noise[rb, j]
    if ip[P_OCC_ON]:
        row = t % OCCLUSION_PERIOD
        for j in range(MARKER_PORT_SIZE):
            if occ[row, j]:
                x[O_MARKERS + j] = np.nan


# The argument types of the two entry points after ``x`` (and ``stim``): declared, so they are
# compiled (or loaded from the cache) when this module is imported, before any simulation
# starts: a run's progress bar never stalls on the first tick's compilation.
_TABLE_TYPES = (
    "float64[::1], int64[::1], float64[:, :, :, ::1], float64[:, ::1], "
    "float64[:, :, :, :, ::1], float64[:, :, :, ::1], float64[:, ::1], boolean[:, ::1]"
)


@njit("void(float64[::1], " + _TABLE_TYPES + ")", cache=True)
def initial_state(
    x: np.ndarray,
    fp: np.ndarray,
    ip: np.ndarray,
    table: np.ndarray,
    strides: np.ndarray,
    support: np.ndarray,
    toe: np.ndarray,
    noise: np.ndarray,
    occ: np.ndarray,
) -> None:
    """Fill ``x`` (zeros, ``STATE_SIZE``) with the state at t = 0: right heel strike,
    reference pose, fresh muscles, no stimulation, the measured markers of tick 0."""
    x[I_T] = strides[0, 0]
    for c in range(4):
        x[O_FAT + c] = 1.0
    x[I_MTC_RUN] = 1.0
    x[I_MTC_RUN + 1] = 1.0
    lookup(x, I_KIN, table, strides, LEFT, 0.5, 0, x[I_T], True)
    lookup(x, I_KIN + 15, table, strides, RIGHT, 0.0, 0, x[I_T], True)
    if fp[F_BELT] > 0.0:
        _belt_stance(x, fp, support, LEFT, True, 0.5, 0.5)
        _belt_stance(x, fp, support, RIGHT, True, 0.0, 0.0)
    write_outputs(x, fp, ip, support, toe, 0.5, 0.0)
    measure_markers(x, ip, noise, occ)


@njit("void(float64[::1], float64[::1], " + _TABLE_TYPES + ")", cache=True)
def step(
    x: np.ndarray,
    stim: np.ndarray,
    fp: np.ndarray,
    ip: np.ndarray,
    table: np.ndarray,
    strides: np.ndarray,
    support: np.ndarray,
    toe: np.ndarray,
    noise: np.ndarray,
    occ: np.ndarray,
) -> None:
    """Advance the state vector ``x`` (``STATE_SIZE``) in place by one tick with stimulation
    ``stim`` (8: pulse widths [us], then currents [mA], ``CHANNELS`` order).

    Long: one compiled tick of the walker, called once per 10 ms step: the muscles, the swing and
    stance legs and the outputs in the order the tick computes them, with no Python call between
    them.
    """
    h = fp[F_H]
    fo = fp[F_FO]
    tick = int(x[I_TICK])
    # --- muscles: recruitment (ring buffer), exact activation, fatigue.
    ch0 = _channel(x, stim, fp, ip, 0)
    ch1 = _channel(x, stim, fp, ip, 1)
    ch2 = _channel(x, stim, fp, ip, 2)
    ch3 = _channel(x, stim, fp, ip, 3)

    # --- gait clock.
    phi_r = x[I_PHI]
    t0 = x[I_T]
    stride_r1, stride_l1 = int(x[I_STRIDE_R]), int(x[I_STRIDE_L])
    phi_new = phi_r + h / t0
    t1 = t0
    hs_l = hs_r = False
    if phi_new >= 1.0:
        stride_r1 += 1
        t1 = strides[stride_r1 % NUM_STRIDES_TABLE, 0]
        phi_new = (phi_new - 1.0) * t0 / t1
        hs_r = True
    elif phi_r < 0.5 <= phi_new:
        stride_l1 += 1
        t1 = strides[stride_r1 % NUM_STRIDES_TABLE, 13]
        phi_new = 0.5 + (phi_new - 0.5) * t0 / t1
        hs_l = True
    p0_l, p0_r = (phi_r + 0.5) % 1.0, phi_r
    p1_l, p1_r = (phi_new + 0.5) % 1.0, phi_new
    # Swing inputs at the tick start, from the kinematics the last tick stored (same phase,
    # stride and T), before the tick end's overwrite them.
    sw_l, sw_r = p0_l >= fo, p0_r >= fo
    u0_l = tff0_l = u0_r = tff0_r = 0.0
    if sw_l:
        u0_l, tff0_l = swing_inputs(x, I_KIN, x[I_E], fp, LEFT)
    if sw_r:
        u0_r, tff0_r = swing_inputs(x, I_KIN + 15, x[I_E + 2], fp, RIGHT)
    # Derivatives are needed only where the next tick may integrate a swing ankle.
    lookup(x, I_KIN, table, strides, LEFT, p1_l, stride_l1, t1, p1_l + 1.5 * h / t1 >= fo)
    lookup(x, I_KIN + 15, table, strides, RIGHT, p1_r, stride_r1, t1, p1_r + 1.5 * h / t1 >= fo)
    # --- clearance strategy: the per-stride updates at heel strike, then the flexion command.
    if hs_l:
        _regulate(x, fp, LEFT)
        _adapt(x, fp, LEFT)
        x[I_LIFT + LEFT] = 0.0
        x[I_TOE_X + 1] = 0.0
    if hs_r:
        _regulate(x, fp, RIGHT)
        _adapt(x, fp, RIGHT)
        x[I_LIFT + RIGHT] = 0.0
        x[I_TOE_X + 3] = 0.0
    _strategy(x, fp, ip, LEFT, p1_l, t1, tick)
    _strategy(x, fp, ip, RIGHT, p1_r, t1, tick)
    belt = fp[F_BELT] > 0.0
    # stimulation felt by each leg in this cycle (recruitment reaching one of its muscles)
    if ch0[3] > 0.0 or ch2[3] > 0.0:
        x[I_FELT + LEFT] = 1.0
    if ch1[3] > 0.0 or ch3[3] > 0.0:
        x[I_FELT + RIGHT] = 1.0
    x[I_PHI] = phi_new
    x[I_T] = t1
    x[I_STRIDE_R] = float(stride_r1)
    x[I_STRIDE_L] = float(stride_l1)
    x[I_TICK] = tick + 1.0

    # --- ankles.
    _ankle(x, fp, LEFT, sw_l, u0_l, tff0_l, hs_l, p1_l, ch0, ch2)
    _ankle(x, fp, RIGHT, sw_r, u0_r, tff0_r, hs_r, p1_r, ch1, ch3)
    if belt and p1_l < fo:
        _belt_stance(x, fp, support, LEFT, hs_l, p0_l, p1_l)
    if belt and p1_r < fo:
        _belt_stance(x, fp, support, RIGHT, hs_r, p0_r, p1_r)
    hn, cr_l, cr_r = write_outputs(x, fp, ip, support, toe, p1_l, p1_r)
    x[O_CONTACT] = 0.0
    x[O_CONTACT + 1] = 0.0
    lift_l = _contact(x, fp, ip, support, toe, LEFT, p1_l, cr_l, hn)
    lift_r = _contact(x, fp, ip, support, toe, RIGHT, p1_r, cr_r, hn)
    ev = O_EVENTS
    x[ev] = 1.0 if hs_l else 0.0
    x[ev + 1] = 1.0 if lift_l else 0.0
    x[ev + 2] = x[I_LIFT + LEFT]
    x[ev + 3] = 1.0 if hs_r else 0.0
    x[ev + 4] = 1.0 if lift_r else 0.0
    x[ev + 5] = x[I_LIFT + RIGHT]
    _after_tick(x, fp, LEFT, p1_l, tick)
    _after_tick(x, fp, RIGHT, p1_r, tick)
    measure_markers(x, ip, noise, occ)


# The batch entry point's tables: each of :data:`_TABLE_TYPES` stacked over the instances (a
# leading axis; the toe cells and occlusion rows zero-padded to the longest instance's, which
# the tick never reads: it stops at its own ``ip[P_TOE_CELLS]`` and reads occlusions only when
# ``ip[P_OCC_ON]``).
_BATCH_TABLE_TYPES = (
    "float64[:, ::1], int64[:, ::1], float64[:, :, :, :, ::1], float64[:, :, ::1], "
    "float64[:, :, :, :, :, ::1], float64[:, :, :, :, ::1], float64[:, :, ::1], "
    "boolean[:, :, ::1]"
)


@njit("void(float64[::1], float64[::1], " + _BATCH_TABLE_TYPES + ")", cache=True)
def step_batch(
    x: np.ndarray,
    stim: np.ndarray,
    fp: np.ndarray,
    ip: np.ndarray,
    table: np.ndarray,
    strides: np.ndarray,
    support: np.ndarray,
    toe: np.ndarray,
    noise: np.ndarray,
    occ: np.ndarray,
) -> None:
    """:func:`step` for each of N walkers: instance ``i`` advances its state
    ``x[STATE_SIZE i:STATE_SIZE (i + 1)]`` with its stimulation (``stim[8 i:8 i + 8]``) and
    its own tables (row ``i`` of each stacked table): exactly the tick of a walker alone."""
    batch = fp.shape[0]
    k = stim.shape[0] // batch
    for i in range(batch):
        step(x[STATE_SIZE * i : STATE_SIZE * i + STATE_SIZE], stim[k * i : k * i + k], fp[i],
             ip[i], table[i], strides[i], support[i], toe[i], noise[i], occ[i])
