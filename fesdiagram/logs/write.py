"""Writing a log: one ``.npz`` file per run, written atomically, readable with numpy alone.

- :func:`save` writes a whole log at once, atomically (``<name>.npz.tmp``, fsync, rename), with
  ``complete=True`` and ``fesdiagram_version``;
- :class:`LogWriter` writes a log while the run goes on: chunks into ``<name>.partial/`` at least
  every ``chunk_s`` seconds (so a crash loses at most the last chunk), merged into ``<name>.npz``
  on :meth:`LogWriter.close`;
- :func:`recover` merges the chunks a dead run left behind into a log with ``complete=False``;
  :func:`unrecovered_chunk_dirs` finds the chunk folders under a folder that have no log yet;
- :func:`is_complete` says whether a file is a finished, readable log.

Nothing is pickled: every value is a plain numpy array (strings as numpy unicode arrays), so
``np.load(path, allow_pickle=False)`` reads every key.
"""

from __future__ import annotations

import functools
import os
import shutil
import time
import warnings
import zipfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from fesdiagram.errors import UserInputError
from fesdiagram.logs.keys import (
    FAULT_KEY,
    FAULT_LAYOUT,
    FAULT_LAYOUT_KEY,
    META_KEYS,
    OPERATOR_STOP_BIT,
    SOFTWARE_KEY,
    STATIC_KEYS,
)

PARTIAL_SUFFIX = ".partial"
META_FILE = "meta.npz"
CHUNK_PATTERN = "chunk_{:06d}.npz"


def _version() -> str:
    from fesdiagram import __version__

    return __version__


SOFTWARE_PACKAGES: tuple[str, ...] = ("drake", "numpy", "scipy", "numba")
"""The libraries whose version a log records: the same scenario gives bit-identical logs on one
stack, but not across them (Drake 1.51.1 / numpy 2.4 against 1.58 / 2.5 differ in the last
bits from the first sample, which the gait events can grow to centimetres; docs/performance.md)."""

@functools.cache
def software_versions() -> str:
    """``"python 3.11.7; drake 1.51.1; numpy ...; scipy ...; numba ..."`` for this process
    (a package that is not installed reads ``-``); computed once."""
    import platform
    from importlib import metadata

    parts = [f"python {platform.python_version()}"]
    for name in SOFTWARE_PACKAGES:
        try:
            parts.append(f"{name} {metadata.version(name)}")
        except metadata.PackageNotFoundError:
            parts.append(f"{name} -")
    return "; ".join(parts)


def log_path(path: str | os.PathLike[str]) -> Path:
    """``path`` as a log file name: ``.npz`` appended when it has no suffix ``.npz``."""
    p = Path(path)
    return p if p.suffix == ".npz" else p.with_name(p.name + ".npz")


def partial_dir_for(path: str | os.PathLike[str]) -> Path:
    """The chunk folder of a log: ``run.npz`` -> ``run.partial/``."""
    p = log_path(path)
    return p.with_name(p.name[: -len(".npz")] + PARTIAL_SUFFIX)


def _as_array(key: str, value: Any) -> np.ndarray:
    """``value`` as a numpy array that needs no pickle; ``ValueError`` naming ``key`` otherwise."""
    if not isinstance(key, str) or not key:
        raise ValueError(f"log key: got {key!r}, must be a non-empty string")
    arr = np.asarray(value)
    if arr.dtype.hasobject:
        raise ValueError(
            f"log key {key!r}: dtype object cannot be stored without pickle; "
            "use numbers, booleans or str"
        )
    return arr


def _write_npz_atomic(path: Path, arrays: Mapping[str, np.ndarray], *, compress: bool) -> None:
    """Write ``arrays`` to ``path`` via ``<path>.tmp`` + fsync + ``os.replace``."""
    tmp = path.with_name(path.name + ".tmp")
    path.parent.mkdir(parents=True, exist_ok=True)
    writer = np.savez_compressed if compress else np.savez
    try:
        with open(tmp, "wb") as fh:
            writer(fh, **arrays)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    _fsync_dir(path.parent)


def _fsync_dir(folder: Path) -> None:
    """Make a rename durable (POSIX); a no-op where directories cannot be opened."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _check_lengths(arrays: Mapping[str, np.ndarray]) -> None:
    """Every time series has ``len(t)`` samples (``docs/logs.md``: all share the time axis)."""
    if "t" not in arrays:
        return
    t = arrays["t"]
    if t.ndim != 1:
        raise ValueError(f"log key 't': got shape {t.shape}, must be one-dimensional (N,)")
    n = t.shape[0]
    for key, arr in arrays.items():
        if key in STATIC_KEYS or arr.ndim == 0:
            continue
        if arr.shape[0] != n:
            raise ValueError(
                f"log key {key!r}: got {arr.shape[0]} samples (shape {arr.shape}), "
                f"must have len(t) = {n}"
            )


def _assemble(
    arrays: Mapping[str, Any],
    *,
    scenario_yaml: str,
    participant_yaml: str,
    extra: Mapping[str, Any] | None,
    complete: bool,
    operator_stop: bool = False,
) -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    for source in (arrays, extra or {}):
        for key, value in source.items():
            if key in META_KEYS:
                raise ValueError(f"log key {key!r} is written by fesdiagram.logs; do not pass it")
            out[key] = _as_array(key, value)
    _check_lengths(out)
    if FAULT_KEY in out:
        out.setdefault(FAULT_LAYOUT_KEY, np.asarray(FAULT_LAYOUT))
        fault = out[FAULT_KEY]
        if operator_stop and fault.ndim == 1 and len(fault):
            fault = fault.copy()
            fault[-1] |= OPERATOR_STOP_BIT
            out[FAULT_KEY] = fault
    out["scenario_yaml"] = np.asarray(str(scenario_yaml))
    out["participant_yaml"] = np.asarray(str(participant_yaml))
    out["fesdiagram_version"] = np.asarray(_version())
    # kept when given (a merged run's chunks carry the stack that recorded them)
    out.setdefault(SOFTWARE_KEY, np.asarray(software_versions()))
    out["complete"] = np.asarray(bool(complete))
    return out


def save(
    path: str | os.PathLike[str],
    arrays: Mapping[str, np.ndarray],
    *,
    scenario_yaml: str,
    participant_yaml: str,
    extra: Mapping[str, Any] | None = None,
    complete: bool = True,
    compress: bool = False,
    operator_stop: bool = False,
) -> Path:
    """Write a whole log atomically and return its path.

    ``arrays`` holds the keys of ``docs/logs.md`` (``t``, ``markers``, ``left/clearance_m``, ...);
    ``extra`` holds any further keys (e.g. ``recording/label_map``). The file is first written to
    ``<name>.npz.tmp``, flushed to disk and renamed, so a run that dies never leaves a file that
    looks complete. ``complete`` (default True) and ``fesdiagram_version`` are added here.
    ``compress`` trades write time for a smaller file (zip deflate; numpy still reads it).
    ``operator_stop``: the runner stopped stimulation after the last sample (the end of the run,
    Ctrl-C, SIGTERM or an exception): ``OPERATOR_STOP`` is set on the last ``supervisor/fault``.

    Raises ``ValueError`` naming the key when a value needs pickle or a time series does not have
    ``len(t)`` samples.
    """
    p = log_path(path)
    out = _assemble(
        arrays,
        scenario_yaml=scenario_yaml,
        participant_yaml=participant_yaml,
        extra=extra,
        complete=complete,
        operator_stop=operator_stop,
    )
    _write_npz_atomic(p, out, compress=compress)
    return p


class LogWriter:
    """Write a log while a run goes on, so a crash loses at most the last ``chunk_s`` seconds.

    ``append`` buffers samples; whenever the buffer spans ``chunk_s`` seconds of run time, or
    ``chunk_s`` seconds of wall-clock time have passed since the last chunk, the buffer is
    written (atomically) as ``<name>.partial/chunk_NNNNNN.npz``. ``close(complete)`` writes the
    rest, merges every chunk into ``<name>.npz`` atomically and removes the chunk folder. Used as
    a context manager, the log is closed with ``complete=True`` on a normal exit and
    ``complete=False`` when an exception escapes (the data are still merged).

    ``static`` holds keys that are not time series (``marker_labels``, ``recording/label_map``);
    they are stored once, in ``<name>.partial/meta.npz``, with the scenario and participant.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        scenario_yaml: str,
        participant_yaml: str,
        chunk_s: float = 1.0,
        static: Mapping[str, Any] | None = None,
        compress: bool = False,
    ) -> None:
        if not chunk_s > 0.0:
            raise ValueError(f"chunk_s: got {chunk_s}, must be > 0 s")
        self.path = log_path(path)
        self.partial_dir = partial_dir_for(self.path)
        self.chunk_s = float(chunk_s)
        self._compress = compress
        if self.partial_dir.exists():
            raise UserInputError(
                f"{self.partial_dir}: chunks of an earlier run are still there; recover them "
                "with 'fesdiagram recover DIR' (or fesdiagram.logs.recover()) or delete the folder"
            )
        self.partial_dir.mkdir(parents=True)
        meta = {key: _as_array(key, value) for key, value in (static or {}).items()}
        meta["scenario_yaml"] = np.asarray(str(scenario_yaml))
        meta["participant_yaml"] = np.asarray(str(participant_yaml))
        meta["fesdiagram_version"] = np.asarray(_version())
        meta[SOFTWARE_KEY] = np.asarray(software_versions())
        _write_npz_atomic(self.partial_dir / META_FILE, meta, compress=False)
        self._keys: tuple[str, ...] | None = None
        self._buffer: dict[str, list[np.ndarray]] = {}
        self._buffer_t: list[np.ndarray] = []
        self._next_chunk = 0
        self._last_flush_wall = time.monotonic()
        self._closed = False

    @property
    def num_chunks(self) -> int:
        """Chunks written so far."""
        return self._next_chunk

    def append(self, t_chunk: Any, arrays_chunk: Mapping[str, Any]) -> None:
        """Add samples: ``t_chunk`` (n,) or a scalar; each array has n rows (or is one sample).

        The same keys must come with every call (a log is a table).
        """
        if self._closed:
            raise RuntimeError(f"{self.path}: LogWriter is closed")
        t = np.asarray(t_chunk, dtype=float)
        single = t.ndim == 0
        t = np.atleast_1d(t)
        if t.ndim != 1:
            raise ValueError(f"t_chunk: got shape {t.shape}, must be a scalar or (n,)")
        keys = tuple(sorted(arrays_chunk))
        if "t" in arrays_chunk:
            raise ValueError("arrays_chunk: pass time as t_chunk, not as key 't'")
        if self._keys is None:
            self._keys = keys
            self._buffer = {k: [] for k in keys}
        elif keys != self._keys:
            missing = sorted(set(self._keys) - set(keys))
            added = sorted(set(keys) - set(self._keys))
            raise ValueError(
                f"arrays_chunk: keys changed between appends (missing {missing}, new {added})"
            )
        for key in keys:
            arr = _as_array(key, arrays_chunk[key])
            if single:
                arr = arr[np.newaxis, ...]
            if arr.ndim == 0 or arr.shape[0] != t.shape[0]:
                raise ValueError(
                    f"log key {key!r}: got shape {arr.shape}, must have {t.shape[0]} rows "
                    "like t_chunk"
                )
            self._buffer[key].append(arr)
        self._buffer_t.append(t)
        span = float(self._buffer_t[-1][-1] - self._buffer_t[0][0]) if t.size else 0.0
        wall = time.monotonic() - self._last_flush_wall
        if span >= self.chunk_s or wall >= self.chunk_s:
            self.flush()

    def flush(self) -> None:
        """Write the buffered samples as the next chunk now (nothing when empty)."""
        if not self._buffer_t:
            self._last_flush_wall = time.monotonic()
            return
        chunk = {"t": np.concatenate(self._buffer_t)}
        for key, parts in self._buffer.items():
            chunk[key] = np.concatenate(parts, axis=0)
        name = CHUNK_PATTERN.format(self._next_chunk)
        _write_npz_atomic(self.partial_dir / name, chunk, compress=False)
        self._next_chunk += 1
        self._buffer_t = []
        self._buffer = {k: [] for k in self._buffer}
        self._last_flush_wall = time.monotonic()

    def close(self, complete: bool = True, *, operator_stop: bool = False) -> Path:
        """Flush, merge the chunks into ``<name>.npz`` atomically, remove the chunk folder.
        ``operator_stop``: as for :func:`save` (the runner stopped stimulation at the end)."""
        if self._closed:
            return self.path
        self.flush()
        path = _merge(
            self.partial_dir,
            self.path,
            complete=complete,
            compress=self._compress,
            operator_stop=operator_stop,
        )
        shutil.rmtree(self.partial_dir, ignore_errors=True)
        self._closed = True
        return path

    def __enter__(self) -> LogWriter:
        return self

    def __exit__(self, exc_type: object, exc: object, tb: object) -> None:
        self.close(complete=exc_type is None)


def _chunk_files(partial_dir: Path) -> list[Path]:
    return sorted(partial_dir.glob("chunk_*.npz"))


def _merge(
    partial_dir: Path,
    out_path: Path,
    *,
    complete: bool,
    compress: bool,
    operator_stop: bool = False,
) -> Path:
    """Concatenate the readable chunks of ``partial_dir`` into ``out_path`` (atomic)."""
    meta_path = partial_dir / META_FILE
    try:
        with np.load(meta_path, allow_pickle=False) as meta_file:
            meta = {k: meta_file[k] for k in meta_file.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise UserInputError(f"{meta_path}: cannot read the run's metadata ({exc})") from exc
    for key in ("scenario_yaml", "participant_yaml"):
        if key not in meta:
            raise UserInputError(f"{meta_path}: missing key {key!r}")
    parts: dict[str, list[np.ndarray]] = {}
    for chunk_path in _chunk_files(partial_dir):
        try:
            with np.load(chunk_path, allow_pickle=False) as chunk_file:
                chunk = {k: chunk_file[k] for k in chunk_file.files}
        except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
            warnings.warn(f"{chunk_path}: unreadable chunk skipped ({exc})", stacklevel=3)
            continue
        if parts and set(chunk) != set(parts):
            warnings.warn(f"{chunk_path}: keys differ from earlier chunks; skipped", stacklevel=3)
            continue
        for key, arr in chunk.items():
            parts.setdefault(key, []).append(arr)
    arrays: dict[str, np.ndarray] = {k: np.concatenate(v, axis=0) for k, v in parts.items()}
    if "t" not in arrays:
        arrays["t"] = np.zeros(0)
    static = {k: v for k, v in meta.items() if k not in META_KEYS}
    return save(
        out_path,
        arrays,
        scenario_yaml=str(meta["scenario_yaml"]),
        participant_yaml=str(meta["participant_yaml"]),
        extra=static,
        complete=complete,
        compress=compress,
        operator_stop=operator_stop,
    )


def recover(partial_dir: str | os.PathLike[str]) -> Path:
    """Merge the chunks a dead run left in ``<name>.partial/`` into ``<name>.npz``.

    The result has ``complete=False`` (the run did not finish). Unreadable chunks (a write cut
    short) are skipped with a warning. The chunk folder is kept; delete it once the recovered log
    has been checked. If ``<name>.npz`` already exists and is complete (the run finished but the
    folder was not removed), it is returned unchanged.
    """
    folder = Path(partial_dir)
    if not folder.is_dir():
        raise UserInputError(f"{folder}: no such chunk folder")
    if not folder.name.endswith(PARTIAL_SUFFIX):
        raise UserInputError(f"{folder}: a chunk folder is named <run>{PARTIAL_SUFFIX}")
    out = folder.with_name(folder.name[: -len(PARTIAL_SUFFIX)] + ".npz")
    if is_complete(out):
        return out
    return _merge(folder, out, complete=False, compress=False)


def unrecovered_chunk_dirs(folder: str | os.PathLike[str]) -> list[Path]:
    """Every ``<name>.partial/`` chunk folder under ``folder`` (recursively, or ``folder``
    itself) whose log ``<name>.npz`` does not exist yet: a run cut short by a crash or a kill
    whose chunks :func:`recover` has not merged. Sorted; empty for a missing folder."""
    root = Path(folder)
    if not root.is_dir():
        return []
    candidates = [root] if root.name.endswith(PARTIAL_SUFFIX) else []
    candidates += [p for p in root.rglob("*" + PARTIAL_SUFFIX) if p.is_dir()]
    return sorted(
        p for p in candidates
        if not p.with_name(p.name[: -len(PARTIAL_SUFFIX)] + ".npz").is_file()
    )


def is_complete(path: str | os.PathLike[str]) -> bool:
    """True only for a readable log whose ``complete`` flag is True.

    False for a missing file, a ``.tmp`` file, a truncated or corrupt zip (every member's CRC is
    checked), a file without ``complete``, or ``complete=False`` (a recovered run).
    """
    p = Path(path)
    if p.name.endswith(".tmp") or not p.is_file():
        return False
    try:
        with zipfile.ZipFile(p) as zf:
            if zf.testzip() is not None:
                return False
        with np.load(p, allow_pickle=False) as f:
            if "complete" not in f.files:
                return False
            return bool(f["complete"])
    except (OSError, ValueError, zipfile.BadZipFile, EOFError, KeyError):
        return False
