"""compile_timer: how long the per-step code took to compile in a run (reported on first runs)."""

from __future__ import annotations

from numba import njit

from fesdiagram.runs.compile_report import compile_note, compile_timer


def test_counts_compilation_and_not_calls_of_compiled_code() -> None:
    @njit
    def square(x: float) -> float:
        return x * x

    with compile_timer() as first:
        assert square(3.0) == 9.0  # compiles here: a fresh function, no cache
    with compile_timer() as again:
        assert square(4.0) == 16.0  # same signature: already compiled
    # compiling even a one-line function takes milliseconds; calling it takes microseconds
    assert first[0] > 1e-3
    assert again[0] == 0.0


def test_note_only_when_something_compiled() -> None:
    assert compile_note(0.0) is None  # everything came from the cache
    note = compile_note(12.34)
    assert note is not None and "12.3 s" in note and "cached" in note
