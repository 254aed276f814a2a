"""Exact keys for the inputs of pure, deterministic functions, and a per-process memo on them.

Building a diagram repeats work whose result depends only on its inputs: the shoe's hulls for
every recording of a protocol worker (all participants wear the packaged shoe), the swing fit
of a participant at a speed and slope. :func:`encode` writes such inputs as bytes that differ
whenever the inputs differ in any bit (floats as ``float.hex``, arrays with dtype and shape),
:func:`digest` hashes them, and :class:`Memo` keeps a function's results under that digest in
this process. The swing-fit store (``systems/plant/swing_fit_store.py``) keys its files on disk
the same way.

A memo hands every caller the *same* result object, so results are made read-only
(:func:`freeze_arrays`): a caller that tried to change one in place would change it for every
later caller, and gets numpy's "assignment destination is read-only" error instead.
"""

from __future__ import annotations

import dataclasses
import hashlib
import weakref
from collections.abc import Callable
from typing import Generic, TypeVar

import numpy as np

T = TypeVar("T")


def encode(obj: object) -> bytes:
    """An exact, unambiguous byte encoding of ``obj`` (``TypeError`` for other types).

    Handles bool, int, float, str, bytes, numpy arrays, tuples and lists of those, and
    dataclass instances (field by field)."""
    if isinstance(obj, bool):
        return b"B" + str(obj).encode()
    if isinstance(obj, float | np.floating):
        return b"F" + float(obj).hex().encode()
    if isinstance(obj, int | np.integer):
        return b"I" + str(int(obj)).encode()
    if isinstance(obj, str):
        raw = obj.encode()
        return b"S%d:" % len(raw) + raw
    if isinstance(obj, bytes):
        return b"Y%d:" % len(obj) + obj
    if isinstance(obj, np.ndarray):
        raw = np.ascontiguousarray(obj).tobytes()
        return f"A{obj.dtype.str}{obj.shape}".encode() + b"%d:" % len(raw) + raw
    if isinstance(obj, tuple | list):
        return b"T%d(" % len(obj) + b"".join(encode(x) for x in obj) + b")"
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        items = [(f.name, getattr(obj, f.name)) for f in dataclasses.fields(obj)]
        return (
            f"D{type(obj).__qualname__}(".encode()
            + b"".join(encode(n) + encode(v) for n, v in items)
            + b")"
        )
    raise TypeError(f"cannot key on a {type(obj).__name__}")


def digest(*parts: object) -> str:
    """SHA-256 (hex) of :func:`encode` of ``parts``."""
    return hashlib.sha256(encode(parts)).hexdigest()


def freeze_arrays(obj: T) -> T:
    """Make ``obj`` (an array, a tuple of arrays, or a dataclass's array fields) read-only;
    returns ``obj``."""
    if isinstance(obj, np.ndarray):
        obj.setflags(write=False)
    elif isinstance(obj, tuple):
        for item in obj:
            freeze_arrays(item)
    elif dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        for field in dataclasses.fields(obj):
            value = getattr(obj, field.name)
            if isinstance(value, np.ndarray):
                value.setflags(write=False)
    return obj


_MEMOS: weakref.WeakSet[Memo] = weakref.WeakSet()  # every live memo, for clear_memos
_LRU_CACHES: list[Callable[[], None]] = []  # cache_clear of each cleared_with_memos function

F = TypeVar("F", bound=Callable[..., object])


def cleared_with_memos(cached: F) -> F:
    """Register a ``functools.lru_cache`` function (a file parsed once per content) so that
    :func:`clear_memos` empties it too; returns it unchanged. For the caches that key on
    text or a file's identity rather than on :func:`digest`."""
    _LRU_CACHES.append(cached.cache_clear)  # type: ignore[attr-defined]
    return cached


def clear_memos() -> None:
    """Forget everything this process keeps of its builds: every :class:`Memo`'s results and
    every :func:`cleared_with_memos` cache (tests that must build afresh)."""
    for memo in _MEMOS:
        memo.clear()
    for clear in _LRU_CACHES:
        clear()


class Memo(Generic[T]):
    """Results of one pure function in this process, under the :func:`digest` of its inputs.

    ``maxsize`` bounds the memory (the oldest entry goes first); the results are frozen with
    :func:`freeze_arrays`."""

    def __init__(self, maxsize: int = 16) -> None:
        self._maxsize = maxsize
        self._entries: dict[str, T] = {}
        _MEMOS.add(self)

    def get(self, key_parts: tuple, make: Callable[[], T]) -> T:
        """The result for ``key_parts``, made with ``make()`` the first time."""
        key = digest(*key_parts)
        hit = self._entries.get(key)
        if hit is None:
            hit = freeze_arrays(make())
            if len(self._entries) >= self._maxsize:
                self._entries.pop(next(iter(self._entries)))
            self._entries[key] = hit
        return hit

    def clear(self) -> None:
        """Forget every result (tests)."""
        self._entries.clear()

    def __len__(self) -> int:
        return len(self._entries)
