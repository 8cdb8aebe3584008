"""texture_labeler: /robot/pose (PoseStamped) + a texture layout file -> /sim/env_factors.

Publishes, for every pose, the Sphero's privileged factor as sensor_msgs/JointState (``name`` =
[``friction``], ``position`` = [the coefficient assigned to the texture under the robot],
stamped with the pose's stamp), so a bag pairs each /robot/odom state with its label by stamp
(the estimator stamps odometry with the frame's stamp; logic in perception/texture_labeler.py).
A pose older than the newest labelled (a lock-step re-publish of earlier frames) is skipped, so
the output's stamps never decrease. /diagnostics counts the labels per texture, the poses off
the table and the skipped ones.
"""

from __future__ import annotations

import sys
from collections import Counter

from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from sensor_msgs.msg import JointState

from adnode_ros.node_support import rclpy_messages as conv
from adnode_ros.node_support.parameters import declare_settings, reject_unknown_parameters
from adnode_ros.node_support.runtime import (
    LOCKSTEP_QOS,
    diagnostic_array,
    diagnostics_publisher,
    run_node,
)
from adnode_ros.perception.texture_labeler import TextureLabeler, TextureLabelerSettings

LOG_THROTTLE_S = 5.0


class TextureLabelerNode(Node):
    """The texture labeler as a ROS node (see module docstring)."""

    def __init__(self, **node_kwargs) -> None:
        super().__init__("texture_labeler", **node_kwargs)
        self.settings = declare_settings(self, TextureLabelerSettings)
        reject_unknown_parameters(self)
        self.labeler = TextureLabeler(self.settings)
        self.counts: Counter[str] = Counter({"labels": 0, "off_table": 0, "rejected": 0,
                                             "older_skipped": 0})
        self.pub_env = self.create_publisher(JointState, "/sim/env_factors", LOCKSTEP_QOS)
        self.pub_diag = diagnostics_publisher(self, self._publish_diagnostics)
        self.create_subscription(PoseStamped, "/robot/pose", self._on_pose, LOCKSTEP_QOS)
        self.get_logger().info(f"layout {self.labeler.layout.name}: textures "
                               f"{dict(self.labeler.layout.friction)}")

    def _on_pose(self, msg: PoseStamped) -> None:
        p = msg.pose.position
        stamp = conv.stamp_ns(msg.header.stamp)
        try:
            label = self.labeler.label_stamped(stamp, p.x, p.y)
        except ValueError as exc:
            self.counts["rejected"] += 1
            self.get_logger().warn(f"pose rejected: {exc}", throttle_duration_sec=LOG_THROTTLE_S)
            return
        if label is None:
            self.counts["older_skipped"] += 1
            return
        self.counts["labels"] += 1
        self.counts[f"texture_{label.texture}"] += 1
        if not label.on_table:
            self.counts["off_table"] += 1
            self.get_logger().warn(f"robot off the table at ({p.x:.3f}, {p.y:.3f}) m",
                                   throttle_duration_sec=LOG_THROTTLE_S)
        self.pub_env.publish(conv.joint_state(self.labeler.labels, label.env_factors, stamp))

    def _publish_diagnostics(self) -> None:
        bad = self.counts["off_table"] + self.counts["rejected"]
        level = DiagnosticStatus.WARN if bad else DiagnosticStatus.OK
        message = "ok" if not bad else f"{self.counts['off_table']} poses off the table, " \
            f"{self.counts['rejected']} rejected"
        self.pub_diag.publish(diagnostic_array(self, level, message,
                                               dict(self.counts, layout=self.labeler.layout.name),
                                               summary=True))


def main(args=None) -> int:
    """Entry point of the ``texture_labeler`` executable."""
    return run_node(TextureLabelerNode, args)


if __name__ == "__main__":
    sys.exit(main())
