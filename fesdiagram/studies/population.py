"""The population a virtual cohort is drawn from: each sampled quantity's distribution, its
source and the range it is kept in (``docs/plant.md``, "A virtual cohort").

:func:`draw_values` draws one person as a flat mapping of participant fields (dotted paths,
``segments.thigh_fraction``, ``ta_left.u_thr_us``) plus ``bmi``, rounded to the precision the file
keeps; :func:`to_participant` makes the :class:`Participant` of it. Every field not drawn keeps
the schema's default (``systems/plant/participant.py``), as in the six default participants.

How people are drawn:

* sex first; height and body-mass index from the sex's distributions, independently, so mass
  (BMI x height^2) correlates with height as in surveys (r about 0.5);
* leg proportions: the thigh + shank fraction of height and the shank's share of it;
* the swing's targets: MTC log-normal (positively skewed), MX1 above it by a normal amount;
* strength: voluntary dorsiflexion and plantarflexion torque scaled with mass^(2/3) and sex and
  a person's own factor; each channel's evoked maximum a fraction of it (a person's factor
  shared by TA and GS, an electrode's own part, a side's part);
* each channel's threshold pulse width from a log-normal with a person's factor shared by the
  four channels, put on the identification's 50 us ladder as the first step at or above it;
  its recruitment shape constant; ``u_max`` above ``u_thr`` by a multiple of that constant,
  put on the ladder as the last step at or below it, at most the stimulator's 500 us;
* stride variability and the adaptation amounts (issue 11's swing strategy, issue 23's
  response to assistance) uniform within the ranges their sources give.

Each value is drawn from its distribution truncated to its range (given the person's shared
part, by inverting the CDF: exact, and the same number of draws from the stream for everyone),
so the cohort's distributions are the documented ones, truncated; whole people are redrawn only
when they fail the validation of ``fesdiagram/studies/cohort.py``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.special import ndtr, ndtri

from systems.channels import CHANNELS
from systems.plant.leg_geometry import SHANK_FRACTION, THIGH_FRACTION
from systems.plant.participant import (
    IDENTIFICATION_STEP_US,
    GaitVariabilityParams,
    Participant,
)

GENERATOR_VERSION = 1
"""Version of the cohort generator: raised whenever a distribution, its order of draws or its
rounding changes, so a cohort file says which population it came from."""


@dataclass(frozen=True)
class Normal:
    """Normal, truncated to ``[low, high]``."""

    mean: float
    sd: float
    low: float
    high: float

    def value(self, z: float) -> float:
        return self.mean + self.sd * z

    def z_of(self, x: float) -> float:
        return (x - self.mean) / self.sd

    def describe(self) -> str:
        return f"normal {self.mean:g} ± {self.sd:g}, in [{self.low:g}, {self.high:g}]"


@dataclass(frozen=True)
class LogNormal:
    """Log-normal with this median and SD of the log, truncated to ``[low, high]``."""

    median: float
    sigma: float
    low: float
    high: float

    def value(self, z: float) -> float:
        return self.median * math.exp(self.sigma * z)

    def z_of(self, x: float) -> float:
        return math.log(x / self.median) / self.sigma if x > 0 else -math.inf

    def describe(self) -> str:
        return f"log-normal, median {self.median:g}, log-SD {self.sigma:g}, in " \
               f"[{self.low:g}, {self.high:g}]"


@dataclass(frozen=True)
class Uniform:
    """Uniform on ``[low, high]``."""

    low: float
    high: float

    def describe(self) -> str:
        return f"uniform on [{self.low:g}, {self.high:g}]"


@dataclass(frozen=True)
class Population:
    """Every distribution of the cohort generator (defaults: ``docs/plant.md``, "A virtual
    cohort", where each has its source). Units: the participant fields' (m, kg, N*m, us, m of
    clearance); ``female_fraction`` and the correlations are fractions."""

    female_fraction: float = 0.5
    age_years: Normal = Normal(29.0, 6.0, 18.0, 45.0)
    height_male_m: Normal = Normal(1.756, 0.069, 1.55, 1.96)
    height_female_m: Normal = Normal(1.629, 0.064, 1.44, 1.82)
    bmi_male: LogNormal = LogNormal(24.5, 0.15, 18.5, 30.0)
    bmi_female: LogNormal = LogNormal(22.5, 0.15, 18.5, 30.0)
    leg_fraction: Normal = Normal(THIGH_FRACTION + SHANK_FRACTION, 0.013, 0.452, 0.530)
    """Thigh + shank over height."""
    shank_share: Normal = Normal(SHANK_FRACTION / (THIGH_FRACTION + SHANK_FRACTION), 0.0088,
                                 0.475, 0.527)
    """Shank over thigh + shank."""
    target_mtc_m: LogNormal = LogNormal(0.01136, 0.332, 0.006, 0.025)
    mx1_above_mtc_m: Normal = Normal(0.0205, 0.004, 0.005, 0.040)
    target_mx1_m: Uniform = Uniform(0.020, 0.045)
    """Only the range MX1 is kept in (MX1 itself is MTC + ``mx1_above_mtc_m``)."""
    max_dorsiflexion_male_nm: float = 35.0
    """Median voluntary dorsiflexion torque of a man of the men's median mass [N*m]."""
    max_plantarflexion_male_nm: float = 100.0
    """Median voluntary plantarflexion torque of a man of the men's median mass [N*m]."""
    female_strength_ratio: float = 0.65
    """Women's over men's median ankle strength (raw, not size-normalised)."""
    strength_mass_exponent: float = 2.0 / 3.0
    strength_sigma: float = 0.2
    """Log-SD of a person's voluntary dorsiflexion and plantarflexion torque."""
    strength_correlation: float = 0.7
    """Share of the two voluntary torques' log-variance common to a person."""
    max_dorsiflexion_range_nm: Uniform = Uniform(15.0, 70.0)
    max_plantarflexion_range_nm: Uniform = Uniform(40.0, 200.0)
    ta_evoked_fraction: LogNormal = LogNormal(0.5, 0.2, 0.25, 0.9)
    gs_evoked_fraction: LogNormal = LogNormal(0.28, 0.2, 0.12, 0.6)
    evoked_person_correlation: float = 0.5
    """Share of the evoked fractions' log-variance common to a person's TA and GS."""
    evoked_side_sigma: float = 0.05
    """Log-SD of one leg's evoked maximum about the person's (left-right asymmetry)."""
    ta_max_torque_nm: Uniform = Uniform(8.0, 25.0)
    gs_max_torque_nm: Uniform = Uniform(8.0, 40.0)
    threshold_us: LogNormal = LogNormal(125.0, 0.25, 60.0, 300.0)
    """Pulse width at which a channel's torque becomes measurable [us] (continuous; the file
    holds the ladder step at or above it)."""
    threshold_person_correlation: float = 0.5
    span_per_tau: Normal = Normal(1.35, 0.12, 1.0, 1.55)
    """``u_max - u_thr`` over the channel's ``recruitment_tau_us`` before it is put on the
    ladder (the last step at or below it): the identified range scales with the recruitment
    curve's shape; above about 1.6 the last step adds less than 5 % and the identification
    finds ``u_max`` a step lower."""
    max_u_max_us: float = 500.0
    """Highest ``u_max``: the RehaMove3's channel-list maximum, the supervisor's default."""
    recruitment_tau_us: LogNormal = LogNormal(194.1, 0.1, 150.0, 250.0)
    ta_threshold_torque_nm: float = 1.0
    gs_threshold_torque_nm: Uniform = Uniform(1.4, 2.1)
    stride_time_cv: LogNormal = LogNormal(0.02, 0.25, 0.01, 0.035)
    joint_sd_scale: LogNormal = LogNormal(1.0, 0.25, 0.6, 1.6)
    """Factor on the default per-stride hip, knee and ankle perturbation SDs."""
    uniform_fields: dict[str, Uniform] = field(default_factory=lambda: {
        "swing.reflex_gain_deg_per_deg": Uniform(0.5, 0.8),
        "swing.knee_per_hip": Uniform(1.3, 1.7),
        "swing.adaptation_rate": Uniform(0.3, 0.45),
        "response.regulation_gain": Uniform(0.03, 0.05),
        "response.regulation_forgetting": Uniform(0.01, 0.02),
        "response.ankle_share": Uniform(0.2, 0.4),
        "response.ta_drive_floor": Uniform(0.72, 0.8),
        "response.hip_knee_slack_deg": Uniform(3.0, 5.0),
        "response.perturbation_memory": Uniform(0.45, 0.6),
    })
    """The adaptation amounts: uniform within their sources' ranges."""

    def median_mass_kg(self, sex: str) -> float:
        """Median body mass of a sex: its median BMI at its mean height squared [kg]."""
        if sex == "female":
            return self.bmi_female.median * self.height_female_m.mean ** 2
        return self.bmi_male.median * self.height_male_m.mean ** 2

    @property
    def female_strength_factor(self) -> float:
        """Women's strength factor at equal mass: the raw ratio over what the mass difference
        alone gives (0.76 with the defaults: 0.65 / (59.7 kg / 75.5 kg)^(2/3))."""
        mass_ratio = self.median_mass_kg("female") / self.median_mass_kg("male")
        return self.female_strength_ratio / mass_ratio ** self.strength_mass_exponent


POPULATION = Population()
"""The documented population (``docs/plant.md``, "A virtual cohort")."""

DECIMALS: dict[str, int] = {
    "age_years": 0, "height_m": 3, "mass_kg": 1, "bmi": 2,
    "segments.thigh_fraction": 4, "segments.shank_fraction": 4,
    "target_mtc_m": 4, "swing.target_mx1_m": 4,
    "ankle.max_dorsiflexion_torque_nm": 1, "ankle.max_plantarflexion_torque_nm": 1,
    "variability.stride_time_cv": 4, "variability.hip_sd_deg": 2, "variability.knee_sd_deg": 2,
    "variability.ankle_sd_deg": 2,
    **{f"{c}.max_torque_nm": 1 for c in CHANNELS},
    **{f"{c}.threshold_torque_nm": 2 for c in CHANNELS},
    **{f"{c}.recruitment_tau_us": 0 for c in CHANNELS},
}
"""Decimals a drawn value keeps (the file's precision: 1 mm of height, 0.1 mm of clearance,
0.1 N*m of torque, 1 us); every other drawn field keeps 3."""

NOT_FIELDS = ("bmi",)
"""Drawn values that are not participant fields (kept for the cohort's statistics)."""


def truncated_standard_normal(rng: np.random.Generator, a: float, b: float) -> float:
    """A standard normal draw conditioned on ``[a, b]``, by inverting the CDF at one uniform
    draw (exact, and always one draw from ``rng``; the upper tail mirrored for precision)."""
    if not a <= b:
        raise ValueError(f"empty range [{a}, {b}]")
    if a > 0.0:
        return -truncated_standard_normal(rng, -b, -a)
    return float(ndtri(rng.uniform(ndtr(a), ndtr(b))))


class _Drawer:
    """One person's draws from ``rng``."""

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng

    def normal(self, d: Normal | LogNormal, shared: float = 0.0, share: float = 0.0, *,
               low: float = -math.inf, high: float = math.inf) -> float:
        """``d`` at the standard normal ``sqrt(share) shared + sqrt(1 - share) z``, with the
        own part ``z`` drawn conditioned on the value lying in ``d``'s range (narrowed to
        ``[low, high]``): the truncated distribution, given the shared part."""
        if not 0.0 <= share < 1.0:
            raise ValueError(f"shared variance {share!r}, must be in [0, 1)")
        lo, hi = max(low, d.low), min(high, d.high)
        base, own = math.sqrt(share) * shared, math.sqrt(1.0 - share)
        z = truncated_standard_normal(self.rng, (d.z_of(lo) - base) / own,
                                      (d.z_of(hi) - base) / own)
        return d.value(base + own * z)

    def uniform(self, d: Uniform) -> float:
        return float(self.rng.uniform(d.low, d.high))


def draw_values(population: Population, rng: np.random.Generator) -> dict[str, Any]:
    """One person of ``population`` (module docstring), drawn from ``rng`` in a fixed order
    (the same number of draws for every person), as participant fields (dotted paths) plus
    ``bmi``, rounded (:data:`DECIMALS`)."""
    pop = population
    d = _Drawer(rng)
    v: dict[str, Any] = {}
    female = bool(rng.uniform() < pop.female_fraction)
    v["sex"] = "female" if female else "male"
    v["age_years"] = d.normal(pop.age_years)
    v["height_m"] = round(d.normal(pop.height_female_m if female else pop.height_male_m), 3)
    v["bmi"] = round(d.normal(pop.bmi_female if female else pop.bmi_male), 2)
    v["mass_kg"] = round(v["bmi"] * v["height_m"] ** 2, DECIMALS["mass_kg"])
    leg, share = d.normal(pop.leg_fraction), d.normal(pop.shank_share)
    v["segments.thigh_fraction"], v["segments.shank_fraction"] = leg * (1 - share), leg * share
    mtc = round(d.normal(pop.target_mtc_m), DECIMALS["target_mtc_m"])
    v["target_mtc_m"] = mtc
    mx1 = pop.target_mx1_m
    v["swing.target_mx1_m"] = mtc + d.normal(pop.mx1_above_mtc_m, low=mx1.low - mtc,
                                             high=mx1.high - mtc)
    _strength(pop, d, v)
    _stimulation(pop, d, v)
    v["variability.stride_time_cv"] = d.normal(pop.stride_time_cv)
    scale = d.normal(pop.joint_sd_scale)
    defaults = GaitVariabilityParams()
    for joint in ("hip", "knee", "ankle"):
        v[f"variability.{joint}_sd_deg"] = scale * getattr(defaults, f"{joint}_sd_deg")
    for name, dist in pop.uniform_fields.items():
        v[name] = d.uniform(dist)
    return {k: _rounded(k, x) for k, x in v.items()}


def _rounded(name: str, x: Any) -> Any:
    if isinstance(x, str):
        return x
    return round(float(x), DECIMALS.get(name, 3)) + 0.0  # + 0.0: never -0.0


def _strength(pop: Population, d: _Drawer, v: dict[str, Any]) -> None:
    """Voluntary ankle torques (mass^(2/3), sex, a person's factor) and each channel's evoked
    maximum (a fraction of its muscle group's voluntary maximum, each leg about it)."""
    size = (v["mass_kg"] / pop.median_mass_kg("male")) ** pop.strength_mass_exponent
    sex_factor = pop.female_strength_factor if v["sex"] == "female" else 1.0
    person = float(d.rng.standard_normal())
    for key, male, limits in (
        ("ankle.max_dorsiflexion_torque_nm", pop.max_dorsiflexion_male_nm,
         pop.max_dorsiflexion_range_nm),
        ("ankle.max_plantarflexion_torque_nm", pop.max_plantarflexion_male_nm,
         pop.max_plantarflexion_range_nm),
    ):
        strength = LogNormal(male * size * sex_factor, pop.strength_sigma, limits.low,
                             limits.high)
        v[key] = round(d.normal(strength, person, pop.strength_correlation), DECIMALS[key])
    evoked_person = float(d.rng.standard_normal())
    for muscle, fraction, limits, group in (
        ("ta", pop.ta_evoked_fraction, pop.ta_max_torque_nm, "ankle.max_dorsiflexion_torque_nm"),
        ("gs", pop.gs_evoked_fraction, pop.gs_max_torque_nm, "ankle.max_plantarflexion_torque_nm"),
    ):
        # The person's evoked maximum in the channel's range, never more than 95 % of the
        # whole muscle group (validated: at most all of it), then each leg about it.
        group_nm = v[group]
        low, high = limits.low, min(limits.high, 0.95 * group_nm)
        f = d.normal(fraction, evoked_person, pop.evoked_person_correlation,
                     low=low / group_nm, high=high / group_nm)
        both = group_nm * f
        side = LogNormal(both, pop.evoked_side_sigma, low, high)
        for leg in ("left", "right"):
            v[f"{muscle}_{leg}.max_torque_nm"] = d.normal(side)


def _stimulation(pop: Population, d: _Drawer, v: dict[str, Any]) -> None:
    """Each channel's identified threshold and maximum (on the 50 us ladder), recruitment shape
    and threshold torque."""
    step = IDENTIFICATION_STEP_US
    person = float(d.rng.standard_normal())
    for channel in CHANNELS:
        threshold = d.normal(pop.threshold_us, person, pop.threshold_person_correlation)
        u_thr = step * math.ceil(threshold / step)
        tau = round(d.normal(pop.recruitment_tau_us))
        span = step * math.floor(d.normal(pop.span_per_tau) * tau / step)
        v[f"{channel}.u_thr_us"] = u_thr
        v[f"{channel}.u_max_us"] = min(u_thr + span, pop.max_u_max_us)
        v[f"{channel}.recruitment_tau_us"] = tau
        v[f"{channel}.threshold_torque_nm"] = (
            pop.ta_threshold_torque_nm if channel.startswith("ta")
            else d.uniform(pop.gs_threshold_torque_nm))


def to_participant(values: dict[str, Any], name: str, seed: int) -> Participant:
    """The participant of :func:`draw_values`' ``values`` (every other field its default), not
    yet validated: ``ValueError`` names the first field out of range when validated."""
    person = Participant(name=name, seed=seed)
    for dotted, value in values.items():
        if dotted in NOT_FIELDS:
            continue
        *path, last = dotted.split(".")
        obj: Any = person
        for part in path:
            obj = getattr(obj, part)
        if not dataclasses.is_dataclass(obj) or last not in {f.name for f in
                                                             dataclasses.fields(obj)}:
            raise KeyError(f"{dotted}: not a participant field")
        setattr(obj, last, value)
    return person


def documented(pop: Population) -> dict[str, str]:
    """Each drawn value's distribution in words (``cohort.yaml``'s ``distribution``), by the
    key of :func:`draw_values`; a channel's key stands for all four."""
    sexes = lambda m, f: f"men {m.describe()}; women {f.describe()}"  # noqa: E731
    men, women = pop.median_mass_kg("male"), pop.median_mass_kg("female")
    strength = (f"log-normal, men's median {{:g}} N*m at {men:.1f} kg, x (mass / {men:.1f} kg)^"
                f"{pop.strength_mass_exponent:.3g} x {pop.female_strength_factor:.3g} for women "
                f"(women's median {pop.female_strength_ratio:g} of men's at {women:.1f} kg), "
                f"log-SD {pop.strength_sigma:g} ({pop.strength_correlation:g} of its variance "
                "the person's, shared by dorsiflexion and plantarflexion)")
    evoked = ("the muscle group's voluntary maximum x a fraction, {} ({:g} of its variance the "
              "person's, shared by TA and GS), x a leg's log-normal factor (log-SD {:g}), in "
              "[{:g}, {:g}] N*m and at most 0.95 of the voluntary maximum")
    return {
        "sex": f"female with probability {pop.female_fraction:g}",
        "age_years": pop.age_years.describe(),
        "height_m": sexes(pop.height_male_m, pop.height_female_m),
        "bmi": sexes(pop.bmi_male, pop.bmi_female),
        "mass_kg": "bmi x height_m^2",
        "segments.thigh_fraction": f"(thigh + shank) x (1 - shank share); thigh + shank "
                                   f"{pop.leg_fraction.describe()}",
        "segments.shank_fraction": f"(thigh + shank) x shank share; shank share "
                                   f"{pop.shank_share.describe()}",
        "target_mtc_m": pop.target_mtc_m.describe(),
        "swing.target_mx1_m": f"target_mtc_m + {pop.mx1_above_mtc_m.describe()}, in "
                              f"[{pop.target_mx1_m.low:g}, {pop.target_mx1_m.high:g}]",
        "ankle.max_dorsiflexion_torque_nm": strength.format(pop.max_dorsiflexion_male_nm)
        + f", in {_bounds(pop.max_dorsiflexion_range_nm)}",
        "ankle.max_plantarflexion_torque_nm": strength.format(pop.max_plantarflexion_male_nm)
        + f", in {_bounds(pop.max_plantarflexion_range_nm)}",
        "ta.max_torque_nm": evoked.format(pop.ta_evoked_fraction.describe(),
                                          pop.evoked_person_correlation, pop.evoked_side_sigma,
                                          pop.ta_max_torque_nm.low, pop.ta_max_torque_nm.high),
        "gs.max_torque_nm": evoked.format(pop.gs_evoked_fraction.describe(),
                                          pop.evoked_person_correlation, pop.evoked_side_sigma,
                                          pop.gs_max_torque_nm.low, pop.gs_max_torque_nm.high),
        "u_thr_us": f"the first 50 us step at or above a threshold, "
                    f"{pop.threshold_us.describe()} ({pop.threshold_person_correlation:g} of "
                    "its variance the person's, shared by the four channels)",
        "u_max_us": f"u_thr_us + the last 50 us step at or below recruitment_tau_us x "
                    f"{pop.span_per_tau.describe()}, at most {pop.max_u_max_us:g} us",
        "recruitment_tau_us": pop.recruitment_tau_us.describe(),
        "threshold_torque_nm": f"TA {pop.ta_threshold_torque_nm:g} N*m; GS "
                               f"{pop.gs_threshold_torque_nm.describe()}",
        "variability.stride_time_cv": pop.stride_time_cv.describe(),
        "variability.hip_sd_deg": f"the default x a person's factor, "
                                  f"{pop.joint_sd_scale.describe()} (knee, ankle alike)",
        **{name: d.describe() for name, d in pop.uniform_fields.items()},
    }


def _bounds(d: Uniform) -> str:
    return f"[{d.low:g}, {d.high:g}]"
