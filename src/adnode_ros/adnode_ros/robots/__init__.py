"""Per-platform facts: state layout, action bounds, env-factor labels, default settings.

``get_robot(name)`` returns the :class:`RobotSpec` of ``diffdrive``, ``quadrotor``, ``msd`` or
``sphero``.
"""

from adnode_ros.robots.registry import ROBOT_NAMES, get_robot
from adnode_ros.robots.spec import RobotSpec

__all__ = ["RobotSpec", "get_robot", "ROBOT_NAMES"]
