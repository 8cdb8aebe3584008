"""Print the docs/nodes.md parameter table of a node from the settings dataclasses it declares
(nodes/<node>.py: its ``declare_settings`` calls), so the docs are written from the code;
tests/node/test_readme_nodes.py checks that docs/nodes.md holds every row.

    .venv/bin/python scripts/node_params_table.py sphero_driver [more nodes ...]
"""

from __future__ import annotations

import ast
import importlib
import sys
import typing
from pathlib import Path

from adnode_ros.settings import flat_fields

REPO = Path(__file__).resolve().parents[1]
NODES_DIR = REPO / "src/adnode_ros/adnode_ros/nodes"
SETUP = REPO / "src/adnode_ros/setup.py"


def node_names() -> list[str]:
    """Every node executable of setup.py's NODES table."""
    tree = ast.parse(SETUP.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Assign) and getattr(node.targets[0], "id", "") == "NODES":
            return list(ast.literal_eval(node.value))
    raise RuntimeError(f"{SETUP}: no NODES table")


def declared_settings(node: str) -> list[tuple[type, str]]:
    """(settings class, parameter prefix) of every ``declare_settings`` call in the node."""
    tree = ast.parse((NODES_DIR / f"{node}.py").read_text())
    module = importlib.import_module(f"adnode_ros.nodes.{node}")
    out = []
    for call in ast.walk(tree):
        if isinstance(call, ast.Call) and getattr(call.func, "id", "") == "declare_settings":
            cls = getattr(module, call.args[1].id)
            arg = call.args[2] if len(call.args) > 2 else next(
                (k.value for k in call.keywords if k.arg == "prefix"), None)
            prefix = "" if arg is None else \
                arg.value if isinstance(arg, ast.Constant) else getattr(module, arg.id)
            out.append((cls, prefix))
    return out


def type_name(tp) -> str:
    """bool, int, float, string or a list of them, as docs/nodes.md writes parameter types."""
    if typing.get_origin(tp) is tuple:
        return f"{type_name(typing.get_args(tp)[0])}[]"
    return {str: "string"}.get(tp, tp.__name__)


def default_text(value) -> str:
    """A default as a params file writes it (YAML flow)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, tuple):
        return "[" + ", ".join(default_text(v) for v in value) + "]"
    return repr(value)


def param_rows(node: str) -> list[tuple[str, str, str, str]]:
    """(name, type, default, description) of every parameter the node declares."""
    rows = []
    for cls, prefix in declared_settings(node):
        for name, tp, default, doc in flat_fields(cls):   # a section's as <section>.<field>
            rows.append((prefix + name, type_name(tp), default_text(default), doc))
    return rows


def markdown_row(row: tuple[str, str, str, str]) -> str:
    """One table row: | `name` | type | `default` | description |."""
    name, tp, default, doc = row
    return f"| `{name}` | {tp} | `{default}` | {doc.replace('|', '/')} |"


def markdown_table(node: str) -> str:
    """The node's parameter table."""
    lines = ["| parameter | type | default | description (units) |", "| --- | --- | --- | --- |"]
    return "\n".join(lines + [markdown_row(r) for r in param_rows(node)])


if __name__ == "__main__":
    for name in sys.argv[1:] or node_names():
        print(f"### {name}\n\n{markdown_table(name)}\n")
