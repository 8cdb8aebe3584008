"""The package's shape (docs/architecture.md): nodes/ holds one module per installed executable
and nothing else; no function over 80 lines and no module over 600 lines (data/bag_io.py
aside: its docstring says why)."""

from __future__ import annotations

import ast
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
PACKAGE = REPO / "src" / "adnode_ros" / "adnode_ros"
MAX_FUNCTION_LINES = 80
MAX_MODULE_LINES = 600
#: Modules allowed to be longer, each with the reason in its docstring.
LONG_MODULES = {"data/bag_io.py"}


def installed_nodes() -> dict[str, str]:
    tree = ast.parse((REPO / "src" / "adnode_ros" / "setup.py").read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Assign) and getattr(node.targets[0], "id", "") == "NODES":
            return ast.literal_eval(node.value)
    raise AssertionError("setup.py has no NODES table")


def test_nodes_holds_exactly_the_installed_executables():
    nodes = installed_nodes()
    assert all(target == f"adnode_ros.nodes.{name}:main" for name, target in nodes.items())
    modules = {p.stem for p in (PACKAGE / "nodes").glob("*.py")} - {"__init__"}
    assert modules == set(nodes), (sorted(modules - set(nodes)), sorted(set(nodes) - modules))


def test_no_long_functions_or_modules():
    long = []
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE).as_posix()
        text = path.read_text(encoding="utf-8")
        if text.count("\n") > MAX_MODULE_LINES and rel not in LONG_MODULES:
            long.append(f"{rel}: {text.count(chr(10))} lines")
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                n = node.end_lineno - node.lineno + 1
                if n > MAX_FUNCTION_LINES:
                    long.append(f"{rel}:{node.lineno} {node.name}: {n} lines")
    assert not long, long


def test_one_ros_domain_fixture_in_the_tests():
    """tests/conftest.py's ``domain`` is the only fixture handing out a ROS domain."""
    found = []
    for path in sorted((REPO / "tests").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.FunctionDef) and "domain" in node.name and any(
                    "fixture" in ast.unparse(d) for d in node.decorator_list):
                found.append(f"{path.relative_to(REPO)}:{node.name}")
    assert found == ["tests/conftest.py:domain"], found
