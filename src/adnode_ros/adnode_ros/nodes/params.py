"""Declare a settings dataclass as ROS parameters (with descriptors) and read it back."""

from __future__ import annotations

import dataclasses
import typing
from typing import TypeVar

from rcl_interfaces.msg import ParameterDescriptor, ParameterType
from rclpy.exceptions import InvalidParameterTypeException, ParameterException
from rclpy.node import Node
from rclpy.parameter import Parameter

from adnode_ros.settings import SettingsError, coerce, field_types

T = TypeVar("T")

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
    """Declare every field of ``cls`` as parameter ``prefix + name`` with its doc as the
    descriptor, and return ``cls`` filled from the parameters.

    Raises SettingsError naming the parameter when an override has the wrong type, when the
    values are invalid for ``cls``, or when an override names no declared parameter.
    """
    types = field_types(cls)
    values = {}
    for f in dataclasses.fields(cls):
        name = prefix + f.name
        tp = types[f.name]
        descriptor = ParameterDescriptor(name=name, type=_ros_type(tp),
                                         description=f.metadata.get("doc", ""))
        default = list(f.default) if isinstance(f.default, tuple) else f.default
        if default == []:  # an empty list cannot tell rclpy its element type
            default = Parameter.Type(descriptor.type)
        try:
            param = node.declare_parameter(name, default, descriptor)
        except (InvalidParameterTypeException, ParameterException) as exc:
            raise SettingsError(f"node {node.get_name()}: parameter {name!r}: {exc}") from exc
        value = param.value
        if typing.get_origin(tp) is tuple:
            value = [] if value is None else list(value)
        values[f.name] = coerce(value, tp, f"node {node.get_name()}: parameter {name!r}")
    try:
        return cls(**values)
    except (TypeError, ValueError) as exc:
        raise SettingsError(f"node {node.get_name()}: {exc}") from exc


def reject_unknown_parameters(node: Node) -> None:
    """Raise SettingsError if a params file or ``-p`` override names a parameter the node
    did not declare (rclpy would otherwise ignore it silently)."""
    overrides = getattr(node, "_parameter_overrides", {}) or {}
    unknown = sorted(n for n in overrides
                     if not node.has_parameter(n) and n != "use_sim_time")
    if unknown:
        raise SettingsError(f"node {node.get_name()}: unknown parameter(s) {', '.join(unknown)}")
