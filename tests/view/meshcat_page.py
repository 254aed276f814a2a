"""Reading a saved Meshcat page back: its commands (msgpack, base64 in the page) for the tests."""

from __future__ import annotations

import base64
import re
from typing import Any

import msgpack

_BLOB = re.compile(r"data:application/octet-binary;base64,([A-Za-z0-9+/=]+)")


def page_commands(html: str) -> list[dict[str, Any]]:
    """Every command the page replays into its viewer, in order."""
    return [
        msgpack.unpackb(base64.b64decode(b), raw=False, strict_map_key=False)
        for b in _BLOB.findall(html)
    ]


def animation_tracks(commands: list[dict[str, Any]]) -> dict[tuple[str, str], list[dict]]:
    """``{(path, track name): keys}`` of the page's animation (``.position``, ``.visible``...)."""
    (anim,) = [c for c in commands if c["type"] == "set_animation"]
    return {
        (a["path"], t["name"]): t["keys"] for a in anim["animations"] for t in a["clip"]["tracks"]
    }


def step_values(keys: list[dict], frames: int) -> list[Any]:
    """A discrete track's value at each frame (each key holds until the next)."""
    out, value, k = [], None, 0
    ordered = sorted(keys, key=lambda key: key["time"])
    for frame in range(frames):
        while k < len(ordered) and ordered[k]["time"] <= frame:
            value = ordered[k]["value"]
            k += 1
        out.append(value)
    return out
