"""Declare a settings dataclass as ROS parameters (with descriptors) and read it back, naming
the params file a bad parameter came from (the shipped models and bags a params file names:
node_support/model_location.py)."""

from __future__ import annotations

import sys
import typing
from typing import TypeVar

from rcl_interfaces.msg import ParameterDescriptor, ParameterType
from rclpy.exceptions import InvalidParameterTypeException, ParameterException
from rclpy.node import Node
from rclpy.parameter import Parameter

from adnode_ros.settings import (
    SettingsError,
    coerce,
    flat_fields,
    from_mapping,
    read_ros_params_file,
    read_yaml,
)

T = TypeVar("T")

#: The command line the node's context was initialised with (set by ``run_node``); errors
#: name the params file a bad parameter came from.
_command_line: list[str] | None = None


def use_command_line(argv: list[str] | None) -> None:
    """Remember the arguments given to ``rclpy.init`` (None: ``sys.argv``)."""
    global _command_line
    _command_line = list(argv) if argv is not None else None


def params_files(argv: list[str]) -> list[str]:
    """The ``--params-file`` paths among the ``--ros-args`` of ``argv``, in order."""
    files, in_ros_args = [], False
    for i, arg in enumerate(argv):
        if arg == "--ros-args":
            in_ros_args = True
        elif arg == "--":
            in_ros_args = False
        elif in_ros_args and arg == "--params-file" and i + 1 < len(argv):
            files.append(argv[i + 1])
    return files


def check_params_files(argv: list[str]) -> None:
    """SettingsError naming the first ``--params-file`` of ``argv`` that cannot be read, is not
    YAML or is not laid out as ``{node: {ros__parameters: {...}}}`` (checked before rcl reads
    them, so the error is one line, not rcl's log plus a traceback)."""
    for path in params_files(argv):
        doc = read_yaml(path, "params file")
        if not isinstance(doc, dict) or not all(
                isinstance(v, dict) and isinstance(v.get("ros__parameters"), dict)
                for v in doc.values()):
            raise SettingsError(f"{path}: a params file maps node names to "
                                "{ros__parameters: {...}} mappings")


def _flat(params: dict, prefix: str = "") -> set[str]:
    out: set[str] = set()
    for key, value in params.items():
        if isinstance(value, dict):
            out |= _flat(value, f"{prefix}{key}.")
        else:
            out.add(f"{prefix}{key}")
    return out


def origin(node: Node, names: list[str]) -> str:
    """``"<params file>: "`` naming the last params file that sets any of ``names`` for
    ``node`` (later files win, as in rcl), or "" when they came from ``-p`` overrides."""
    argv = _command_line if _command_line is not None else sys.argv
    found = ""
    for path in params_files(argv):
        try:
            if _flat(read_ros_params_file(path, node.get_name())) & set(names):
                found = path
        except SettingsError:
            continue
    return f"{found}: " if found else ""

_PARAM_TYPES = {bool: ParameterType.PARAMETER_BOOL, int: ParameterType.PARAMETER_INTEGER,
                float: ParameterType.PARAMETER_DOUBLE, str: ParameterType.PARAMETER_STRING}
_ARRAY_TYPES = {float: ParameterType.PARAMETER_DOUBLE_ARRAY,
                int: ParameterType.PARAMETER_INTEGER_ARRAY,
                str: ParameterType.PARAMETER_STRING_ARRAY, bool: ParameterType.PARAMETER_BOOL_ARRAY}


def _ros_type(tp) -> int:
    if typing.get_origin(tp) is tuple:
        return _ARRAY_TYPES[typing.get_args(tp)[0]]
    return _PARAM_TYPES[tp]


def declare_settings(node: Node, cls: type[T], prefix: str = "") -> T:
    """Declare every parameter of ``cls`` (a section's fields as ``<section>.<field>``,
    settings.flat_fields) as parameter ``prefix + name`` with its doc as the descriptor, and
    return ``cls`` filled from the parameters.

    Raises SettingsError naming the parameter when an override has the wrong type, when the
    values are invalid for ``cls``, or when an override names no declared parameter.
    """
    values = {}
    for field_name, tp, field_default, doc in flat_fields(cls):
        name = prefix + field_name
        descriptor = ParameterDescriptor(name=name, type=_ros_type(tp), description=doc)
        default = list(field_default) if isinstance(field_default, tuple) else field_default
        if default == []:  # an empty list cannot tell rclpy its element type
            default = Parameter.Type(descriptor.type)
        try:
            param = node.declare_parameter(name, default, descriptor)
        except (InvalidParameterTypeException, ParameterException) as exc:
            raise SettingsError(f"{origin(node, [name])}node {node.get_name()}: parameter "
                                f"{name!r}: {exc}") from exc
        value = param.value
        if typing.get_origin(tp) is tuple:
            value = [] if value is None else list(value)
        values[field_name] = coerce(value, tp, f"{origin(node, [name])}node "
                                    f"{node.get_name()}: parameter {name!r}")
    return from_mapping(cls, values, source=f"node {node.get_name()}")


def reject_unknown_parameters(node: Node) -> None:
    """Raise SettingsError if a params file or ``-p`` override names a parameter the node
    did not declare (rclpy would otherwise ignore it silently)."""
    overrides = getattr(node, "_parameter_overrides", {}) or {}
    unknown = sorted(n for n in overrides
                     if not node.has_parameter(n) and n != "use_sim_time")
    if unknown:
        raise SettingsError(f"{origin(node, unknown)}node {node.get_name()}: unknown "
                            f"parameter(s) {', '.join(unknown)}")
