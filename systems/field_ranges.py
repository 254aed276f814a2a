"""A parameter dataclass's range checks, raised as the scenario loader reports them."""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any


def raise_first_out_of_range(params: Any, checks: Iterable[tuple[str, bool, str]]) -> None:
    """Raise ``ValueError("<field>: got <value>, must be in <allowed>")`` for the first of
    ``checks`` (field name, whether its value is in range, the allowed range in words) whose
    field of ``params`` is not a finite number or is out of its range."""
    for name, ok, allowed in checks:
        value = getattr(params, name)
        if not (isinstance(value, int | float) and math.isfinite(value) and ok):
            raise ValueError(f"{name}: got {value!r}, must be in {allowed}")
