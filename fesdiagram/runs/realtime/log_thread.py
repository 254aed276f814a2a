"""The real-time run's log writer: a background thread hands log blocks to a ``LogWriter``."""

from __future__ import annotations

import os
import queue
import threading
from pathlib import Path
from typing import Any

import numpy as np


class LogThread:
    """Hands log blocks to a LogWriter in a background thread so that a chunk's write and fsync
    never delay a control step."""

    def __init__(self, writer: Any) -> None:
        self.writer = writer
        self.error: BaseException | None = None
        self._queue: queue.Queue[tuple[np.ndarray, dict[str, np.ndarray]] | None] = queue.Queue()
        self._thread = threading.Thread(target=self._run, name="log_writer", daemon=True)
        self._thread.start()

    @property
    def native_id(self) -> int | None:
        """The writer thread's kernel thread id (for its scheduling policy)."""
        return self._thread.native_id

    def put(self, t: np.ndarray, arrays: dict[str, np.ndarray]) -> None:
        if len(t):
            self._queue.put((t, arrays))

    def _run(self) -> None:
        while True:
            item = self._queue.get()
            if item is None:
                return
            try:
                self.writer.append(*item)
            except BaseException as exc:  # noqa: BLE001 - reported by the runner
                self.error = exc

    def drain(self) -> None:
        self._queue.put(None)
        self._thread.join()


def set_static(partial_dir: Path, values: dict[str, str]) -> None:
    """Add static keys to the chunk folder's ``meta.npz`` (atomic rewrite; docs/logs.md layout)."""
    meta_path = partial_dir / "meta.npz"
    with np.load(meta_path, allow_pickle=False) as f:
        meta = {k: f[k] for k in f.files}
    meta.update({k: np.asarray(str(v)) for k, v in values.items()})
    tmp = meta_path.with_name("meta.npz.tmp")
    with open(tmp, "wb") as fh:
        np.savez(fh, **meta)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, meta_path)
