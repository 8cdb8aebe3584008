"""random_driver: /robot/odom (Odometry) -> /cmd_vel (Twist), random actions for data collection.

Answers every new odometry stamp once with a random Sphero (``robot: sphero``) or diff-drive
(``robot: diffdrive``, kept in the arena) action (``linear.x`` = u_forward,
``angular.z`` = u_turn), uniform in the bounds or nominal + noise, held a few steps, and replaced
by a return-to-centre action whenever the robot comes near a table edge (logic in
collect/random_driver.py). Works in lock-step (one command per step; a re-published stamp is
not answered twice) and in realtime (one command per odometry message; with no odometry it
sends nothing and the sphero_driver's command timeout stops the robot). /diagnostics counts the
steps, the steps the boundary rule drove and the repeated stamps; at shutdown it prints what it
sent. Ctrl-C and SIGTERM let the running callback finish (node_support/orderly_stop.py).
"""

from __future__ import annotations

import sys
from collections import Counter

from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rclpy.node import Node

from adnode_ros.collect.random_driver import RandomDriver, RandomDriverSettings
from adnode_ros.node_support import rclpy_messages as conv
from adnode_ros.node_support.orderly_stop import spin_until_signal, wait_for_acks
from adnode_ros.node_support.parameters import declare_settings, reject_unknown_parameters
from adnode_ros.node_support.runtime import (
    LOCKSTEP_QOS,
    diagnostic_array,
    diagnostics_publisher,
    run_node,
)
from adnode_ros.robots import get_robot


class RandomDriverNode(Node):
    """The random driver as a ROS node (see module docstring)."""

    def __init__(self, **node_kwargs) -> None:
        super().__init__("random_driver", **node_kwargs)
        self.settings = declare_settings(self, RandomDriverSettings)
        reject_unknown_parameters(self)
        self.spec = get_robot(self.settings.robot)
        self.driver = RandomDriver(self.settings)
        self.counts: Counter[str] = Counter({"steps": 0, "returning": 0, "repeated": 0})
        self.pub_cmd = self.create_publisher(Twist, "/cmd_vel", LOCKSTEP_QOS)
        self.pub_diag = diagnostics_publisher(self, self._publish_diagnostics)
        self.create_subscription(Odometry, "/robot/odom", self._on_odom, LOCKSTEP_QOS)
        self.get_logger().info(f"{self.settings.robot}: {self.settings.mode} actions held {self.settings.hold_steps} "
                               f"steps on table {self.driver.table}")

    def _on_odom(self, msg: Odometry) -> None:
        if self.pub_cmd.get_subscription_count() == 0:
            # nobody has matched /cmd_vel yet: a command now would be lost and, in lock-step,
            # the step with it; the bridge re-publishes the state until someone answers
            self.counts["held_no_subscriber"] += 1
            return
        step = self.driver.act(conv.stamp_ns(msg.header.stamp),
                               conv.state_from_odometry(self.spec, msg))
        if step is None:
            self.counts["repeated"] += 1
            return
        self.counts["steps"] += 1
        self.counts["returning"] += int(step.returning)
        self.pub_cmd.publish(conv.twist_from_action(self.spec, step.action))

    def destroy_node(self) -> None:
        """Let the subscribers acknowledge the last commands, print what was sent, then go."""
        wait_for_acks([self.pub_cmd])
        print(f"random_driver: sent /cmd_vel {self.counts['steps']}", file=sys.stderr,
              flush=True)
        super().destroy_node()

    def _publish_diagnostics(self) -> None:
        values = dict(self.counts, episodes=self.driver.episodes.episodes,
                      returning_now=self.driver.returning, mode=self.settings.mode)
        self.pub_diag.publish(diagnostic_array(self, DiagnosticStatus.OK, "ok", values,
                                               summary=True))


def main(args=None) -> int:
    """Entry point of the ``random_driver`` executable."""
    return run_node(RandomDriverNode, args, run=spin_until_signal)


if __name__ == "__main__":
    sys.exit(main())
