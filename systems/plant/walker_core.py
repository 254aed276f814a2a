"""The simulated walker's arithmetic: one capture tick of both legs, on one flat state vector.

:class:`WalkerCore` holds what is constant for a walk (geometry, reference gait tables, exact
update matrices, the seeded variability/noise tables: all built once from the seeds) and
:meth:`WalkerCore.step`, which advances a state vector in place by one tick given the
stimulation. The state vector holds the outputs (first :data:`OUTPUT_SIZE` entries, in
``OUTPUT_LAYOUT`` order) and the internal state after them, so the Drake system keeps it as one
discrete-state group. Nothing in the core changes after construction: a cloned context replays
bit for bit.

Model (``docs/plant.md`` gives the equations with sources):

* Gait clock: the right leg's cycle phase advances by ``h / T_n`` per tick; stride ``n`` has its
  own duration ``T_n`` and joint perturbations (seeded table); the left leg runs half a cycle
  out of phase.
* Hip and knee (and the stance ankle) follow the reference; the pelvis height puts the lowest
  rear-sole point of the stance foot that needs the highest hip on the (sloped) belt, so no
  stance foot passes through it. In stance the toe part of the shoe turns up about the MTP line
  by the smallest angle that keeps it on or above the belt (toe hinge); in swing it is rigid.
* Swing ankle deviation ``e = theta - theta_ref``:
  ``I e'' = -(k + kp) e - (b + kd) e' + tau_fes + [tau_gi(theta_ref + e) - tau_gi(theta_ref)]``
  (the voluntary feed-forward cancels the known dynamics; ``tau_gi`` = gravity plus the inertial
  coupling of the accelerating ankle). Integrated exactly over the tick: the FES torque through
  the exact joint response of activation and ankle, the small gravity/inertial difference with
  ``e`` frozen at the tick start and linear in time between the tick's ends (first-order hold).
  When the voluntary torque would exceed the participant's strength it is clipped and the
  feedback gains drop out (``mode 1``).
"""

from __future__ import annotations

import math
import struct

import numpy as np

from systems.channels import CHANNELS
from systems.markers import MARKER_PORT_SIZE, NUM_MARKERS
from systems.plant.leg_geometry import (
    BodyGeometry,
    FootInertia,
    G,
    ShoeLike,
    ShoePoints,
    body_geometry,
    foot_inertia,
    shoe_points,
)
from systems.plant.muscle import (
    MAX_DELAY_TICKS,
    MuscleBank,
    activation_system,
    exact_step,
    make_muscle_bank,
    piecewise_response,
)
from systems.plant.participant import Participant
from systems.plant.reference_gait import (
    ANKLE,
    KNEE,
    THIGH,
    TILT,
    ReferenceGait,
    fourier_basis,
    make_reference_gait,
)

LEFT, RIGHT = 0, 1
TA_L, TA_R, GS_L, GS_R = (CHANNELS.index(c) for c in ("ta_left", "ta_right", "gs_left", "gs_right"))
LEG_CHANNELS = ((TA_L, GS_L), (TA_R, GS_R))

OUTPUT_LAYOUT: tuple[tuple[str, int], ...] = (
    ("markers", MARKER_PORT_SIZE),
    ("true_clearance_m", 2),
    ("joint_angles_deg", 6),
    ("true_events", 6),
    ("muscle_activation", 4),
    ("fatigue", 4),
)
OUTPUT_SIZE = sum(n for _, n in OUTPUT_LAYOUT)
O_MARKERS, O_CLEAR, O_ANGLES, O_EVENTS, O_ACT, O_FAT = (
    int(i) for i in np.cumsum([0] + [n for _, n in OUTPUT_LAYOUT])[:-1]
)  # plain ints: they index Python lists on the hot path

NUM_STRIDES_TABLE = 2048
"""Per-stride variability table length; the pattern repeats after this many strides."""
NOISE_PERIODS = (4093, 4099)
"""Marker noise = sum of two Gaussian tables of these prime lengths indexed by the tick: a
Gaussian of the requested SD whose pattern repeats after 4093 * 4099 ticks (46 h at 100 Hz)."""
OCCLUSION_PERIOD = 30011
"""Occlusion pattern length [ticks] (5 min at 100 Hz), per marker."""
LANDING_TIME_CONSTANT_S = 0.03
"""Time constant with which the ground brings a foot that lands off its reference angle back
onto it (foot slap; design value)."""
TABLE_SIZE = 4096
"""Phase samples of the reference tables (linear interpolation; error < 1e-3 deg)."""
SUPPORT_STEPS = 2048
"""Direction samples of the hull support-vertex tables (see ``_build_fast_tables``)."""
TOE_HINGE_STEP_M = 0.00025
"""Hinge-height cell [m] of the toe hinge's binding-point table (see ``_stance_clearance``)."""
MTC_WINDOW = (0.25, 0.75)
"""Fractions of swing between which the minimum toe clearance is sought (MTC occurs at about
51 % of swing, Moosabhoy & Gard 2006, S30)."""

# Internal state, after the outputs.
_I = OUTPUT_SIZE
I_TICK, I_PHI, I_STRIDE_R, I_STRIDE_L, I_T = _I, _I + 1, _I + 2, _I + 3, _I + 4
I_E = _I + 5  # e_L, edot_L, e_R, edot_R
I_LAND = _I + 9  # landing deviation L, R
I_ACT = _I + 11  # 4 x (a, adot)
I_HIST = _I + 19  # 4 x MAX_DELAY_TICKS recruitment ring buffer (slot = tick mod length)
I_KIN = I_HIST + 4 * MAX_DELAY_TICKS  # 2 legs x 15: last tick-end reference kinematics
STATE_SIZE = I_KIN + 30


_ZERO5 = [0.0, 0.0, 0.0, 0.0, 0.0]


MTC_CHANGE_PER_DEG_UPHILL = -0.25 / 3.0
"""Relative change of median MTC per degree of uphill slope: -25 % at +3 deg in young adults
(Khandoker et al. 2010, JNER 7:18, treadmill; fes-models-and-devices.md §4)."""
MTC_CHANGE_PER_DEG_DOWNHILL = 0.33 / 3.0
"""Relative change of median MTC per degree of downhill slope: +33 % at -3 deg (same source)."""
MTC_SLOPE_LIMIT_DEG = 5.0
"""The trend is measured at +-3 deg; it is extrapolated to +-5 deg (the paper's slopes) and
held constant beyond (no data)."""


def slope_mtc_factor(slope_deg: float) -> float:
    """Factor on the level-ground target MTC for a belt slope [deg] (Khandoker et al. 2010)."""
    s = max(-MTC_SLOPE_LIMIT_DEG, min(MTC_SLOPE_LIMIT_DEG, slope_deg))
    per_deg = MTC_CHANGE_PER_DEG_UPHILL if s >= 0.0 else -MTC_CHANGE_PER_DEG_DOWNHILL
    return 1.0 + per_deg * s


def _smooth(x: float) -> float:
    x = 0.0 if x < 0.0 else (1.0 if x > 1.0 else x)
    return x * x * (3.0 - 2.0 * x)


class WalkerCore:
    """Constants and the tick function of one simulated walker (see module docstring)."""

    def __init__(
        self,
        participant: Participant,
        speed_m_s: float,
        slope_deg: float,
        shoes: tuple[ShoeLike, ShoeLike],
        *,
        seed: int,
        period_s: float,
        marker_noise_m: float,
        occlusion_rate_hz: float,
        occlusion_burst_s: float,
    ) -> None:
        self.participant = participant
        self.h = period_s
        self.slope = math.radians(slope_deg)
        self.normal = np.array([-math.sin(self.slope), math.cos(self.slope)])
        self.body: BodyGeometry = body_geometry(participant.height_m, shoes[RIGHT])
        self.shoe_pts: tuple[ShoePoints, ShoePoints] = (
            shoe_points(shoes[LEFT]),
            shoe_points(shoes[RIGHT]),
        )
        self.foot: tuple[FootInertia, FootInertia] = (
            foot_inertia(
                participant.height_m, participant.mass_kg, shoes[LEFT], participant.shoe_mass_kg
            ),
            foot_inertia(
                participant.height_m, participant.mass_kg, shoes[RIGHT], participant.shoe_mass_kg
            ),
        )
        self.target_mtc_m = participant.target_mtc_m * slope_mtc_factor(slope_deg)
        self.swing_offset = self.calibrate_swing_offset(
            speed_m_s, self.target_mtc_m, slope_deg=slope_deg
        )
        self.ref: ReferenceGait = make_reference_gait(
            speed_m_s, slope_deg, self.body.leg_length_m, self.swing_offset
        )
        self.bank: MuscleBank = make_muscle_bank(participant, period_s)
        self._build_ankle_matrices()
        self._build_tables(seed, marker_noise_m, occlusion_rate_hz, occlusion_burst_s)
        self._build_points()
        self.nx, self.nz = float(self.normal[0]), float(self.normal[1])
        self.landing_decay = math.exp(-self.h / LANDING_TIME_CONSTANT_S)
        self.rest_decay = np.exp(-self.h / self.bank.recovery_time_s).tolist()
        self._build_fast_tables()

    # ----------------------------------------------------------------------------- construction
    def _build_ankle_matrices(self) -> None:
        a = self.participant.ankle
        self.k_p, self.b_p = a.passive_stiffness_nm_per_rad, a.passive_damping_nms_per_rad
        self.k_v, self.b_v = a.voluntary_stiffness_nm_per_rad, a.voluntary_damping_nms_per_rad
        self.tau_lo = -a.max_plantarflexion_torque_nm
        self.tau_hi = a.dorsiflexor_strength * a.max_dorsiflexion_torque_nm
        self.k_push = self.k_p + self.k_v
        h = self.h
        # Per leg and mode: Phi (2x2), first-order-hold input gains G0, G1 (2,), and the exact
        # response H (2x4) of [e, e'] to one channel's [a, a', r_old, r_new] per unit torque.
        self.ankle_phi = np.zeros((2, 2, 2, 2))
        self.ankle_g0 = np.zeros((2, 2, 2))
        self.ankle_g1 = np.zeros((2, 2, 2))
        self.ankle_h = np.zeros((2, 2, 4, 2, 4))
        modes = ((self.k_p + self.k_v, self.b_p + self.b_v), (self.k_p, self.b_p))
        for leg in (LEFT, RIGHT):
            inertia = self.foot[leg].inertia_about_ankle_kgm2
            for mode, (k, b) in enumerate(modes):
                am = np.array([[0.0, 1.0], [-k / inertia, -b / inertia]])
                bm = np.array([0.0, 1.0 / inertia])
                # First-order hold: augment with u and du/dt.
                aug = np.zeros((4, 4))
                aug[:2, :2] = am
                aug[:2, 2] = bm
                aug[2, 3] = 1.0
                e = exact_step(aug, np.zeros(4), h)[0]
                self.ankle_phi[leg, mode] = e[:2, :2]
                gu, gd = e[:2, 2], e[:2, 3]
                self.ankle_g0[leg, mode] = gu - gd / h
                self.ankle_g1[leg, mode] = gd / h
                for c in range(4):
                    aa, ba = activation_system(float(self.bank.activation_tau_s[c]))
                    full = np.zeros((4, 4))
                    full[:2, :2] = am
                    full[1, 2] = 1.0 / inertia  # unit torque per unit activation
                    full[2:, 2:] = aa
                    bfull = np.array([0.0, 0.0, ba[0], ba[1]])
                    phi, g_old, g_new = piecewise_response(
                        full, bfull, float(self.bank.delay_fraction_s[c]), h
                    )
                    self.ankle_h[leg, mode, c] = np.column_stack(
                        [phi[:2, 2], phi[:2, 3], g_old[:2], g_new[:2]]
                    )
        self.ankle_phi_l = self.ankle_phi.tolist()
        self.ankle_g0_l = self.ankle_g0.tolist()
        self.ankle_g1_l = self.ankle_g1.tolist()
        self.ankle_h_l = self.ankle_h.tolist()

    def _build_tables(self, seed: int, noise_m: float, occ_rate: float, occ_burst: float) -> None:
        rng = np.random.default_rng([int(seed), int(self.participant.seed), 0x57A1C])
        var = self.participant.variability
        t0 = self.ref.stride_time_s
        st = t0 * (1.0 + var.stride_time_cv * rng.standard_normal(NUM_STRIDES_TABLE))
        self.stride_times = np.maximum(st, 0.5 * t0)
        self.stride_times_l = self.stride_times.tolist()
        # Per-stride perturbation amplitudes (leg, stride, shape, joint) [rad] of thigh, knee,
        # ankle with the shapes w1 = (1 - cos 2 pi phi)/2, w2 = (sin 2 pi phi - sin 4 pi phi/2)/1.3,
        # both zero with zero slope at heel strike, so strides join smoothly.
        sd = np.radians([var.hip_sd_deg, var.knee_sd_deg, var.ankle_sd_deg])
        self.stride_z = rng.standard_normal((2, NUM_STRIDES_TABLE, 2, 3)) * sd
        # Reference tables per leg: (TABLE_SIZE + 1, 3 derivatives, 7 columns): thigh, knee,
        # ankle (leg phase), pelvis tilt and nominal pelvis height (right-leg phase), w1, w2.
        phi = np.arange(TABLE_SIZE + 1) / TABLE_SIZE
        b = fourier_basis(phi)  # (3, n, K)
        base = np.einsum("jk,dnk->ndj", self.ref.coeffs, b)  # (n, 3, 4)
        pelvis = self._pelvis_height_coeffs()
        tab = np.zeros((2, TABLE_SIZE + 1, 3, 7))
        for leg in (LEFT, RIGHT):
            tab[leg, :, :, :4] = base
            shifted = fourier_basis((phi + (0.5 if leg == LEFT else 0.0)) % 1.0)
            tab[leg, :, :, 3] = np.einsum("k,dnk->nd", self.ref.coeffs[TILT], shifted)
            tab[leg, :, :, 4] = np.einsum("k,dnk->nd", pelvis, shifted)
        w = 2.0 * math.pi
        c1, s1, s2, c2 = np.cos(w * phi), np.sin(w * phi), np.sin(2 * w * phi), np.cos(2 * w * phi)
        tab[:, :, 0, 5] = 0.5 * (1.0 - c1)
        tab[:, :, 1, 5] = 0.5 * w * s1
        tab[:, :, 2, 5] = 0.5 * w * w * c1
        tab[:, :, 0, 6] = (s1 - 0.5 * s2) / 1.3
        tab[:, :, 1, 6] = (w * c1 - w * c2) / 1.3
        tab[:, :, 2, 6] = (-w * w * s1 + 2.0 * w * w * s2) / 1.3
        self.table = tab
        self.pelvis_coeffs = pelvis
        # Marker noise tables.
        scale = noise_m / math.sqrt(2.0)
        self.noise_a = rng.standard_normal((NOISE_PERIODS[0], MARKER_PORT_SIZE)) * scale
        self.noise_b = rng.standard_normal((NOISE_PERIODS[1], MARKER_PORT_SIZE)) * scale
        self.noise_on = noise_m > 0.0
        # Occlusions: per marker a two-state Markov chain; a burst starts with probability
        # rate * h per tick and ends with probability h / burst (mean length = burst).
        self.occ_on = occ_rate > 0.0
        if self.occ_on:
            p_start = min(1.0, occ_rate * self.h)
            p_end = min(1.0, self.h / max(occ_burst, self.h))
            u = rng.random((OCCLUSION_PERIOD, NUM_MARKERS))
            mask = np.zeros((OCCLUSION_PERIOD, NUM_MARKERS), dtype=bool)
            state = np.zeros(NUM_MARKERS, dtype=bool)
            for t in range(OCCLUSION_PERIOD):
                state = np.where(state, u[t] >= p_end, u[t] < p_start)
                mask[t] = state
            self.occ_mask = np.repeat(mask, 3, axis=1)
        else:
            self.occ_mask = np.zeros((1, MARKER_PORT_SIZE), dtype=bool)

    def _pelvis_height_coeffs(self) -> np.ndarray:
        """Fourier coefficients (right-leg phase) of the nominal pelvis height: the contact
        height of the unperturbed reference; its second derivative is the hip's vertical
        acceleration used in the ankle's inertial coupling."""
        num = 200
        phi = np.arange(num) / num
        vals = self._chain(self.ref, phi)
        z = np.zeros(num)
        for i in range(num):
            req = [self._required_height(leg, *vals[leg][:, i]) for leg in (LEFT, RIGHT)]
            z[i] = self.contact_height(req, ((phi[i] + 0.5) % 1.0, phi[i]))
        coeffs, *_ = np.linalg.lstsq(fourier_basis(phi)[0], z, rcond=None)
        return coeffs

    def _build_points(self) -> None:
        """Per leg one (2, P) array of shoe points relative to the ankle: 4 markers, the stance
        contact hull, the anterior-sole hull (padded to equal lengths by repetition)."""
        pts = []
        for sp in self.shoe_pts:
            pts.append((sp.markers_xz, sp.sole_hull_xz, sp.anterior_hull_xz))
        n_sole = max(len(p[1]) for p in pts)
        n_ant = max(len(p[2]) for p in pts)

        def pad(a: np.ndarray, n: int) -> np.ndarray:
            return np.vstack([a, np.repeat(a[-1:], n - len(a), axis=0)])

        self.points = np.stack(
            [np.vstack([m, pad(s, n_sole), pad(a, n_ant)]).T for m, s, a in pts]
        )  # (2 legs, 2 (x,z), P)
        self.sl_sole = slice(4, 4 + n_sole)
        self.sl_ant = slice(4 + n_sole, 4 + n_sole + n_ant)
        b = self.body
        hw = b.hip_half_width_m
        template = np.zeros((NUM_MARKERS, 3))
        template[0:4, 1] = hw + self.shoe_pts[LEFT].markers_y
        template[4:8, 1] = -hw + self.shoe_pts[RIGHT].markers_y
        lat = hw + b.asis_lateral_from_hip_m
        template[8, 1], template[9, 1] = lat, -lat
        self.marker_template = template
        self.normal_row = self.normal.reshape(1, 1, 2)

    # ----------------------------------------------------------------------------- calibration
    def _chain(self, ref: ReferenceGait, phi_r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(thigh, shank, foot pitch) [rad] of (left, right) at right-leg phases ``phi_r``."""
        out = []
        for phases in ((phi_r + 0.5) % 1.0, phi_r):
            v = ref.evaluate(phases)[0]
            th, kn, an = v[THIGH], v[KNEE], v[ANKLE]
            out.append(np.stack([th, th - kn, th - kn + an]))
        return out[0], out[1]

    def nominal_clearance(
        self,
        ref: ReferenceGait,
        normal: np.ndarray,
        num: int = 400,
        right_ankle_offset_rad: float = 0.0,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Right-leg toe clearance over the cycle of the unperturbed reference (phases, m).

        ``right_ankle_offset_rad`` turns the right foot only (not the stance contact), to
        measure the clearance's sensitivity to the swing ankle."""
        phi = np.arange(num) / num
        vals = self._chain(ref, phi)
        out = np.zeros(num)
        ant = self.shoe_pts[RIGHT].anterior_hull_xz
        for i in range(num):
            req = [self._required_height(leg, *vals[leg][:, i], normal=normal) for leg in (0, 1)]
            hz = self.contact_height(req, ((phi[i] + 0.5) % 1.0, phi[i]), ref.foot_off)
            th, al, pitch = vals[RIGHT][:, i]
            pitch += right_ankle_offset_rad
            ax, az = self.ankle_xz(th, al)
            c, s = math.cos(pitch), math.sin(pitch)
            d = normal[0] * (ax + c * ant[:, 0] - s * ant[:, 1]) + normal[1] * (
                az + s * ant[:, 0] + c * ant[:, 1] + hz
            )
            out[i] = d.min()
        return phi, out

    def nominal_mtc(
        self, ref: ReferenceGait, normal: np.ndarray, right_ankle_offset_rad: float = 0.0
    ) -> float:
        """Minimum toe clearance of the reference: the lowest clearance in the middle half of
        swing (:data:`MTC_WINDOW`) [m]."""
        phi, c = self.nominal_clearance(ref, normal, right_ankle_offset_rad=right_ankle_offset_rad)
        f = (phi - ref.foot_off) / (1.0 - ref.foot_off)
        return float(c[(f >= MTC_WINDOW[0]) & (f <= MTC_WINDOW[1])].min())

    def calibrate_swing_offset(
        self, speed_m_s: float, target_m: float, *, slope_deg: float = 0.0
    ) -> float:
        """Swing offset [reference SDs] (``make_reference_gait``) at which the reference's MTC
        on a belt of ``slope_deg`` equals ``target_m`` (secant iterations, nearly linear map)."""
        sl = math.radians(slope_deg)
        normal = np.array([-math.sin(sl), math.cos(sl)])
        leg_len = self.body.leg_length_m

        def mtc(offset: float) -> float:
            ref = make_reference_gait(speed_m_s, slope_deg, leg_len, offset)
            return self.nominal_mtc(ref, normal)

        x0, x1 = 0.0, 0.5
        f0, f1 = mtc(x0) - target_m, mtc(x1) - target_m
        for _ in range(8):
            if abs(f1) < 1e-5 or f1 == f0:
                break
            x0, x1, f0 = x1, x1 - f1 * (x1 - x0) / (f1 - f0), f1
            f1 = mtc(x1) - target_m
        if not -2.0 <= x1 <= 2.0:
            raise ValueError(
                f"target_mtc_m: got {target_m!r}, reaching it needs a swing offset of {x1:.2f} "
                "SD of the reference data (allowed +-2) with this shoe and body"
            )
        return float(x1)

    # ----------------------------------------------------------------------------- geometry
    def ankle_xz(self, alpha_t: np.ndarray, alpha_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Ankle position relative to the hip joint centre (x, z) [m]."""
        b = self.body
        x = b.thigh_m * np.sin(alpha_t) + b.shank_m * np.sin(alpha_s)
        z = -b.thigh_m * np.cos(alpha_t) - b.shank_m * np.cos(alpha_s)
        return x, z

    def _required_height(
        self,
        leg: int,
        alpha_t: float,
        alpha_s: float,
        phi: float,
        normal: np.ndarray | None = None,
    ) -> float:
        """Hip height above the belt plane's origin that makes the shoe touch the belt."""
        nx, nz = self.normal if normal is None else normal
        ax, az = self.ankle_xz(alpha_t, alpha_s)
        c, s = math.cos(phi), math.sin(phi)
        hull = self.shoe_pts[leg].sole_hull_xz
        px = ax + c * hull[:, 0] - s * hull[:, 1]
        pz = az + s * hull[:, 0] + c * hull[:, 1]
        return float(-(nx * px + nz * pz).min() / nz)

    def contact_height(
        self, required: list[float], phases: tuple[float, float], foot_off: float | None = None
    ) -> float:
        """Hip height [m] from the legs' required contact heights (``_required_height``): the
        highest requirement among the legs in stance, so that no stance foot passes through
        the belt; in double support the other stance foot is on or just above it."""
        fo = self.ref.foot_off if foot_off is None else foot_off
        return max(r for r, p in zip(required, phases, strict=True) if p < fo)

    # ----------------------------------------------------------------------------- hot-path data
    def _build_fast_tables(self) -> None:
        """Plain-Python copies of everything the tick reads (lists index faster than arrays)."""
        self.table_l = [
            [self.table[leg, :, d, :].tolist() for d in range(3)] for leg in (LEFT, RIGHT)
        ]
        self.stride_z_l = self.stride_z.reshape(2, NUM_STRIDES_TABLE, 6).tolist()
        self.marker_xz_l = [self.shoe_pts[leg].markers_xz.tolist() for leg in (LEFT, RIGHT)]
        # Support-vertex tables: for a direction angle gamma the hull vertex lowest along the
        # belt normal; the tick checks that vertex and its two neighbours (exact for a convex
        # polygon as long as the table step is finer than the hull's smallest exterior angle
        # difference, which holds with 2048 steps for these hulls).
        self.support = []
        for leg in (LEFT, RIGHT):
            per_leg = []
            sp = self.shoe_pts[leg]
            for hull in (
                sp.sole_hull_xz,
                sp.anterior_hull_xz,
                sp.anterior_rear_hull_xz,
                sp.toe_hull_xz,
            ):
                gam = np.arange(SUPPORT_STEPS) * (2.0 * math.pi / SUPPORT_STEPS) - math.pi
                # Height of vertex p along the belt normal in the shoe frame rotated by gamma:
                # -sin(gamma) p_x + cos(gamma) p_z.
                heights = (
                    -np.sin(gam)[:, None] * hull[None, :, 0]
                    + np.cos(gam)[:, None] * (hull[None, :, 1])
                )
                idx = heights.argmin(axis=1)
                n = len(hull)
                cand = [
                    [hull[(i - 1) % n].tolist(), hull[i].tolist(), hull[(i + 1) % n].tolist()]
                    for i in idx
                ]
                per_leg.append(cand)
            self.support.append(per_leg)
        # Toe hinge: the hinge point relative to the ankle and the toe hull vertices in polar
        # form about the hinge, (r, angle) with q = r (cos a, sin a) (see _toe_hinge).
        self.mtp_l = [self.shoe_pts[leg].mtp_xz.tolist() for leg in (LEFT, RIGHT)]
        # The binding point depends on the hinge height only: per cell of TOE_HINGE_STEP_M the
        # points that bind at the cell's two ends (checked against all points in the tests).
        self.toe_polar = []
        self.toe_cells = []
        for leg in (LEFT, RIGHT):
            q = self.shoe_pts[leg].toe_hull_xz
            r = np.hypot(q[:, 0], q[:, 1])
            keep = r > 1e-6
            r, ang = r[keep], np.arctan2(q[keep, 1], q[keep, 0])
            self.toe_polar.append(list(zip(r.tolist(), ang.tolist(), strict=True)))
            hh = np.arange(int(r.max() / TOE_HINGE_STEP_M) + 2) * TOE_HINGE_STEP_M
            with np.errstate(invalid="ignore"):
                val = -ang[None, :] - np.arcsin(hh[:, None] / r[None, :])
            val = np.where(hh[:, None] < r[None, :], val, -np.inf)
            best = val.argmax(axis=1)
            self.toe_cells.append(
                [
                    [(float(r[j]), float(ang[j])) for j in sorted({best[c], best[c + 1]})]
                    for c in range(len(hh) - 1)
                ]
            )
        b = self.body
        self.geom = (b.thigh_m, b.shank_m)
        self.asis_xz = b.asis_from_hip_xz_m
        self.template_l = self.marker_template.ravel().tolist()
        bank = self.bank
        self.muscle_l = (
            bank.pw0_us.tolist(),
            (1.0 / bank.tau_us).tolist(),
            bank.norm.tolist(),
            (1.0 / bank.cal_ma).tolist(),
            bank.max_torque_nm.tolist(),
            bank.delay_ticks.tolist(),
            bank.transition.tolist(),
            bank.mean.tolist(),
            bank.fatigue_min.tolist(),
            (1.0 / bank.fatigue_time_s).tolist(),
            (1.0 / bank.recovery_time_s).tolist(),
        )
        # Per channel, everything the muscle update reads, flattened into one tuple (state
        # indices, then the constants of ``muscle_l`` and ``rest_decay``), so the tick unpacks
        # one tuple per channel instead of indexing a dozen lists.
        (pw0, inv_tau, norm, inv_cal, tmax, delay, trans, mean, mu_min, inv_tf, inv_tr) = (
            self.muscle_l
        )
        self.channel_l = tuple(
            (
                c,
                I_HIST + c * MAX_DELAY_TICKS,
                I_ACT + 2 * c,
                pw0[c],
                inv_tau[c],
                norm[c],
                inv_cal[c],
                tmax[c],
                int(delay[c]),
                *trans[c][0],
                *trans[c][1],
                *mean[c],
                mu_min[c],
                inv_tf[c],
                inv_tr[c],
                self.rest_decay[c],
            )
            for c in range(4)
        )
        # Marker noise rows as lists (added in plain Python on the tick, same sums as numpy's).
        self.noise_a_l = self.noise_a.tolist() if self.noise_on else []
        self.noise_b_l = self.noise_b.tolist() if self.noise_on else []
        self.pack_state = struct.Struct(f"={STATE_SIZE}d").pack_into
        # Per leg (m * rho, CoM angle, inertia about the ankle) of the foot: the same floats
        # _swing_inputs would otherwise derive from ``self.foot`` (properties) on every call.
        self.foot_l = [
            (f.mass_kg * f.com_radius_m, f.com_angle_rad, f.inertia_about_ankle_kgm2)
            for f in self.foot
        ]

    # ----------------------------------------------------------------------------- state
    def initial_state(self) -> np.ndarray:
        """State at t = 0: right heel strike, reference pose, fresh muscles, no stimulation."""
        xs = [0.0] * STATE_SIZE
        xs[I_T] = float(self.stride_times[0])
        for c in range(4):
            xs[O_FAT + c] = 1.0
        k = [self._lookup(LEFT, 0.5, 0, xs[I_T]), self._lookup(RIGHT, 0.0, 0, xs[I_T])]
        for leg in (LEFT, RIGHT):
            xs[I_KIN + 15 * leg : I_KIN + 15 * leg + 15] = k[leg][0] + k[leg][1] + k[leg][2]
        self._write_outputs(xs, k, (0.5, 0.0), (0.0, 0.0))
        x = np.array(xs)
        self._finish_markers(x)
        return x

    def outputs(self, x: np.ndarray) -> dict[str, np.ndarray]:
        """The output slices of a state vector, by port name."""
        out, i = {}, 0
        for name, n in OUTPUT_LAYOUT:
            out[name] = x[i : i + n]
            i += n
        return out

    def _lookup(
        self, leg: int, phase: float, stride: int, t_stride: float, full: bool = True
    ) -> list[list[float]]:
        """Reference (thigh, knee, ankle, tilt, pelvis z) of one leg at ``phase`` with its
        stride's perturbation: ``[deriv][row]`` (time derivatives 0-2, rows 0-4), floats.
        With ``full=False`` only the positions are computed (derivatives left at 0)."""
        f = phase * TABLE_SIZE
        i = int(f)
        fr = f - i
        # (shape, joint) flattened
        z0, z1, z2, z3, z4, z5 = self.stride_z_l[leg][stride % NUM_STRIDES_TABLE]
        inv = 1.0 / t_stride
        out = []
        scale = 1.0
        tables = self.table_l[leg]
        for d in range(3 if full else 1):
            tab = tables[d]
            a0, a1, a2, a3, a4, a5, a6 = tab[i]
            b0, b1, b2, b3, b4, b5, b6 = tab[i + 1]
            w1 = a5 + (b5 - a5) * fr
            w2 = a6 + (b6 - a6) * fr
            out.append(
                [
                    (a0 + (b0 - a0) * fr + w1 * z0 + w2 * z3) * scale,
                    (a1 + (b1 - a1) * fr + w1 * z1 + w2 * z4) * scale,
                    (a2 + (b2 - a2) * fr + w1 * z2 + w2 * z5) * scale,
                    (a3 + (b3 - a3) * fr) * scale,
                    (a4 + (b4 - a4) * fr) * scale,
                ]
            )
            scale *= inv
        if not full:
            out += [_ZERO5, _ZERO5]
        return out

    # ----------------------------------------------------------------------------- tick
    def step(self, x: np.ndarray, stim: np.ndarray) -> None:
        """Advance the state vector ``x`` in place by one tick with stimulation ``stim`` (8,)."""
        xs = x.tolist()
        x_kin = (xs[I_KIN : I_KIN + 15], xs[I_KIN + 15 : I_KIN + 30])
        st = stim.tolist()
        h = self.h
        fo = self.ref.foot_off
        exp = math.exp
        tick = int(xs[I_TICK])
        slot = tick % MAX_DELAY_TICKS
        # --- muscles: recruitment (ring buffer), exact activation, fatigue.
        s_l = []
        torque_scale = [0.0] * 4
        torque_end = [0.0] * 4
        for (
            c,
            base,
            ia,
            pw0,
            inv_tau,
            norm,
            inv_cal,
            tmax,
            m,
            t00,
            t01,
            t02,
            t03,
            t10,
            t11,
            t12,
            t13,
            m0,
            m1,
            m2,
            m3,
            mu_min,
            inv_tf,
            inv_tr,
            rest_decay,
        ) in self.channel_l:
            cur = st[4 + c]
            pw_eff = st[c] * cur * inv_cal if cur > 0.0 else 0.0
            if pw_eff > pw0:
                r = (1.0 - exp(-(pw_eff - pw0) * inv_tau)) * norm
                r = 1.0 if r > 1.0 else r
            else:
                r = 0.0
            xs[base + slot] = r
            r_new = xs[base + (tick - m) % MAX_DELAY_TICKS]
            r_old = xs[base + (tick - m - 1) % MAX_DELAY_TICKS]
            a0 = xs[ia]
            ad0 = xs[ia + 1]
            s_l.append((a0, ad0, r_old, r_new))
            mu0 = xs[O_FAT + c]
            torque_scale[c] = tmax * mu0
            if a0 == 0.0 and ad0 == 0.0 and r_old == 0.0 and r_new == 0.0:
                # Resting muscle: activation stays 0, fitness recovers (exact, a = 0).
                xs[O_FAT + c] = 1.0 - (1.0 - mu0) * rest_decay
                xs[O_ACT + c] = 0.0
                continue
            a1 = t00 * a0 + t01 * ad0 + t02 * r_old + t03 * r_new
            ad1 = t10 * a0 + t11 * ad0 + t12 * r_old + t13 * r_new
            am = m0 * a0 + m1 * ad0 + m2 * r_old + m3 * r_new
            am = 0.0 if am < 0.0 else (1.0 if am > 1.0 else am)
            rate = am * inv_tf + (1.0 - am) * inv_tr
            target = (mu_min * am * inv_tf + (1.0 - am) * inv_tr) / rate
            mu1 = target + (mu0 - target) * exp(-rate * h)
            xs[ia] = a1
            xs[ia + 1] = ad1
            xs[O_FAT + c] = mu1
            a1c = 0.0 if a1 < 0.0 else a1
            xs[O_ACT + c] = 1.0 if a1c > 1.0 else a1c
            torque_end[c] = tmax * mu1 * a1c

        # --- gait clock.
        phi_r = xs[I_PHI]
        t0 = xs[I_T]
        stride_r0, stride_l0 = int(xs[I_STRIDE_R]), int(xs[I_STRIDE_L])
        phi_new = phi_r + h / t0
        t1 = t0
        stride_r1, stride_l1 = stride_r0, stride_l0
        hs_l = hs_r = False
        if phi_new >= 1.0:
            stride_r1 += 1
            t1 = self.stride_times_l[stride_r1 % NUM_STRIDES_TABLE]
            phi_new = (phi_new - 1.0) * t0 / t1
            hs_r = True
        elif phi_r < 0.5 <= phi_new:
            stride_l1 += 1
            hs_l = True
        p0 = ((phi_r + 0.5) % 1.0, phi_r)
        p1 = ((phi_new + 0.5) % 1.0, phi_new)
        strides1 = (stride_l1, stride_r1)
        # Derivatives are needed only where the next tick may integrate a swing ankle.
        reach = p1[0] + 1.5 * h / t1 >= fo, p1[1] + 1.5 * h / t1 >= fo
        kin1 = [self._lookup(leg, p1[leg], strides1[leg], t1, reach[leg]) for leg in (0, 1)]
        for leg in (LEFT, RIGHT):
            k = kin1[leg]
            xs[I_KIN + 15 * leg : I_KIN + 15 * leg + 15] = k[0] + k[1] + k[2]
        xs[I_PHI] = phi_new
        xs[I_T] = t1
        xs[I_STRIDE_R] = float(stride_r1)
        xs[I_STRIDE_L] = float(stride_l1)
        xs[I_TICK] = tick + 1.0

        # --- ankles.
        hs = (hs_l, hs_r)
        decay = self.landing_decay
        e_new = [0.0, 0.0]
        for leg in (LEFT, RIGHT):
            ie = I_E + 2 * leg
            e0, ed0 = xs[ie], xs[ie + 1]
            if p0[leg] >= fo:
                # The tick start's kinematics are the last tick end's (same phase, stride, T).
                kk = x_kin[leg]
                k0 = (kk[0:5], kk[5:10], kk[10:15])
                e1, ed1 = self._swing_update(leg, e0, ed0, k0, kin1[leg], s_l, torque_scale)
            else:
                e1, ed1 = e0, ed0
            land = xs[I_LAND + leg]
            if hs[leg]:
                land = e1
            if p1[leg] < fo:  # stance at the tick end: landing transient + push-off
                if not hs[leg]:
                    land *= decay
                ta, gs = LEG_CHANNELS[leg]
                q = p1[leg]
                w_push = _smooth((q - 0.5) / (fo - 0.5)) if q > 0.5 else 0.0
                e_st = land + w_push * (torque_end[ta] - torque_end[gs]) / self.k_push
                ed1 = (e_st - e0) / h
                e1 = e_st
            xs[I_LAND + leg] = land
            xs[ie], xs[ie + 1] = e1, ed1
            e_new[leg] = e1
        ev = O_EVENTS
        xs[ev] = 1.0 if hs_l else 0.0
        xs[ev + 1] = 1.0 if p0[0] < fo <= p1[0] else 0.0
        xs[ev + 2] = 1.0 if p1[0] >= fo else 0.0
        xs[ev + 3] = 1.0 if hs_r else 0.0
        xs[ev + 4] = 1.0 if p0[1] < fo <= p1[1] else 0.0
        xs[ev + 5] = 1.0 if p1[1] >= fo else 0.0
        self._write_outputs(xs, kin1, p1, e_new)
        if self.noise_on:
            # The seeded noise of the new tick, added as ``_finish_markers`` does ((m + a) + b,
            # element by element), on the list before the one write into ``x``.
            t = tick + 1
            na = self.noise_a_l[t % NOISE_PERIODS[0]]
            nb = self.noise_b_l[t % NOISE_PERIODS[1]]
            for j in range(MARKER_PORT_SIZE):
                xs[O_MARKERS + j] = xs[O_MARKERS + j] + na[j] + nb[j]
        if x.dtype == np.float64 and x.flags.c_contiguous and x.size == STATE_SIZE:
            self.pack_state(x, 0, *xs)  # one C-level copy (a slice assignment is ~2x slower)
        else:
            x[:] = xs
        if self.occ_on:
            hidden = self.occ_mask[(tick + 1) % OCCLUSION_PERIOD]
            x[O_MARKERS : O_MARKERS + MARKER_PORT_SIZE][hidden] = np.nan

    def _swing_update(
        self,
        leg: int,
        e0: float,
        ed0: float,
        k0: list,
        k1: list,
        s_l: list,
        torque_scale: list,
    ) -> tuple[float, float]:
        """Exact one-tick update of a swing ankle's deviation (module docstring)."""
        u0, tff0 = self._swing_inputs(leg, e0, k0)
        u1, tff1 = self._swing_inputs(leg, e0, k1)
        tau_v0 = tff0 - self.k_v * e0 - self.b_v * ed0
        if self.tau_lo <= tau_v0 <= self.tau_hi:
            mode = 0
        else:
            mode = 1
            tau_sat = self.tau_hi if tau_v0 > self.tau_hi else self.tau_lo
            u0 += tau_sat - tff0
            u1 += tau_sat - tff1
        phi = self.ankle_phi_l[leg][mode]
        g0 = self.ankle_g0_l[leg][mode]
        g1 = self.ankle_g1_l[leg][mode]
        e1 = phi[0][0] * e0 + phi[0][1] * ed0 + g0[0] * u0 + g1[0] * u1
        ed1 = phi[1][0] * e0 + phi[1][1] * ed0 + g0[1] * u0 + g1[1] * u1
        hm = self.ankle_h_l[leg][mode]
        for c, sign in zip(LEG_CHANNELS[leg], (1.0, -1.0), strict=True):
            scale = sign * torque_scale[c]
            sc = s_l[c]
            if scale == 0.0 or (sc[0] == 0.0 and sc[1] == 0.0 and sc[2] == 0.0 and sc[3] == 0.0):
                continue
            h0, h1 = hm[c]
            e1 += scale * (h0[0] * sc[0] + h0[1] * sc[1] + h0[2] * sc[2] + h0[3] * sc[3])
            ed1 += scale * (h1[0] * sc[0] + h1[1] * sc[1] + h1[2] * sc[2] + h1[3] * sc[3])
        return e1, ed1

    def _swing_inputs(self, leg: int, e0: float, k: list) -> tuple[float, float]:
        """Gravity/inertia difference torque at deviation ``e0`` and the voluntary feed-forward
        torque, from one time point's reference kinematics ``k[deriv][row]``."""
        pos, vel, acc = k
        th_t, th_k, th_a = pos[0], pos[1], pos[2]
        al_s = th_t - th_k
        w_t, w_s = vel[0], vel[0] - vel[1]
        dw_t, dw_s = acc[0], acc[0] - acc[1]
        lt, ls = self.geom
        cos, sin = math.cos, math.sin
        ct, stt, cs, ss = cos(th_t), sin(th_t), cos(al_s), sin(al_s)
        ax = lt * (dw_t * ct - w_t * w_t * stt) + ls * (dw_s * cs - w_s * w_s * ss)
        az = acc[4] + lt * (dw_t * stt + w_t * w_t * ct) + ls * (dw_s * ss + w_s * w_s * cs) + G
        m_rho, com_angle, inertia = self.foot_l[leg]
        ang = al_s + th_a + com_angle
        tau_ref = -m_rho * (cos(ang) * az - sin(ang) * ax)
        tau_act = -m_rho * (cos(ang + e0) * az - sin(ang + e0) * ax)
        tff = inertia * (acc[2] + dw_s) + self.k_p * th_a + self.b_p * vel[2] - tau_ref
        return tau_act - tau_ref, tff

    # ----------------------------------------------------------------------------- outputs
    def _lowest(self, leg: int, which: int, gamma: float, px: float, pz: float) -> float:
        """Lowest height along the belt normal of a shoe hull (0 sole, 1 anterior sole)."""
        k = int((gamma + math.pi) * (SUPPORT_STEPS / (2.0 * math.pi))) % SUPPORT_STEPS
        cg, sg = math.cos(gamma), math.sin(gamma)
        (q0x, q0z), (q1x, q1z), (q2x, q2z) = self.support[leg][which][k]
        return px + min(cg * q0z - sg * q0x, cg * q1z - sg * q1x, cg * q2z - sg * q2x)

    def _write_outputs(
        self, xs: list[float], kin: list, phases: tuple[float, float], e: list | tuple
    ) -> None:
        """Markers (noise-free), clearance and joint angles at the tick end, into ``xs``."""
        lt, ls = self.geom
        fo = self.ref.foot_off
        nx, nz = self.nx, self.nz
        sin, cos = math.sin, math.cos
        deg = 180.0 / math.pi
        low = [0.0, 0.0]
        frames = [(0, 0.0, 0.0, 0.0, 0.0), (0, 0.0, 0.0, 0.0, 0.0)]
        poses = [(0.0, 0.0, 0.0), (0.0, 0.0, 0.0)]
        steps = SUPPORT_STEPS / (2.0 * math.pi)
        slope = self.slope
        support = self.support
        m = self.template_l[:]
        for leg in (LEFT, RIGHT):
            pos = kin[leg][0]
            th_t, th_k = pos[0], pos[1]
            ankle = pos[2] + e[leg]
            al_s = th_t - th_k
            pitch = al_s + ankle
            axp = lt * sin(th_t) + ls * sin(al_s)
            azp = -lt * cos(th_t) - ls * cos(al_s)
            # Height of the ankle along the belt normal, then of the rear sole's lowest point.
            base = nx * axp + nz * azp
            gamma = slope - pitch
            k = int((gamma + math.pi) * steps) % SUPPORT_STEPS
            cg, sg = cos(gamma), sin(gamma)
            frames[leg] = (k, cg, sg, gamma, base)
            (q0x, q0z), (q1x, q1z), (q2x, q2z) = support[leg][0][k]
            low[leg] = -base - min(cg * q0z - sg * q0x, cg * q1z - sg * q1x, cg * q2z - sg * q2x)
            c, s = cos(pitch), sin(pitch)
            # Shoe marker x now; z once the pelvis height is known (below).
            poses[leg] = (azp, c, s)
            (q0x, q0z), (q1x, q1z), (q2x, q2z), (q3x, q3z) = self.marker_xz_l[leg]
            j = 12 * leg
            m[j] = axp + c * q0x - s * q0z
            m[j + 3] = axp + c * q1x - s * q1z
            m[j + 6] = axp + c * q2x - s * q2z
            m[j + 9] = axp + c * q3x - s * q3z
            io = O_ANGLES + 3 * leg
            xs[io] = (th_t + pos[3]) * deg
            xs[io + 1] = th_k * deg
            xs[io + 2] = ankle * deg
        # Pelvis height: the stance foot that needs the highest hip touches the belt; any other
        # stance foot is on or above it (docs/plant.md, "Pelvis and stance contact").
        st_l, st_r = phases[LEFT] < fo, phases[RIGHT] < fo
        if st_l and st_r:
            hn = low[0] if low[0] > low[1] else low[1]
        else:
            hn = low[0] if st_l else low[1]
        hz = hn / nz
        for leg in (LEFT, RIGHT):
            k, cg, sg, gamma, base = frames[leg]
            # The rigid anterior sole (toe hinge at 0): the clearance in swing, and in stance
            # while it is not below the belt (then the hinge stays at 0).
            (q0x, q0z), (q1x, q1z), (q2x, q2z) = support[leg][1][k]
            c_rigid = base + hn + min(cg * q0z - sg * q0x, cg * q1z - sg * q1x, cg * q2z - sg * q2x)
            if c_rigid < 0.0 and phases[leg] < fo:
                c_rigid = self._stance_clearance(leg, k, cg, sg, gamma, base + hn)
            xs[O_CLEAR + leg] = c_rigid
            # Shoe marker z: (ankle z + rotated point) + pelvis height, in that order.
            azp, c, s = poses[leg]
            (q0x, q0z), (q1x, q1z), (q2x, q2z), (q3x, q3z) = self.marker_xz_l[leg]
            j = 12 * leg + 2
            m[j] = azp + s * q0x + c * q0z + hz
            m[j + 3] = azp + s * q1x + c * q1z + hz
            m[j + 6] = azp + s * q2x + c * q2z + hz
            m[j + 9] = azp + s * q3x + c * q3z + hz
        tilt = kin[RIGHT][0][3]
        ct, st = math.cos(tilt), math.sin(tilt)
        fx, fz = self.asis_xz
        # Anterior tilt turns the pelvis forward-down (clockwise seen from the left).
        m[24] = m[27] = ct * fx + st * fz
        m[26] = m[29] = hz - st * fx + ct * fz
        xs[O_MARKERS : O_MARKERS + MARKER_PORT_SIZE] = m

    def _stance_clearance(
        self, leg: int, k: int, cg: float, sg: float, gamma: float, ankle_h: float
    ) -> float:
        """Anterior-sole clearance [m] of a stance foot with the toe hinge (docs/plant.md).

        ``gamma`` = belt slope - foot pitch [rad] (``k`` its support-table index, ``cg, sg`` its
        cosine and sine); ``ankle_h`` = the ankle's height above the
        belt along its normal [m]. The toe part turns up about the hinge by the smallest angle
        ``beta >= 0`` that keeps every toe point ``q = r (cos a, sin a)`` (about the hinge) on
        or above the belt: ``h_H + r sin(psi + beta + a) >= 0`` with ``psi = -gamma``, i.e.
        ``beta = max(0, max_q(-a - asin(h_H / r)) - psi)``."""
        sup = self.support[leg]
        (q0x, q0z), (q1x, q1z), (q2x, q2z) = sup[2][k]
        rear = ankle_h + min(cg * q0z - sg * q0x, cg * q1z - sg * q1x, cg * q2z - sg * q2x)
        hx, hzz = self.mtp_l[leg]
        h_hinge = ankle_h + cg * hzz - sg * hx
        (q0x, q0z), (q1x, q1z), (q2x, q2z) = sup[3][k]
        toe = h_hinge + min(cg * q0z - sg * q0x, cg * q1z - sg * q1x, cg * q2z - sg * q2x)
        if toe < 0.0:
            hh = h_hinge if h_hinge > 0.0 else 0.0  # hinge below the belt: toe lies flat
            i = int(hh * (1.0 / TOE_HINGE_STEP_M))
            cells = self.toe_cells[leg]
            need = -math.pi
            if i < len(cells):
                for r, a in cells[i]:
                    v = hh / r
                    if v < 1.0:  # else the point cannot reach the belt
                        v = -a - math.asin(v)
                        if v > need:
                            need = v
            beta = need + gamma
            if beta > 0.0:
                toe = self._lowest(leg, 3, gamma - beta, h_hinge, 0.0)
        return rear if rear < toe else toe

    def _finish_markers(self, x: np.ndarray) -> None:
        """Add the seeded measurement noise and occlusions of this tick to the markers."""
        if not (self.noise_on or self.occ_on):
            return
        tick = int(x[I_TICK])
        mv = x[O_MARKERS : O_MARKERS + MARKER_PORT_SIZE]
        if self.noise_on:
            mv += self.noise_a[tick % NOISE_PERIODS[0]]
            mv += self.noise_b[tick % NOISE_PERIODS[1]]
        if self.occ_on:
            mv[self.occ_mask[tick % OCCLUSION_PERIOD]] = np.nan
