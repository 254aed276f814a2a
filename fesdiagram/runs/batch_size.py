"""How many recordings a study simulates in one batched diagram by default (``--batch``).

Plain values only, so a command's ``--help`` can show them without importing Drake.
"""

from __future__ import annotations

DEFAULT_BATCH = 36
"""Recordings per batched diagram when a study does not say (``--batch``): where the tick's
cost per recording stops falling (``docs/performance.md``, "Batches": the knee of the cost
against N), a group of the default cohort's protocol (6 participants x 6 recordings of one
condition) in one diagram. ``--batch 1`` is the unbatched run, each recording alone."""
