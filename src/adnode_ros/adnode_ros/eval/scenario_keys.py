"""Typed, key-checked reading of a scenario file's YAML mappings: every problem is a
:class:`ScenarioError` naming the file, the key and what was expected (eval/scenario.py builds
scenarios with it)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from adnode_ros.settings import SettingsError


class ScenarioError(SettingsError):
    """A scenario file is missing a key, has an unknown one or a value of the wrong kind."""


class KeyReader:
    """Typed access to one YAML mapping with errors that name the file and the key."""

    def __init__(self, source: str, mapping: Any, prefix: str = "") -> None:
        self.source = source
        self.prefix = prefix
        if not isinstance(mapping, dict):
            raise self.error("", "a mapping of keys to values", mapping)
        self.mapping = mapping
        self.used: set[str] = set()

    def key(self, name: str) -> str:
        return f"{self.prefix}{name}" if name else self.prefix.rstrip(".") or "(top level)"

    def error(self, name: str, expected: str, got: Any) -> ScenarioError:
        return ScenarioError(f"{self.source}: key {self.key(name)!r}: expected {expected}, "
                             f"got {got!r}")

    def has(self, name: str) -> bool:
        return name in self.mapping

    def raw(self, name: str, default: Any = ..., expected: str = "a value") -> Any:
        self.used.add(name)
        if name not in self.mapping:
            if default is ...:
                raise ScenarioError(f"{self.source}: missing key {self.key(name)!r} "
                                    f"({expected})")
            return default
        return self.mapping[name]

    def choice(self, name: str, choices: Sequence[str], default: Any = ...) -> str:
        value = self.raw(name, default, f"one of {', '.join(choices)}")
        if value not in choices:
            raise self.error(name, f"one of {', '.join(choices)}", value)
        return value

    def string(self, name: str, default: Any = ...) -> str:
        value = self.raw(name, default, "a string")
        if not isinstance(value, str):
            raise self.error(name, "a string", value)
        return value

    def number(self, name: str, default: Any = ..., positive: bool = False) -> float:
        expected = "a positive number" if positive else "a number"
        value = self.raw(name, default, expected)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or \
                not math.isfinite(value) or (positive and value <= 0):
            raise self.error(name, expected, value)
        return float(value)

    def integer(self, name: str, default: Any = ..., minimum: int = 0) -> int:
        expected = f"an integer >= {minimum}"
        value = self.raw(name, default, expected)
        if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
            raise self.error(name, expected, value)
        return value

    def boolean(self, name: str, default: Any = ...) -> bool:
        value = self.raw(name, default, "true or false")
        if not isinstance(value, bool):
            raise self.error(name, "true or false", value)
        return value

    def vector(self, name: str, length: int | None = None, default: Any = ...) -> tuple:
        expected = f"a list of {length} numbers" if length else "a list of numbers"
        value = self.raw(name, default, expected)
        ok = isinstance(value, (list, tuple)) and (length is None or len(value) == length) \
            and all(not isinstance(v, bool) and isinstance(v, (int, float)) for v in value)
        if not ok:
            raise self.error(name, expected, value)
        return tuple(float(v) for v in value)

    def matrix(self, name: str, width: int | Sequence[int]) -> tuple[tuple[float, ...], ...]:
        widths = (width,) if isinstance(width, int) else tuple(width)
        expected = f"a list of [{' or '.join(map(str, widths))} numbers] rows"
        value = self.raw(name, expected=expected)
        if not isinstance(value, list) or not value:
            raise self.error(name, expected, value)
        rows = []
        for i, row in enumerate(value):
            ok = isinstance(row, (list, tuple)) and len(row) in widths and all(
                not isinstance(v, bool) and isinstance(v, (int, float)) for v in row)
            if not ok:
                raise self.error(f"{name}[{i}]", f"a list of {' or '.join(map(str, widths))} "
                                 "numbers", row)
            rows.append(tuple(float(v) for v in row))
        return tuple(rows)

    def sub(self, name: str, default: Any = ...) -> KeyReader:
        return KeyReader(self.source, self.raw(name, default, "a mapping"),
                       f"{self.prefix}{name}.")

    def finish(self) -> None:
        """Raise on keys nobody read (typos)."""
        unknown = sorted(set(self.mapping) - self.used)
        if unknown:
            raise ScenarioError(f"{self.source}: unknown key(s) "
                                f"{', '.join(repr(self.key(k)) for k in unknown)}; known here: "
                                f"{', '.join(sorted(self.used))}")


def check_value(reader: KeyReader, name: str, expected: str, build, *args, **kwargs) -> Any:
    """``build(*args, **kwargs)``; a ValueError / TypeError becomes a ScenarioError on key
    ``name``."""
    try:
        return build(*args, **kwargs)
    except (ValueError, TypeError) as exc:
        raise ScenarioError(f"{reader.source}: key {reader.key(name)!r}: expected {expected}: "
                            f"{exc}") from exc
