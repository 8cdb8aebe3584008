"""The package's floors (docs/architecture.md, "Floors"): no module imports from a floor above
its own, control/ and training/ (one floor) never import each other, and there is no import
circle between modules. Walks every import statement of the package, lazy ones included."""

from __future__ import annotations

import ast
import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
PACKAGE = REPO / "src" / "adnode_ros" / "adnode_ros"
ARCHITECTURE = REPO / "docs" / "architecture.md"


def read_floors(text: str) -> tuple[tuple[str, ...], ...]:
    """The ```floors block of docs/architecture.md: one floor a line, from the top down, the
    rooms (a folder or a top-level module) of a floor separated by spaces."""
    blocks = re.findall(r"^```floors\n(.*?)^```", text, flags=re.S | re.M)
    assert len(blocks) == 1, "docs/architecture.md must hold exactly one ```floors block"
    return tuple(tuple(line.split()) for line in blocks[0].splitlines() if line.strip())


FLOORS = read_floors(ARCHITECTURE.read_text(encoding="utf-8"))
FLOOR = {room: i for i, rooms in enumerate(FLOORS) for room in rooms}
#: Rooms on one floor that must not import each other.
APART = {frozenset(("control", "training"))}


def module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def imports() -> dict[str, set[str]]:
    """{module: the adnode_ros modules it imports}."""
    modules = {module_name(p): p for p in PACKAGE.rglob("*.py")}
    out: dict[str, set[str]] = {}
    for name, path in modules.items():
        found = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and node.module and node.level == 0 \
                    and node.module.split(".")[0] == "adnode_ros":
                for alias in node.names:   # ``from pkg import module`` names a module
                    sub = f"{node.module}.{alias.name}"
                    found.add(sub if sub in modules else node.module)
            elif isinstance(node, ast.Import):
                found |= {a.name for a in node.names if a.name.split(".")[0] == "adnode_ros"}
        out[name] = {m for m in found if m in modules and m != name}
    return out


def room(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else None


def test_every_room_is_on_a_floor():
    rooms = {room(m) for m in imports()} - {None}
    assert rooms <= set(FLOOR), sorted(rooms - set(FLOOR))


def test_every_floor_names_a_room_that_exists():
    present = {p.stem if p.is_file() else p.name for p in PACKAGE.iterdir()
               if (p.is_dir() and (p / "__init__.py").is_file())
               or (p.suffix == ".py" and p.stem != "__init__")}
    assert set(FLOOR) <= present, sorted(set(FLOOR) - present)


def test_no_module_imports_from_a_floor_above_its_own():
    wrong = []
    for module, targets in imports().items():
        here = room(module)
        for target in targets:
            there = room(target)
            if here is None or there is None or here == there:
                continue
            if FLOOR[there] < FLOOR[here] or frozenset((here, there)) in APART:
                wrong.append(f"{module} -> {target}")
    assert not wrong, wrong


def test_no_import_circle():
    edges = imports()
    state: dict[str, int] = {}
    circles = []

    def visit(node: str, stack: list[str]) -> None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(edges[node]):
            if state.get(nxt) == 1:
                circles.append(stack[stack.index(nxt):] + [nxt])
            elif nxt not in state:
                visit(nxt, stack)
        stack.pop()
        state[node] = 2

    for module in sorted(edges):
        if module not in state:
            visit(module, [])
    assert not circles, circles[:5]
