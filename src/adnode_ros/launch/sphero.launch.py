"""ros2 launch adnode_ros sphero.launch.py [record:=true] [part:=robot|planner]

The same nodes, params files and parameter overrides as ``adnode graph sphero``
(adnode_ros/graph.py, GRAPHS["sphero"]); needs a full ROS 2 install (launch, launch_ros), a
camera and a Sphero BOLT over Bluetooth (BlueZ; name it with toy_name in sphero_driver.yaml).
"""

from adnode_ros.graph import launch_description


def generate_launch_description():
    """The launch description of the sphero graph."""
    return launch_description("sphero")
