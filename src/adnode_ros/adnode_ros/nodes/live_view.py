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
import time
from dataclasses import replace

from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

from adnode_ros.node_support.model_location import ModelLocation, node_checkpoint
from adnode_ros.node_support.orderly_stop import StopFlag, spin_until_signal
from adnode_ros.node_support.parameters import declare_settings, reject_unknown_parameters
from adnode_ros.node_support.runtime import message_class, run_node
from adnode_ros.viewer.live import SUBSCRIBED, LiveView
from adnode_ros.viewer.settings import LiveViewSettings

#: Best effort, the newest message only (the planner's per-step /diagnostics: the last 10): the
#: view takes what has arrived view_hz times a second (:func:`spin_at_view_rate`), so a faster
#: graph costs it nothing more, and it never holds a publisher back.
VIEW_QOS = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                      reliability=ReliabilityPolicy.BEST_EFFORT)
DIAGNOSTICS_QOS = QoSProfile(depth=10, history=HistoryPolicy.KEEP_LAST,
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
        self.taken = 0
        for topic, msgtype in SUBSCRIBED.items():
            self.create_subscription(message_class(msgtype), topic,
                                     lambda cdr, t=topic: self._take(t, cdr),
                                     DIAGNOSTICS_QOS if topic == "/diagnostics" else VIEW_QOS,
                                     raw=True)
        self.get_logger().info(f"serving the graph on ws://{self.settings.host}:"
                               f"{self.server.port} (Foxglove: Open connection → Foxglove "
                               "WebSocket)")

    def _take(self, topic: str, cdr: bytes) -> None:
        self.taken += 1
        self.view.on_message(topic, cdr)

    def destroy_node(self) -> bool:
        self.server.stop()
        return super().destroy_node()


def spin_at_view_rate(node: LiveViewNode) -> None:
    """Every 1 / ``view_hz`` s take what has arrived (each subscription's newest message, the
    QoS depth), then sleep, until SIGINT or SIGTERM (node_support/orderly_stop.py)."""
    period = 1.0 / node.settings.view_hz

    def take_what_arrived(executor: SingleThreadedExecutor, flag: StopFlag) -> None:
        started = time.monotonic()
        before = -1
        while node.taken != before and not flag.count:   # until nothing more is ready
            before = node.taken
            executor.spin_once(timeout_sec=0.0)
        time.sleep(max(0.0, period - (time.monotonic() - started)))

    spin_until_signal(node, step=take_what_arrived)


def main(args=None) -> int:
    """Entry point of the ``live_view`` executable."""
    return run_node(LiveViewNode, args, run=spin_at_view_rate)


if __name__ == "__main__":
    sys.exit(main())
