"""What goes wrong in a lab, injected into the simulated lab: sim-lab's ``fault`` console command.

Each fault changes what the lab's devices deliver, never the system under test: the marker
stream (the belt turned under the walker, exchanged labels, a marker slipped on its shoe, a
marker or a shoe hidden, the capture stalling) or the fake RehaMove3 (the cable pulled, late
answers, corrupt bytes: :meth:`systems.hardware.fake_rehamove3.FakeRehaMove3Core.inject`).

========================  =========================================================================
``fault slope DEG``       the belt turned to DEG (lab Y axis through the origin, like ``slope``)
                          while the walker keeps its gait: the capture sees its whole walk turned
``fault swap left``       the left shoe's toe and heel labels exchanged (LPP2 <-> LHEEL); ``right``
                          the same on the right; ``sides``: the two shoes' labels exchanged;
                          ``A B``: any two layout labels
``fault slip MARKER MM``  MARKER moved MM mm along its shoe (heel -> toe; negative: back)
``fault dropout M S``     M (a layout label, labels joined by commas, ``left``/``right``: a whole
                          shoe, ``all``) hidden (NaN) for S seconds
``fault stall MS``        the capture publishes nothing for MS ms
``fault unplug``          the stimulator cable pulled: the link is cut (``fault clear`` plugs it
                          back in, on a new port)
``fault ack-late MS``     the stimulator answers MS ms late
``fault garble``          the stimulator's answers arrive with a damaged byte
``fault clear``           every fault off (a pulled cable plugged back in: the new port is printed)
``fault``                 the faults on now
========================  =========================================================================
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from systems.markers import FOOT_MARKERS, LEGS, MARKER_LABELS, NUM_MARKERS, foot_marker_indices

MAX_SLIP_MM = 50.0
MAX_DROPOUT_S = 60.0
MAX_STALL_MS = 10_000.0
MAX_ACK_LATE_MS = 5_000.0
USAGE = ("fault slope DEG | swap left|right|sides|A B | slip MARKER MM | dropout MARKER S | "
         "stall MS | unplug | ack-late MS | garble | clear")


def belt_rotation(deg: float) -> np.ndarray:
    """Rotation turning the level belt to ``deg`` [deg] (uphill along +X: turned by -deg about
    the lab Y axis through the origin, the belt of ``GroundPlane.from_slope``)."""
    a = math.radians(-deg)
    return np.array([[math.cos(a), 0.0, math.sin(a)], [0.0, 1.0, 0.0],
                     [-math.sin(a), 0.0, math.cos(a)]])


@dataclass
class LabFaults:
    """The marker faults on now, applied to every published frame (:meth:`apply`), and the
    device faults' descriptions. Thread-safe: the console sets, the publisher applies."""

    belt_deg: float | None = None
    swaps: list[tuple[int, int]] = field(default_factory=list)
    slips: dict[int, float] = field(default_factory=dict)
    dropouts: dict[int, float] = field(default_factory=dict)
    stall_until: float = 0.0
    device: list[str] = field(default_factory=list)
    _lock: threading.Lock = field(default_factory=threading.Lock)

    def stalled(self, now: float) -> bool:
        """The capture is stalled at ``now`` (monotonic): publish nothing."""
        return now < self.stall_until

    def apply(self, frame: np.ndarray, shoes: dict[str, Any], slope_deg: float,
              now: float) -> np.ndarray:
        """``frame`` (3M,) [m] as the capture delivers it with the faults on: the belt turned
        from ``slope_deg`` (the walk's own) to the fault's, the slipped markers moved along
        their shoes, the labels exchanged, the hidden markers NaN."""
        with self._lock:
            if self.belt_deg is None and not (self.swaps or self.slips or self.dropouts):
                return frame
            belt, swaps = self.belt_deg, list(self.swaps)
            slips, dropouts = dict(self.slips), dict(self.dropouts)
        pts = np.array(frame, dtype=float).reshape(NUM_MARKERS, 3)
        if belt is not None:
            pts = pts @ belt_rotation(belt - slope_deg).T
        for index, mm in slips.items():
            leg = "left" if MARKER_LABELS[index].startswith("L") else "right"
            foot = list(foot_marker_indices(leg))
            try:
                axis = shoes[leg].register(pts[foot]).rotation[:, 0]  # heel -> toe
            except ValueError:
                continue  # fewer than three markers: nothing to slip along
            pts[index] += mm * 1e-3 * axis
        for a, b in swaps:
            pts[[a, b]] = pts[[b, a]]
        for index, until in dropouts.items():
            if now < until:
                pts[index] = np.nan
        with self._lock:
            self.dropouts = {i: u for i, u in self.dropouts.items() if u > now}
        return pts.reshape(3 * NUM_MARKERS)

    def describe(self) -> str:
        """The faults on now, one line."""
        with self._lock:
            parts = []
            if self.belt_deg is not None:
                parts.append(f"belt at {self.belt_deg:+g} deg")
            parts += [f"{MARKER_LABELS[a]}<->{MARKER_LABELS[b]}" for a, b in self.swaps]
            parts += [f"{MARKER_LABELS[i]} slipped {mm:+g} mm" for i, mm in self.slips.items()]
            now = time.monotonic()
            parts += [f"{MARKER_LABELS[i]} hidden {u - now:.1f} s more"
                      for i, u in self.dropouts.items() if u > now]
            parts += self.device
        return ", ".join(parts) or "none"

    def clear(self) -> None:
        with self._lock:
            self.belt_deg, self.stall_until = None, 0.0
            self.swaps, self.slips, self.dropouts, self.device = [], {}, {}, []


def _number(text: str, low: float, high: float, what: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (low <= value <= high):
        raise ValueError(f"{what}: got {text!r}, must be a number in [{low:g}, {high:g}]")
    return value


def _label(text: str) -> int:
    name = text.upper()
    if name not in MARKER_LABELS:
        raise ValueError(f"got marker {text!r}, allowed: {', '.join(MARKER_LABELS)}")
    return MARKER_LABELS.index(name)


def _markers(text: str) -> list[int]:
    """A dropout's markers: a label, labels joined by commas, a shoe (left/right) or all."""
    if text.lower() == "all":
        return list(range(NUM_MARKERS))
    if text.lower() in LEGS:
        return list(foot_marker_indices(text.lower()))
    return [_label(part) for part in text.split(",") if part]


def _swap_pairs(args: list[str]) -> list[tuple[int, int]]:
    if len(args) == 1 and args[0].lower() in LEGS:
        p = "L" if args[0].lower() == "left" else "R"
        return [(MARKER_LABELS.index(p + "PP2"), MARKER_LABELS.index(p + "HEEL"))]
    if len(args) == 1 and args[0].lower() == "sides":
        return [(MARKER_LABELS.index("L" + m), MARKER_LABELS.index("R" + m))
                for m in FOOT_MARKERS]
    if len(args) == 2:
        a, b = _label(args[0]), _label(args[1])
        if a == b:
            raise ValueError(f"got {args[0]!r} twice, must be two different markers")
        return [(a, b)]
    raise ValueError(f"got {' '.join(args)!r}, must be left, right, sides or two labels")


def fault_command(faults: LabFaults, args: list[str], *, slope_deg: float,
                  stimulator: Any) -> str:
    """Apply one ``fault ...`` console line (the words after ``fault``); the answer line.
    ``slope_deg``: the belt's slope the walk is on; ``stimulator``: the lab's
    :class:`~systems.hardware.fake_rehamove3.FakeRehaMove3` (device faults, re-plugging).

    Long: one branch per fault of the module docstring's table, each a few lines.
    """
    from systems.hardware.fake_rehamove3 import FakeFault

    if not args:
        return f"ok faults: {faults.describe()}"
    kind, rest = args[0].lower(), args[1:]
    try:
        if kind == "slope" and len(rest) == 1:
            deg = _number(rest[0], -15.0, 15.0, "slope")
            with faults._lock:
                faults.belt_deg = deg
            return (f"ok fault slope {deg:+g} (the belt at {deg:+g} deg under a walk on "
                    f"{slope_deg:+g} deg)")
        if kind == "swap":
            pairs = _swap_pairs(rest)
            with faults._lock:
                faults.swaps += pairs
            names = ", ".join(f"{MARKER_LABELS[a]}<->{MARKER_LABELS[b]}" for a, b in pairs)
            return f"ok fault swap {names}"
        if kind == "slip" and len(rest) == 2:
            index = _label(rest[0])
            if index >= 8:
                raise ValueError(f"got {rest[0]!r}: only shoe markers slip on a shoe")
            mm = _number(rest[1], -MAX_SLIP_MM, MAX_SLIP_MM, "slip")
            with faults._lock:
                faults.slips[index] = mm
            return f"ok fault slip {MARKER_LABELS[index]} {mm:+g} mm along its shoe"
        if kind == "dropout" and len(rest) == 2:
            indices = _markers(rest[0])
            seconds = _number(rest[1], 0.01, MAX_DROPOUT_S, "dropout")
            until = time.monotonic() + seconds
            with faults._lock:
                faults.dropouts.update({i: until for i in indices})
            return (f"ok fault dropout {','.join(MARKER_LABELS[i] for i in indices)} for "
                    f"{seconds:g} s")
        if kind == "stall" and len(rest) == 1:
            ms = _number(rest[0], 1.0, MAX_STALL_MS, "stall")
            faults.stall_until = time.monotonic() + ms * 1e-3
            return f"ok fault stall {ms:g} ms"
        if kind in ("unplug", "garble") and not rest:
            stimulator.core.inject(FakeFault("disconnect" if kind == "unplug" else "corrupt"))
            faults.device.append("cable unplugged" if kind == "unplug" else "answers garbled")
            return f"ok fault {kind}"
        if kind == "ack-late" and len(rest) == 1:
            ms = _number(rest[0], 1.0, MAX_ACK_LATE_MS, "ack-late")
            stimulator.core.inject(FakeFault("slow_ack", delay_s=ms * 1e-3))
            faults.device.append(f"answers {ms:g} ms late")
            return f"ok fault ack-late {ms:g} ms"
        if kind == "clear" and not rest:
            faults.clear()
            stimulator.core.clear_faults()
            if stimulator.core.disconnected_at_s is not None:
                return f"ok fault clear; port: {stimulator.replug()} (plugged back in)"
            return "ok fault clear"
    except ValueError as exc:
        return f"error: fault {kind}: {exc}"
    return f"error: fault: got {' '.join(args)!r}; allowed: {USAGE}"
