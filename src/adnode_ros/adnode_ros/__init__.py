"""adnode_ros: AD-NODE adaptive dynamics learning with neural ODEs inside MPPI, for ROS 2.

Everything in this package except :mod:`adnode_ros.nodes` and :mod:`adnode_ros.node_support` is
ROS-free and imports without rclpy.
"""

__version__ = "0.1.0"
