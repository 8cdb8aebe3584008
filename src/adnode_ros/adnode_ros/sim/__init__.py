"""ROS-free simulators behind one interface (:class:`adnode_ros.sim.base.Simulator`).

``make_simulator(robot, **options)`` builds the diff-drive (MuJoCo), quadrotor or
mass-spring-damper simulator by robot name.
"""

from adnode_ros.sim.base import Simulator, make_simulator

__all__ = ["Simulator", "make_simulator"]
