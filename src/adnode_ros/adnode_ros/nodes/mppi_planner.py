"""mppi_planner: /robot/odom + /robot/latent (+ /goal_pose, /plan) -> /cmd_vel or /cmd.

MPPI over a learned dynamics model (any checkpoint, ``model_path``), one command per odometry
stamp, matched with the latent of the same stamp (control/planner_loop.py):

* lock-step: a command only for a step not yet answered (``/cmd`` stamped with that
  odometry's stamp); a watchdog on the wall clock publishes the safe command once, with a
  diagnostic, when a step's odometry or latent is still missing after 2·``lockstep_wait_s``
  (steps are heard of from /clock, odometry or latent) and marks the step answered; later
  messages for an answered stamp are ignored. While the graph starts up, a step is not
  answered before the command topic has a subscriber (a command sent earlier would be lost
  and the step with it, stalling the loop) and the watchdog waits for the first latent (so
  the first step is not answered with the safe command because a node is still loading).
* realtime: one command per odometry message; a timer at the control rate on the node clock
  (sim time with ``use_sim_time``) only checks staleness: when the newest answered odometry
  is older than ``odom_timeout_s`` it publishes the safe command.

Warm-up actions while the latent says the history is incomplete; NaN/Inf odometry or latent,
odometry whose orientation is not a unit quaternion (norm outside 1 ± 1e-3; counted by reason
in /diagnostics: ``rejected_odom_non_finite``, ``rejected_odom_quaternion``), or odometry whose
position jumped more than ``max_odom_jump_m`` within an episode -> the safe
command for that message. A goal or path outside ±``goal_limit_m`` (or not finite) is rejected
(counted in ``rejected_tasks``) and the current task kept. Also publishes /robot/planned_path (the optimal rollout,
nav_msgs/Path in ``odom``) and /diagnostics with the processing time of every step. The task
is the ``task`` parameter until a /goal_pose (goal / hover) or /plan (diff-drive or Sphero
path) arrives.
"""

from __future__ import annotations

import sys
from collections import Counter, deque

import numpy as np
import torch
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped, Twist, TwistStamped
from nav_msgs.msg import Odometry, Path
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from adnode_ros.control.mppi import MPPISettings
from adnode_ros.control.planner_loop import (
    SOURCE_SAFE,
    Command,
    MissedStep,
    PlannerCore,
    PlannerNodeSettings,
    ReadyStep,
    StepMatcher,
    check_goal,
)
from adnode_ros.control.tasks import make_critic
from adnode_ros.data.messages import joint_fields_to_latent
from adnode_ros.dynamics import CheckpointError, load_model
from adnode_ros.nodes import conversions as conv
from adnode_ros.nodes.common import (
    LOCKSTEP_QOS,
    diagnostic_array,
    run_node,
    wall_now_s,
    wall_timer,
)
from adnode_ros.nodes.params import (
    ModelLocation,
    declare_settings,
    origin,
    reject_unknown_parameters,
    resolve_shipped_path,
)
from adnode_ros.robots import get_robot
from adnode_ros.settings import SettingsError

DIAGNOSTICS_PERIOD_S = 1.0
#: Watchdog checks per lock-step wait period.
WATCHDOG_CHECKS_PER_WAIT = 10
PATH_FRAME = "odom"
LOG_THROTTLE_S = 5.0
#: Steps whose timings the 1 Hz summary reports.
TIMING_WINDOW = 100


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
        if not s.model_path:
            raise SettingsError(f"node {self.get_name()}: parameter 'model_path' is empty; "
                                "name a checkpoint directory (models/<robot>/<kind>)")
        self.model_dir = resolve_shipped_path(
            s.model_path, f"{origin(self, ['model_path', 'models_dir'])}node "
            f"{self.get_name()}: model_path", location.models_dir)
        try:
            model = load_model(self.model_dir, robot=ms.robot, device=ms.torch_device)
            critic = make_critic(ms, s.task, s.goal_values())
        except (CheckpointError, ValueError) as exc:
            raise SettingsError(f"node {self.get_name()}: {exc}") from exc
        self.model = model.to(dtype=ms.torch_dtype)
        self.spec = get_robot(ms.robot)
        self.core = PlannerCore(ms, self.model, critic, s.warmup_seed, s.explore_prob,
                                s.max_odom_jump_m)
        self.lockstep = s.mode == "lockstep"
        self.matcher = StepMatcher(s.watchdog_s if self.lockstep else None)
        self.counts: Counter[str] = Counter()
        #: Messages received per input (odom, latent, goal, plan), for diagnostics.
        self.received: Counter[str] = Counter()
        self.last_note = ""
        self.compute_s: deque[float] = deque(maxlen=TIMING_WINDOW)
        self.odom_to_cmd_s: deque[float] = deque(maxlen=TIMING_WINDOW)
        self._odom_wall_s: dict[int, float] = {}
        #: Realtime staleness reference: the newest answered odometry stamp (ns).
        self._fresh_ns: int | None = None
        self._stale = False
        self._latent_seen = False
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
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", qos)
        if self.lockstep:
            self.create_subscription(Clock, "/clock", self._on_clock, qos)
            wall_timer(self, s.lockstep_wait_s / WATCHDOG_CHECKS_PER_WAIT, self._watchdog)
        else:
            self.create_timer(self.spec.dt, self._check_staleness)   # node clock
        wall_timer(self, DIAGNOSTICS_PERIOD_S, self._publish_summary)
        self.get_logger().info(
            f"{s.mode} planner for {ms.robot}, task {s.task}, model {self.model.kind} from "
            f"{self.model_dir}; N {ms.num_samples}, H {ms.horizon}, command on "
            f"{self.spec.command_topic}")

    # -- inputs -----------------------------------------------------------------------------
    def _invalid_stamp(self, msg, what: str) -> bool:
        if conv.valid_stamp(msg.header.stamp):
            return False
        self.counts["invalid_stamps"] += 1
        self.get_logger().warn(f"{what} dropped: stamp {msg.header.stamp} is not a time",
                               throttle_duration_sec=LOG_THROTTLE_S)
        return True

    def _on_odom(self, msg: Odometry) -> None:
        self.received["odom"] += 1
        if self._invalid_stamp(msg, "odometry"):
            return
        stamp = conv.stamp_ns(msg.header.stamp)
        if not self.matcher.is_open(stamp):
            self.matcher.ignored += 1
            return
        self._odom_wall_s[stamp] = wall_now_s()
        try:
            state = conv.checked_state_from_odometry(self.spec, msg)
        except ValueError as exc:   # NaN/Inf or not a unit quaternion: counted by reason
            reason = conv.rejection_reason(exc)
            self.counts[reason] += 1
            what = ("non-finite odometry" if reason == conv.REJECTED_NON_FINITE
                    else "odometry orientation is not a unit quaternion")
            self._answer(stamp, self.core.safe(stamp, f"{what}: {exc}"))
            return
        if not self.lockstep:
            age_s = (self.get_clock().now().nanoseconds - stamp) / conv.NS_PER_S
            if age_s > self.settings.odom_timeout_s:
                self._answer(stamp, self.core.safe(stamp, f"odometry is {age_s:.3f} s old "
                                                   f"(odom_timeout_s {self.settings.odom_timeout_s})"))
                return
        self._maybe_plan(self.matcher.odometry(stamp, state, wall_now_s()))

    def _on_latent(self, msg: JointState) -> None:
        self.received["latent"] += 1
        if self._invalid_stamp(msg, "latent"):
            return
        self._latent_seen = True
        stamp = conv.stamp_ns(msg.header.stamp)
        if not self.matcher.is_open(stamp):
            self.matcher.ignored += 1
            return
        try:
            z, complete = joint_fields_to_latent(msg.name, msg.position, self.model.nz)
        except ValueError as exc:
            self._answer(stamp, self.core.safe(stamp, f"unusable latent: {exc}"))
            return
        self._maybe_plan(self.matcher.latent(stamp, z, complete, wall_now_s()))

    def _on_clock(self, msg: Clock) -> None:
        self.matcher.heard(conv.stamp_ns(msg.clock), wall_now_s())

    def _on_goal(self, msg: PoseStamped) -> None:
        self.received["goal"] += 1
        p = msg.pose.position
        goal = {"diffdrive": (p.x, p.y), "sphero": (p.x, p.y), "quadrotor": (p.x, p.y, p.z),
                "msd": (p.x,)}
        task = {"diffdrive": "goal", "sphero": "goal", "quadrotor": "hover",
                "msd": "msd_goal"}[self.spec.name]
        self._set_task(task, goal[self.spec.name])

    def _on_plan(self, msg: Path) -> None:
        self.received["plan"] += 1
        points = np.array([[ps.pose.position.x, ps.pose.position.y] for ps in msg.poses])
        self._set_task("path", (), points)

    def _set_task(self, task: str, goal: tuple[float, ...], waypoints=None) -> None:
        try:
            if waypoints is None:
                check_goal(goal, self.settings.goal_limit_m, f"{task} goal")
            else:
                check_goal(waypoints, self.settings.goal_limit_m, "path")
            self.core.set_critic(make_critic(self.mppi_settings, task, goal, waypoints))
        except ValueError as exc:
            self.counts["rejected_tasks"] += 1
            self.get_logger().error(f"task {task} rejected: {exc}")
            return
        self.get_logger().info(f"new task: {task} "
                               + (f"goal {np.round(goal, 3).tolist()}" if goal else
                                  f"{len(waypoints)} waypoints"))

    # -- commands ---------------------------------------------------------------------------
    def _command_unheard(self) -> bool:
        """Lock-step: nobody subscribes the command yet, so a step must not be answered (the
        bridge re-publishes it until someone does)."""
        if not self.lockstep or self.pub_cmd.get_subscription_count() > 0:
            return False
        self.counts["held_no_subscriber"] += 1
        self.get_logger().info(f"holding the step: nothing subscribes "
                               f"{self.spec.command_topic} yet",
                               throttle_duration_sec=LOG_THROTTLE_S)
        return True

    def _maybe_plan(self, step: ReadyStep | None) -> None:
        if step is not None and not self._command_unheard():
            self._answer(step.stamp_ns, self.core.command(step.stamp_ns, step.state, step.z,
                                                          step.history_complete))

    def _answer(self, stamp: int, command: Command) -> None:
        """Publish ``command`` for the step ``stamp`` (ns) and mark the step answered."""
        if command.source == SOURCE_SAFE and self._command_unheard():
            return   # planned commands are held before they are computed (_maybe_plan)
        self.matcher.answer(stamp)
        self._fresh_ns = stamp if self._fresh_ns is None else max(self._fresh_ns, stamp)
        self._stale = False
        self._publish_command(command, stamp)
        arrived = self._odom_wall_s.pop(stamp, None)
        for old in [k for k in self._odom_wall_s if k < stamp]:
            del self._odom_wall_s[old]
        if arrived is not None:
            self.odom_to_cmd_s.append(wall_now_s() - arrived)
        if command.source != SOURCE_SAFE:
            self.compute_s.append(command.compute_s)
        if command.trajectory is not None and self.settings.publish_planned_path:
            self.pub_path.publish(self._path(command.trajectory, stamp))
        self._publish_step_diagnostics(stamp, command)

    def _publish_command(self, command: Command, stamp: int) -> None:
        self.counts[command.source] += 1
        if command.source == SOURCE_SAFE:
            self.last_note = command.reason
            self.get_logger().warn(f"safe command at {stamp} ns: {command.reason}",
                                   throttle_duration_sec=LOG_THROTTLE_S)
        if self.spec.command_topic == "/cmd_vel":
            self.pub_cmd.publish(conv.twist_from_action(self.spec, command.action))
        else:
            self.pub_cmd.publish(conv.twist_stamped(self.spec, command.action, stamp))

    def _watchdog(self) -> None:
        if not self._latent_seen:
            self.get_logger().info("waiting for the first /robot/latent before arming the "
                                   "watchdog", throttle_duration_sec=LOG_THROTTLE_S)
            return
        missed: MissedStep | None = self.matcher.expired(wall_now_s())
        if missed is not None:
            self.counts["watchdog"] += 1
            self._answer(missed.stamp_ns, self.core.safe(
                missed.stamp_ns, f"watchdog: no {missed.missing} for stamp {missed.stamp_ns} ns "
                f"after {self.settings.watchdog_s:.2f} s"))

    def _check_staleness(self) -> None:
        if self._fresh_ns is None:
            return
        now = self.get_clock().now().nanoseconds
        age_s = (now - self._fresh_ns) / conv.NS_PER_S
        if age_s <= self.settings.odom_timeout_s:
            return
        self.counts["stale_ticks"] += 1
        command = self.core.safe(None, f"odometry stale: newest answered stamp is {age_s:.3f} s "
                                 f"old (odom_timeout_s {self.settings.odom_timeout_s})")
        if not self._stale:
            self._stale = True
            self._publish_step_diagnostics(now, command)
        self._publish_command(command, now)

    # -- outputs ----------------------------------------------------------------------------
    def _path(self, trajectory: np.ndarray, stamp: int) -> Path:
        """nav_msgs/Path of predicted states [H+1, nx] (positions and orientations)."""
        msg = Path()
        msg.header.stamp = conv.stamp_msg(stamp)
        msg.header.frame_id = PATH_FRAME
        step_ns = round(self.spec.dt * conv.NS_PER_S)
        for k, state in enumerate(trajectory):
            pos, quat, _, _ = self.spec.state_to_odom(state)
            ps = PoseStamped()
            ps.header.stamp = conv.stamp_msg(min(stamp + k * step_ns, conv.MAX_STAMP_NS))
            ps.header.frame_id = PATH_FRAME
            p, o = ps.pose.position, ps.pose.orientation
            p.x, p.y, p.z = (float(v) for v in pos)
            o.x, o.y, o.z, o.w = (float(v) for v in quat)
            msg.poses.append(ps)
        return msg

    def _publish_step_diagnostics(self, stamp: int, command: Command) -> None:
        level = DiagnosticStatus.WARN if command.source == SOURCE_SAFE else DiagnosticStatus.OK
        values = {"stamp_ns": stamp, "source": command.source,
                  "compute_ms": f"{1e3 * command.compute_s:.2f}",
                  "action": np.round(command.action, 4).tolist()}
        if self.odom_to_cmd_s:
            values["odom_to_cmd_ms"] = f"{1e3 * self.odom_to_cmd_s[-1]:.2f}"
        self.pub_diag.publish(diagnostic_array(self, level, command.reason or "ok", values))

    def _publish_summary(self) -> None:
        values: dict = dict(self.counts, ignored=self.matcher.ignored,
                            superseded=self.matcher.superseded, mode=self.settings.mode,
                            odom_jumps=self.core.jumps.flagged,
                            **{f"received_{k}": n for k, n in self.received.items()},
                            episodes=self.core.episodes.episodes, last_note=self.last_note)
        for name, samples in (("compute", self.compute_s), ("odom_to_cmd", self.odom_to_cmd_s)):
            if samples:
                values[f"{name}_mean_ms"] = f"{1e3 * np.mean(samples):.2f}"
                values[f"{name}_max_ms"] = f"{1e3 * np.max(samples):.2f}"
        level = DiagnosticStatus.WARN if self.counts[SOURCE_SAFE] else DiagnosticStatus.OK
        self.pub_diag.publish(diagnostic_array(self, level, self.last_note or "ok", values))


def main(args=None) -> int:
    """Entry point of the ``mppi_planner`` executable."""
    return run_node(MPPIPlanner, args)


if __name__ == "__main__":
    sys.exit(main())
