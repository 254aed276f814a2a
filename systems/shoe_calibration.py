"""Session calibration: a shoe model and a floor plane made from a recording's own markers.

**This is an approximation, not the paper's calibration.** The paper scans each shoe with its
markers on, so the sole is known relative to the markers to a fraction of a millimetre, and it
records static poses of the unloaded shoes to place the ground plane (``docs/method.md``,
"Per-participant calibration"). Public recordings have neither: they were made barefoot or in
other footwear, with markers placed elsewhere than on the packaged default shoe, so the rigid
fit of the default shoe to them leaves a residual of 8-29 mm, far above the clearance
estimator's 5 mm limit (``docs/markers.md``). This module builds, from the recording alone,

1. a **floor plane** (:func:`estimate_floor`): from the shoe markers during foot-flat stance;
2. a **session shoe** per leg (:func:`calibrate_shoe`): marker centres = the session's own
   marker constellation (median over frames after rigid alignment: the session template), sole
   mesh = the default shoe's mesh placed under them (stretched in length to the session's foot).

With them the clearance estimator's registration residual is 1-3 mm in most frames, so the
clearance is valid, reads about 0 in foot-flat stance by construction, and follows the foot in
swing. Its absolute value in swing is only as good as the assumption that the real sole lies
where the default sole is placed under the markers (errors of several mm are likely: the real
foot or shoe is not the default shoe). Use it to exercise the closed loop on real walking, not
to measure clearance.

Definitions (lab frame: X walking, Y left, Z up; metres):

- **used markers** of a leg: the layout shoe markers the recording has (recorded, substitute or
  derived, i.e. not ``missing`` in ``MarkerRecording.label_map``); **recorded markers**: those
  not derived (a derived PP2 was placed with the default shoe's geometry and may sit below the
  floor, so it never enters the floor estimate).
- **foot-flat frame** of a leg: every recorded marker is within ``flat_band_m`` of its own
  ``low_percentile`` height over the recording and moves vertically slower than
  ``flat_vertical_speed_m_s``. On the floor or a belt the stance foot translates without
  rotating, so its markers sit at their lowest and do not move up or down; heel strike (toe
  up), heel rise and swing fail one of the two tests.
- **floor**: level, normal = lab Z (overground labs are level, and the reader has checked that
  Z is up). The tilt of the least-squares fit through the foot-flat marker heights (one offset
  per marker, slope along X) is reported as a check, not used: a recording on an inclined
  treadmill or a ramp is not supported (its stance markers do not sit at one height, so the
  foot-flat test above fails too). The floor lies ``marker_height_m`` below the median
  height of the lowest recorded marker in foot-flat frames: the marker centre sits that far
  above the sole (marker radius plus base plus the skin or sole under it).
  ``marker_height_m`` (default 20 mm) matters little: the floor and the session sole move
  together with it (the sole is put where the floor is in foot-flat), so only the lever-arm
  effect of the foot's rotation in swing remains (measured on Qualisys.c3d: the minimum swing
  clearance rises about 1.2 mm per 10 mm of ``marker_height_m``; the foot-flat clearance does
  not change).
- **session template** of a leg: generalised Procrustes over every frame in which all used
  markers are visible: align each frame rigidly (Kabsch) to the current template, take the
  per-coordinate median, repeat ``iterations`` times. All frames, stance and swing: a foot is
  not rigid (skin, fat pad and midfoot motion move its markers against each other by several
  mm over the gait cycle), and a stance-only template leaves residuals above 5 mm in swing,
  where the clearance matters (Qualisys.c3d right foot: median 5.8 mm in swing with a foot-flat
  template, 3.1 mm with the all-frame one).
- **session shoe frame**: z = the floor normal seen from the foot (the median over foot-flat
  frames of the floor normal in template coordinates), z = 0 on the floor in foot-flat; x =
  HEEL -> PP2 (else HEEL -> the MTP1/MTP5 midpoint, else HEEL -> the one MTP) projected on the
  sole plane: the default shoe's heel -> second toe axis; y = z x x (to the wearer's left);
  origin on the sole plane such that the HEEL marker sits where the default shoe carries it
  relative to the heel end of its sole (6.9 mm behind it, on the centre line), scaled with the
  length. Needs the HEEL marker and >= 3 used markers.
- **length**: the default mesh, its ankle centre and its heel-marker offset are stretched along
  x by ``s = L_session / L_default``, with ``L`` the distance along x from HEEL to the same MTP
  reference (the MTP1/MTP5 midpoint, or the one MTP, or PP2) on the session template and on the
  default shoe. ``|s - 1| > max_length_change`` (default 0.25) is refused: such a foot is more
  likely a labelling error than a foot. ``scale_length=False`` keeps the default length.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from systems.ground_plane import GroundPlane
from systems.markers import (
    FOOT_MARKERS,
    LEGS,
    as_matrix,
    check_leg,
    foot_marker_indices,
    leg_prefix,
)
from systems.mocap.c3d_recording import MarkerRecording
from systems.mocap.label_map import MIN_CLEARANCE_MARKERS
from systems.rigid_fit import rigid_fit_batch
from systems.shoe import ShoeModel

_I_MTP1, _I_MTP5, _I_PP2, _I_HEEL = (FOOT_MARKERS.index(n) for n in FOOT_MARKERS)


@dataclass(frozen=True)
class SessionCalibrationParams:
    """How a session shoe and floor are made from a recording (see the module docstring).

    Attributes:
        marker_height_m: height of the lowest recorded shoe marker's centre above the sole in
            foot-flat stance [m] (marker radius + base + skin or sole under it). Default 0.020;
            the swing clearance moves about 1 mm per 10 mm of it. Range [0, 0.1].
        flat_band_m: a marker is "down" when within this of its low height [m]. Default 0.015
            (markers rise 2-4 cm at heel rise and toe lift). Range (0, 0.05].
        flat_vertical_speed_m_s: and moves vertically slower than this [m/s]. Default 0.10
            (swing: 0.3-1 m/s). Range (0, 1].
        low_percentile: percentile of a marker's height over the recording taken as its low
            height (robust to a few bad frames). Default 5. Range [0, 50].
        min_flat_frames: fewest foot-flat frames (both legs together for the floor, per leg for
            the shoe's sole orientation). Default 5. Range [1, 1000].
        min_template_frames: fewest frames with every used marker visible. Default 10.
        iterations: Procrustes iterations (the template settles in 2-3). Range [1, 50].
        scale_length: stretch the default mesh to the session's HEEL -> MTP distance.
        max_length_change: largest accepted ``|s - 1|`` for the length scale. Range (0, 1).
    """

    marker_height_m: float = 0.020
    flat_band_m: float = 0.015
    flat_vertical_speed_m_s: float = 0.10
    low_percentile: float = 5.0
    min_flat_frames: int = 5
    min_template_frames: int = 10
    iterations: int = 5
    scale_length: bool = True
    max_length_change: float = 0.25

    def __post_init__(self) -> None:
        checks = (
            ("marker_height_m", 0.0 <= self.marker_height_m <= 0.1, "[0, 0.1] m"),
            ("flat_band_m", 0.0 < self.flat_band_m <= 0.05, "(0, 0.05] m"),
            (
                "flat_vertical_speed_m_s",
                0.0 < self.flat_vertical_speed_m_s <= 1.0,
                "(0, 1] m/s",
            ),
            ("low_percentile", 0.0 <= self.low_percentile <= 50.0, "[0, 50]"),
            ("max_length_change", 0.0 < self.max_length_change < 1.0, "(0, 1)"),
        )
        for name, ok, allowed in checks:
            if not ok:
                raise ValueError(f"{name}: got {getattr(self, name)}, must be in {allowed}")
        for name, lo, hi in (
            ("min_flat_frames", 1, 1000),
            ("min_template_frames", 3, 100000),
            ("iterations", 1, 50),
        ):
            value = getattr(self, name)
            if not (isinstance(value, int) and lo <= value <= hi):
                raise ValueError(f"{name}: got {value}, must be an int in [{lo}, {hi}]")


@dataclass(frozen=True)
class FloorEstimate:
    """The floor of a recording and how it was found.

    Attributes:
        plane: the floor (``GroundPlane``), lab frame.
        flat_frames: per leg, (N,) bool: the foot-flat frames of the recording.
        lowest_marker_height_m: median height of the lowest recorded shoe marker above the
            floor in foot-flat frames [m] (= ``marker_height_m`` by construction).
        fitted_tilt_deg: tilt along X of the least-squares fit through the foot-flat markers
            [deg] (> 0 rises along +X; a check only, the floor is taken level; NaN when the
            foot-flat frames span less than 0.2 m along X).
        notes: what was done, for the log.
    """

    plane: GroundPlane
    flat_frames: dict[str, np.ndarray]
    lowest_marker_height_m: float
    fitted_tilt_deg: float
    notes: tuple[str, ...] = ()


@dataclass(frozen=True)
class ShoeCalibration:
    """A session shoe for one leg and its quality.

    Attributes:
        leg: "left" or "right".
        shoe: the session ShoeModel (marker centres = template, default mesh under them).
        template_m: (4, 3) template marker centres [m] in the session shoe frame (NaN rows for
            markers the recording lacks; equal to ``shoe.marker_positions``).
        markers_used: layout labels in the template.
        length_scale: the stretch ``s`` applied to the default mesh along x.
        residual_m: (N,) per-frame RMS residual of the rigid fit of the template [m] (NaN where
            a used marker is missing).
        template_frames: frames that built the template.
        flat_frames: foot-flat frames that oriented the sole.
        notes: what was done, for the log.
    """

    leg: str
    shoe: ShoeModel
    template_m: np.ndarray
    markers_used: tuple[str, ...]
    length_scale: float
    residual_m: np.ndarray
    template_frames: int
    flat_frames: int
    notes: tuple[str, ...] = field(default=())

    def fraction_within(self, threshold_m: float) -> float:
        """Fraction of frames with every used marker visible whose residual is <= threshold."""
        r = self.residual_m[np.isfinite(self.residual_m)]
        return float(np.mean(r <= threshold_m)) if len(r) else 0.0


@dataclass(frozen=True)
class SessionCalibration:
    """Floor and per-leg shoes of one recording; ``shoes[leg]`` is None when it cannot be made.

    ``reasons[leg]`` says why a leg has no session shoe (e.g. only 2 shoe markers).
    """

    floor: FloorEstimate
    shoes: dict[str, ShoeCalibration | None]
    reasons: dict[str, str]

    def shoe(self, leg: str) -> ShoeModel | None:
        """The session ShoeModel of ``leg`` or None."""
        cal = self.shoes[check_leg(leg)]
        return None if cal is None else cal.shoe


# ------------------------------------------------------------------------------ helpers


def _foot(recording: MarkerRecording, leg: str) -> np.ndarray:
    """(N, 4, 3) shoe markers of ``leg`` in FOOT_MARKERS order."""
    return as_matrix(recording.markers)[:, list(foot_marker_indices(leg))]


def _kinds(recording: MarkerRecording, leg: str) -> list[str]:
    p = leg_prefix(leg)
    return [recording.label_map[p + name]["kind"] for name in FOOT_MARKERS]


def _used(recording: MarkerRecording, leg: str) -> np.ndarray:
    """(4,) bool: markers present in the recording (recorded, substitute or derived)."""
    return np.array([k != "missing" for k in _kinds(recording, leg)])


def _recorded(recording: MarkerRecording, leg: str) -> np.ndarray:
    """(4,) bool: markers recorded (not derived, not missing)."""
    return np.array([k in ("recorded", "substitute") for k in _kinds(recording, leg)])


def foot_flat_frames(
    recording: MarkerRecording,
    leg: str,
    params: SessionCalibrationParams = SessionCalibrationParams(),  # noqa: B008
) -> np.ndarray:
    """(N,) bool: frames in which ``leg``'s foot is flat on the floor (see the module doc).

    A frame with any recorded shoe marker missing is not foot-flat; a leg with no recorded
    shoe marker has none.
    """
    check_leg(leg)
    rec = _recorded(recording, leg)
    n = recording.num_frames
    if not rec.any() or n < 3:
        return np.zeros(n, dtype=bool)
    z = _foot(recording, leg)[:, rec, 2]
    with np.errstate(invalid="ignore"):
        vz = np.gradient(z, 1.0 / recording.rate_hz, axis=0)
        finite = np.isfinite(z)
        low = np.array(
            [
                np.percentile(z[finite[:, j], j], params.low_percentile) if finite[:, j].any()
                else np.nan
                for j in range(z.shape[1])
            ]
        )
        down = (z - low) < params.flat_band_m
        still = np.abs(vz) < params.flat_vertical_speed_m_s
    return np.all(finite & down & still, axis=1)


def _procrustes(frames: np.ndarray, iterations: int) -> np.ndarray:
    """Template (k, 3), centred, from (n, k, 3) frames by iterated rigid alignment + median."""
    template = frames[len(frames) // 2] - frames[len(frames) // 2].mean(axis=0)
    for _ in range(iterations):
        r, t = rigid_fit_batch(template, frames)  # frames ~ template @ R.T + t
        aligned = np.einsum("nkj,nji->nki", frames - t[:, None, :], r)  # back to template
        template = np.median(aligned, axis=0)
        template -= template.mean(axis=0)
    return template


def _residuals(template: np.ndarray, frames: np.ndarray) -> tuple[np.ndarray, ...]:
    """Per-frame rigid fit of ``template`` (k, 3) to (n, k, 3): rotations, translations, RMS."""
    r, t = rigid_fit_batch(template, frames)
    fitted = np.einsum("nij,kj->nki", r, template) + t[:, None, :]
    rms = np.sqrt(np.mean(np.sum((fitted - frames) ** 2, axis=2), axis=1))
    return r, t, rms


# ------------------------------------------------------------------------------ floor


def estimate_floor(
    recording: MarkerRecording,
    params: SessionCalibrationParams = SessionCalibrationParams(),  # noqa: B008
) -> FloorEstimate:
    """The floor plane of a recording from its shoe markers in foot-flat stance.

    Falls back to the lab plane z = 0 (with a note) when there are fewer than
    ``min_flat_frames`` foot-flat frames over both legs.
    """
    flat = {leg: foot_flat_frames(recording, leg, params) for leg in LEGS}
    num_flat = int(sum(int(f.sum()) for f in flat.values()))
    notes: list[str] = []
    tilt = _fit_tilt(recording, flat)
    if num_flat < params.min_flat_frames:
        notes.append(
            f"floor: only {num_flat} foot-flat frame(s) (need {params.min_flat_frames}); the lab "
            "plane z = 0 is assumed"
        )
        plane = GroundPlane(np.zeros(3), np.array([0.0, 0.0, 1.0]))
        return FloorEstimate(plane, flat, float("nan"), tilt, tuple(notes))

    normal = np.array([0.0, 0.0, 1.0])
    how = (
        "level (normal = lab Z); the least-squares fit through the foot-flat markers "
        f"rises {tilt:.2f} deg along X"
    )
    heights = []
    for leg in LEGS:
        rec = _recorded(recording, leg)
        feet = _foot(recording, leg)[flat[leg]][:, rec]
        if feet.size:
            heights.append((feet @ normal).min(axis=1))
    lowest = float(np.median(np.concatenate(heights)))
    offset = lowest - params.marker_height_m
    plane = GroundPlane(normal * offset, normal)
    notes.append(
        f"floor from {num_flat} foot-flat frames: {how}; {params.marker_height_m * 1e3:.0f} mm "
        f"below the lowest shoe marker (median {lowest * 1e3:.1f} mm), i.e. at "
        f"z = {offset * 1e3:+.1f} mm in the lab frame"
    )
    return FloorEstimate(plane, flat, params.marker_height_m, tilt, tuple(notes))


def _fit_tilt(recording: MarkerRecording, flat: dict[str, np.ndarray]) -> float:
    """Tilt along X [deg] of ``z = a x + c_marker`` through the foot-flat markers (> 0 rises
    along +X), one offset per marker; NaN with less than 0.2 m of travel along X. A tilt about
    X is not fitted: the two feet are 0.1-0.2 m apart and their markers have their own heights."""
    xs, zs, which = [], [], []
    k = 0
    for leg in LEGS:
        rec = _recorded(recording, leg)
        feet = _foot(recording, leg)[flat[leg]][:, rec]
        for j in range(feet.shape[1]):
            xs.append(feet[:, j, 0])
            zs.append(feet[:, j, 2])
            which.append(np.full(len(feet), k))
            k += 1
    if k == 0:
        return float("nan")
    x = np.concatenate(xs)
    z = np.concatenate(zs)
    idx = np.concatenate(which)
    if len(z) < k + 2 or np.ptp(x) < 0.2:
        return float("nan")
    a = np.zeros((len(z), 1 + k))
    a[:, 0] = x
    a[np.arange(len(z)), 1 + idx] = 1.0
    coef, *_ = np.linalg.lstsq(a, z, rcond=None)
    return math.degrees(math.atan(coef[0]))


# ------------------------------------------------------------------------------ shoe


def calibrate_shoe(
    recording: MarkerRecording,
    leg: str,
    floor: FloorEstimate | None = None,
    params: SessionCalibrationParams = SessionCalibrationParams(),  # noqa: B008
) -> ShoeCalibration:
    """The session shoe of ``leg`` (see the module docstring for every step).

    ``floor``: from :func:`estimate_floor` (estimated here when None). Raises ``ValueError``
    saying why when the recording cannot give one (fewer than 3 shoe markers, no HEEL, too
    few frames, an implausible foot length).

    Long: the module docstring's steps in their order, each refusing with its own reason; split,
    the checks would lose the frames and markers they share.
    """
    check_leg(leg)
    floor = estimate_floor(recording, params) if floor is None else floor
    used = _used(recording, leg)
    p = leg_prefix(leg)
    names = tuple(p + n for n, u in zip(FOOT_MARKERS, used, strict=True) if u)
    if int(_recorded(recording, leg).sum()) < MIN_CLEARANCE_MARKERS:
        raise ValueError(
            f"{leg} shoe: the recording has {int(_recorded(recording, leg).sum())} recorded shoe "
            f"marker(s) ({', '.join(names) or 'none'}); a rigid shoe model needs "
            f"{MIN_CLEARANCE_MARKERS}, so the {leg} clearance stays invalid"
        )
    if not used[_I_HEEL]:
        raise ValueError(f"{leg} shoe: no HEEL marker; the session shoe frame needs it")
    feet = _foot(recording, leg)[:, used]
    visible = np.isfinite(feet).all(axis=(1, 2))
    if int(visible.sum()) < params.min_template_frames:
        raise ValueError(
            f"{leg} shoe: {int(visible.sum())} frame(s) with all of {', '.join(names)} visible, "
            f"need {params.min_template_frames}"
        )
    template = _procrustes(feet[visible], params.iterations)
    r, t, rms = _residuals(template, feet[visible])
    residual = np.full(recording.num_frames, np.nan)
    residual[visible] = rms

    flat = floor.flat_frames[leg][visible]
    if int(flat.sum()) < params.min_flat_frames:
        raise ValueError(
            f"{leg} shoe: {int(flat.sum())} foot-flat frame(s) with every marker visible, need "
            f"{params.min_flat_frames}; the sole cannot be oriented"
        )
    n_lab, d_lab = floor.plane.normal, floor.plane.offset_m
    # the floor in template coordinates: (R^T n) . p = d - n . t, per foot-flat frame
    normals = np.einsum("nji,j->ni", r[flat], n_lab)
    ez = np.median(normals, axis=0)
    ez /= np.linalg.norm(ez)
    offsets = d_lab - t[flat] @ n_lab
    sole_offset = float(np.median(offsets))

    full = np.full((len(FOOT_MARKERS), 3), np.nan)
    full[used] = template
    heel = full[_I_HEEL]
    fwd_ref = _forward_reference(full)
    fwd = fwd_ref - heel
    fwd -= (fwd @ ez) * ez
    if np.linalg.norm(fwd) < 0.05:
        raise ValueError(f"{leg} shoe: HEEL and the forefoot markers are < 5 cm apart")
    ex = fwd / np.linalg.norm(fwd)
    ey = np.cross(ez, ex)
    rot = np.vstack([ex, ey, ez])  # rows: shoe axes in template coordinates

    default = ShoeModel.default(leg)
    dm = default.marker_positions
    local = (full - heel) @ rot.T  # heel at x = y = 0, z relative to the heel marker
    heel_height = float(heel @ ez - sole_offset)
    scale, scale_note = _length_scale(local, dm, used, params)
    heel_x = scale * float(dm[_I_HEEL, 0])
    heel_y = float(dm[_I_HEEL, 1])
    markers = local + np.array([heel_x, heel_y, heel_height])
    stretch = np.array([scale, 1.0, 1.0])
    shoe = ShoeModel(
        default.vertices * stretch,
        default.faces,
        markers,
        default.ankle_position * stretch,
        leg=leg,
        params=default.params,
        source=f"session calibration of {recording.source} ({leg}; default shoe mesh, no scan)",
    )
    heights = ", ".join(
        f"{n} {z * 1e3:.0f}" for n, z, u in zip(FOOT_MARKERS, markers[:, 2], used, strict=True)
        if u
    )
    notes = (
        f"{leg} session shoe: template of {', '.join(names)} from {int(visible.sum())} frames; "
        f"sole oriented from {int(flat.sum())} foot-flat frames; marker heights above the sole "
        f"[mm]: {heights}; {scale_note}; rigid-fit residual median "
        f"{np.median(rms) * 1e3:.1f} mm, 95th percentile {np.percentile(rms, 95) * 1e3:.1f} mm; "
        "APPROXIMATION: default shoe mesh under the session markers, no scan",
    )
    return ShoeCalibration(
        leg=leg,
        shoe=shoe,
        template_m=shoe.marker_positions.copy(),
        markers_used=names,
        length_scale=scale,
        residual_m=residual,
        template_frames=int(visible.sum()),
        flat_frames=int(flat.sum()),
        notes=notes,
    )


def _forward_reference(markers: np.ndarray) -> np.ndarray:
    """The point the shoe's x axis aims at: PP2, else the MTP1/MTP5 midpoint, else one MTP."""
    if np.isfinite(markers[_I_PP2]).all():
        return markers[_I_PP2]
    mtp = markers[[_I_MTP1, _I_MTP5]]
    ok = np.isfinite(mtp).all(axis=1)
    return mtp[ok].mean(axis=0)


def _mtp_reference(markers: np.ndarray, used: np.ndarray) -> np.ndarray:
    """The MTP1/MTP5 midpoint, else the one MTP, else PP2 (same markers on both shoes)."""
    if used[_I_MTP1] and used[_I_MTP5]:
        return 0.5 * (markers[_I_MTP1] + markers[_I_MTP5])
    for i in (_I_MTP1, _I_MTP5, _I_PP2):
        if used[i]:
            return markers[i]
    raise ValueError("no forefoot marker")


def _length_scale(
    local: np.ndarray, default: np.ndarray, used: np.ndarray, params: SessionCalibrationParams
) -> tuple[float, str]:
    """(s, note): session HEEL -> MTP distance along x over the default shoe's."""
    session = float(_mtp_reference(local, used)[0])  # heel is at x = 0 in ``local``
    dflt = float(_mtp_reference(default, used)[0] - default[_I_HEEL, 0])
    scale = session / dflt
    if not params.scale_length:
        return 1.0, f"default length kept (HEEL->MTP {session * 1e3:.0f} vs {dflt * 1e3:.0f} mm)"
    if not abs(scale - 1.0) <= params.max_length_change:
        raise ValueError(
            f"length: the session HEEL->MTP distance {session * 1e3:.0f} mm is {scale:.2f} times "
            f"the default shoe's {dflt * 1e3:.0f} mm; allowed 1 +- {params.max_length_change} "
            "(check the marker labels)"
        )
    return scale, (
        f"default mesh stretched x{scale:.3f} (HEEL->MTP {session * 1e3:.0f} mm vs "
        f"{dflt * 1e3:.0f} mm)"
    )


def calibrate_session(
    recording: MarkerRecording,
    params: SessionCalibrationParams = SessionCalibrationParams(),  # noqa: B008
) -> SessionCalibration:
    """Floor and both legs' session shoes; a leg that cannot have one gets None and a reason."""
    floor = estimate_floor(recording, params)
    shoes: dict[str, ShoeCalibration | None] = {}
    reasons: dict[str, str] = {}
    for leg in LEGS:
        try:
            shoes[leg] = calibrate_shoe(recording, leg, floor, params)
        except ValueError as exc:
            shoes[leg] = None
            reasons[leg] = str(exc)
    return SessionCalibration(floor, shoes, reasons)
