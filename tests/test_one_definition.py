"""Each block parameter's default is stated once, in its block (``systems/``), never again in
``fesdiagram/``: the scenario embeds the blocks' own config dataclasses instead of copies.

The check reads the source (``ast``): in ``fesdiagram/``, no dataclass field that has the name
of a block parameter may have a literal default, and no call of a block's ``*Params`` or
``*Config`` class may pass a literal for one of its parameters (a literal there restates, or
silently changes, the block's own default).
"""

from __future__ import annotations

import ast
import dataclasses
import typing
from pathlib import Path

from fesdiagram.scenario.schema import BLOCK_SECTIONS, Scenario

ROOT = Path(__file__).resolve().parents[1]
BLOCK_MODULES = (
    "assist_as_needed",
    "clearance_estimator",
    "gait_phase",
    "safety_supervisor",
    "stimulation_gate",
    "stimulator_sink",
    "trapezoid",
)
"""The control blocks of ``systems/`` whose parameters a scenario sets."""
OTHER_MEANINGS = {"seed"}
"""Field names a block shares with an unrelated setting: the scenario's and the analysis' own
``seed`` (the gates' seeds are derived from the scenario's, never defaulted)."""


def _is_dataclass(node: ast.ClassDef) -> bool:
    for dec in node.decorator_list:
        target = dec.func if isinstance(dec, ast.Call) else dec
        if (isinstance(target, ast.Name) and target.id == "dataclass") or (
            isinstance(target, ast.Attribute) and target.attr == "dataclass"
        ):
            return True
    return False


def _is_literal(node: ast.expr | None) -> bool:
    if isinstance(node, ast.UnaryOp):
        node = node.operand
    return isinstance(node, ast.Constant) and not isinstance(node.value, str | type(None))


def _block_fields() -> dict[str, set[str]]:
    """Parameter/config class name -> its field names, for every block module."""
    found: dict[str, set[str]] = {}
    for module in BLOCK_MODULES:
        tree = ast.parse((ROOT / "systems" / f"{module}.py").read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.ClassDef) and _is_dataclass(node):
                if node.name.endswith(("Params", "Config")):
                    found[node.name] = {
                        item.target.id
                        for item in node.body
                        if isinstance(item, ast.AnnAssign) and isinstance(item.target, ast.Name)
                    }
    return found


def restated_defaults(source: str, where: str, blocks: dict[str, set[str]]) -> list[str]:
    """Places in ``source`` where a block parameter's value is stated as a literal."""
    names = set().union(*blocks.values()) - OTHER_MEANINGS
    problems: list[str] = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.ClassDef) and _is_dataclass(node):
            for item in node.body:
                if (
                    isinstance(item, ast.AnnAssign)
                    and isinstance(item.target, ast.Name)
                    and item.target.id in names
                    and _is_literal(item.value)
                ):
                    problems.append(f"{where}:{item.lineno} {node.name}.{item.target.id}")
        if isinstance(node, ast.Call):
            func = node.func
            name = func.id if isinstance(func, ast.Name) else getattr(func, "attr", "")
            for kw in node.keywords:
                if name in blocks and kw.arg in blocks[name] and _is_literal(kw.value):
                    problems.append(f"{where}:{kw.value.lineno} {name}({kw.arg}=...)")
    return problems


def test_the_check_sees_a_restated_default() -> None:
    # What the scenario module held before issue 14: a copy of the controller's gains.
    blocks = _block_fields()
    copy = "@dataclass\nclass AssistAsNeededConfig:\n    kp_us_per_mm: float = 25.0\n"
    assert restated_defaults(copy, "old.py", blocks) == [
        "old.py:3 AssistAsNeededConfig.kp_us_per_mm"
    ]
    call = "TrapezoidParams(u_thr_us=u, u_max_us=v, ramp_up_s=0.1)\n"
    assert restated_defaults(call, "x.py", blocks) == ["x.py:1 TrapezoidParams(ramp_up_s=...)"]
    # A value taken from elsewhere (a variable, the block's own constant) is not a restatement.
    assert restated_defaults("TrapezoidParams(ramp_up_s=cfg.ramp_up_s)\n", "y.py", blocks) == []


def test_no_block_default_is_stated_outside_its_block() -> None:
    blocks = _block_fields()
    problems: list[str] = []
    for path in sorted((ROOT / "fesdiagram").rglob("*.py")):
        problems += restated_defaults(path.read_text(), str(path.relative_to(ROOT)), blocks)
    assert not problems, problems


def test_scenario_sections_are_the_blocks_own_configs() -> None:
    hints = typing.get_type_hints(Scenario)
    for section in BLOCK_SECTIONS:
        config = hints[section]
        # Defined in the block's module, with a validate() of its own.
        assert config.__module__.startswith("systems."), (section, config.__module__)
        assert dataclasses.is_dataclass(config) and callable(config.validate)
        # The scenario's default section is the block's default config, field for field.
        assert getattr(Scenario(), section) == config()
