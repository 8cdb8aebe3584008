"""The platforms by name: :func:`get_robot` imports the one module asked for (each platform
module imports :mod:`adnode_ros.robots.spec` for :class:`RobotSpec`; this registry sits above them,
so no import circle)."""

from __future__ import annotations

from adnode_ros.robots.spec import RobotSpec

ROBOT_NAMES = ("diffdrive", "quadrotor", "msd", "sphero")


def get_robot(name: str) -> RobotSpec:
    """Return the spec of a platform by name; ValueError naming the choices otherwise."""
    if name == "diffdrive":
        from adnode_ros.robots.diffdrive import SPEC
    elif name == "quadrotor":
        from adnode_ros.robots.quadrotor import SPEC
    elif name == "msd":
        from adnode_ros.robots.msd import SPEC
    elif name == "sphero":
        from adnode_ros.robots.sphero import SPEC
    else:
        raise ValueError(f"unknown robot {name!r}; choose one of {', '.join(ROBOT_NAMES)}")
    return SPEC
