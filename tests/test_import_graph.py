"""The import graph of ``fesdiagram/`` and ``systems/`` has no cycle, counting imports inside
functions (a function-level import only hides a cycle until the function runs), ``systems/``
never imports ``fesdiagram/`` (blocks know nothing of scenarios), and every ``fesdiagram``
module imports only the layers ``docs/architecture.md`` allows its layer (the table "Allowed
imports", read from the document itself, so the document and the rule cannot drift apart).

The graph is read from the source (``ast``), not by importing: every ``import`` and
``from ... import`` statement anywhere in a module is an edge to the project module it names
(``from package import name`` is an edge to ``package.name`` when that is a module, else to the
package).
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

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


# ------------------------------------------------------------------------------ the layer rule

ARCHITECTURE = ROOT / "docs" / "architecture.md"


def allowed_imports(text: str) -> tuple[dict[str, tuple[str, ...]], dict[str, set[str]]]:
    """The table "Allowed imports" of ``docs/architecture.md``: ``{layer: module prefixes}``
    and ``{layer: layers and systems modules it may import}``."""
    section = text.split("### Allowed imports", 1)[1].split("\n## ", 1)[0]
    rows = [line for line in section.splitlines()
            if line.startswith("| ") and not line.startswith("| layer ")]
    modules: dict[str, tuple[str, ...]] = {}
    allowed: dict[str, set[str]] = {}
    for row in rows:
        layer, prefixes, imports = (c.strip() for c in row.strip("|").split("|"))
        modules[layer] = tuple(re.findall(r"`([\w.]+)`", prefixes))
        names = {x.strip().strip("`") for x in imports.split(",")} - {"—", ""}
        allowed[layer] = names | {layer}
    return modules, allowed


def layer_of(module: str, modules: dict[str, tuple[str, ...]]) -> str | None:
    """The layer a module belongs to (the longest matching prefix: a package's modules are its
    layer's; the root package ``fesdiagram`` is only its own ``__init__``), ``systems`` for a
    block, None for a ``fesdiagram`` module the table does not place."""
    if module == "systems" or module.startswith("systems."):
        return "systems"
    best = None
    for layer, prefixes in modules.items():
        for prefix in prefixes:
            inside = prefix != "fesdiagram" and module.startswith(prefix + ".")
            if module == prefix or inside:
                if best is None or len(prefix) > len(best[1]):
                    best = (layer, prefix)
    return None if best is None else best[0]


def layer_violations(
    graph: dict[str, set[str]], modules: dict[str, tuple[str, ...]], allowed: dict[str, set[str]]
) -> list[str]:
    """``"importer -> imported (layer a may not import layer b)"`` for every edge the table
    does not allow, and every ``fesdiagram`` module that belongs to no layer."""
    bad: list[str] = []
    for module, targets in sorted(graph.items()):
        if not module.startswith("fesdiagram"):
            continue
        layer = layer_of(module, modules)
        if layer is None:
            bad.append(f"{module}: in no layer of docs/architecture.md")
            continue
        for target in sorted(targets):
            other = layer_of(target, modules)
            ok = other in allowed[layer] or (
                other == "systems"
                and any(target == a or target.startswith(a + ".") for a in allowed[layer])
            )
            if not ok:
                bad.append(f"{module} -> {target} ({layer} may not import {other})")
    return bad


def test_the_layer_table_is_read_from_the_document() -> None:
    modules, allowed = allowed_imports(ARCHITECTURE.read_text())
    # every package of fesdiagram/ is a layer, and the log format is below the scenario
    packages = {p.name for p in (ROOT / "fesdiagram").iterdir() if (p / "__init__.py").is_file()}
    assert packages - {"data"} <= {m.split(".")[1] for ms in modules.values() for m in ms
                                   if "." in m}
    assert "scenario" not in allowed["logs"]  # a log is read without the scenario layer
    assert allowed["base"] == {"base"}
    assert allowed["analysis"] == {"analysis", "base", "logs", "systems.clearance_profile"}
    assert layer_of("fesdiagram.yaml_reading", modules) == "base"
    assert layer_of("fesdiagram.runs.realtime.runner", modules) == "runs"


def test_the_layer_rule_finds_a_planted_violation() -> None:
    # the checker must see what it is for: an upward import (the log reader importing the
    # scenario loader), a lab procedure importing a study, a block module the layer may not
    # use, and a module outside every layer; and a clean graph must pass
    modules, allowed = allowed_imports(ARCHITECTURE.read_text())
    clean = {
        "fesdiagram.logs.read": {"fesdiagram.errors"},
        "fesdiagram.lab.recording": {"fesdiagram.runs.realtime.runner", "systems.shoe"},
        "fesdiagram.analysis.cycles": {"fesdiagram.logs", "systems.clearance_profile"},
    }
    assert layer_violations(clean, modules, allowed) == []
    planted = {
        **clean,
        "fesdiagram.logs.read": {"fesdiagram.errors", "fesdiagram.scenario.loading"},
        "fesdiagram.lab.session": {"fesdiagram.studies.protocol"},
        "fesdiagram.analysis.metrics": {"systems.safety_supervisor"},
        "fesdiagram.helpers": set(),
    }
    assert layer_violations(planted, modules, allowed) == [
        "fesdiagram.analysis.metrics -> systems.safety_supervisor (analysis may not import "
        "systems)",
        "fesdiagram.helpers: in no layer of docs/architecture.md",
        "fesdiagram.lab.session -> fesdiagram.studies.protocol (lab may not import studies)",
        "fesdiagram.logs.read -> fesdiagram.scenario.loading (logs may not import scenario)",
    ]


def test_each_layer_imports_only_what_the_architecture_allows() -> None:
    modules, allowed = allowed_imports(ARCHITECTURE.read_text())
    bad = layer_violations(_graph(), modules, allowed)
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("layer", ["logs", "analysis", "scenario"])
def test_the_lower_layers_reach_no_builder_or_runner_even_lazily(layer: str) -> None:
    # transitively, not only directly: what the log reader, the analysis and the scenario
    # loader import never pulls in a Diagram builder, a station or a runner
    graph = _graph()
    start = [m for m in graph if m == f"fesdiagram.{layer}" or m.startswith(f"fesdiagram.{layer}.")]
    reached = set().union(*(_closure(graph, m) for m in start))
    assert not {m for m in reached
                if m.startswith(("fesdiagram.builders", "fesdiagram.runs", "fesdiagram.lab"))}
