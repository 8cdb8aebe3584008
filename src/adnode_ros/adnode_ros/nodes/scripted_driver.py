"""scripted_driver: drives the diff-drive robot to a goal with the turn-then-drive controller on
/sim/ground_truth, one /cmd_vel per new state stamp (lock-step friendly), and records the run.

When the goal is reached (``goal_tolerance``) or ``max_steps`` have been answered it publishes
the safe command, writes ``record_path`` (.npz: stamps_ns, states) if set, and exits 0.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

import numpy as np
import rclpy
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rclpy.node import Node

from adnode_ros.control.scripted import TurnThenDrive, TurnThenDriveSettings
from adnode_ros.nodes import conversions as conv
from adnode_ros.nodes.common import LOCKSTEP_QOS, run_node
from adnode_ros.nodes.params import declare_settings, reject_unknown_parameters
from adnode_ros.robots import get_robot
from adnode_ros.settings import setting


@dataclass(frozen=True)
class ScriptedDriverSettings:
    """Run limits of the scripted driver."""

    max_steps: int = setting(150, "answer at most this many states, then stop")
    goal_tolerance: float = setting(0.01, "stop when this close to the goal, m")
    record_path: str = setting("", "write stamps and states here (.npz) when done")


class ScriptedDriver(Node):
    """Turn-then-drive on ground truth (see module docstring)."""

    def __init__(self) -> None:
        super().__init__("scripted_driver")
        self.settings = declare_settings(self, ScriptedDriverSettings)
        self.controller = TurnThenDrive(declare_settings(self, TurnThenDriveSettings,
                                                         prefix="controller."))
        reject_unknown_parameters(self)
        self.spec = get_robot("diffdrive")
        self.pub = self.create_publisher(Twist, "/cmd_vel", LOCKSTEP_QOS)
        self.create_subscription(Odometry, "/sim/ground_truth", self._on_truth, LOCKSTEP_QOS)
        self.stamps: list[int] = []
        self.states: list[np.ndarray] = []
        self.done = False

    def _on_truth(self, msg: Odometry) -> None:
        stamp = conv.stamp_ns(msg.header.stamp)
        if self.done or (self.stamps and stamp <= self.stamps[-1]):
            return  # lock-step re-publish or a late message: answer each stamp once
        state = conv.state_from_odometry(self.spec, msg)
        self.stamps.append(stamp)
        self.states.append(state)
        goal = np.array(self.controller.s.goal)
        reached = np.hypot(*(state[:2] - goal)) <= self.settings.goal_tolerance
        if reached or len(self.stamps) > self.settings.max_steps:
            self.pub.publish(conv.twist_from_action(self.spec, self.spec.safe_action))
            self._finish("goal reached" if reached else "step limit")
            return
        self.pub.publish(conv.twist_from_action(self.spec, self.controller(state)))

    def _finish(self, why: str) -> None:
        self.done = True
        if self.settings.record_path:
            np.savez(self.settings.record_path, stamps_ns=np.array(self.stamps),
                     states=np.array(self.states))
        final = self.states[-1]
        self.get_logger().info(f"{why} after {len(self.stamps) - 1} steps at "
                               f"({final[0]:.4f}, {final[1]:.4f}) m")
        rclpy.try_shutdown()


def main(args=None) -> int:
    """Entry point of the ``scripted_driver`` executable."""
    return run_node(ScriptedDriver, args)


if __name__ == "__main__":
    sys.exit(main())
