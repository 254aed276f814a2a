"""One participant's lab session folder: the protocol's recordings, their order and outcomes.

``OUT/session.yaml`` (written atomically after every change, so an abort or a crash leaves it
as it was at the last recording)::

    fesdiagram_lab_session: 1
    participant: P01
    participant_yaml: |-            # the participant file as used
      ...
    calibration:                    # the session file's sections ('fesdiagram calibrate ...',
      source: /abs/sessions/P01.yaml  #  'fesdiagram identify --hardware'), as they were
      ground: {...}
      shoe: {...}
      muscles: {...}
    order: file                     # or 'random (seed 3)'
    created_utc: '...'
    recordings:                     # in the order they are run
      - {name: off_0.7ms_decline5, scenario: /abs/.../off_0.7ms_decline5.yaml,
         speed_m_s: 0.7, slope_deg: -5.0, status: pending}
      - {name: ..., status: done, started_utc: ..., ended_utc: ..., log: off_...npz,
         end_reason: completed, faults: none, missed_deadlines: 0, notes: [...]}

``status``: ``pending``, ``running`` (started; a crash leaves it so, with its chunks),
``done`` (the run completed or the operator stopped it), ``fault`` (ended on a fault),
``refused`` (pre-flight or input error), ``skipped``. Resuming runs every recording that is not
``done`` or ``skipped``, in the stored order.
"""

from __future__ import annotations

import datetime
import os
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from fesdiagram.errors import UserInputError
from fesdiagram.yaml_reading import read_yaml_file

FORMAT_KEY = "fesdiagram_lab_session"
FORMAT_VERSION = 1
SESSION_YAML = "session.yaml"
FINISHED = ("done", "skipped")
"""Statuses a resumed session does not run again."""


def utc_now() -> str:
    return datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")


def recording_order(files: list[Path], order: str, seed: int) -> list[Path]:
    """``file``: the files as given (sorted protocol order); ``random``: a permutation drawn
    with ``numpy.random.default_rng(seed)`` (recorded, so the order is reproducible)."""
    if order == "file":
        return list(files)
    if order == "random":
        rng = np.random.default_rng(seed)
        return [files[i] for i in rng.permutation(len(files))]
    raise UserInputError(f"--order: got {order!r}, must be 'file' or 'random'")


def session_path(folder: Path) -> Path:
    return Path(folder) / SESSION_YAML


def read_lab_session(folder: Path) -> dict[str, Any] | None:
    """The folder's session.yaml, or None when the folder has none yet."""
    p = session_path(folder)
    if not p.is_file():
        return None
    doc = read_yaml_file(p)
    if not isinstance(doc, dict) or doc.get(FORMAT_KEY) != FORMAT_VERSION:
        raise UserInputError(f"{p}: {FORMAT_KEY}: must be {FORMAT_VERSION} (a folder written "
                             "by 'fesdiagram session')")
    return doc


def write_lab_session(folder: Path, doc: dict[str, Any]) -> Path:
    p = session_path(folder)
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_name(p.name + ".tmp")
    tmp.write_text(yaml.safe_dump(doc, sort_keys=False, default_flow_style=None))
    os.replace(tmp, p)
    return p


def new_lab_session(*, participant: str, participant_yaml: str,
                    calibration: dict[str, Any] | None, calibration_source: str | None,
                    files: list[Path], order: str, seed: int,
                    scenarios: dict[Path, Any]) -> dict[str, Any]:
    """A fresh session document with every recording ``pending``."""
    ordered = recording_order(files, order, seed)
    return {
        FORMAT_KEY: FORMAT_VERSION,
        "participant": participant,
        "participant_yaml": participant_yaml,
        "calibration": ({"source": calibration_source, **(calibration or {})}
                        if calibration_source else None),
        "order": "file" if order == "file" else f"random (seed {seed})",
        "created_utc": utc_now(),
        "recordings": [
            {"name": scenarios[f].name, "scenario": str(Path(f).resolve()),
             "speed_m_s": float(scenarios[f].speed_m_s),
             "slope_deg": float(scenarios[f].slope_deg), "status": "pending"}
            for f in ordered
        ],
        "notes": [],
    }


def check_same_plan(doc: dict[str, Any], participant: str, folder: Path) -> None:
    """A folder resumed must be the same participant's session."""
    if doc.get("participant") != participant:
        raise UserInputError(
            f"{session_path(folder)}: participant: got {doc.get('participant')!r} in the folder, "
            f"{participant!r} asked; one folder holds one participant's session"
        )


def to_run(doc: dict[str, Any]) -> list[dict[str, Any]]:
    """The recordings a (resumed) session still has to run, in order."""
    return [r for r in doc["recordings"] if r.get("status") not in FINISHED]
