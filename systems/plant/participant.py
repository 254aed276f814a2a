"""A virtual participant: body size, shoe, per-muscle FES response, ankle control, gait variability.

Loaded from ``scenarios/participants/<name>.yaml`` with pydrake's ``yaml_load_typed`` (see
:func:`load_participant`). The dataclasses are *not* frozen because ``yaml_load_typed`` fills a
default instance field by field; treat them as read-only and call :meth:`Participant.validated`
(``load_participant`` and ``make_simulated_walker`` do) to run every range check.

Where each default comes from is in ``docs/plant.md`` (parameter table); the short version is in
each field's comment.

(No ``from __future__ import annotations`` here: ``yaml_load_typed`` reads the field types at
run time and needs them as real types, not strings.)
"""

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path

from systems.channels import CHANNELS
from systems.plant.leg_geometry import (
    SHANK_FRACTION,
    THIGH_FRACTION,
    BodyGeometry,
    ShoeLike,
    body_geometry,
)

PARTICIPANTS_DIR = Path(__file__).resolve().parents[2] / "scenarios" / "participants"
"""Where the default participant files live."""

IDENTIFICATION_STEP_US: float = 50.0
"""Pulse-width step of the paper's muscle identification [us] (``docs/method.md``,
"Per-participant calibration")."""


def _check(name: str, value: float, low: float, high: float, *, low_open: bool = False) -> None:
    ok = (value > low if low_open else value >= low) and value <= high and math.isfinite(value)
    if not ok:
        bracket = "(" if low_open else "["
        raise ValueError(f"{name}: got {value!r}, must be in {bracket}{low}, {high}]")


@dataclass
class MuscleParams:
    """FES response of one stimulated muscle (one channel) at the calibration current/frequency.

    Recruitment (fraction of the muscle's evoked torque) against pulse width ``pw`` [us]:
    ``r = min(1, (1 - exp(-(pw - pw0)/tau)) / (1 - exp(-(u_max - pw0)/tau)))`` for ``pw > pw0``,
    else 0: Ding et al. 2007's exponential pulse-width scaling (shape constant ``tau`` = pdt,
    194 us in Ding 2007), normalised to saturate at ``u_max_us``. ``pw0`` (the model threshold)
    sits just below ``u_thr_us`` so that the torque at ``u_thr_us`` is ``threshold_torque_nm``:
    ``u_thr_us`` is what a 50-us-step identification finds, the first step with torque.
    """

    u_thr_us: float = 150.0
    """Identified threshold [us]: first 50-us step with measurable torque (25 Hz, 25 mA)."""
    u_max_us: float = 400.0
    """Identified maximum [us]: the step where the evoked torque saturates."""
    max_torque_nm: float = 15.0
    """Evoked ankle torque at saturation, fresh muscle [N*m] (issue: TA 10-25, GS 10-40)."""
    threshold_torque_nm: float = 1.0
    """Evoked torque at ``u_thr_us`` [N*m] (GS: 10-15 N at the forefoot, paper calibration)."""
    recruitment_tau_us: float = 194.1
    """Shape constant of the exponential recruitment [us] (Ding 2007 pdt = 194.1 us)."""
    delay_s: float = 0.020
    """Electromechanical delay [s] (evoked EMD 17.2 ms, Zhou et al. 1995 via S13; issue 15-25)."""
    activation_time_constant_s: float = 0.060
    """Time constant of each pole of the critically damped activation lag [s] (issue 40-80 ms;
    Ding 2003 tau1 51 ms, tau2 60 ms)."""
    fatigue_min: float = 0.1
    """Riener fitness floor mu_min (0..1): chosen with T_fat/T_rec so that a sustained 20 %
    isometric contraction fails in about 3 min (TA endurance under FES, S12)."""
    fatigue_time_s: float = 25.0
    """Riener fatigue time constant T_fat [s] (cocofest default 30 s, S7; tuned to S12)."""
    recovery_time_s: float = 120.0
    """Riener recovery time constant T_rec [s] (design range 30-300 s; tuned to S12)."""
    calibration_current_ma: float = 25.0
    """Current at which u_thr/u_max were identified [mA] (paper: 25 mA)."""

    def __post_init__(self) -> None:
        self.validate()

    def validate(self, prefix: str = "") -> None:
        """Raise ``ValueError`` naming the first out-of-range parameter."""
        p = prefix
        _check(p + "u_thr_us", self.u_thr_us, 0.0, 1000.0, low_open=True)
        if not self.u_max_us > self.u_thr_us:
            raise ValueError(
                f"{p}u_max_us: got {self.u_max_us!r}, must be > u_thr_us ({self.u_thr_us!r})"
            )
        _check(p + "u_max_us", self.u_max_us, 0.0, 1000.0)
        _check(p + "max_torque_nm", self.max_torque_nm, 0.0, 100.0, low_open=True)
        _check(
            p + "threshold_torque_nm",
            self.threshold_torque_nm,
            0.0,
            0.5 * self.max_torque_nm,
            low_open=True,
        )
        _check(p + "recruitment_tau_us", self.recruitment_tau_us, 10.0, 2000.0)
        _check(p + "delay_s", self.delay_s, 0.0, 0.1)
        _check(p + "activation_time_constant_s", self.activation_time_constant_s, 0.005, 0.5)
        _check(p + "fatigue_min", self.fatigue_min, 0.0, 1.0)
        _check(p + "fatigue_time_s", self.fatigue_time_s, 0.0, 1e5, low_open=True)
        _check(p + "recovery_time_s", self.recovery_time_s, 0.0, 1e5, low_open=True)
        _check(p + "calibration_current_ma", self.calibration_current_ma, 0.0, 200.0, low_open=True)
        offset = self.threshold_offset_us
        if offset >= IDENTIFICATION_STEP_US:
            raise ValueError(
                f"{p}threshold_torque_nm: got {self.threshold_torque_nm!r}, the model threshold "
                f"would sit {offset:.1f} us below u_thr_us, must be < {IDENTIFICATION_STEP_US} "
                "(else the step below u_thr_us would already show torque)"
            )

    @property
    def threshold_offset_us(self) -> float:
        """``u_thr_us - pw0``: how far below the identified threshold recruitment starts [us]."""
        # r(u_thr) = f: (1 - e^{-d/tau}) = f (1 - e^{-(d + span)/tau}), solved by bisection.
        f = self.threshold_torque_nm / self.max_torque_nm
        tau, span = self.recruitment_tau_us, self.u_max_us - self.u_thr_us
        lo, hi = 0.0, 1000.0
        for _ in range(80):
            mid = 0.5 * (lo + hi)
            r = (1.0 - math.exp(-mid / tau)) / (1.0 - math.exp(-(mid + span) / tau))
            lo, hi = (mid, hi) if r < f else (lo, mid)
        return 0.5 * (lo + hi)

    @property
    def model_threshold_us(self) -> float:
        """``pw0``: pulse width below which nothing is recruited [us] at the calibration current."""
        return self.u_thr_us - self.threshold_offset_us


@dataclass
class AnkleControlParams:
    """Passive ankle and the participant's voluntary tracking of the reference ankle angle.

    Voluntary torque ``tau_v = tau_ff + kp (theta_ref - theta) + kd (dtheta_ref - dtheta)``,
    clipped to ``[-max_plantarflexion, dorsiflexor_strength * max_dorsiflexion]``; ``tau_ff`` is the
    torque that makes the modelled foot follow the reference exactly (an ideal internal model).
    """

    passive_stiffness_nm_per_rad: float = 10.0
    """Linear passive stiffness about neutral [N*m/rad] (design 5-15, fes-models §6, S23/S24)."""
    passive_damping_nms_per_rad: float = 0.8
    """Passive damping [N*m*s/rad] (0.8 in the FootDropModel, S36; range 0.3-1.5)."""
    voluntary_stiffness_nm_per_rad: float = 25.0
    """Feedback stiffness of the voluntary controller [N*m/rad] (design; sets how much of a GS
    disturbance a healthy participant rejects within one swing)."""
    voluntary_damping_nms_per_rad: float = 0.6
    """Feedback damping of the voluntary controller [N*m*s/rad] (design; about 0.7 of critical
    with the foot inertia)."""
    max_dorsiflexion_torque_nm: float = 35.0
    """Healthy maximal voluntary dorsiflexion torque [N*m] (adult MVC order, S20a-c)."""
    max_plantarflexion_torque_nm: float = 100.0
    """Maximal voluntary plantarflexion torque [N*m] (adult MVC order, S20a-c)."""
    dorsiflexor_strength: float = 1.0
    """Fraction of ``max_dorsiflexion_torque_nm`` available: 1 healthy (induced foot drop is a
    healthy participant), < 1 for pathological foot drop."""

    def __post_init__(self) -> None:
        self.validate()

    def validate(self, prefix: str = "") -> None:
        p = prefix
        _check(p + "passive_stiffness_nm_per_rad", self.passive_stiffness_nm_per_rad, 0.0, 500.0)
        _check(p + "passive_damping_nms_per_rad", self.passive_damping_nms_per_rad, 0.0, 20.0)
        _check(
            p + "voluntary_stiffness_nm_per_rad", self.voluntary_stiffness_nm_per_rad, 0.0, 1000.0
        )
        _check(p + "voluntary_damping_nms_per_rad", self.voluntary_damping_nms_per_rad, 0.0, 50.0)
        _check(p + "max_dorsiflexion_torque_nm", self.max_dorsiflexion_torque_nm, 0.0, 200.0)
        _check(p + "max_plantarflexion_torque_nm", self.max_plantarflexion_torque_nm, 0.0, 500.0)
        _check(p + "dorsiflexor_strength", self.dorsiflexor_strength, 0.0, 1.0)
        if self.passive_stiffness_nm_per_rad + self.voluntary_stiffness_nm_per_rad <= 0.0:
            raise ValueError(
                "passive_stiffness_nm_per_rad + voluntary_stiffness_nm_per_rad: got "
                "0, must be > 0 (the swing ankle needs a restoring torque)"
            )
        if self.passive_damping_nms_per_rad + self.voluntary_damping_nms_per_rad <= 0.0:
            raise ValueError(
                "passive_damping_nms_per_rad + voluntary_damping_nms_per_rad: got 0, must be > 0"
            )


@dataclass
class SegmentParams:
    """Leg segment lengths as fractions of body height (``docs/plant.md``, "Participants"): the
    thigh from the hip joint centre to the knee joint centre, the shank from the knee to the
    ankle joint centre. The defaults are the Drillis & Contini 1966 fractions (via Winter 2009,
    Fig. 4.1, recalled); people's vary by a few per cent (``fesdiagram cohort`` samples them)."""

    thigh_fraction: float = THIGH_FRACTION
    """Thigh length over body height (Drillis & Contini: 0.245)."""
    shank_fraction: float = SHANK_FRACTION
    """Shank length over body height (Drillis & Contini: 0.246)."""

    def __post_init__(self) -> None:
        self.validate()

    def validate(self, prefix: str = "") -> None:
        _check(prefix + "thigh_fraction", self.thigh_fraction, 0.2, 0.3)
        _check(prefix + "shank_fraction", self.shank_fraction, 0.2, 0.3)


@dataclass
class GaitVariabilityParams:
    """Stride-to-stride variability, drawn per stride from the participant's seed."""

    stride_time_cv: float = 0.02
    """Coefficient of variation of stride time (healthy adults 1-3 %, Hausdorff 2005; fes-models
    §6 suggests 2.5 %)."""
    hip_sd_deg: float = 0.6
    """SD of the per-stride hip-angle perturbation [deg] (tuned so MTC SD is about 4 mm, S27:
    1.2 deg before issue 23; with the stance held to the belt the step's own timing moves the
    pelvis height too, and 1.2 deg gave a per-leg MTC SD of 5.0 mm at 1.2 m/s)."""
    knee_sd_deg: float = 1.5
    """SD of the per-stride knee-angle perturbation [deg]."""
    ankle_sd_deg: float = 0.6
    """SD of the per-stride reference ankle-angle perturbation [deg] (0.8 deg before issue 23;
    with ``hip_sd_deg`` retuned to MTC SD about 4 mm at 1.2 m/s with the stance on the belt)."""

    def __post_init__(self) -> None:
        self.validate()

    def validate(self, prefix: str = "") -> None:
        _check(prefix + "stride_time_cv", self.stride_time_cv, 0.0, 0.2)
        _check(prefix + "hip_sd_deg", self.hip_sd_deg, 0.0, 10.0)
        _check(prefix + "knee_sd_deg", self.knee_sd_deg, 0.0, 10.0)
        _check(prefix + "ankle_sd_deg", self.ankle_sd_deg, 0.0, 10.0)


@dataclass
class SwingParams:
    """The participant's swing: the toe path of their healthy swing and their voluntary
    clearance strategy (``docs/plant.md``, "Swing" and "Clearance strategy").

    The strategy adds one *flexion command* ``u`` [deg] to the swing hip (``u``) and knee
    (``knee_per_hip * u``), made of a stride-to-stride feed-forward part and a reflex-like part
    within the swing, capped at ``max_flexion_deg``. Every amount 0 switches its part off; all
    zero is a walker that never adapts (an ablation).
    """

    target_mx1_m: float = 0.030
    """Early-swing maximum toe clearance (MX1) of the healthy swing on level ground [m]
    (20-45 mm at 10-35 % of swing; issue 11's band from Winter 1992 / Schulz 2011)."""
    max_mx2_m: float = 0.062
    """Ceiling of the late-swing maximum toe clearance (MX2) of the fitted swing [m] (MX2
    33-68 mm, issue 11's band; the data's own late swing sets it below the ceiling)."""
    slope_adaptation: float = 1.0
    """Fraction of the swing change a belt slope calls for that the participant makes:
    1 = the swing is re-fitted on the slope to the slope's target MTC (Khandoker et al. 2010:
    MTC relative to the belt -25 % at +3 deg, +33 % at -3 deg), 0 = the level-ground swing is
    replayed on the slope (geometry alone changes the clearance)."""
    knee_per_hip: float = 1.5
    """Knee flexion added per degree of hip flexion by the strategy [deg/deg] (people with a
    plantarflexed swing ankle raise both; knee more than hip in steppage gait, Perry 1992,
    recalled)."""
    reflex_gain_deg_per_deg: float = 0.6
    """Hip flexion command per degree of swing ankle plantarflexion away from the participant's
    own reference [deg/deg] (design: with ``knee_per_hip`` 1.5 it recovers about 40 % of the
    MTC lost, by the sensitivities of Moosabhoy & Gard 2006: ankle 3.0, hip 1.7, knee 0.44
    mm/deg)."""
    reflex_latency_s: float = 0.12
    """Delay from the ankle deviation to the flexion response [s] (100-150 ms: long-latency
    responses to swing perturbations, e.g. stumble reactions 60-140 ms, Eng et al. 1994,
    recalled)."""
    reflex_time_constant_s: float = 0.05
    """First-order lag of the flexion response after its latency [s] (design)."""
    scuff_flexion_deg: float = 4.0
    """Extra hip flexion command after a toe contact in swing [deg] (an elevating response,
    design size of a few degrees)."""
    adaptation_rate: float = 0.35
    """Fraction of the last swing's MTC shortfall (below ``target - adaptation_deadband_m``)
    made up by the next swing's feed-forward flexion (time constant about 3 strides; design,
    'a few strides' in split-belt and perturbation adaptation)."""
    adaptation_decay: float = 0.15
    """Fraction of the feed-forward flexion given up per stride when clearance is back (design:
    de-adaptation over about 7 strides)."""
    adaptation_deadband_m: float = 0.004
    """Shortfall below the target MTC that is not corrected [m] (about one stride-to-stride SD
    of MTC, Winter 1992: normal variability is not 'corrected')."""
    max_flexion_deg: float = 8.0
    """Largest hip flexion command of the strategy [deg] (typical compensations are a few
    degrees)."""

    def __post_init__(self) -> None:
        self.validate()

    def validate(self, prefix: str = "") -> None:
        p = prefix
        _check(p + "target_mx1_m", self.target_mx1_m, 0.015, 0.05)
        _check(p + "max_mx2_m", self.max_mx2_m, 0.03, 0.1)
        _check(p + "slope_adaptation", self.slope_adaptation, 0.0, 1.5)
        _check(p + "knee_per_hip", self.knee_per_hip, 0.0, 5.0)
        _check(p + "reflex_gain_deg_per_deg", self.reflex_gain_deg_per_deg, 0.0, 5.0)
        _check(p + "reflex_latency_s", self.reflex_latency_s, 0.0, 0.2)
        _check(p + "reflex_time_constant_s", self.reflex_time_constant_s, 0.01, 0.5)
        _check(p + "scuff_flexion_deg", self.scuff_flexion_deg, 0.0, 20.0)
        _check(p + "adaptation_rate", self.adaptation_rate, 0.0, 1.0)
        _check(p + "adaptation_decay", self.adaptation_decay, 0.0, 1.0)
        _check(p + "adaptation_deadband_m", self.adaptation_deadband_m, 0.0, 0.02)
        _check(p + "max_flexion_deg", self.max_flexion_deg, 0.0, 20.0)


@dataclass
class StanceParams:
    """The stance foot on the treadmill belt (``docs/plant.md``, "Stance on the belt")."""

    belt_contact: float = 1.0
    """Fraction of the stance thigh correction that holds the stance foot's contact point fixed
    to the belt from heel strike to the opposite heel strike, with the stride time matched to
    the belt's travel (1: the contact moves with the belt; 0: the reference's stance is
    replayed, its foot moving relative to the belt by -0.15 to +0.40 m/s, and the cadence law's
    stride time: the walker before issue 23)."""

    def __post_init__(self) -> None:
        self.validate()

    def validate(self, prefix: str = "") -> None:
        _check(prefix + "belt_contact", self.belt_contact, 0.0, 1.0)


@dataclass
class ResponseParams:
    """How the participant answers assistance and perturbation (``docs/plant.md``, "Response to
    assistance"): every amount 0 is the walker before issue 23 (an ablation).

    * **Regulation of clearance in both directions** (Emken et al. 2007): per stride the
      participant's own contribution to clearance ``x`` [m of MTC] is updated by
      ``x <- (1 - regulation_forgetting) x + regulation_gain (MTC_pref + margin - MTC)``;
      ``x < 0`` is slacking (less voluntary TA drive, less hip and knee flexion), ``x > 0``
      extra effort. It moves only once the participant has felt stimulation.
    * **Anticipation**: memories of the evoked ankle torque the last swings brought and of how
      far it was from the expected (``perturbation_memory``); the unexpected part raises the
      ankle's impedance (co-contraction) and the preferred MTC a little (a safety margin).
    * **FES on top of voluntary muscle**: stimulation recruits the voluntarily active motor
      units again, so its torque is ``T_FES mu a_s (1 - overlap a_v)``.
    """

    overlap: float = 1.0
    """Fraction of the voluntarily active share of a muscle that stimulation recruits again
    (1: stimulated and voluntary units are independent samples of the pool, so the evoked
    increment falls linearly with voluntary activation, Langzam et al. 2007; Kooistra et al.
    2007; 0: evoked and voluntary torques add)."""
    regulation_gain: float = 0.04
    """Emken 2007's ``g``: fraction of a stride's MTC error (preferred minus measured) the
    participant's own contribution takes up on the next stride (with ``regulation_forgetting``
    a time constant of 1 / (g + forgetting) = 10-100 strides, Noel et al. 2009)."""
    regulation_forgetting: float = 0.015
    """``1 - f`` of Emken 2007: fraction of the own-contribution change given up per stride
    (the effort term: without error the contribution relaxes back to the participant's own
    swing)."""
    ankle_share: float = 0.3
    """Share of a change of the own contribution taken by the voluntary ankle (TA drive) first;
    the rest goes to hip and knee flexion, and either takes over what the other cannot
    (Kao & Ferris 2009: the swing TA burst stayed under a dorsiflexion assist, so a small
    share)."""
    ta_drive_floor: float = 0.75
    """Lowest voluntary TA drive kept under assistance, as a fraction of the participant's own
    (Kao & Ferris 2009: heel-strike TA burst -28 % with a TA exoskeleton; Geboers et al. 2002:
    TA EMG -20 % with an AFO)."""
    ta_drive_boost: float = 0.5
    """Largest extra voluntary TA drive of anticipation, as a fraction of the own (design)."""
    hip_knee_slack_deg: float = 4.0
    """Largest hip flexion given up below the participant's own swing [deg] (knee
    ``swing.knee_per_hip`` times it; design: compensations of a few degrees)."""
    hip_knee_boost_deg: float = 4.0
    """Largest extra hip flexion of the regulation [deg] (design; the whole strategy stays
    under ``swing.max_flexion_deg``)."""
    perturbation_memory: float = 0.5
    """Weight of the last swing's experienced evoked ankle torque in the participant's estimate
    of the perturbation (0.5: mostly the last one or two strides; Scheidt, Dingwell &
    Mussa-Ivaldi 2001; Takahashi, Scheidt & Reinkensmeyer 2001)."""
    impedance_gain_per_rad: float = 10.0
    """Rise of the swing ankle's voluntary stiffness and damping per radian of expected
    surprise (the memory of the felt torque's distance from the expected, over the passive
    plus voluntary stiffness): a co-contraction that scales with what was experienced and
    could not be predicted (design; Takahashi 2001: impedance rises under unpredictable
    perturbations)."""
    max_impedance_scale: float = 2.0
    """Largest factor on the voluntary ankle stiffness and damping (design)."""
    margin_fraction: float = 0.25
    """Fraction of the MTC loss the expected surprise would cause (its deviation times the
    MTC's sensitivity to the ankle) added to the preferred MTC as a safety margin (design;
    'slightly larger clearance' under unpredictable perturbations: Bucklin et al. 2022,
    Lawrence et al. 2015)."""
    max_margin_m: float = 0.003
    """Largest safety margin [m] (design)."""

    def __post_init__(self) -> None:
        self.validate()

    @classmethod
    def none(cls) -> "ResponseParams":
        """Every amount 0: evoked and voluntary torques add, the own contribution, the
        memories and the impedance never move (the walker before issue 23)."""
        return cls(
            overlap=0.0, regulation_gain=0.0, regulation_forgetting=0.0, ta_drive_floor=1.0,
            ta_drive_boost=0.0, hip_knee_slack_deg=0.0, hip_knee_boost_deg=0.0,
            perturbation_memory=0.0, impedance_gain_per_rad=0.0, max_impedance_scale=1.0,
            margin_fraction=0.0, max_margin_m=0.0,
        )

    def validate(self, prefix: str = "") -> None:
        p = prefix
        _check(p + "overlap", self.overlap, 0.0, 1.0)
        _check(p + "regulation_gain", self.regulation_gain, 0.0, 0.5)
        _check(p + "regulation_forgetting", self.regulation_forgetting, 0.0, 0.5)
        _check(p + "ankle_share", self.ankle_share, 0.0, 1.0)
        _check(p + "ta_drive_floor", self.ta_drive_floor, 0.0, 1.0)
        _check(p + "ta_drive_boost", self.ta_drive_boost, 0.0, 2.0)
        _check(p + "hip_knee_slack_deg", self.hip_knee_slack_deg, 0.0, 10.0)
        _check(p + "hip_knee_boost_deg", self.hip_knee_boost_deg, 0.0, 10.0)
        _check(p + "perturbation_memory", self.perturbation_memory, 0.0, 1.0)
        _check(p + "impedance_gain_per_rad", self.impedance_gain_per_rad, 0.0, 100.0)
        _check(p + "max_impedance_scale", self.max_impedance_scale, 1.0, 3.0)
        _check(p + "margin_fraction", self.margin_fraction, 0.0, 1.0)
        _check(p + "max_margin_m", self.max_margin_m, 0.0, 0.01)


@dataclass
class Participant:
    """One virtual participant of the simulated protocol."""

    name: str = "P00"
    sex: str = "male"
    """``"male"`` or ``"female"``."""
    age_years: float = 29.0
    height_m: float = 1.78
    mass_kg: float = 75.0
    segments: SegmentParams = field(default_factory=SegmentParams)
    """Thigh and shank length as fractions of ``height_m``."""
    shoe_mesh: str = ""
    """Shoe scan (mesh file) for ``ShoeModel.load``; empty = the packaged default shoe."""
    shoe_markers: str = ""
    """Marker sidecar YAML for ``ShoeModel.load``; empty = the packaged default shoe."""
    target_mtc_m: float = 0.013
    """Minimum toe clearance the participant's swing produces with FES off on level ground [m]
    (young adults 12.9 mm, Winter 1992; 11.1 +- 5.7 mm, Schulz 2011; fes-models §4): healthy
    swing regulates clearance tightly (MTC SD ~4 mm), so the walker fits its swing to it
    (``systems/plant/swing_calibration.py``); allowed 0.005-0.03 m."""
    shoe_mass_kg: float = 0.35
    """Mass of one shoe [kg] (typical trainer 0.3-0.5 kg, fes-models §1.6; not sourced)."""
    ta_left: MuscleParams = field(default_factory=MuscleParams)
    ta_right: MuscleParams = field(default_factory=MuscleParams)
    gs_left: MuscleParams = field(default_factory=MuscleParams)
    gs_right: MuscleParams = field(default_factory=MuscleParams)
    ankle: AnkleControlParams = field(default_factory=AnkleControlParams)
    variability: GaitVariabilityParams = field(default_factory=GaitVariabilityParams)
    swing: SwingParams = field(default_factory=SwingParams)
    stance: StanceParams = field(default_factory=StanceParams)
    response: ResponseParams = field(default_factory=ResponseParams)
    seed: int = 0
    """Seed of this participant's stride-to-stride variability (combined with the run's seed)."""

    def muscle(self, channel: str) -> MuscleParams:
        """The :class:`MuscleParams` of a channel (``"ta_left"``, ``"gs_right"``, ...)."""
        if channel not in CHANNELS:
            raise ValueError(f"channel: got {channel!r}, allowed channels are {CHANNELS}")
        return getattr(self, channel)

    def body_geometry(self, shoe: ShoeLike) -> BodyGeometry:
        """This participant's segment lengths and pelvis landmarks on ``shoe`` (the right one:
        its ankle height is the leg's last segment)."""
        return body_geometry(
            self.height_m, shoe, self.segments.thigh_fraction, self.segments.shank_fraction
        )

    def validate(self) -> None:
        """Raise ``ValueError`` naming the first out-of-range parameter (with its path)."""
        if self.sex not in ("male", "female"):
            raise ValueError(f"sex: got {self.sex!r}, allowed values are ('male', 'female')")
        _check("age_years", self.age_years, 0.0, 120.0)
        _check("height_m", self.height_m, 1.2, 2.2)
        _check("mass_kg", self.mass_kg, 30.0, 200.0)
        self.segments.validate(prefix="segments.")
        _check("shoe_mass_kg", self.shoe_mass_kg, 0.0, 2.0)
        _check("target_mtc_m", self.target_mtc_m, 0.005, 0.03)
        if bool(self.shoe_mesh) != bool(self.shoe_markers):
            raise ValueError(
                f"shoe_mesh/shoe_markers: got {self.shoe_mesh!r}/{self.shoe_markers!r}, give both "
                "or neither"
            )
        for channel in CHANNELS:
            self.muscle(channel).validate(prefix=f"{channel}.")
        self.ankle.validate(prefix="ankle.")
        self.variability.validate(prefix="variability.")
        self.swing.validate(prefix="swing.")
        self.stance.validate(prefix="stance.")
        self.response.validate(prefix="response.")
        for muscle, limit, field_name in (
            ("ta", self.ankle.max_dorsiflexion_torque_nm, "max_dorsiflexion_torque_nm"),
            ("gs", self.ankle.max_plantarflexion_torque_nm, "max_plantarflexion_torque_nm"),
        ):
            for side in ("left", "right"):
                evoked = self.muscle(f"{muscle}_{side}").max_torque_nm
                if not evoked <= limit:
                    raise ValueError(
                        f"{muscle}_{side}.max_torque_nm: got {evoked!r}, must be <= "
                        f"ankle.{field_name} ({limit!r}): stimulation recruits part of the "
                        "muscle group, never more than all of it"
                    )
        if not self.swing.target_mx1_m >= self.target_mtc_m + 0.005:
            raise ValueError(
                f"swing.target_mx1_m: got {self.swing.target_mx1_m!r}, must be at least "
                f"target_mtc_m + 0.005 = {self.target_mtc_m + 0.005!r} m (MX1 lies above MTC)"
            )
        if not 0 <= self.seed < 2**63:
            raise ValueError(f"seed: got {self.seed!r}, must be in [0, 2**63)")

    def validated(self) -> "Participant":
        """``self`` after :meth:`validate` (convenient in expressions)."""
        self.validate()
        return self

    def replace(self, **changes: object) -> "Participant":
        """A validated copy with some fields changed (``dataclasses.replace``)."""
        return dataclasses.replace(self, **changes).validated()


def participant_path(name_or_file: str | Path) -> Path:
    """Resolve ``"P01"`` to ``scenarios/participants/P01.yaml``; a path is returned as is."""
    path = Path(name_or_file)
    if path.suffix in (".yaml", ".yml") or path.exists():
        return path
    return PARTICIPANTS_DIR / f"{name_or_file}.yaml"


def load_participant(name_or_file: str | Path) -> Participant:
    """Load and validate a participant file (``yaml_load_typed(schema=Participant, ...)``).

    Raises ``FileNotFoundError`` naming the path when it does not exist and ``ValueError`` for an
    out-of-range value.
    """
    from pydrake.common.yaml import yaml_load_typed

    path = participant_path(name_or_file)
    if not path.is_file():
        available = sorted(p.stem for p in PARTICIPANTS_DIR.glob("*.yaml"))
        raise FileNotFoundError(f"participant file {str(path)!r} not found; defaults: {available}")
    participant = yaml_load_typed(schema=Participant, filename=str(path))
    return participant.validated()


def default_participant_names() -> list[str]:
    """Names of the participant files in ``scenarios/participants/``."""
    return sorted(p.stem for p in PARTICIPANTS_DIR.glob("*.yaml"))
