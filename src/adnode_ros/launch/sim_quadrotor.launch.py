"""ros2 launch adnode_ros sim_quadrotor.launch.py [record:=true] [part:=robot|planner]

The same nodes, params files and parameter overrides as ``adnode graph sim_quadrotor``
(adnode_ros/graph.py, GRAPHS["sim_quadrotor"]); needs a full ROS 2 install (launch, launch_ros).
"""

from adnode_ros.graph import launch_description


def generate_launch_description():
    """The launch description of the sim_quadrotor graph."""
    return launch_description("sim_quadrotor")
