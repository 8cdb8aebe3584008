"""Odometry (and tracked poses) whose orientation is not a unit quaternion — Inf, NaN, zero, or
a norm outside 1 ± 1e-3 — are rejected at the message layer by the planner (the safe command),
the latent node and the state estimator, each counting the reason in /diagnostics (issue 15:
orientation z = ∞ used to give heading 3π/4 and a planned command)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import rclpy
from adnode_ros.data.messages import latent_labels
from adnode_ros.nodes import conversions as conv
from adnode_ros.nodes.common import LOCKSTEP_QOS
from adnode_ros.nodes.latent_inference import LatentInference
from adnode_ros.nodes.mppi_planner import MPPIPlanner
from adnode_ros.nodes.state_estimator import StateEstimatorNode
from adnode_ros.robots import get_robot
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, Twist
from nav_msgs.msg import Odometry
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from ros_spin import spin_until
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

SPEC = get_robot("diffdrive")
NS = 1_000_000_000
STEP_NS = round(SPEC.dt * NS)
NZ = 8
FAST_MPPI = {"num_samples": 64, "horizon": 5}
STATE = np.array([0.2, -0.1, 0.7, 0.1, 0.0, 0.0])
S, C = math.sin(0.35), math.cos(0.35)   # the quaternion of θ = 0.7 is (0, 0, S, C)
#: Orientations (x, y, z, w) that are not a rotation.
BAD = {"inf_z": (0.0, 0.0, math.inf, 1.0), "nan_w": (0.0, 0.0, S, math.nan),
       "zero": (0.0, 0.0, 0.0, 0.0), "half": (0.0, 0.0, 0.5 * S, 0.5 * C),
       "long": (0.0, 0.0, 1.002 * S, 1.002 * C), "minus_inf_x": (-math.inf, 0.0, S, C)}
#: Slightly off unit quaternions that are still accepted (norm within 1 ± 1e-3).
ALMOST = {"short": (0.0, 0.0, 0.9992 * S, 0.9992 * C), "long": (0.0, 0.0, 1.0008 * S, 1.0008 * C)}


def odometry(stamp: int, quaternion=None) -> Odometry:
    msg = conv.odometry(SPEC, STATE, stamp)
    if quaternion is not None:
        o = msg.pose.pose.orientation
        o.x, o.y, o.z, o.w = (float(v) for v in quaternion)
    return msg


def pose(stamp: int, quaternion) -> PoseStamped:
    msg = PoseStamped()
    msg.header.stamp = conv.stamp_msg(stamp)
    msg.header.frame_id = "odom"
    msg.pose.position.x, msg.pose.position.y = 0.2, -0.1
    o = msg.pose.orientation
    o.x, o.y, o.z, o.w = (float(v) for v in quaternion)
    return msg


class Probe:
    """Publishes the inputs of the three nodes; records commands, latents, odometry and
    diagnostics."""

    def __init__(self, node) -> None:
        self.node = node
        self.cmds: list[tuple[float, float]] = []
        self.latents: list[JointState] = []
        self.odom: list[Odometry] = []
        self.status: list[tuple[str, str, dict[str, str]]] = []
        node.create_subscription(Twist, "/cmd_vel",
                                 lambda m: self.cmds.append((m.linear.x, m.angular.z)),
                                 LOCKSTEP_QOS)
        node.create_subscription(JointState, "/robot/latent", self.latents.append, LOCKSTEP_QOS)
        node.create_subscription(Odometry, "/robot/odom", self.odom.append, LOCKSTEP_QOS)
        node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, LOCKSTEP_QOS)
        self.pub_odom = node.create_publisher(Odometry, "/robot/odom", LOCKSTEP_QOS)
        self.pub_latent = node.create_publisher(JointState, "/robot/latent", LOCKSTEP_QOS)
        self.pub_clock = node.create_publisher(Clock, "/clock", LOCKSTEP_QOS)
        self.pub_pose = node.create_publisher(PoseStamped, "/robot/pose", LOCKSTEP_QOS)

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for s in msg.status:
            self.status.append((s.name, s.message, {kv.key: kv.value for kv in s.values}))

    def step_status(self, stamp: int) -> tuple[str, dict[str, str]] | None:
        for name, message, values in self.status:
            if name == "mppi_planner" and values.get("stamp_ns") == str(stamp):
                return message, values
        return None

    def summary(self, node: str, key: str) -> int:
        """The latest value of ``key`` in ``node``'s diagnostics (-1 if never seen)."""
        for name, _, values in reversed(self.status):
            if name == node and key in values:
                return int(values[key])
        return -1


@pytest.fixture()
def executor():
    rclpy.init()
    ex = SingleThreadedExecutor()
    nodes = []

    def add(node):
        ex.add_node(node)
        nodes.append(node)
        return node

    yield ex, add
    ex.shutdown()
    for n in nodes:
        n.destroy_node()
    rclpy.try_shutdown()


def test_the_planner_sends_the_safe_command_for_a_non_unit_quaternion(model_dir, executor):
    ex, add = executor
    planner = add(MPPIPlanner(parameter_overrides=[Parameter(k, value=v) for k, v in {
        "model_path": str(model_dir), "mode": "realtime", "use_sim_time": True,
        "odom_timeout_s": 0.5, "publish_planned_path": False, **FAST_MPPI}.items()]))
    probe = Probe(add(rclpy.create_node("quaternion_probe")))
    assert spin_until(ex, lambda: probe.pub_odom.get_subscription_count() > 0
                      and probe.pub_latent.get_subscription_count() > 0
                      and probe.node.count_publishers("/cmd_vel") > 0
                      and probe.node.count_subscribers("/diagnostics") > 0)
    cases = [("good", None)] + [(f"bad {k}", q) for k, q in BAD.items()] + \
        [(f"almost {k}", q) for k, q in ALMOST.items()] + [("good again", None)]
    stamp = 10 * NS
    for label, q in cases:
        stamp += STEP_NS
        probe.pub_clock.publish(Clock(clock=conv.stamp_msg(stamp)))
        assert spin_until(ex, lambda s=stamp: planner.get_clock().now().nanoseconds == s)
        n = len(probe.cmds)
        probe.pub_latent.publish(conv.joint_state(latent_labels(NZ),
                                                  np.append(np.zeros(NZ), 1.0), stamp))
        probe.pub_odom.publish(odometry(stamp, q))
        assert spin_until(ex, lambda s=stamp: probe.step_status(s) is not None
                          and len(probe.cmds) > n), label
        message, values = probe.step_status(stamp)
        if label.startswith("bad"):
            assert values["source"] == "safe", (label, values)
            assert probe.cmds[n] == SPEC.safe_action, label
            assert "not a unit quaternion" in message, (label, message)
        else:
            assert values["source"] == "plan", (label, values, message)
    assert planner.session.counts[conv.REJECTED_QUATERNION] == len(BAD)
    assert planner.session.counts[conv.REJECTED_NON_FINITE] == 0
    assert spin_until(ex, lambda: probe.summary("mppi_planner", conv.REJECTED_QUATERNION)
                      == len(BAD), timeout=5.0)


def test_the_latent_node_counts_and_does_not_pair_a_non_unit_quaternion(model_dir, executor):
    ex, add = executor
    node = add(LatentInference(parameter_overrides=[Parameter("model_path",
                                                              value=str(model_dir))]))
    probe = Probe(add(rclpy.create_node("quaternion_probe")))
    assert spin_until(ex, lambda: probe.pub_odom.get_subscription_count() > 0
                      and probe.node.count_publishers("/robot/latent") > 0
                      and probe.node.count_subscribers("/diagnostics") > 0)
    for k, q in enumerate([None, *BAD.values()]):
        stamp = k * STEP_NS
        n = len(probe.latents)
        probe.pub_odom.publish(odometry(stamp, q))
        # every step still gets its latent (the planner decides), marked incomplete
        assert spin_until(ex, lambda: len(probe.latents) > n), k
        assert conv.stamp_ns(probe.latents[-1].header.stamp) == stamp
    counts = node.core.counts
    assert counts[conv.REJECTED_QUATERNION] == len(BAD) and counts["non_finite"] == len(BAD)
    assert conv.REJECTED_NON_FINITE not in counts
    assert spin_until(ex, lambda: probe.summary("latent_inference", conv.REJECTED_QUATERNION)
                      == len(BAD), timeout=5.0)
    # the rejected orientations left no state to pair an applied action with
    assert list(node.core._states) == [0]


def test_the_estimator_drops_a_pose_whose_quaternion_is_not_a_unit_one(executor):
    ex, add = executor
    add(StateEstimatorNode(parameter_overrides=[Parameter("fps", value=50.0)]))
    probe = Probe(add(rclpy.create_node("quaternion_probe")))
    assert spin_until(ex, lambda: probe.pub_pose.get_subscription_count() > 0
                      and probe.node.count_publishers("/robot/odom") > 0
                      and probe.node.count_subscribers("/diagnostics") > 0)
    frame_ns = NS // 50
    # frames 0 and 2 are due (2 frames per step): 0 good, then every bad one at a due frame
    stamps = [2 * k * frame_ns for k in range(len(BAD) + 2)]
    quats = [(0.0, 0.0, S, C), *BAD.values(), (0.0, 0.0, S, C)]
    for stamp, q in zip(stamps, quats, strict=True):
        probe.pub_pose.publish(pose(stamp, q))
    assert spin_until(ex, lambda: probe.summary("state_estimator", "rejected_pose_quaternion")
                      == len(BAD), timeout=5.0)
    assert spin_until(ex, lambda: len(probe.odom) == 2)
    assert [conv.stamp_ns(m.header.stamp) for m in probe.odom] == [stamps[0], stamps[-1]]
    assert probe.summary("state_estimator", "non_finite") == 0
