"""mppi_planner: /robot/odom + /robot/latent (+ /goal_pose, /plan) -> /cmd_vel or /cmd.

MPPI over a learned dynamics model (any checkpoint, ``model_path``), one command per odometry
stamp matched with the latent of the same stamp; lock-step (a watchdog answers a step still
missing its odometry or latent with the safe command) or realtime (odometry staleness). The
decisions are control/planner_session.py's (the rules, NaN/Inf and quaternion rejections, the
jump guard); this node adapts the messages. A goal or path outside ±``goal_limit_m`` (or not
finite) is rejected (``rejected_tasks``) and the current task kept. Also publishes
/robot/planned_path (the optimal rollout, nav_msgs/Path in ``odom``), with ``publish_rollouts``
/mppi/rollouts (a subset of the step's sampled rollouts coloured by cost, MarkerArray, every
``rollouts_every`` planned steps) and /diagnostics with the processing time of every step.
The task is the ``task`` parameter until a /goal_pose (goal / hover) or /plan (diff-drive or
Sphero path) arrives.
"""

from __future__ import annotations

import sys

import numpy as np
import torch
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped, Twist, TwistStamped
from nav_msgs.msg import Odometry, Path
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from visualization_msgs.msg import MarkerArray

from adnode_ros.control.mppi import MPPISettings
from adnode_ros.control.planner_core import SOURCE_SAFE, PlannerNodeSettings, check_goal
from adnode_ros.control.planner_session import LOG_THROTTLE_S, Answer, PlannerSession
from adnode_ros.control.tasks import goal_pose_task, make_critic
from adnode_ros.data.marker_cdr import rollout_markers_cdr
from adnode_ros.data.messages import joint_fields_to_latent
from adnode_ros.dynamics import CheckpointError, load_model
from adnode_ros.node_support import rclpy_messages as conv
from adnode_ros.node_support.model_location import ModelLocation, node_checkpoint
from adnode_ros.node_support.parameters import declare_settings, reject_unknown_parameters
from adnode_ros.node_support.runtime import (
    LOCKSTEP_QOS,
    diagnostic_array,
    diagnostics_publisher,
    run_node,
    wall_now_s,
    wall_timer,
)
from adnode_ros.robots import get_robot
from adnode_ros.settings import SettingsError

#: Watchdog checks per lock-step wait period.
WATCHDOG_CHECKS_PER_WAIT = 10
PATH_FRAME = "odom"


class MPPIPlanner(Node):
    """The MPPI planner as a ROS node (see module docstring)."""

    def __init__(self, **node_kwargs) -> None:
        super().__init__("mppi_planner", **node_kwargs)
        self.mppi_settings = declare_settings(self, MPPISettings)
        self.settings = declare_settings(self, PlannerNodeSettings)
        location = declare_settings(self, ModelLocation)
        reject_unknown_parameters(self)
        s, ms = self.settings, self.mppi_settings
        torch.set_num_threads(s.threads)
        self.model_dir = node_checkpoint(self, s.model_path, location)
        try:
            model = load_model(self.model_dir, robot=ms.robot, device=ms.torch_device)
            critic = make_critic(ms, s.task, s.goal_values())
        except (CheckpointError, ValueError) as exc:
            raise SettingsError(f"node {self.get_name()}: {exc}") from exc
        self.model = model.to(dtype=ms.torch_dtype)
        self.spec = get_robot(ms.robot)
        qos = LOCKSTEP_QOS
        # subscriptions before publishers (as latent_inference: announced before we are seen)
        self.create_subscription(Odometry, "/robot/odom", self._on_odom, qos)
        self.create_subscription(JointState, "/robot/latent", self._on_latent, qos)
        self.create_subscription(PoseStamped, "/goal_pose", self._on_goal, qos)
        self.create_subscription(Path, "/plan", self._on_plan, qos)
        if self.spec.command_topic == "/cmd_vel":
            self.pub_cmd = self.create_publisher(Twist, "/cmd_vel", qos)
        else:
            self.pub_cmd = self.create_publisher(TwistStamped, self.spec.command_topic, qos)
        self.pub_path = self.create_publisher(Path, "/robot/planned_path", qos)
        self.pub_rollouts = self.create_publisher(MarkerArray, "/mppi/rollouts", qos) \
            if s.publish_rollouts else None
        self.pub_diag = diagnostics_publisher(self, self._publish_summary, qos)
        self.session = PlannerSession(s, ms, self.model, critic,
                                      lambda: self.pub_cmd.get_subscription_count() > 0,
                                      wall_now_s, self.get_logger())
        if self.session.lockstep:
            self.create_subscription(Clock, "/clock", self._on_clock, qos)
            wall_timer(self, s.lockstep_wait_s / WATCHDOG_CHECKS_PER_WAIT, self._watchdog)
        else:
            self.create_timer(self.spec.dt, self._check_staleness)   # on the node clock
        self.get_logger().info(
            f"{s.mode} planner for {ms.robot}, task {s.task}, model {self.model.kind} from "
            f"{self.model_dir}; N {ms.num_samples}, H {ms.horizon}, command on "
            f"{self.spec.command_topic}")

    # -- inputs -----------------------------------------------------------------------------
    def _invalid_stamp(self, msg, what: str) -> bool:
        if conv.valid_stamp(msg.header.stamp):
            return False
        self.session.invalid_stamp()
        self.get_logger().warn(f"{what} dropped: stamp {msg.header.stamp} is not a time",
                               throttle_duration_sec=LOG_THROTTLE_S)
        return True

    def _on_odom(self, msg: Odometry) -> None:
        self.session.received["odom"] += 1
        if self._invalid_stamp(msg, "odometry"):
            return
        state, rejected = None, None
        try:
            state = conv.checked_state_from_odometry(self.spec, msg)
        except ValueError as exc:   # NaN/Inf or not a unit quaternion: counted by reason
            reason = conv.rejection_reason(exc)
            what = ("non-finite odometry" if reason == conv.REJECTED_NON_FINITE
                    else "odometry orientation is not a unit quaternion")
            rejected = (reason, f"{what}: {exc}")
        self._publish(self.session.odometry(conv.stamp_ns(msg.header.stamp), state,
                                            self.get_clock().now().nanoseconds, rejected))

    def _on_latent(self, msg: JointState) -> None:
        self.session.received["latent"] += 1
        if self._invalid_stamp(msg, "latent"):
            return
        try:
            z, complete = joint_fields_to_latent(msg.name, msg.position, self.model.nz)
            problem = ""
        except ValueError as exc:
            z, complete, problem = None, False, str(exc)
        self._publish(self.session.latent(conv.stamp_ns(msg.header.stamp), z, complete,
                                          problem))

    def _on_clock(self, msg: Clock) -> None:
        self.session.clock(conv.stamp_ns(msg.clock))

    def _on_goal(self, msg: PoseStamped) -> None:
        self.session.received["goal"] += 1
        p = msg.pose.position
        self._set_task(*goal_pose_task(self.spec.name, (p.x, p.y, p.z)))

    def _on_plan(self, msg: Path) -> None:
        self.session.received["plan"] += 1
        points = np.array([[ps.pose.position.x, ps.pose.position.y] for ps in msg.poses])
        self._set_task("path", (), points)

    def _set_task(self, task: str, goal: tuple[float, ...], waypoints=None) -> None:
        try:
            if waypoints is None:
                check_goal(goal, self.settings.goal_limit_m, f"{task} goal")
            else:
                check_goal(waypoints, self.settings.goal_limit_m, "path")
            self.session.core.set_critic(make_critic(self.mppi_settings, task, goal,
                                                     waypoints))
        except ValueError as exc:
            self.session.task_rejected()
            self.get_logger().error(f"task {task} rejected: {exc}")
            return
        self.get_logger().info(f"new task: {task} "
                               + (f"goal {np.round(goal, 3).tolist()}" if goal else
                                  f"{len(waypoints)} waypoints"))

    def _watchdog(self) -> None:
        self._publish(self.session.watchdog())

    def _check_staleness(self) -> None:
        self._publish(self.session.staleness(self.get_clock().now().nanoseconds))

    # -- outputs ----------------------------------------------------------------------------
    def _publish(self, answers: list[Answer]) -> None:
        for answer in answers:
            command, stamp = answer.command, answer.stamp_ns
            if self.spec.command_topic == "/cmd_vel":
                self.pub_cmd.publish(conv.twist_from_action(self.spec, command.action))
            else:
                self.pub_cmd.publish(conv.twist_stamped(self.spec, command.action, stamp))
            if command.trajectory is not None and self.settings.publish_planned_path:
                self.pub_path.publish(conv.planned_path(self.spec, command.trajectory, stamp,
                                                        PATH_FRAME))
            if command.rollouts is not None and self.pub_rollouts is not None:
                self.pub_rollouts.publish(rollout_markers_cdr(   # CDR bytes: see the module
                    self.spec, command.rollouts, command.rollout_costs, command.trajectory,
                    stamp, PATH_FRAME))
            if answer.diagnostics is not None:
                level = DiagnosticStatus.WARN if command.source == SOURCE_SAFE \
                    else DiagnosticStatus.OK
                self.pub_diag.publish(diagnostic_array(self, level, command.reason or "ok",
                                                       answer.diagnostics))

    def _publish_summary(self) -> None:
        level = DiagnosticStatus.WARN if self.session.counts[SOURCE_SAFE] \
            else DiagnosticStatus.OK
        self.pub_diag.publish(diagnostic_array(self, level, self.session.last_note or "ok",
                                               self.session.summary(), summary=True))


def main(args=None) -> int:
    """Entry point of the ``mppi_planner`` executable."""
    return run_node(MPPIPlanner, args)


if __name__ == "__main__":
    sys.exit(main())
