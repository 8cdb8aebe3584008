"""state_estimator: /robot/pose (PoseStamped) -> /robot/odom (nav_msgs/Odometry, REP-105).

Finite differences over the tracked poses (perception/state_estimator.py): one odometry message
per control step, stamped with that frame's stamp, carrying the diff-drive state
[x, y, θ, ẋ, ẏ, ω] (twist in base_link); on a repeated stamp (lock-step re-publish) the stored
odometry of that stamp is published again. /diagnostics counts every event (published,
republished, buffered, out of order, non-finite, a pose orientation that is not a unit quaternion:
``rejected_pose_quaternion``), the episodes and the velocity fallbacks.
"""

from __future__ import annotations

import sys
from collections import Counter

from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node

from adnode_ros.node_support import rclpy_messages as conv
from adnode_ros.node_support.parameters import declare_settings, reject_unknown_parameters
from adnode_ros.node_support.runtime import (
    LOCKSTEP_QOS,
    diagnostic_array,
    diagnostics_publisher,
    run_node,
)
from adnode_ros.perception.state_estimator import (
    EVENT_NON_FINITE,
    EVENT_OUT_OF_ORDER,
    EVENTS,
    StateEstimator,
    StateEstimatorSettings,
)
from adnode_ros.robots import get_robot
from adnode_ros.robots.frames import quat_xyzw_to_yaw
from adnode_ros.stamps import TimingWindow

#: Counter key of a pose whose stamp is not a time (negative, nanosec >= 1e9): dropped.
INVALID_STAMP = "invalid_stamp"
#: Counter key of a pose whose orientation is not a unit quaternion (non-finite, zero or a norm
#: outside 1 ± 1e-3): dropped like a lost pose.
REJECTED_QUATERNION = "rejected_pose_quaternion"
#: The state layout the estimator fills ([x, y, θ, ẋ, ẏ, ω]).
ROBOT = "diffdrive"
LOG_THROTTLE_S = 5.0


class StateEstimatorNode(Node):
    """The finite-difference estimator as a ROS node (see module docstring)."""

    def __init__(self, **node_kwargs) -> None:
        super().__init__("state_estimator", **node_kwargs)
        self.settings = declare_settings(self, StateEstimatorSettings)
        reject_unknown_parameters(self)
        self.spec = get_robot(ROBOT)
        self.estimator = StateEstimator(self.settings)
        self.counts: Counter[str] = Counter({e: 0 for e in (*EVENTS, REJECTED_QUATERNION)})
        #: Wall time of the latest pose callbacks (estimate and publish), s.
        self.callback_s = TimingWindow("callback")
        self.pub_odom = self.create_publisher(Odometry, "/robot/odom", LOCKSTEP_QOS)
        self.pub_diag = diagnostics_publisher(self, self._publish_diagnostics)
        self.create_subscription(PoseStamped, "/robot/pose", self._on_pose, LOCKSTEP_QOS)

    def _on_pose(self, msg: PoseStamped) -> None:
        with self.callback_s.timed():
            self._estimate(msg)

    def _estimate(self, msg: PoseStamped) -> None:
        if not conv.valid_stamp(msg.header.stamp):
            self.counts[INVALID_STAMP] += 1
            return
        p = msg.pose.position
        stamp = conv.stamp_ns(msg.header.stamp)
        try:
            q = conv.check_pose_quaternion(msg.pose.orientation)
        except ValueError as exc:   # dropped like a lost pose
            self.counts[REJECTED_QUATERNION] += 1
            self.get_logger().warn(f"pose at {stamp} ns rejected: {exc}",
                                   throttle_duration_sec=LOG_THROTTLE_S)
            return
        estimate, event = self.estimator.add_pose(stamp, p.x, p.y, quat_xyzw_to_yaw(q))
        self.counts[event] += 1
        if event in (EVENT_OUT_OF_ORDER, EVENT_NON_FINITE):
            self.get_logger().warn(f"pose at {stamp} ns rejected: {event}",
                                   throttle_duration_sec=LOG_THROTTLE_S)
        if estimate is not None:
            self.pub_odom.publish(conv.odometry(self.spec, estimate.state, estimate.stamp_ns))

    def _publish_diagnostics(self) -> None:
        rejected = self.counts[EVENT_OUT_OF_ORDER] + self.counts[EVENT_NON_FINITE] + \
            self.counts[INVALID_STAMP] + self.counts[REJECTED_QUATERNION]
        level = DiagnosticStatus.WARN if rejected else DiagnosticStatus.OK
        values = dict(self.counts, episodes=self.estimator.episodes,
                      velocity_fallbacks=self.estimator.velocity_fallbacks,
                      mode=self.settings.mode)
        values.update(self.callback_s.values())
        self.pub_diag.publish(diagnostic_array(self, level, "ok" if not rejected else
                                               f"{rejected} poses rejected", values,
                                               summary=True))


def main(args=None) -> int:
    """Entry point of the ``state_estimator`` executable."""
    return run_node(StateEstimatorNode, args)


if __name__ == "__main__":
    sys.exit(main())
