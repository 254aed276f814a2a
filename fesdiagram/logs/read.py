"""Reading a log: :func:`load` returns a typed, read-only view (:class:`RunLog`).

Old logs are brought to today's layouts on reading (``fesdiagram/logs/layouts.py``).
"""

from __future__ import annotations

import os
import zipfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fesdiagram.errors import UserInputError
from fesdiagram.logs.keys import (
    CHANNEL_FIELDS,
    CHANNELS,
    FAULT_LAYOUT_KEY,
    LEG_FIELDS,
    LEG_SIMULATION_FIELDS,
    LEGS,
    META_KEYS,
    SOFTWARE_KEY,
)
from fesdiagram.logs.layouts import upgrade


@dataclass(frozen=True)
class LegLog:
    """One leg's time series from a log (each (N,), sampled at the control period).

    ``clearance_true_m`` and the joint angles are NaN outside simulation. The ``true_*`` and
    ``recording_*`` events are None when the log lacks them.
    """

    leg: str
    clearance_m: np.ndarray
    """Estimated toe clearance [m]."""
    clearance_true_m: np.ndarray
    """True toe clearance [m] (simulation; NaN otherwise)."""
    clearance_valid: np.ndarray
    """Estimator validity (0/1)."""
    phase: np.ndarray
    """``systems.gait_codes.Phase`` code: 0 early stance, 1 late stance, 2 swing."""
    cycle_index: np.ndarray
    """Heel strikes counted so far."""
    toe_off: np.ndarray
    """Detected toe-off, one-sample flag (0/1)."""
    heel_strike: np.ndarray
    """Detected heel strike, one-sample flag (0/1)."""
    mid_stance: np.ndarray
    """Detected mid-stance onset, one-sample flag (0/1)."""
    stimulated_cycle: np.ndarray
    """1 while the current cycle was drawn for stimulation (StimulationGate)."""
    hip_deg: np.ndarray
    """Hip flexion [deg], positive flexion (simulation; NaN otherwise)."""
    knee_deg: np.ndarray
    """Knee flexion [deg], positive flexion (simulation; NaN otherwise)."""
    ankle_deg: np.ndarray
    """Ankle angle [deg], positive dorsiflexion (simulation; NaN otherwise)."""
    true_heel_strike: np.ndarray | None = None
    true_toe_off: np.ndarray | None = None
    true_swing: np.ndarray | None = None
    recording_heel_strike: np.ndarray | None = None
    recording_toe_off: np.ndarray | None = None


@dataclass(frozen=True)
class ChannelLog:
    """One stimulation channel's time series (each (N,))."""

    channel: str
    pulse_width_us: np.ndarray
    """Pulse width as sent [µs]."""
    current_ma: np.ndarray
    """Current as sent [mA]."""
    charge_mc: np.ndarray
    """Cumulative delivered charge [mC]."""
    activation: np.ndarray | None = None
    """Simulated muscle activation 0..1 (None when absent)."""
    fatigue: np.ndarray | None = None
    """Simulated muscle fitness 0..1, 1 fresh (None when absent)."""


class RunLog:
    """Read-only typed view of a log file (everything loaded into memory; the file is closed).

    ``log.t``, ``log.leg("right").clearance_m``, ``log.channel("ta_right").charge_mc``,
    ``log.fault``, ``log.scenario_yaml``; ``log["any/key"]`` or ``log.get(key, default)`` for the
    rest. Missing keys raise :class:`~fesdiagram.errors.UserInputError` naming file and key.
    """

    REQUIRED: tuple[str, ...] = ("t", *META_KEYS)

    def __init__(self, path: Path, arrays: dict[str, np.ndarray]) -> None:
        self.fault_layout_read: int = int(arrays.get(FAULT_LAYOUT_KEY, 1))
        """The fault layout the file was written with (1: mapped on loading, see
        :func:`fault_from_layout_1`; :attr:`fault` is always in the current layout)."""
        upgrade(arrays, where=str(path))
        self.path = path
        self._arrays = arrays
        for key in self.REQUIRED:
            self._require(key)
        self.t: np.ndarray = arrays["t"]
        self.scenario_yaml: str = str(arrays["scenario_yaml"])
        self.participant_yaml: str = str(arrays["participant_yaml"])
        self.version: str = str(arrays["fesdiagram_version"])
        self.software_versions: str = str(arrays.get(SOFTWARE_KEY, ""))
        """The stack that wrote the log ("" for logs older than the key)."""
        self.complete: bool = bool(arrays["complete"])

    def _require(self, key: str) -> np.ndarray:
        try:
            return self._arrays[key]
        except KeyError:
            raise UserInputError(f"{self.path}: log has no key {key!r}") from None

    def __getitem__(self, key: str) -> np.ndarray:
        return self._require(key)

    def __contains__(self, key: object) -> bool:
        return key in self._arrays

    def __iter__(self) -> Iterator[str]:
        return iter(self._arrays)

    def keys(self) -> list[str]:
        """Every key in the file."""
        return list(self._arrays)

    def get(self, key: str, default: Any = None) -> Any:
        """The array under ``key``, or ``default`` when the log lacks it."""
        return self._arrays.get(key, default)

    @property
    def num_samples(self) -> int:
        return int(self.t.shape[0])

    @property
    def markers(self) -> np.ndarray:
        """(N, 3M) lab-frame marker positions [m], NaN where occluded."""
        return self._require("markers")

    @property
    def marker_labels(self) -> tuple[str, ...]:
        """The marker layout's labels, in column order of :attr:`markers`."""
        return tuple(str(s) for s in self._require("marker_labels"))

    @property
    def marker_age_s(self) -> np.ndarray:
        """(N,) age of the newest marker frame when the step ran [s]."""
        return self._require("marker_age_s")

    @property
    def fault(self) -> np.ndarray:
        """(N,) ``systems.gait_codes.Fault`` bit flags of the safety supervisor."""
        return self._require("supervisor/fault")

    def leg(self, leg: str) -> LegLog:
        """The per-leg series of ``"left"`` or ``"right"``."""
        if leg not in LEGS:
            raise ValueError(f"leg: got {leg!r}, allowed values are {LEGS}")
        fields: dict[str, Any] = {}
        nan = np.full(self.num_samples, np.nan)
        for name in LEG_FIELDS:
            key = f"{leg}/{name}"
            if key not in self._arrays and name in LEG_SIMULATION_FIELDS:
                fields[name] = nan
            else:
                fields[name] = self._require(key)
        fields["true_heel_strike"] = self.get(f"true/{leg}/heel_strike")
        fields["true_toe_off"] = self.get(f"true/{leg}/toe_off")
        fields["true_swing"] = self.get(f"true/{leg}/swing")
        fields["recording_heel_strike"] = self.get(f"recording/{leg}/heel_strike")
        fields["recording_toe_off"] = self.get(f"recording/{leg}/toe_off")
        return LegLog(leg=leg, **fields)

    def channel(self, channel: str) -> ChannelLog:
        """The series of one stimulation channel (``ta_left``, ``ta_right``, ``gs_left``, ...)."""
        if channel not in CHANNELS:
            raise ValueError(f"channel: got {channel!r}, allowed channels are {CHANNELS}")
        fields = {name: self._require(f"{channel}/{name}") for name in CHANNEL_FIELDS}
        return ChannelLog(
            channel=channel,
            activation=self.get(f"plant/{channel}/activation"),
            fatigue=self.get(f"plant/{channel}/fatigue"),
            **fields,
        )

    def __repr__(self) -> str:
        state = "complete" if self.complete else "INCOMPLETE"
        return f"RunLog({str(self.path)!r}, {self.num_samples} samples, {state})"


def load(path: str | os.PathLike[str]) -> RunLog:
    """Read a log into a :class:`RunLog`; ``UserInputError`` naming the file for bad files."""
    p = Path(path)
    if not p.is_file():
        raise UserInputError(f"{p}: no such log file")
    if not zipfile.is_zipfile(p):
        raise UserInputError(f"{p}: not a readable fesdiagram log (.npz is a zip archive)")
    try:
        with np.load(p, allow_pickle=False) as f:
            arrays = {k: f[k] for k in f.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise UserInputError(f"{p}: not a readable fesdiagram log (.npz): {exc}") from exc
    return RunLog(p, arrays)
