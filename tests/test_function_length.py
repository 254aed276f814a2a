"""No function of ``fesdiagram/`` or ``systems/`` is longer than 80 lines unless its docstring
says why (a paragraph starting ``Long:``, e.g. a compiled kernel kept in one piece for speed):
a long function is read as several jobs, and each job wants a name (``docs/architecture.md``).
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MAX_LINES = 80


def long_functions(source: str, name: str) -> list[str]:
    """``"<name>:<line> <function> (<n> lines)"`` of every function over :data:`MAX_LINES`
    lines (decorators excluded, docstring included) whose docstring gives no ``Long:`` reason."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if not isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            continue
        lines = node.end_lineno - node.lineno + 1  # type: ignore[operator]
        doc = ast.get_docstring(node) or ""
        if lines > MAX_LINES and "Long:" not in doc:
            found.append(f"{name}:{node.lineno} {node.name} ({lines} lines)")
    return found


def test_the_check_finds_a_long_function_without_a_reason() -> None:
    body = "\n".join(f"    x{i} = {i}" for i in range(MAX_LINES))
    plain = f'def f() -> None:\n    """What."""\n{body}\n'
    reasoned = f'def f() -> None:\n    """What.\n\n    Long: one compiled step.\n    """\n{body}\n'
    short = 'def f() -> None:\n    """What."""\n    return None\n'
    assert long_functions(plain, "m.py") == [f"m.py:1 f ({MAX_LINES + 2} lines)"]
    assert long_functions(reasoned, "m.py") == []
    assert long_functions(short, "m.py") == []


def test_no_function_is_over_80_lines_without_a_reason() -> None:
    found = []
    for package in ("fesdiagram", "systems"):
        for path in sorted((ROOT / package).rglob("*.py")):
            found += long_functions(path.read_text(encoding="utf-8"),
                                    str(path.relative_to(ROOT)))
    assert not found, "\n".join(found)
