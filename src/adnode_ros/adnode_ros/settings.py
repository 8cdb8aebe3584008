"""Frozen settings dataclasses from YAML or plain mappings, with clear errors.

Every settings class is a frozen dataclass whose fields carry a ``doc`` in their metadata
(``setting(default, "what it is, units")``). The same class is filled from a ROS params file
(``{node: {ros__parameters: {...}}}``), from declared ROS parameters
(node_support/parameters.py) or from keyword arguments, and an unknown key or a value of the wrong type is an error naming the
source and the key.
"""

from __future__ import annotations

import dataclasses
import math
import typing
from pathlib import Path
from typing import Any, TypeVar

import yaml

T = TypeVar("T")


class SettingsError(ValueError):
    """A settings source holds an unknown key, a value of the wrong type or bad YAML."""


def yaml_problem(exc: yaml.YAMLError) -> str:
    """A YAML error on one line: what is wrong and where (line, column)."""
    problem, mark = getattr(exc, "problem", None), getattr(exc, "problem_mark", None)
    if problem and mark is not None:
        return f"{problem} at line {mark.line + 1}, column {mark.column + 1}"
    return " ".join(str(exc).split())


def read_yaml(path: str | Path, what: str, error: type[SettingsError] = SettingsError) -> Any:
    """The document of the YAML file ``path`` (the one reader of every settings, params,
    scenario, layout and calibration file; rosbag2's metadata.yaml has its own in data/).
    ``error`` (SettingsError or a subclass) names the file and ``what`` it is when it cannot be
    read, and the line and column when it is not YAML."""
    path = Path(path)
    try:
        return yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise error(f"{path}: cannot read {what}: {exc}") from exc
    except yaml.YAMLError as exc:
        raise error(f"{path}: not valid YAML: {yaml_problem(exc)}") from exc


def setting(default: Any, doc: str, **kwargs) -> Any:
    """A dataclass field with a default and a one-line description (units included)."""
    return dataclasses.field(default=default, metadata={"doc": doc, **kwargs})


def field_types(cls) -> dict[str, Any]:
    """Resolved type of every field of the settings class ``cls``."""
    hints = typing.get_type_hints(cls)
    return {f.name: hints[f.name] for f in dataclasses.fields(cls)}


def is_section(tp: Any) -> bool:
    """Whether the field type ``tp`` is a settings class of its own (a section: its fields are
    the parameters ``<field>.<name>``, e.g. one critic's weights)."""
    return isinstance(tp, type) and dataclasses.is_dataclass(tp)


def flat_fields(cls, prefix: str = "") -> list[tuple[str, Any, Any, str]]:
    """(parameter name, type, default, doc) of every parameter of ``cls``, a section's fields
    named ``<section>.<field>`` (as ROS names nested parameters), in field order."""
    out = []
    types = field_types(cls)
    for f in dataclasses.fields(cls):
        if is_section(types[f.name]):
            out += flat_fields(types[f.name], f"{prefix}{f.name}.")
        else:
            out.append((prefix + f.name, types[f.name], f.default, f.metadata.get("doc", "")))
    return out


def _nested(mapping: dict[Any, Any], sections: set[str]) -> dict[Any, Any]:
    """``mapping`` with each dotted key of a section (``goal_critic.w_velocity``: a ``-p``
    override, a declared ROS parameter) folded into that section's mapping
    (``{goal_critic: {w_velocity: …}}``: a params file's layout); other keys as they are."""
    out: dict[Any, Any] = {}
    for key, value in mapping.items():
        head, _, rest = key.partition(".") if isinstance(key, str) else (key, "", "")
        if rest and head in sections and isinstance(out.get(head, {}), dict):
            out[head] = {**out.get(head, {}), rest: value}
        elif key in sections and isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = {**value, **out[key]}
        else:
            out[key] = value
    return out


def coerce(value: Any, tp: Any, where: str) -> Any:
    """Check ``value`` against the field type ``tp`` (bool, int, float, str, tuple[float, ...],
    tuple[int, ...], tuple[str, ...]) and return it converted; SettingsError otherwise."""
    origin = typing.get_origin(tp)
    if origin is tuple:
        item = typing.get_args(tp)[0]
        if not isinstance(value, (list, tuple)):
            raise SettingsError(f"{where}: expected a list of {item.__name__}, got {value!r}")
        return tuple(coerce(v, item, f"{where}[{i}]") for i, v in enumerate(value))
    if tp is bool:
        if not isinstance(value, bool):
            raise SettingsError(f"{where}: expected true/false, got {value!r}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise SettingsError(f"{where}: expected an integer, got {value!r}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise SettingsError(f"{where}: expected a number, got {value!r}")
        if math.isnan(float(value)):
            raise SettingsError(f"{where}: NaN is not a valid value")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise SettingsError(f"{where}: expected a string, got {value!r}")
        return value
    raise SettingsError(f"{where}: unsupported settings type {tp!r}")


def from_mapping(cls: type[T], mapping: dict[str, Any], source: str = "settings",
                 prefix: str = "") -> T:
    """Build ``cls`` from ``mapping``; unknown keys and ill-typed values raise SettingsError.
    A section field (:func:`is_section`) takes a mapping of its own or dotted keys
    (``goal.w_velocity``); ``prefix`` names the section being read in errors."""
    types = field_types(cls)
    if not isinstance(mapping, dict):
        what = f"section {prefix.rstrip('.')!r}" if prefix else "parameters"
        raise SettingsError(f"{source}: expected a mapping of {what}, got {mapping!r}")
    mapping = _nested(mapping, {k for k, tp in types.items() if is_section(tp)})
    unknown = sorted((k for k in mapping if k not in types), key=str)
    if unknown:
        names = ", ".join(prefix + k if isinstance(k, str) and k.isprintable() and k else repr(k)
                          for k in unknown)
        raise SettingsError(f"{source}: unknown parameter(s) {names}; "
                            f"known: {', '.join(prefix + k for k in types)}")
    values = {k: from_mapping(types[k], v, source, f"{prefix}{k}.") if is_section(types[k])
              else coerce(v, types[k], f"{source}: parameter {prefix + k!r}")
              for k, v in mapping.items()}
    try:
        return cls(**values)
    except (TypeError, ValueError) as exc:
        raise SettingsError(f"{source}: {exc}") from exc


def as_flat_params(settings: Any) -> dict[str, Any]:
    """The parameters of a settings object by their ROS names (a section's fields as
    ``<section>.<field>``; tuples as lists), e.g. as ``-p`` overrides or a params file."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(settings):
        value = getattr(settings, f.name)
        if is_section(type(value)):
            out.update({f"{f.name}.{k}": v for k, v in as_flat_params(value).items()})
        else:
            out[f.name] = list(value) if isinstance(value, tuple) else value
    return out


def read_ros_params_file(path: str | Path, node_name: str) -> dict[str, Any]:
    """The ``ros__parameters`` of ``node_name`` (or of ``/**``) in a ROS 2 params file."""
    path = Path(path)
    doc = read_yaml(path, "params file")
    if not isinstance(doc, dict):
        raise SettingsError(f"{path}: a params file maps node names to ros__parameters")
    params: dict[str, Any] = {}
    for key in ("/**", node_name, f"/{node_name}"):
        entry = doc.get(key)
        if entry is None:
            continue
        if not isinstance(entry, dict) or not isinstance(entry.get("ros__parameters"), dict):
            raise SettingsError(f"{path}: entry {key!r} has no ros__parameters mapping")
        params.update(entry["ros__parameters"])
    return params


def from_ros_params_file(cls: type[T], path: str | Path, node_name: str) -> T:
    """Build ``cls`` from the params file's section for ``node_name`` (ROS layout)."""
    return from_mapping(cls, read_ros_params_file(path, node_name), source=str(path))


#: config/ of the source tree (beside the package).
SOURCE_CONFIG = Path(__file__).resolve().parents[1] / "config"


def package_config_dir() -> Path:
    """config/ of the source tree, else share/adnode_ros/config of an installed package (the
    params files, presets, scenarios and layouts)."""
    if SOURCE_CONFIG.is_dir():
        return SOURCE_CONFIG
    from ament_index_python.packages import get_package_share_directory
    return Path(get_package_share_directory("adnode_ros")) / "config"
