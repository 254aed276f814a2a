"""The import graph of ``fesdiagram/`` and ``systems/`` has no cycle, counting imports inside
functions (a function-level import only hides a cycle until the function runs), and
``systems/`` never imports ``fesdiagram/`` (blocks know nothing of scenarios).

The graph is read from the source (``ast``), not by importing: every ``import`` and
``from ... import`` statement anywhere in a module is an edge to the project module it names
(``from package import name`` is an edge to ``package.name`` when that is a module, else to the
package).
"""

from __future__ import annotations

from pathlib import Path

from systems.plant.swing_fit_store import module_imports

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("fesdiagram", "systems")


def _modules() -> dict[str, Path]:
    """Dotted module name -> file, for every module of the two packages."""
    found: dict[str, Path] = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            found[".".join(parts)] = path
    return found


def _graph() -> dict[str, set[str]]:
    modules = _modules()
    return {name: module_imports(name, path, modules) for name, path in modules.items()}


def _find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle as a list of modules (first == last), or None (iterative depth-first search)."""
    colour: dict[str, int] = dict.fromkeys(graph, 0)  # 0 new, 1 on the stack, 2 done
    for start in sorted(graph):
        if colour[start]:
            continue
        stack: list[tuple[str, list[str]]] = [(start, sorted(graph[start]))]
        colour[start] = 1
        while stack:
            node, todo = stack[-1]
            if not todo:
                colour[node] = 2
                stack.pop()
                continue
            nxt = todo.pop()
            if colour[nxt] == 1:
                path = [n for n, _ in stack]
                return [*path[path.index(nxt) :], nxt]
            if colour[nxt] == 0:
                colour[nxt] = 1
                stack.append((nxt, sorted(graph[nxt])))
    return None


def test_walker_finds_a_planted_cycle() -> None:
    # The search itself must see a cycle when there is one (a -> b -> c -> a), and only then.
    assert _find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _find_cycle({"a": {"b"}, "b": {"c"}, "c": set()}) is None


def test_walker_counts_imports_inside_functions() -> None:
    # scenario loading must not import a builder, even lazily: the graph has to see the
    # function-level imports (the diagram builder imports its blocks inside functions).
    graph = _graph()
    assert "systems.safety_supervisor" in graph["fesdiagram.builders.controller"]


def test_no_import_cycle() -> None:
    cycle = _find_cycle(_graph())
    assert cycle is None, "import cycle: " + " -> ".join(cycle or [])


def test_systems_never_imports_fesdiagram() -> None:
    graph = _graph()
    bad = sorted(
        f"{m} -> {t}"
        for m, targets in graph.items()
        if m.startswith("systems")
        for t in targets
        if t.startswith("fesdiagram")
    )
    assert not bad, bad


def _closure(graph: dict[str, set[str]], start: str) -> set[str]:
    seen: set[str] = set()
    todo = [start]
    while todo:
        for nxt in graph[todo.pop()]:
            if nxt not in seen:
                seen.add(nxt)
                todo.append(nxt)
    return seen


BUILDERS = (
    "fesdiagram.builders.controller", "fesdiagram.builders.diagram", "fesdiagram.builders.station"
)


def test_loading_a_scenario_imports_no_builder() -> None:
    # docs/architecture.md: scenario -> plan -> builders, never back; loading (and the plan it
    # makes to check the blocks' values) reaches no builder, station or runner, even lazily.
    reached = _closure(_graph(), "fesdiagram.scenario.loading")
    bad = sorted(
        m
        for m in reached
        if m in BUILDERS
        or m.startswith(("fesdiagram.builders.stations", "fesdiagram.runs.realtime"))
        or m in ("fesdiagram.runs.core", "fesdiagram.runs.simulate", "fesdiagram.runs.replay")
    )
    assert not bad, bad
    # and what it does reach is the scenario's own modules and the blocks
    assert "fesdiagram.scenario.plan" in reached and "systems.safety_supervisor" in reached


def test_analysis_needs_only_the_log_reader() -> None:
    # the analysis layer reads logs with numpy alone: no scenario, no builder, no block. The
    # one exception is a numpy-only definition shared with a block: the swing-profile features
    # (MX1, MTC, MX2) that the walker's swing fit and the validation report must agree on.
    # fesdiagram.yaml_reading is the project's YAML reader (yaml and errors only): the analysis
    # parses the log's scenario_yaml with it.
    graph = _graph()
    allowed = {
        "fesdiagram", "fesdiagram.errors", "fesdiagram.logs", "fesdiagram.yaml_reading",
        "systems", "systems.clearance_profile",
    }
    bad = sorted(
        f"{m} -> {t}"
        for m, targets in graph.items()
        if m.startswith("fesdiagram.analysis")
        for t in targets
        if not t.startswith("fesdiagram.analysis") and t not in allowed
    )
    assert not bad, bad
