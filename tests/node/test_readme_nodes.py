"""docs/nodes.md (the README links it) documents every node the package installs: each
parameter the node declares (its ``declare_settings`` calls) has a table row with its type and default and
no row names a parameter that does not exist; each fixed topic the node publishes or
subscribes is listed with its message type. So the docs cannot drift from the code."""

from __future__ import annotations

import ast
import importlib.util
import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
_spec = importlib.util.spec_from_file_location("node_params_table",
                                               REPO / "scripts/node_params_table.py")
npt = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(npt)

DOC = "docs/nodes.md"
PARAM_ROW = re.compile(r"^\| `([^`]+)` \| ([^|]+?) \| `(.*)` \| .* \|$")


def node_sections() -> dict[str, str]:
    """``### <name>`` subsections of the ``## Nodes`` section of docs/nodes.md, which the README
    links."""
    assert f"({DOC})" in (REPO / "README.md").read_text(), f"README.md does not link {DOC}"
    text = (REPO / DOC).read_text()
    match = re.search(r"^## Nodes\n(.*?)(?=^## |\Z)", text, re.MULTILINE | re.DOTALL)
    assert match, f"{DOC} has no '## Nodes' section"
    parts = re.split(r"^### (\S+)\n", match.group(1), flags=re.MULTILINE)
    return dict(zip(parts[1::2], parts[2::2], strict=True))


def fixed_topics(node: str) -> list[tuple[str, str]]:
    """(topic, message class name) of every create_publisher/create_subscription call with a
    literal topic in the node's source."""
    tree = ast.parse((npt.NODES_DIR / f"{node}.py").read_text())
    out = []
    for call in ast.walk(tree):
        if isinstance(call, ast.Call) and getattr(call.func, "attr", "") in (
                "create_publisher", "create_subscription") and len(call.args) >= 2 \
                and isinstance(call.args[1], ast.Constant) and isinstance(call.args[0], ast.Name):
            out.append((call.args[1].value, call.args[0].id))
    return out


@pytest.mark.parametrize("node", npt.node_names())
def test_every_parameter_of_the_node_is_in_its_readme_table(node):
    sections = node_sections()
    assert node in sections, f"{DOC} '## Nodes' has no '### {node}'"
    rows = {m.group(1): (m.group(2), m.group(3)) for line in sections[node].splitlines()
            if (m := PARAM_ROW.match(line))}
    declared = {name: (tp, default) for name, tp, default, _ in npt.param_rows(node)}
    assert declared or "no parameters of its own" in sections[node], \
        f"{node} declares no parameters (the scan of its source failed?)"
    missing = sorted(set(declared) - set(rows))
    stale = sorted(set(rows) - set(declared))
    assert not missing and not stale, (
        f"{DOC} {node}: missing rows {missing}, rows for undeclared parameters {stale}; "
        f"print the table with: scripts/node_params_table.py {node}")
    wrong = {n: (rows[n], declared[n]) for n in declared if rows[n] != declared[n]}
    assert not wrong, f"{DOC} {node}: (type, default) in the docs vs the code: {wrong}"


@pytest.mark.parametrize("node", npt.node_names())
def test_every_fixed_topic_of_the_node_is_listed_with_its_type(node):
    section = node_sections()[node]
    for topic, msg_type in fixed_topics(node):
        assert f"`{topic}`" in section, f"{DOC} {node}: topic {topic} not listed"
        assert re.search(rf"\b\w+/{msg_type}\b", section), \
            f"{DOC} {node}: message type {msg_type} of {topic} not listed"
