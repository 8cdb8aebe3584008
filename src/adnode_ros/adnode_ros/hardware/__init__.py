"""Real robots behind the ROS graph, without ROS: the Sphero BOLT's command mapping
(sphero_commands.py), its Bluetooth link through spherov2 (sphero_link.py) and the driver
logic of the ``sphero_driver`` node (sphero_driver_core.py)."""
