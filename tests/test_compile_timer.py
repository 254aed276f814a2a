"""compile_timer: how long the per-step code took to compile in a run (reported on first runs)."""

from __future__ import annotations

from numba import njit

from fesdiagram.simulate import compile_timer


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
