"""Per-platform facts: state layout, action bounds, env-factor labels, default settings.

``get_robot(name)`` returns the :class:`RobotSpec` of ``diffdrive``, ``quadrotor``, ``msd`` or
``sphero``.
"""

from adnode_ros.robots.spec import RobotSpec, get_robot, ROBOT_NAMES

__all__ = ["RobotSpec", "get_robot", "ROBOT_NAMES"]
