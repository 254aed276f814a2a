"""The same test data computed with numba's JIT off, in a subprocess: the reference for the
tests that require compiled kernels to give bit-identical results to their plain-Python source.

``NUMBA_DISABLE_JIT`` is read when numba is imported, so the interpreted run needs a process of
its own; the test module's results function is imported there by name and its arrays come back
through an ``.npz`` file.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

_SCRIPT = textwrap.dedent(
    """
    import importlib
    import sys

    import numba
    import numpy as np

    assert numba.config.DISABLE_JIT  # the kernels run as plain Python here
    module, name = sys.argv[1].split(":")
    np.savez(sys.argv[2], **getattr(importlib.import_module(module), name)())
    """
)


def interpreted_results(function: str, tmp_path: Path) -> dict[str, np.ndarray]:
    """Arrays returned by ``function`` ("module:name", a function returning a dict of arrays)
    when it runs with ``NUMBA_DISABLE_JIT=1``."""
    out = tmp_path / "interpreted.npz"
    env = dict(os.environ, NUMBA_DISABLE_JIT="1", PYTHONPATH=str(ROOT))
    subprocess.run(
        [sys.executable, "-c", _SCRIPT, function, str(out)], check=True, cwd=ROOT, env=env,
        timeout=300,
    )
    with np.load(out) as data:
        return {key: data[key] for key in data.files}
