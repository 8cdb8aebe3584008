"""live_view: the running graph in Foxglove over its WebSocket protocol (viewer/live.py).

Subscribes to the graph's topics (viewer.live.SUBSCRIBED; each as serialized CDR, so a
forwarded message is not decoded and encoded again) and serves them, with the derived
/view/trail, /view/camera, /view/planner and /view/latent, on ``ws://host:port``: open it in
Foxglove (Open connection → Foxglove WebSocket) with docs/viewer/foxglove_<robot>.json. It
publishes nothing into the graph. The planner's rollouts come from /mppi/rollouts
(``mppi_planner`` with ``publish_rollouts``; ``adnode graph --view`` turns it on).
"""

from __future__ import annotations

import sys
from dataclasses import replace

from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

from adnode_ros.node_support.model_location import ModelLocation, node_checkpoint
from adnode_ros.node_support.parameters import declare_settings, reject_unknown_parameters
from adnode_ros.node_support.runtime import message_class, run_node
from adnode_ros.viewer.live import SUBSCRIBED, LiveView
from adnode_ros.viewer.settings import LiveViewSettings

#: Best effort, newest few: a slow viewer drops frames, it never holds the graph back.
VIEW_QOS = QoSProfile(depth=5, history=HistoryPolicy.KEEP_LAST,
                      reliability=ReliabilityPolicy.BEST_EFFORT)


class LiveViewNode(Node):
    """The live view as a ROS node (see module docstring)."""

    def __init__(self, **node_kwargs) -> None:
        super().__init__("live_view", **node_kwargs)
        settings = declare_settings(self, LiveViewSettings)
        location = declare_settings(self, ModelLocation)
        reject_unknown_parameters(self)
        if settings.model_path:   # looked up as the planner's (share/, the checkout)
            settings = replace(settings, model_path=str(
                node_checkpoint(self, settings.model_path, location)))
        self.settings = settings
        self.view = LiveView(settings)
        self.server = self.view.serve()
        for topic, msgtype in SUBSCRIBED.items():
            self.create_subscription(message_class(msgtype), topic,
                                     lambda cdr, t=topic: self.view.on_message(t, cdr),
                                     VIEW_QOS, raw=True)
        self.get_logger().info(f"serving the graph on ws://{self.settings.host}:"
                               f"{self.server.port} (Foxglove: Open connection → Foxglove "
                               "WebSocket)")

    def destroy_node(self) -> bool:
        self.server.stop()
        return super().destroy_node()


def main(args=None) -> int:
    """Entry point of the ``live_view`` executable."""
    return run_node(LiveViewNode, args)


if __name__ == "__main__":
    sys.exit(main())
