"""What a C3D file's own header announces, read from its bytes: how many frames it should hold.

ezc3d reads a file cut short in its data part without a word: it returns the frames that are
there and rewrites the header's last frame and ``POINT:FRAMES`` to match, so a truncated
recording looked like a shorter one (``head -c 626176 Qualisys.c3d`` replayed as 0.83 s of its
1.70 s). The first 512-byte block (the header) is never rewritten on disk: its words 4 and 5 are
the first and last frame numbers, and the processor type in the parameter section (its fourth
byte: 84 Intel, 85 DEC, 86 MIPS) says their byte order (C3D.org, "The C3D File Format User
Guide", the header section). :func:`announced_frames` returns their count, which
:func:`systems.mocap.c3d_recording.read_c3d` compares with the frames read.
"""

from __future__ import annotations

import struct
from pathlib import Path

C3D_KEY = 0x50
"""The header's second byte in every C3D file."""
LONG_RECORDING = 0xFFFF
"""A last frame word of 65535: the count does not fit the header (``TRIAL:ACTUAL_END_FIELD``
holds it); such files are not checked."""


def announced_frames(path: str | Path) -> int | None:
    """The number of frames the file's header announces (``last - first + 1``), or None when the
    header cannot tell (not a C3D header, a count beyond 65535 frames)."""
    try:
        with open(path, "rb") as fh:
            header = fh.read(512)
            if len(header) < 512 or header[1] != C3D_KEY or header[0] < 2:
                return None
            fh.seek((header[0] - 1) * 512 + 3)
            processor = fh.read(1)
    except OSError:
        return None
    order = ">" if processor == b"\x56" else "<"  # 86 = 83 + 3: MIPS, big endian
    first, last = struct.unpack(order + "HH", header[6:10])
    if last == LONG_RECORDING or last < first:
        return None
    return last - first + 1
