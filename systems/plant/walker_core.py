"""The simulated walker's arithmetic: one capture tick of both legs, on one flat state vector.

:class:`WalkerCore` holds what is constant for a walk (geometry, reference gait tables, exact
update matrices, the seeded variability/noise tables: all built once from the seeds), packed
into the few arrays of :attr:`WalkerCore.kernel_args`, and :meth:`WalkerCore.step`, which
advances a state vector in place by one tick given the stimulation. The tick itself is the
numba-compiled :func:`systems.plant.walker_kernel.step` (the one copy of its equations; see
``walker_kernel.py`` and ``docs/plant.md``, "The compiled tick"). The state vector holds the
outputs (first :data:`OUTPUT_SIZE` entries, in ``OUTPUT_LAYOUT`` order) and the internal state
after them, so the Drake system keeps it as one discrete-state group. Nothing in the core
changes after construction: a cloned context replays bit for bit.

Model (``docs/plant.md`` gives the equations with sources):

* Gait clock: the right leg's cycle phase advances by ``h / T_n`` per tick; stride ``n`` has its
  own duration ``T_n`` and joint perturbations (seeded table); the left leg runs half a cycle
  out of phase.
* Hip and knee (and the stance ankle) follow the participant's reference, whose swing is
  fitted to a real toe-clearance shape (``swing_calibration.py``); in swing the voluntary
  clearance strategy adds hip and knee flexion (reflex-like and stride-to-stride), shifted by
  the response to assistance (``ResponseParams``: regulation of clearance both ways,
  anticipation, impedance). In stance the foot's contact is held to the belt from heel strike
  to the opposite heel strike: the thigh is solved so that it stays where the belt carried it,
  the ankle takes the opposite (the stride time matches the belt's travel, see
  :meth:`WalkerCore.belt_stride_time`). The pelvis
  height puts the lowest rear-sole point of the stance foot that needs the highest hip on the
  (sloped) belt, so no stance foot passes through it. In stance, and after foot off until the
  rigid toe clears the belt (the true toe-off), the toe part of the shoe turns up about the MTP
  line by the smallest angle that keeps it on or above the belt (toe hinge); in swing it is
  rigid, and a toe that reaches the belt touches it (the belt turns the foot up).
* Swing ankle deviation ``e = theta - theta_ref``:
  ``I e'' = -(k + kp) e - (b + kd) e' + tau_fes + [tau_gi(theta_ref + e) - tau_gi(theta_ref)]``
  (the voluntary feed-forward cancels the known dynamics; ``tau_gi`` = gravity plus the inertial
  coupling of the accelerating ankle; ``kp, kd`` scaled by the impedance level; ``tau_fes``
  each channel's evoked torque times ``1 - overlap a_v``, ``walker_kernel.fes_share``).
  Integrated exactly over the tick: the FES torque through the exact joint response of
  activation and ankle, the small gravity/inertial difference with ``e`` frozen at the tick
  start and linear in time between the tick's ends (first-order hold). When the voluntary
  torque would exceed the participant's strength it is clipped and the feedback gains drop
  out (the saturated mode, ``walker_kernel.NUM_LEVELS``).
"""

from __future__ import annotations

import math

import numpy as np

from systems.content_key import Memo
from systems.markers import FIRST_LAYOUT_LABELS, MARKER_PORT_SIZE, NUM_MARKERS, marker_index
from systems.plant import walker_kernel as kernel
from systems.plant.leg_geometry import (
    ANKLE_MARKER_LATERAL_M,
    BodyGeometry,
    FootInertia,
    G,
    ShoeLike,
    ShoePoints,
    foot_inertia,
    shoe_points,
)
from systems.plant.muscle import (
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
from systems.plant.swing_calibration import (
    SwingFit,
    nominal_pelvis_height,
    nominal_profile,
    participant_swing,
    slope_mtc_factor,
)

# The state layout and table sizes live with the compiled tick (``walker_kernel.py``) and are
# re-exported here (``__all__``), where the rest of the code imports them from.
from systems.plant.walker_kernel import (
    GS_L,
    GS_R,
    I_ACT,
    I_E,
    I_FF,
    I_HIST,
    I_KIN,
    I_LAND,
    I_LIFT,
    I_PHI,
    I_RFX,
    I_STRIDE_L,
    I_STRIDE_R,
    I_T,
    I_TICK,
    LEFT,
    LEG_CHANNELS,
    NOISE_PERIODS,
    NUM_STRIDES_TABLE,
    O_ACT,
    O_ANGLES,
    O_CLEAR,
    O_CONTACT,
    O_EVENTS,
    O_FAT,
    O_MARKERS,
    OCCLUSION_PERIOD,
    OUTPUT_LAYOUT,
    OUTPUT_SIZE,
    RIGHT,
    STATE_SIZE,
    SUPPORT_STEPS,
    TA_L,
    TA_R,
    TABLE_SIZE,
    TOE_HINGE_STEP_M,
)

__all__ = [
    "GS_L",
    "GS_R",
    "I_ACT",
    "I_E",
    "I_FF",
    "I_HIST",
    "I_KIN",
    "I_LAND",
    "I_LIFT",
    "I_PHI",
    "I_RFX",
    "I_STRIDE_L",
    "I_STRIDE_R",
    "I_T",
    "I_TICK",
    "LANDING_TIME_CONSTANT_S",
    "LEFT",
    "LEG_CHANNELS",
    "MTC_WINDOW",
    "NOISE_PERIODS",
    "NUM_STRIDES_TABLE",
    "OCCLUSION_PERIOD",
    "OUTPUT_LAYOUT",
    "OUTPUT_SIZE",
    "O_ACT",
    "O_ANGLES",
    "O_CLEAR",
    "O_CONTACT",
    "O_EVENTS",
    "O_FAT",
    "O_MARKERS",
    "RIGHT",
    "STATE_SIZE",
    "SUPPORT_STEPS",
    "TABLE_SIZE",
    "TA_L",
    "TA_R",
    "TOE_HINGE_STEP_M",
    "WalkerCore",
    "slope_mtc_factor",
]

IMPEDANCE_PER_ACTIVATION_NM_PER_RAD = 500.0
"""Ankle stiffness added per unit of co-contraction (voluntary activation of both TA and GS)
[N m/rad]: intrinsic ankle stiffness rises about linearly with activation, by the order of
5 N m/rad per % of maximal contraction (Weiss, Hunter & Kearney 1988; Mirbagheri et al. 2000;
recalled). Sets how much of each muscle the anticipation's impedance occupies (and so how
much less its stimulation adds, ``walker_kernel.fes_share``)."""
LANDING_TIME_CONSTANT_S = 0.03
"""Time constant with which the ground brings a foot that lands off its reference angle back
onto it (foot slap; design value)."""
MTC_WINDOW = (0.25, 0.75)
"""Fractions of swing between which the minimum toe clearance is sought (MTC occurs at about
51 % of swing, Moosabhoy & Gard 2006, S30)."""


ShoeTables = tuple[np.ndarray, np.ndarray, np.ndarray]
_SHOE_TABLES: Memo[ShoeTables] = Memo()


def shoe_tables(shoe_pts: tuple[ShoePoints, ShoePoints]) -> ShoeTables:
    """The compiled tick's lookup tables of the two shoes (read-only): the support vertices
    (2, 4, SUPPORT_STEPS, 3, 2), the toe-hinge cells (2, cells, 2, 2, zero-padded) and each
    leg's number of cells (2,). They depend on the shoes only, so a process keeps them per pair
    of shoes (``systems/content_key.py``)."""
    return _SHOE_TABLES.get(shoe_pts, lambda: _shoe_tables(shoe_pts))


def _shoe_tables(shoe_pts: tuple[ShoePoints, ShoePoints]) -> ShoeTables:
    # Support-vertex tables: for a direction angle gamma the hull vertex lowest along the
    # belt normal; the tick checks that vertex and its two neighbours (exact for a convex
    # polygon as long as the table step is finer than the hull's smallest exterior angle
    # difference, which holds with 2048 steps for these hulls).
    support = np.zeros((2, 4, SUPPORT_STEPS, 3, 2))
    gam = np.arange(SUPPORT_STEPS) * (2.0 * math.pi / SUPPORT_STEPS) - math.pi
    for leg in (LEFT, RIGHT):
        sp = shoe_pts[leg]
        hulls = (sp.sole_hull_xz, sp.anterior_hull_xz, sp.anterior_rear_hull_xz, sp.toe_hull_xz)
        for which, hull in enumerate(hulls):
            # Height of vertex p along the belt normal in the shoe frame rotated by gamma:
            # -sin(gamma) p_x + cos(gamma) p_z.
            heights = (
                -np.sin(gam)[:, None] * hull[None, :, 0]
                + np.cos(gam)[:, None] * (hull[None, :, 1])
            )
            idx = heights.argmin(axis=1)
            n = len(hull)
            for d, off in enumerate((-1, 0, 1)):
                support[leg, which, :, d] = hull[(idx + off) % n]
    # Toe hinge: the toe hull vertices in polar form about the hinge, (r, angle) with
    # q = r (cos a, sin a). The binding point depends on the hinge height only: per cell
    # of TOE_HINGE_STEP_M the points that bind at the cell's two ends (checked against all
    # points in the tests); a cell with one such point repeats it.
    cells = []
    for leg in (LEFT, RIGHT):
        q = shoe_pts[leg].toe_hull_xz
        r = np.hypot(q[:, 0], q[:, 1])
        keep = r > 1e-6
        r, ang = r[keep], np.arctan2(q[keep, 1], q[keep, 0])
        hh = np.arange(int(r.max() / TOE_HINGE_STEP_M) + 2) * TOE_HINGE_STEP_M
        with np.errstate(invalid="ignore"):
            val = -ang[None, :] - np.arcsin(hh[:, None] / r[None, :])
        val = np.where(hh[:, None] < r[None, :], val, -np.inf)
        best = val.argmax(axis=1)
        leg_cells = np.zeros((len(hh) - 1, 2, 2))
        for c in range(len(hh) - 1):
            pts = sorted({best[c], best[c + 1]})
            for j in range(2):
                leg_cells[c, j] = r[pts[min(j, len(pts) - 1)]], ang[pts[min(j, len(pts) - 1)]]
        cells.append(leg_cells)
    toe = np.zeros((2, max(len(c) for c in cells), 2, 2))
    for leg in (LEFT, RIGHT):
        toe[leg, : len(cells[leg])] = cells[leg]
    return support, toe, np.array([len(c) for c in cells], dtype=np.int64)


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
        self.body: BodyGeometry = participant.body_geometry(shoes[RIGHT])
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
        self.swing: SwingFit = participant_swing(
            participant, self.body, self.shoe_pts, speed_m_s, slope_deg
        )
        self.ref: ReferenceGait = make_reference_gait(
            speed_m_s, slope_deg, self.body.leg_length_m, self.swing.adjust
        )
        self.strategy_mtc_per_rad = self.strategy_sensitivity()
        self.ankle_mtc_per_rad = self.ankle_sensitivity()
        self.stride_time_s = self.belt_stride_time()
        self.bank: MuscleBank = make_muscle_bank(participant, period_s)
        self._build_ankle_matrices()
        self._build_tables(seed, marker_noise_m, occlusion_rate_hz, occlusion_burst_s)
        self._build_points()
        self.nx, self.nz = float(self.normal[0]), float(self.normal[1])
        self.landing_decay = math.exp(-self.h / LANDING_TIME_CONSTANT_S)
        self.rest_decay = np.exp(-self.h / self.bank.recovery_time_s)
        self._build_fast_tables()
        kernel.check_compiled_layout()

    # ----------------------------------------------------------------------------- construction
    def _build_ankle_matrices(self) -> None:
        a = self.participant.ankle
        self.k_p, self.b_p = a.passive_stiffness_nm_per_rad, a.passive_damping_nms_per_rad
        self.k_v, self.b_v = a.voluntary_stiffness_nm_per_rad, a.voluntary_damping_nms_per_rad
        self.tau_lo = -a.max_plantarflexion_torque_nm
        self.tau_hi = a.dorsiflexor_strength * a.max_dorsiflexion_torque_nm
        self.k_push = self.k_p + self.k_v
        h = self.h
        # Impedance levels of the voluntary feedback (anticipation's co-contraction): scale 1
        # (the participant's own) to max_impedance_scale, evenly spaced; the co-contraction
        # activation that stiffens the ankle by that much (IMPEDANCE_PER_ACTIVATION).
        nl = kernel.NUM_LEVELS
        s_max = self.participant.response.max_impedance_scale
        self.impedance_scales = 1.0 + (s_max - 1.0) * np.arange(nl) / (nl - 1)
        self.cocontraction = (
            (self.impedance_scales - 1.0) * self.k_v / IMPEDANCE_PER_ACTIVATION_NM_PER_RAD
        )
        # Per leg and mode: Phi (2x2), first-order-hold input gains G0, G1 (2,), and the exact
        # response H (2x4) of [e, e'] to one channel's [a, a', r_old, r_new] per unit torque.
        # Modes: the impedance levels, then the saturated voluntary torque (feedback off).
        nm = kernel.NUM_MODES
        self.ankle_phi = np.zeros((2, nm, 2, 2))
        self.ankle_g0 = np.zeros((2, nm, 2))
        self.ankle_g1 = np.zeros((2, nm, 2))
        self.ankle_h = np.zeros((2, nm, 4, 2, 4))
        modes = [(self.k_p + self.k_v * sc, self.b_p + self.b_v * sc)
                 for sc in self.impedance_scales] + [(self.k_p, self.b_p)]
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

    def _build_tables(self, seed: int, noise_m: float, occ_rate: float, occ_burst: float) -> None:
        rng = np.random.default_rng([int(seed), int(self.participant.seed), 0x57A1C])
        var = self.participant.variability
        t0 = self.stride_time_s
        # Each step (half cycle: right heel strike to left, left to right) has its own
        # duration, so the strides of *both* legs vary by stride_time_cv (a stride is two
        # steps: the step CV is sqrt(2) times the stride CV). Column 0: the step from right
        # heel strike, column 1: the step from left heel strike [s per cycle at that rate].
        cv_step = math.sqrt(2.0) * var.stride_time_cv
        st = t0 * (1.0 + cv_step * rng.standard_normal((NUM_STRIDES_TABLE, 2)))
        self.stride_times = np.maximum(st, 0.5 * t0)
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
        # Marker noise and occlusion tables: the first layout's markers from ``rng`` as before
        # the ankle markers were added, those added since from a stream of their own, so every
        # marker the layout had keeps its noise and occlusions bit for bit (docs/plant.md).
        added = np.random.default_rng([int(seed), int(self.participant.seed), 0x57A1C, 1])
        first, more = len(FIRST_LAYOUT_LABELS), NUM_MARKERS - len(FIRST_LAYOUT_LABELS)
        scale = noise_m / math.sqrt(2.0)
        noise_a = rng.standard_normal((NOISE_PERIODS[0], 3 * first)) * scale
        noise_b = rng.standard_normal((NOISE_PERIODS[1], 3 * first)) * scale
        self.occ_on = occ_rate > 0.0
        u = rng.random((OCCLUSION_PERIOD, first)) if self.occ_on else None
        noise_a = np.hstack([noise_a, added.standard_normal((NOISE_PERIODS[0], 3 * more)) * scale])
        noise_b = np.hstack([noise_b, added.standard_normal((NOISE_PERIODS[1], 3 * more)) * scale])
        self.noise = np.ascontiguousarray(np.vstack([noise_a, noise_b]))  # the kernel's table
        self.noise_a = self.noise[: NOISE_PERIODS[0]]
        self.noise_b = self.noise[NOISE_PERIODS[0] :]
        self.noise_on = noise_m > 0.0
        # Occlusions: per marker a two-state Markov chain; a burst starts with probability
        # rate * h per tick and ends with probability h / burst (mean length = burst).
        if u is not None:
            u = np.hstack([u, added.random((OCCLUSION_PERIOD, more))])
            p_start = min(1.0, occ_rate * self.h)
            p_end = min(1.0, self.h / max(occ_burst, self.h))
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
        phi = np.arange(200) / 200
        z = nominal_pelvis_height(self.body, self.shoe_pts, self.ref, self.normal, phi)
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
        b = self.body
        hw = b.hip_half_width_m
        template = np.zeros((NUM_MARKERS, 3))
        template[0:4, 1] = hw + self.shoe_pts[LEFT].markers_y
        template[4:8, 1] = -hw + self.shoe_pts[RIGHT].markers_y
        lat = hw + b.asis_lateral_from_hip_m
        template[marker_index("LASI"), 1], template[marker_index("RASI"), 1] = lat, -lat
        ank = hw + ANKLE_MARKER_LATERAL_M  # the ankle joint centre is under the hip centre
        template[marker_index("LANK"), 1], template[marker_index("RANK"), 1] = ank, -ank
        self.marker_template = template

    # ----------------------------------------------------------------------------- calibration
    def nominal_clearance(
        self,
        ref: ReferenceGait,
        normal: np.ndarray,
        num: int = 400,
        right_ankle_offset_rad: float = 0.0,
        right_flexion_rad: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Right-leg rigid toe clearance over the cycle of the unperturbed reference (phases,
        m): :func:`swing_calibration.nominal_profile` on this body and these shoes."""
        return nominal_profile(
            self.body,
            self.shoe_pts,
            ref,
            normal,
            num=num,
            right_ankle_offset_rad=right_ankle_offset_rad,
            right_flexion_rad=right_flexion_rad,
        )

    def nominal_mtc(
        self,
        ref: ReferenceGait,
        normal: np.ndarray,
        right_ankle_offset_rad: float = 0.0,
        right_flexion_rad: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> float:
        """Minimum toe clearance of the reference: the lowest clearance in the middle half of
        swing (:data:`MTC_WINDOW`) [m]."""
        phi, c = self.nominal_clearance(
            ref,
            normal,
            right_ankle_offset_rad=right_ankle_offset_rad,
            right_flexion_rad=right_flexion_rad,
        )
        f = (phi - ref.foot_off) / (1.0 - ref.foot_off)
        return float(c[(f >= MTC_WINDOW[0]) & (f <= MTC_WINDOW[1])].min())

    def strategy_sensitivity(self) -> float:
        """Nominal MTC change per radian of the strategy's hip flexion command at full
        feed-forward shape (hip ``u``, knee ``knee_per_hip u``, ``sin^2(pi s)`` over swing) [m/rad]
        (central difference of :meth:`nominal_mtc`); the stride-to-stride adaptation divides a
        clearance shortfall by it."""
        phi = np.arange(400) / 400
        sw = np.clip((phi - self.ref.foot_off) / (1.0 - self.ref.foot_off), 0.0, 1.0)
        shape = np.sin(math.pi * sw) ** 2
        kr = self.participant.swing.knee_per_hip
        du = math.radians(1.0)
        up = self.nominal_mtc(
            self.ref, self.normal, right_flexion_rad=(du * shape, kr * du * shape)
        )
        down = self.nominal_mtc(
            self.ref, self.normal, right_flexion_rad=(-du * shape, -kr * du * shape)
        )
        return (up - down) / (2.0 * du)

    def stance_travel_m(self) -> float:
        """How far back relative to the hip [m, lab x] the unperturbed reference's stance
        carries a foot that rolls on its rear sole without slipping, from heel strike to the
        opposite heel strike (``walker_kernel.HOLD_END``, while the walker holds the contact
        to the belt): the sum of the backward motion of the rear-sole vertex it rolls on."""
        v = self.ref.evaluate(np.linspace(0.0, kernel.HOLD_END, 801))[0]
        thigh, knee = v[THIGH], v[KNEE]
        pitch = thigh - knee + v[ANKLE]
        hull = self.shoe_pts[RIGHT].sole_hull_xz
        gamma = self.slope - pitch
        pivot = np.argmin(
            np.cos(gamma)[:, None] * hull[None, :, 1] - np.sin(gamma)[:, None] * hull[None, :, 0],
            axis=1,
        )
        q = hull[pivot[:-1]]  # each step's contact vertex, at both ends of the step

        def x_of(i: slice) -> np.ndarray:
            return (self.body.thigh_m * np.sin(thigh[i])
                    + self.body.shank_m * np.sin(thigh[i] - knee[i])
                    + q[:, 0] * np.cos(pitch[i]) - q[:, 1] * np.sin(pitch[i]))

        return float(np.sum(x_of(slice(0, -1)) - x_of(slice(1, None))))

    def belt_stride_time(self) -> float:
        """The walk's nominal stride time [s]: the reference's cadence law (Grieve 1968 / Kuo
        2001) when the stance is replayed, and with the stance held to the belt
        (``stance.belt_contact``) the time in which the belt carries the contact as far as the
        held stance does (:meth:`stance_travel_m`), so the step is the body's own and the hip
        stays over the belt: ``T = travel / (v cos(slope) HOLD_END)``, blended by
        ``belt_contact``."""
        law = self.ref.stride_time_s
        share = self.participant.stance.belt_contact
        if share == 0.0:
            return law
        belt = self.stance_travel_m() / (
            self.ref.speed_m_s * math.cos(self.slope) * kernel.HOLD_END
        )
        return law + share * (belt - law)

    def ta_drive_sensitivity(self) -> float:
        """MTC change [m] per unit change of the voluntary TA drive (a fraction of the own):
        the ankle deviation it causes against the passive and voluntary stiffness, from the
        unperturbed reference's dorsiflexing feed-forward torque over the MTC window, times
        the MTC's sensitivity to the ankle (central difference of :meth:`nominal_mtc`)."""
        fo = self.ref.foot_off
        zero = np.zeros_like(self.strides)
        zero[:, 0] = self.stride_time_s
        kin = np.zeros(15)
        torques = []
        for sw in np.linspace(MTC_WINDOW[0], MTC_WINDOW[1], 21):
            kernel.lookup(kin, 0, self.table, zero, RIGHT, fo + sw * (1.0 - fo), 0,
                          self.stride_time_s, True)
            torques.append(kernel.swing_inputs(kin, 0, 0.0, self.fparams, RIGHT)[1])
        drive = float(np.mean(np.maximum(torques, 0.0)))
        return self.ankle_mtc_per_rad * drive / (self.k_p + self.k_v)

    def ankle_sensitivity(self) -> float:
        """Nominal MTC change per radian of swing ankle dorsiflexion [m/rad] (central
        difference of :meth:`nominal_mtc`; Moosabhoy & Gard 2006: 0.171 m/rad)."""
        da = math.radians(1.0)
        up = self.nominal_mtc(self.ref, self.normal, right_ankle_offset_rad=da)
        down = self.nominal_mtc(self.ref, self.normal, right_ankle_offset_rad=-da)
        return (up - down) / (2.0 * da)

    # ----------------------------------------------------------------------------- hot-path data
    def _build_fast_tables(self) -> None:
        """Pack everything the compiled tick reads into the few contiguous arrays of
        :attr:`kernel_args` (layout in ``walker_kernel.py``): every array argument of a numba
        call costs dispatch time, so scalars and small matrices share one float vector.

        Long: every array the compiled tick reads is packed here, in the layout order
        ``systems/plant/walker_kernel.py`` documents; one place keeps the layout and its packing
        together.
        """
        support, toe, toe_counts = shoe_tables(self.shoe_pts)
        self.support = np.array(support)  # own, writeable copies: the kernel's argument types
        self.toe_cells = np.array(toe)
        b = self.body
        template = self.marker_template.ravel()
        bank = self.bank
        chan = np.column_stack(
            [
                bank.pw0_us,
                1.0 / bank.tau_us,
                bank.norm,
                1.0 / bank.cal_ma,
                bank.max_torque_nm,
                bank.transition.reshape(4, 8),
                bank.mean,
                bank.fatigue_min,
                1.0 / bank.fatigue_time_s,
                1.0 / bank.recovery_time_s,
                self.rest_decay,
            ]
        )
        assert chan.shape == (4, kernel.CHAN_SIZE)
        strategy = self.participant.swing
        response = self.participant.response
        ankle = self.participant.ankle
        scalars = [0.0] * kernel.F_KV_LEV
        for index, value in (
            (kernel.F_H, self.h),
            (kernel.F_FO, self.ref.foot_off),
            (kernel.F_KV, self.k_v),
            (kernel.F_BV, self.b_v),
            (kernel.F_KP, self.k_p),
            (kernel.F_BP, self.b_p),
            (kernel.F_TAU_LO, self.tau_lo),
            (kernel.F_TAU_HI, self.tau_hi),
            (kernel.F_KPUSH, self.k_push),
            (kernel.F_LAND_DECAY, self.landing_decay),
            (kernel.F_NX, self.nx),
            (kernel.F_NZ, self.nz),
            (kernel.F_SLOPE, self.slope),
            (kernel.F_LT, b.thigh_m),
            (kernel.F_LS, b.shank_m),
            (kernel.F_ASIS_X, b.asis_from_hip_xz_m[0]),
            (kernel.F_ASIS_Z, b.asis_from_hip_xz_m[1]),
            (kernel.F_G, G),
            (kernel.F_KNEE_PER_HIP, strategy.knee_per_hip),
            (kernel.F_RFX_GAIN, strategy.reflex_gain_deg_per_deg),
            (kernel.F_RFX_DECAY, math.exp(-self.h / strategy.reflex_time_constant_s)),
            (kernel.F_RFX_INV_TAU, 1.0 / strategy.reflex_time_constant_s),
            (kernel.F_SCUFF, math.radians(strategy.scuff_flexion_deg)),
            (kernel.F_ADAPT_RATE, strategy.adaptation_rate),
            (kernel.F_ADAPT_DECAY, strategy.adaptation_decay),
            (kernel.F_ADAPT_TARGET, self.target_mtc_m - strategy.adaptation_deadband_m),
            (kernel.F_ADAPT_INV_SENS, 1.0 / max(self.strategy_mtc_per_rad, 1e-3)),
            (kernel.F_MAX_FLEX, math.radians(strategy.max_flexion_deg)),
            (kernel.F_OVERLAP, response.overlap),
            (kernel.F_INV_TDF, 1.0 / max(ankle.max_dorsiflexion_torque_nm, 1e-9)),
            (kernel.F_INV_TPF, 1.0 / max(ankle.max_plantarflexion_torque_nm, 1e-9)),
            (kernel.F_TDF_PER_TPF, ankle.max_dorsiflexion_torque_nm
             / max(ankle.max_plantarflexion_torque_nm, 1e-9)),
            (kernel.F_REG_GAIN, response.regulation_gain),
            (kernel.F_REG_KEEP, 1.0 - response.regulation_forgetting),
            (kernel.F_REG_TARGET, self.target_mtc_m),
            (kernel.F_ANK_SHARE, response.ankle_share),
            (kernel.F_ANK_SENS, 0.0),  # below: needs the packed parameters
            (kernel.F_SIG_MIN, response.ta_drive_floor - 1.0),
            (kernel.F_SIG_MAX, response.ta_drive_boost),
            (kernel.F_HK_MIN, -math.radians(response.hip_knee_slack_deg)),
            (kernel.F_HK_MAX, math.radians(response.hip_knee_boost_deg)),
            (kernel.F_HK_SENS, max(self.strategy_mtc_per_rad, 1e-3)),
            (kernel.F_MEM, response.perturbation_memory),
            (kernel.F_P_NORM, 1.0 / (self.k_p + self.k_v)),
            (kernel.F_IMP_GAIN, response.impedance_gain_per_rad),
            (kernel.F_IMP_MAX, response.max_impedance_scale),
            (kernel.F_MARGIN_GAIN, response.margin_fraction * self.ankle_mtc_per_rad),
            (kernel.F_MARGIN_MAX, response.max_margin_m),
            (kernel.F_BELT, self.participant.stance.belt_contact),
            (kernel.F_BELT_DX, self.ref.speed_m_s * self.h * math.cos(self.slope)),
        ):
            scalars[index] = float(value)
        levels = [
            self.k_v * self.impedance_scales,
            self.b_v * self.impedance_scales,
            self.cocontraction,
        ]
        foot = [
            (f.mass_kg * f.com_radius_m, f.com_angle_rad, f.inertia_about_ankle_kgm2)
            for f in self.foot
        ]
        parts = [
            np.array(scalars),
            np.concatenate(levels),
            np.array(foot, dtype=float).ravel(),
            np.concatenate([self.shoe_pts[leg].markers_xz.ravel() for leg in (LEFT, RIGHT)]),
            np.concatenate([np.ravel(self.shoe_pts[leg].mtp_xz) for leg in (LEFT, RIGHT)]),
            template,
            chan.ravel(),
            self.ankle_phi.ravel(),
            self.ankle_g0.ravel(),
            self.ankle_g1.ravel(),
            self.ankle_h.ravel(),
        ]
        offsets = np.cumsum([0] + [len(p) for p in parts])
        expected = [0, kernel.F_KV_LEV, kernel.F_FOOT, kernel.F_MARKER, kernel.F_MTP]
        expected += [kernel.F_TEMPLATE]
        expected += [kernel.F_CHAN, kernel.F_PHI, kernel.F_G0, kernel.F_G1, kernel.F_HM]
        assert offsets.tolist() == [*expected, kernel.F_SIZE], offsets
        self.fparams = np.ascontiguousarray(np.concatenate(parts), dtype=np.float64)
        ip = np.zeros(kernel.P_SIZE, dtype=np.int64)
        ip[kernel.P_NOISE_ON] = int(self.noise_on)
        ip[kernel.P_OCC_ON] = int(self.occ_on)
        ip[kernel.P_TOE_CELLS : kernel.P_TOE_CELLS + 2] = toe_counts
        ip[kernel.P_DELAY : kernel.P_DELAY + 4] = np.asarray(bank.delay_ticks, dtype=np.int64)
        delay = round(strategy.reflex_latency_s / self.h)
        ip[kernel.P_REFLEX_DELAY] = min(max(delay, 1), kernel.MAX_REFLEX_TICKS - 1)
        self.iparams = ip
        strides = np.zeros((NUM_STRIDES_TABLE, 14))
        strides[:, 0] = self.stride_times[:, 0]
        strides[:, 13] = self.stride_times[:, 1]
        strides[:, 1:7] = self.stride_z[LEFT].reshape(NUM_STRIDES_TABLE, 6)
        strides[:, 7:13] = self.stride_z[RIGHT].reshape(NUM_STRIDES_TABLE, 6)
        self.strides = strides
        self.ta_drive_mtc_m = self.ta_drive_sensitivity()
        self.fparams[kernel.F_ANK_SENS] = self.ta_drive_mtc_m
        self.kernel_args: tuple[np.ndarray, ...] = tuple(
            np.ascontiguousarray(a)
            for a in (
                self.fparams,
                self.iparams,
                self.table,
                self.strides,
                self.support,
                self.toe_cells,
                self.noise,
                self.occ_mask,
            )
        )
        """``fp, ip, table, strides, support, toe, noise, occ``: the arguments after
        ``(x, stim)`` of :func:`walker_kernel.step` (and of the other kernels)."""

    # ----------------------------------------------------------------------------- state
    def initial_state(self) -> np.ndarray:
        """State at t = 0: right heel strike, reference pose, fresh muscles, no stimulation."""
        x = np.zeros(STATE_SIZE)
        kernel.initial_state(x, *self.kernel_args)
        return x

    def outputs(self, x: np.ndarray) -> dict[str, np.ndarray]:
        """The output slices of a state vector, by port name."""
        out, i = {}, 0
        for name, n in OUTPUT_LAYOUT:
            out[name] = x[i : i + n]
            i += n
        return out

    # ----------------------------------------------------------------------------- tick
    def step(self, x: np.ndarray, stim: np.ndarray) -> None:
        """Advance the state vector ``x`` in place by one tick with stimulation ``stim`` (8).

        The tick is :func:`walker_kernel.step` (compiled); ``WalkerPlant`` calls it directly.
        Any float array works here (copied when not a contiguous float64 vector)."""
        s = np.ascontiguousarray(stim, dtype=np.float64)
        if x.dtype == np.float64 and x.flags.c_contiguous and x.flags.writeable:
            kernel.step(x, s, *self.kernel_args)
        else:
            y = np.array(x, dtype=np.float64)
            kernel.step(y, s, *self.kernel_args)
            x[:] = y

    # ------------------------------------------------------------ the kernels, one call at a time
    # Python entry points into single kernel functions, used by tests and references.
    def _lookup(
        self, leg: int, phase: float, stride: int, t_stride: float, full: bool = True
    ) -> list[list[float]]:
        """Reference (thigh, knee, ankle, tilt, pelvis z) of one leg at ``phase`` with its
        stride's perturbation: ``[deriv][row]`` (time derivatives 0-2, rows 0-4), floats.
        With ``full=False`` only the positions are computed (derivatives left at 0)."""
        out = np.zeros(15)
        kernel.lookup(
            out, 0, self.table, self.strides, leg, float(phase), int(stride), float(t_stride), full
        )
        return out.reshape(3, 5).tolist()

    def _swing_inputs(self, leg: int, e0: float, k: list) -> tuple[float, float]:
        """Gravity/inertia difference torque at deviation ``e0`` and the voluntary feed-forward
        torque [N m], from one time point's reference kinematics ``k[deriv][row]``."""
        kin = np.ascontiguousarray(k, dtype=np.float64).ravel()
        return kernel.swing_inputs(kin, 0, float(e0), self.fparams, leg)

    def _stance_clearance(
        self, leg: int, k: int, cg: float, sg: float, gamma: float, ankle_h: float
    ) -> float:
        """Anterior-sole clearance [m] of a stance foot with the toe hinge
        (:func:`walker_kernel.stance_clearance`)."""
        fp, ip = self.fparams, self.iparams
        args = (int(k), float(cg), float(sg), float(gamma), float(ankle_h))
        return kernel.stance_clearance(fp, ip, self.support, self.toe_cells, leg, *args)

    def _write_outputs(
        self, xs: list[float], kin: list, phases: tuple[float, float], e: list | tuple
    ) -> None:
        """Markers (noise-free), clearance and joint angles at the tick end, into the list
        ``xs`` (a state vector), from the reference kinematics ``kin[leg][deriv][row]``, leg
        phases and ankle deviations ``e`` [rad] (:func:`walker_kernel.write_outputs`)."""
        x = np.array(xs, dtype=np.float64)
        for leg in (LEFT, RIGHT):
            x[I_KIN + 15 * leg : I_KIN + 15 * leg + 15] = np.ravel(kin[leg])
            x[I_E + 2 * leg] = e[leg]
        kernel.write_outputs(
            x, self.fparams, self.iparams, self.support, self.toe_cells, *map(float, phases)
        )
        xs[:OUTPUT_SIZE] = x[:OUTPUT_SIZE].tolist()
