"""``fesdiagram calibrate shoe``: the shoe model from a 3D scan with its marker balls on.

:func:`calibrate_shoe` finds the marker balls in the scan (``systems/shoe_scan.py``; or takes
their centres from a CSV), labels them ``MTP1``, ``MTP5``, ``PP2``, ``HEEL`` by position (the
operator confirms, or names them), writes the scan's marker sidecar (``SCAN.markers.yaml``,
``systems/shoe.py``), optionally checks the scan against a static pose of the live markers (a
rigid-fit residual above the clearance estimator's 5 mm is refused, nothing written) and writes
the session file's ``shoe`` section (``fesdiagram/lab/session_file.py``).
"""

from __future__ import annotations

import csv
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fesdiagram.errors import UserInputError
from fesdiagram.lab.operator import Console

UNIT_SCALE: dict[str, float] = {"mm": 1e-3, "cm": 1e-2, "m": 1.0}
"""Metres per unit of a scan (and of a centres CSV)."""
MAX_POSE_RESIDUAL_M = 0.005
"""The clearance estimator's residual threshold [m]: a scan whose markers fit the live shoe
worse than this is refused."""


@dataclass(frozen=True)
class ShoeRequest:
    """One shoe calibration (the flags of ``calibrate shoe``).

    scan: the mesh (STL, PLY or OBJ). session: the session file. side: the scanned shoe
    (``left`` or ``right``; the other is its mirror image). units: of the scan and the CSV.
    marker_diameter_mm: the balls' diameter. centres: a CSV of ``label,x,y,z`` instead of the
    sphere search. labels: the found balls' labels in their printed order. markers: a marker
    source spec to check the scan against a static pose of ``pose_s`` seconds.
    """

    scan: Path
    session: Path
    side: str = "right"
    units: str = "mm"
    marker_diameter_mm: float = 14.0
    centres: Path | None = None
    labels: tuple[str, ...] | None = None
    markers: str | None = None
    pose_s: float = 2.0


@dataclass(frozen=True)
class ShoeOutcome:
    """The shoe model, its sidecar, the labelled centres [m] and how they were found, the
    pose check (``{source, residual_mm}`` or None) and the session file written."""

    shoe: Any
    sidecar: Path
    centres: dict[str, np.ndarray]
    centres_from: str
    pose_check: dict[str, Any] | None
    session: Path


def calibrate_shoe(request: ShoeRequest, console: Console) -> ShoeOutcome:
    """The shoe calibration (module docstring); ``UserInputError`` (nothing written) for a
    scan, centres or labels that do not make the shoe, unconfirmed labels, or a failed pose
    check. ``console.ask`` None: the labels need no confirmation."""
    from fesdiagram.lab.session_file import write_section

    scale = UNIT_SCALE[request.units]
    mesh = _load_mesh(request.scan)
    vertices = np.asarray(mesh.vertices, dtype=float) * scale
    if request.centres:
        centres = read_centres(request.centres, scale)
        how = f"csv {request.centres}"
    else:
        centres = _found_centres(request, vertices, np.asarray(mesh.vertex_normals), console)
        how = f"spheres ({request.marker_diameter_mm:g} mm)"
    _show_and_confirm(request, centres, console)
    shoe, sidecar, check = _write_sidecar(request, centres, console)
    path = write_section(request.session, "shoe", {
        "calibrated_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "mesh": str(request.scan.resolve()),
        "markers": str(sidecar.resolve()),
        "side": request.side,
        "centres_from": how,
        "pose_check": check,
    })
    return ShoeOutcome(shoe, sidecar, centres, how, check, path)


def _load_mesh(scan: Path) -> Any:
    import trimesh

    if not scan.is_file():
        raise UserInputError(f"{scan}: no such scan file")
    try:
        return trimesh.load(scan, force="mesh")
    except Exception as exc:  # trimesh raises many types for unreadable files
        raise UserInputError(f"{scan}: not a mesh trimesh can read: {exc}") from None


def read_centres(path: Path, scale: float) -> dict[str, np.ndarray]:
    """``{label: centre [m]}`` from a CSV of ``label,x,y,z`` rows (a header row is allowed)."""
    from systems.markers import FOOT_MARKERS

    p = Path(path)
    if not p.is_file():
        raise UserInputError(f"--centres: {p}: no such file")
    out: dict[str, np.ndarray] = {}
    with p.open(newline="") as fh:
        for row_no, row in enumerate(csv.reader(fh), start=1):
            if not row or row[0].strip().lower() == "label":
                continue
            label = row[0].strip().upper()
            if label not in FOOT_MARKERS or len(row) != 4:
                raise UserInputError(
                    f"{p}: row {row_no}: got {row!r}, must be label,x,y,z with a label in "
                    f"{FOOT_MARKERS}"
                )
            try:
                out[label] = np.array([float(x) for x in row[1:]]) * scale
            except ValueError:
                raise UserInputError(
                    f"{p}: row {row_no}: got {row!r}, x,y,z must be numbers"
                ) from None
    if len(out) < 3:
        raise UserInputError(f"{p}: got {len(out)} marker centres, need >= 3 of {FOOT_MARKERS}")
    return out


def _found_centres(request: ShoeRequest, vertices: np.ndarray, normals: np.ndarray,
                   console: Console) -> dict[str, np.ndarray]:
    """The marker balls found in the scan, each said, labelled by ``request.labels`` or by
    position (4 balls needed)."""
    from systems.markers import FOOT_MARKERS
    from systems.shoe_scan import SphereSearch, find_marker_spheres, label_markers

    try:
        search = SphereSearch(radius_m=request.marker_diameter_mm * 1e-3 / 2.0)
    except ValueError as exc:
        raise UserInputError(f"--marker-diameter-mm: {exc}") from None
    found = find_marker_spheres(vertices, normals, search)
    for k, (c, votes) in enumerate(found, start=1):
        console.say(f"ball #{k}: centre ({c[0] * 1e3:.1f}, {c[1] * 1e3:.1f}, "
                    f"{c[2] * 1e3:.1f}) mm, {votes} vertices")
    if request.labels:
        names = [x.strip().upper() for x in request.labels]
        if len(names) != len(found) or not set(names) <= set(FOOT_MARKERS) or len(
                set(names)) != len(names):
            raise UserInputError(
                f"--labels: got {','.join(request.labels)!r} for {len(found)} balls; give one "
                f"distinct label of {FOOT_MARKERS} per ball, in the printed order"
            )
        return {n: c for n, (c, _) in zip(names, found, strict=True)}
    if len(found) == 4:
        return label_markers(np.array([c for c, _ in found]), vertices.mean(axis=0),
                             request.side)
    raise UserInputError(
        f"{request.scan}: found {len(found)} marker balls of {request.marker_diameter_mm:g} mm, "
        "need 4 to label them by position (name them with --labels, or give --centres)"
    )


def _show_and_confirm(request: ShoeRequest, centres: dict[str, np.ndarray],
                      console: Console) -> None:
    """Say the labelled centres; labels found by position need the operator's yes."""
    from systems.markers import FOOT_MARKERS

    for label in FOOT_MARKERS:
        if label in centres:
            c = centres[label] * 1e3
            console.say(f"{label:<5} ({c[0]:.1f}, {c[1]:.1f}, {c[2]:.1f}) mm")
    if console.ask is None or request.labels or request.centres:
        return
    answer = console.ask("Are these labels right? [y/N] ") or ""
    if answer.strip().lower() not in ("y", "yes"):
        raise UserInputError("shoe calibration aborted: labels not confirmed (name them "
                             "with --labels)")


def _write_sidecar(request: ShoeRequest, centres: dict[str, np.ndarray], console: Console
                   ) -> tuple[Any, Path, dict[str, Any] | None]:
    """Write the scan's sidecar (atomically, only once the shoe loads from it and passes the
    pose check); returns the shoe, the sidecar and the check."""
    import yaml

    from systems.shoe import ShoeModel

    sidecar = {
        "units": "mm",
        "mesh_units": request.units,
        "frame": "scan",
        "side": request.side,
        "markers": {k: [round(float(x) * 1e3, 4) for x in v] for k, v in centres.items()},
    }
    out = request.scan.with_name(request.scan.name + ".markers.yaml")
    tmp = out.with_name(out.name + ".tmp")
    tmp.write_text("# marker centres found by 'fesdiagram calibrate shoe'\n"
                   + yaml.safe_dump(sidecar, sort_keys=False))
    try:
        try:
            shoe = ShoeModel.load(request.scan, tmp)
        except ValueError as exc:
            text = str(exc).replace(str(tmp), str(out))
            raise UserInputError(f"{request.scan}: shoe model: {text}") from None
        check = _pose_check(request, shoe, console) if request.markers else None
        tmp.replace(out)
    finally:
        tmp.unlink(missing_ok=True)
    return shoe, out, check


def _pose_check(request: ShoeRequest, shoe: Any, console: Console) -> dict[str, Any]:
    """The scan against a static pose of the live markers: the rigid-fit residual of the mean
    pose, refused above :data:`MAX_POSE_RESIDUAL_M`."""
    from fesdiagram.lab.static_pose import record_pose
    from fesdiagram.scenario.marker_specs import describe, parse_marker_spec
    from systems.markers import as_matrix, foot_marker_indices

    assert request.markers is not None
    source = parse_marker_spec(request.markers)
    frames = record_pose(source, request.pose_s)
    idx = list(foot_marker_indices(request.side))
    with np.errstate(all="ignore"):
        mean = np.nanmean(as_matrix(frames)[:, idx, :], axis=0)
    try:
        residual = shoe.register(mean).residual_m
    except ValueError as exc:
        raise UserInputError(f"{describe(source)}: {request.side} shoe: {exc}") from None
    console.say(f"check against {describe(source)}: rigid-fit residual "
                f"{residual * 1e3:.2f} mm (allowed <= 5 mm)")
    if residual > MAX_POSE_RESIDUAL_M:
        raise UserInputError(
            f"{describe(source)}: the scan's markers do not fit the live {request.side} "
            f"shoe markers: rigid-fit residual {residual * 1e3:.1f} mm (allowed <= 5.0 "
            "mm); check the labels, the side and the markers on the shoe; nothing written"
        )
    return {"source": describe(source), "residual_mm": round(residual * 1e3, 4)}
