"""Odometry (and tracked poses) whose orientation is not a unit quaternion — Inf, NaN, zero, or
a norm outside 1 ± 1e-3 — are rejected at the message layer by the planner (the safe command),
the latent node and the state estimator, each counting the reason in /diagnostics (issue 15:
orientation z = ∞ used to give heading 3π/4 and a planned command)."""

from __future__ import annotations

import math

import numpy as np
from adnode_ros.data.messages import latent_labels
from adnode_ros.node_support import rclpy_messages as conv
from adnode_ros.nodes.latent_inference import LatentInference
from adnode_ros.nodes.mppi_planner import MPPIPlanner
from adnode_ros.nodes.state_estimator import StateEstimatorNode
from adnode_ros.robots import get_robot
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, Twist
from nav_msgs.msg import Odometry
from rclpy.parameter import Parameter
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
#: The probe's topics.
CMD, LATENT, ODOM, POSE, DIAG = "/cmd_vel", "/robot/latent", "/robot/odom", "/robot/pose", \
    "/diagnostics"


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


def quaternion_probe(ros):
    """The test node: publishes the inputs of the three nodes; records commands, latents,
    odometry and diagnostics."""
    return ros.probe("quaternion_probe",
                     listen={CMD: Twist, LATENT: JointState, ODOM: Odometry,
                             DIAG: DiagnosticArray},
                     publish={ODOM: Odometry, LATENT: JointState, "/clock": Clock,
                              POSE: PoseStamped})


def cmds(probe) -> list[tuple[float, float]]:
    return [(m.linear.x, m.angular.z) for m in probe.got[CMD]]


def step_status(probe, stamp: int) -> tuple[str, dict[str, str]] | None:
    """The message and values of the planner's first diagnostics for step ``stamp``."""
    for values in probe.status("mppi_planner"):
        if values.get("stamp_ns") == str(stamp):
            return values["message"], values
    return None


def summary(probe, node: str, key: str) -> int:
    """The latest value of ``key`` in ``node``'s diagnostics (-1 if never seen)."""
    for values in reversed(probe.status(node)):
        if key in values:
            return int(values[key])
    return -1


def test_the_planner_sends_the_safe_command_for_a_non_unit_quaternion(model_dir, ros):
    planner = ros.add(MPPIPlanner(parameter_overrides=[Parameter(k, value=v) for k, v in {
        "model_path": str(model_dir), "mode": "realtime", "use_sim_time": True,
        "odom_timeout_s": 0.5, "publish_planned_path": False, **FAST_MPPI}.items()]))
    probe = quaternion_probe(ros)
    assert ros.spin_until(lambda: probe.pub[ODOM].get_subscription_count() > 0
                          and probe.pub[LATENT].get_subscription_count() > 0
                          and probe.count_publishers(CMD) > 0
                          and probe.count_subscribers(DIAG) > 0)
    cases = [("good", None)] + [(f"bad {k}", q) for k, q in BAD.items()] + \
        [(f"almost {k}", q) for k, q in ALMOST.items()] + [("good again", None)]
    stamp = 10 * NS
    for label, q in cases:
        stamp += STEP_NS
        probe.send("/clock", Clock(clock=conv.stamp_msg(stamp)))
        assert ros.spin_until(lambda s=stamp: planner.get_clock().now().nanoseconds == s)
        n = len(probe.got[CMD])
        probe.send(LATENT, conv.joint_state(latent_labels(NZ), np.append(np.zeros(NZ), 1.0),
                                            stamp))
        probe.send(ODOM, odometry(stamp, q))
        assert ros.spin_until(lambda s=stamp: step_status(probe, s) is not None
                              and len(probe.got[CMD]) > n), label
        message, values = step_status(probe, stamp)
        if label.startswith("bad"):
            assert values["source"] == "safe", (label, values)
            assert cmds(probe)[n] == SPEC.safe_action, label
            assert "not a unit quaternion" in message, (label, message)
        else:
            assert values["source"] == "plan", (label, values, message)
    assert planner.session.counts[conv.REJECTED_QUATERNION] == len(BAD)
    assert planner.session.counts[conv.REJECTED_NON_FINITE] == 0
    assert ros.spin_until(lambda: summary(probe, "mppi_planner", conv.REJECTED_QUATERNION)
                          == len(BAD), timeout=5.0)


def test_the_latent_node_counts_and_does_not_pair_a_non_unit_quaternion(model_dir, ros):
    node = ros.add(LatentInference(parameter_overrides=[Parameter("model_path",
                                                                  value=str(model_dir))]))
    probe = quaternion_probe(ros)
    latents = probe.got[LATENT]
    assert ros.spin_until(lambda: probe.pub[ODOM].get_subscription_count() > 0
                          and probe.count_publishers(LATENT) > 0
                          and probe.count_subscribers(DIAG) > 0)
    for k, q in enumerate([None, *BAD.values()]):
        stamp = k * STEP_NS
        n = len(latents)
        probe.send(ODOM, odometry(stamp, q))
        # every step still gets its latent (the planner decides), marked incomplete
        assert ros.spin_until(lambda: len(latents) > n), k
        assert conv.stamp_ns(latents[-1].header.stamp) == stamp
    counts = node.core.counts
    assert counts[conv.REJECTED_QUATERNION] == len(BAD) and counts["non_finite"] == len(BAD)
    assert conv.REJECTED_NON_FINITE not in counts
    assert ros.spin_until(lambda: summary(probe, "latent_inference", conv.REJECTED_QUATERNION)
                          == len(BAD), timeout=5.0)
    # the rejected orientations left no state to pair an applied action with
    assert list(node.core._states) == [0]


def test_the_estimator_drops_a_pose_whose_quaternion_is_not_a_unit_one(ros):
    ros.add(StateEstimatorNode(parameter_overrides=[Parameter("fps", value=50.0)]))
    probe = quaternion_probe(ros)
    odom = probe.got[ODOM]
    assert ros.spin_until(lambda: probe.pub[POSE].get_subscription_count() > 0
                          and probe.count_publishers(ODOM) > 0
                          and probe.count_subscribers(DIAG) > 0)
    frame_ns = NS // 50
    # frames 0 and 2 are due (2 frames per step): 0 good, then every bad one at a due frame
    stamps = [2 * k * frame_ns for k in range(len(BAD) + 2)]
    quats = [(0.0, 0.0, S, C), *BAD.values(), (0.0, 0.0, S, C)]
    for stamp, q in zip(stamps, quats, strict=True):
        probe.send(POSE, pose(stamp, q))
    assert ros.spin_until(lambda: summary(probe, "state_estimator", "rejected_pose_quaternion")
                          == len(BAD), timeout=5.0)
    assert ros.spin_until(lambda: len(odom) == 2)
    assert [conv.stamp_ns(m.header.stamp) for m in odom] == [stamps[0], stamps[-1]]
    assert summary(probe, "state_estimator", "non_finite") == 0
