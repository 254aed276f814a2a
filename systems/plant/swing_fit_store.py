"""A persistent on-disk store of the walker's swing fits, so a new process need not fit again.

``swing_calibration.fit_swing`` fits each participant's swing with ``scipy.optimize.least_squares``
(0.5-2 s per speed and slope). The fit is deterministic, and the process already keeps its fits
in memory; this store keeps them across processes: ``fit_swing`` looks here after its memory
cache misses and before fitting, and stores every fit it makes.

**Where.** ``$FESDIAGRAM_CACHE_DIR/swing_fits/`` if that variable is set, else
``$XDG_CACHE_HOME/fesdiagram/swing_fits/`` (an absolute ``XDG_CACHE_HOME`` only, as the XDG
spec says), else ``~/.cache/fesdiagram/swing_fits/``. ``FESDIAGRAM_CACHE_DIR=off`` turns the
store off (nothing is read or written). The variables are read at every look-up, so a test can
change them. A location that cannot be created or written is skipped: the fit is made as if
there were no store, with one note on stderr per process; the store never fails a run.

**The key** of an entry (its file name, ``<sha256 hex>.npz``) is a SHA-256 over everything the
fit's result depends on, so a changed input, code or library never serves a stale fit:

* :data:`FORMAT_VERSION` (the layout of key and entry);
* the fit's own inputs, the tuple ``fit_swing`` keys its memory cache on
  (``swing_calibration.fit_key``: thigh, shank and leg lengths, the bytes of the sole and
  anterior hulls and of the right shoe's markers, speed, slope and the three targets), each
  part encoded exactly (``systems.content_key.encode``: floats as ``float.hex``, arrays with
  dtype and shape);
* the source text of every module the fit runs: :func:`source_modules`, the transitive
  closure of the ``systems`` modules that ``systems.plant.swing_calibration`` imports anywhere
  in its source (read with ``ast``, as ``tests/test_import_graph.py`` does): swing_calibration,
  reference_gait, reference_data (the Schwartz 2008 and OpenSim tables, inlined: the fit reads
  no data file), leg_geometry, clearance_profile, this module, and the participant, channel and
  marker definitions swing_calibration imports (a superset costs at most a refit). The shoe's data
  reach the fit only through the hull and marker arrays, which are in the inputs;
* the numpy and scipy versions, the Python version, the machine architecture and numpy's
  enabled CPU features (the fit's float results depend on the libraries' code and on the SIMD
  kernels they pick: a cache folder shared between unlike machines gets one entry per kind).

The source is read once per process, at the first look-up. A key that cannot be built (a
module without its source file, an input of an unknown type) disables the store for that fit.

**The entry** is an ``np.savez`` file of float64 arrays: ``adjust`` and one 0-d array per
scalar field, plus the key itself. float64 round-trips exactly, so a fit read back is bit for
bit the fit that was made, and a run with a warm store writes the same log as one that fitted
(``tests/systems/plant/test_swing_fit_store.py``). It is written to a temporary file in the same
folder and renamed over the entry (``os.replace``, atomic), so two protocol workers storing the
same fit never leave a torn file. An entry that cannot be read, or whose content does not match
its key and fields, is a miss: the fit is made again and the entry overwritten.
"""

from __future__ import annotations

import ast
import dataclasses
import functools
import hashlib
import os
import platform
import sys
import tempfile
from collections.abc import Iterator, Mapping
from pathlib import Path

import numpy as np
import scipy

from systems.content_key import encode

FORMAT_VERSION = 1
"""Layout of the key and the entry; bump it when either changes."""
ENV_DIR = "FESDIAGRAM_CACHE_DIR"
"""Environment variable: the cache folder (``swing_fits/`` is made inside it), or ``off``."""
OFF = "off"
"""The value of :data:`ENV_DIR` that turns the store off (any case)."""
SUBDIR = "swing_fits"
ENTRY_SUFFIX = ".npz"
TEMP_SUFFIX = ".tmp"
ROOT_MODULE = "systems.plant.swing_calibration"
"""The module whose imports (transitively) the key's source hash covers."""
PACKAGE = "systems"
"""Only this package's modules are hashed; libraries enter the key by their versions."""

_PACKAGE_DIR = Path(__file__).resolve().parents[1]
_noted = False


def cache_location() -> tuple[Path | None, str]:
    """The folder of the swing-fit entries (``None`` when :data:`ENV_DIR` is ``off``) and
    which setting chose it: ``"from FESDIAGRAM_CACHE_DIR"``, ``"from XDG_CACHE_HOME"``,
    ``"the default"`` or ``"off"``."""
    chosen = os.environ.get(ENV_DIR, "").strip()
    if chosen.lower() == OFF:
        return None, "off"
    if chosen:
        return Path(chosen).expanduser() / SUBDIR, f"from {ENV_DIR}"
    xdg = os.environ.get("XDG_CACHE_HOME", "").strip()
    if xdg and Path(xdg).is_absolute():
        return Path(xdg) / "fesdiagram" / SUBDIR, "from XDG_CACHE_HOME"
    return Path.home() / ".cache" / "fesdiagram" / SUBDIR, "the default"


def cache_dir() -> Path | None:
    """The folder of the swing-fit entries, or ``None`` when :data:`ENV_DIR` is ``off``."""
    return cache_location()[0]


def _module_files() -> dict[str, Path]:
    """Dotted name -> source file of every module of :data:`PACKAGE`."""
    found: dict[str, Path] = {}
    for path in sorted(_PACKAGE_DIR.rglob("*.py")):
        parts = [PACKAGE, *path.relative_to(_PACKAGE_DIR).with_suffix("").parts]
        if parts[-1] == "__init__":
            parts = parts[:-1]
        found[".".join(parts)] = path
    return found


def _statements(body: list) -> Iterator[ast.AST]:
    """Every statement of ``body``, nested ones too (an import is a statement: this finds each
    one without walking the expressions, the bulk of a module of tables)."""
    for node in body:
        yield node
        for field in ("body", "orelse", "finalbody", "handlers", "cases"):
            sub = getattr(node, field, None)
            if isinstance(sub, list):
                yield from _statements(sub)


def module_imports(name: str, path: Path, modules: Mapping[str, Path]) -> set[str]:
    """The modules of ``modules`` that module ``name`` (source ``path``) imports anywhere in
    its source, inside functions too (``from package import name`` counts as ``package.name``
    when that is a module, else as the package). Also the edges of
    ``tests/test_import_graph.py``."""
    is_package = path.name == "__init__.py"
    out: set[str] = set()
    for node in _statements(ast.parse(path.read_text(encoding="utf-8"), str(path)).body):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = name.split(".") if is_package else name.split(".")[:-1]
                anchor = anchor[: len(anchor) - (node.level - 1)]
                base = ".".join([*anchor, base] if base else anchor)
            targets = [
                f"{base}.{alias.name}" if f"{base}.{alias.name}" in modules else base
                for alias in node.names
            ]
        else:
            continue
        out.update(t for t in targets if t in modules and t != name)
    return out


@functools.cache
def source_modules(root: str = ROOT_MODULE) -> tuple[tuple[str, Path], ...]:
    """``(name, file)`` of ``root`` and every :data:`PACKAGE` module it imports, transitively,
    sorted by name: the code the swing fit runs, whose text the key hashes."""
    modules = _module_files()
    if root not in modules:
        raise FileNotFoundError(f"no source file for {root} under {_PACKAGE_DIR}")
    seen, todo = {root}, [root]
    while todo:
        name = todo.pop()
        for dep in module_imports(name, modules[name], modules):
            if dep not in seen:
                seen.add(dep)
                todo.append(dep)
    return tuple((name, modules[name]) for name in sorted(seen))


def _cpu_features() -> str:
    """numpy's enabled SIMD features (its kernels, and so float results, depend on them)."""
    for path in ("numpy._core._multiarray_umath", "numpy.core._multiarray_umath"):
        try:
            features = getattr(__import__(path, fromlist=["_"]), "__cpu_features__", None)
        except ImportError:
            continue
        if features is not None:
            return ",".join(sorted(k for k, on in features.items() if on))
    return "unknown"


@functools.cache
def environment_digest() -> str:
    """SHA-256 over the source of :func:`source_modules` and the library versions (read once
    per process)."""
    h = hashlib.sha256()
    for name, path in source_modules():
        text = path.read_bytes()
        h.update(f"module {name} {len(text)}\n".encode())
        h.update(text)
    for part in (
        f"numpy {np.__version__}",
        f"scipy {scipy.__version__}",
        f"python {sys.version}",
        f"machine {platform.machine()}",
        f"cpu {_cpu_features()}",
    ):
        h.update(part.encode() + b"\n")
    return h.hexdigest()


def entry_name(key: tuple) -> str | None:
    """The entry's file name for the fit inputs ``key`` (the module docstring's key), or
    ``None`` when it cannot be built (no source file, an input of an unknown type)."""
    try:
        h = hashlib.sha256(f"swing fit v{FORMAT_VERSION}\n".encode())
        h.update(environment_digest().encode())
        h.update(encode(key))
    except (OSError, TypeError, SyntaxError, UnicodeDecodeError):
        return None
    return h.hexdigest() + ENTRY_SUFFIX


def _note(message: str) -> None:
    """One note on stderr per process: the store is skipped, the run goes on."""
    global _noted
    if not _noted:
        _noted = True
        print(f"fesdiagram: swing-fit cache skipped ({message}); fitting instead", file=sys.stderr)


def load(key: tuple, fields: Mapping[str, type]) -> dict[str, np.ndarray | float] | None:
    """The stored values of the fit for ``key``, or ``None`` (off, absent, unreadable, or not
    matching). ``fields``: field name -> ``np.ndarray`` or ``float``, what the entry must hold;
    arrays come back as float64 arrays, floats as Python floats (bit for bit as stored)."""
    folder, name = cache_dir(), None
    if folder is not None:
        name = entry_name(key)
    if folder is None or name is None:
        return None
    try:
        with np.load(folder / name, allow_pickle=False) as data:
            if str(data["key"][()]) != name:
                return None
            out: dict[str, np.ndarray | float] = {}
            for field, kind in fields.items():
                value = data[field]
                if value.dtype != np.float64:
                    return None
                if kind is float:
                    if value.shape != ():
                        return None
                    out[field] = float(value[()])
                else:
                    out[field] = np.array(value, dtype=np.float64)
            return out
    except Exception:  # noqa: BLE001 (any unreadable or torn entry is a miss)
        return None


def store(key: tuple, values: Mapping[str, np.ndarray | float]) -> Path | None:
    """Write the fit's ``values`` (float64 arrays and floats) for ``key``; the entry's path, or
    ``None`` when the store is off or cannot be written (noted on stderr once, never raised)."""
    folder = cache_dir()
    name = entry_name(key) if folder is not None else None
    if folder is None or name is None:
        return None
    arrays = {k: np.asarray(v, dtype=np.float64) for k, v in values.items()}
    arrays["key"] = np.array(name)
    tmp: str | None = None
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f"{name}.", suffix=TEMP_SUFFIX, dir=folder)
        with os.fdopen(fd, "wb") as f:
            os.fchmod(f.fileno(), 0o644)  # mkstemp makes it private; an entry holds no secret
            np.savez(f, **arrays)
        os.replace(tmp, folder / name)
        return folder / name
    except OSError as exc:
        if tmp is not None:
            try:
                os.unlink(tmp)
            except OSError:
                pass
        _note(f"{folder}: {exc.strerror or exc}")
        return None


@dataclasses.dataclass(frozen=True)
class StoreInfo:
    """What ``fesdiagram cache info`` prints."""

    folder: Path | None
    """``None``: the store is off."""
    chosen_by: str
    """Which setting chose the folder (:func:`cache_location`)."""
    entries: int
    size_bytes: int
    """Total size of the entries (and of any temporary files left by a killed writer)."""


def info() -> StoreInfo:
    """Where the store is, how many entries it holds and their size."""
    folder, chosen_by = cache_location()
    if folder is None or not folder.is_dir():
        return StoreInfo(folder, chosen_by, 0, 0)
    entries = list(folder.glob("*" + ENTRY_SUFFIX))
    temps = list(folder.glob("*" + TEMP_SUFFIX))
    size = sum(p.stat().st_size for p in entries + temps if p.is_file())
    return StoreInfo(folder, chosen_by, len(entries), size)


def clear() -> int:
    """Delete every entry (and leftover temporary file); the number of entries deleted."""
    folder = cache_dir()
    if folder is None or not folder.is_dir():
        return 0
    removed = 0
    for path in folder.glob("*" + ENTRY_SUFFIX):
        path.unlink(missing_ok=True)
        removed += 1
    for path in folder.glob("*" + TEMP_SUFFIX):
        path.unlink(missing_ok=True)
    return removed
