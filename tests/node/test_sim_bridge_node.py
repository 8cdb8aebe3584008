"""In-process rclpy test of the sim_bridge: lock-step timing, camera contents, NaN rejection."""

from __future__ import annotations

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
import cv2
import ros_spin
from adnode_ros.nodes import conversions as conv
from adnode_ros.nodes.common import LOCKSTEP_QOS
from adnode_ros.nodes.sim_bridge import SimBridge
from adnode_ros.robots import get_robot
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Image

SPEC = get_robot("diffdrive")
START = (0.3, -0.2, 0.7, 0.0, 0.0, 0.0)


class Probe:
    """A test node that records what the bridge publishes and sends commands."""

    def __init__(self, node):
        self.node = node
        self.truth: list[Odometry] = []
        self.images: list[Image] = []
        self.applied: list[TwistStamped] = []
        self.clock: list[int] = []
        self.diag: list[DiagnosticArray] = []
        node.create_subscription(Odometry, "/sim/ground_truth", self.truth.append, LOCKSTEP_QOS)
        node.create_subscription(Image, "/camera/image_raw", self.images.append, LOCKSTEP_QOS)
        node.create_subscription(TwistStamped, "/cmd_applied", self.applied.append,
                                 LOCKSTEP_QOS)
        node.create_subscription(Clock, "/clock",
                                 lambda m: self.clock.append(conv.stamp_ns(m.clock)),
                                 LOCKSTEP_QOS)
        node.create_subscription(DiagnosticArray, "/diagnostics", self.diag.append, LOCKSTEP_QOS)
        self.cmd = node.create_publisher(Twist, "/cmd_vel", LOCKSTEP_QOS)


def spin_until(executor, predicate, timeout: float = 20) -> bool:
    return ros_spin.spin_until(executor, predicate, timeout, poll_s=0.05)


@pytest.fixture()
def graph():
    rclpy.init()
    bridge = SimBridge(parameter_overrides=[
        Parameter("robot", value="diffdrive"), Parameter("field", value="radial"),
        Parameter("initial_state", value=list(START)), Parameter("camera_width", value=320),
        Parameter("camera_height", value=240), Parameter("lockstep_wait_s", value=0.3)])
    probe = Probe(rclpy.create_node("probe"))
    ex = SingleThreadedExecutor()
    ex.add_node(bridge)
    ex.add_node(probe.node)
    assert spin_until(ex, lambda: probe.cmd.get_subscription_count() > 0 and probe.truth), \
        "bridge and probe never discovered each other"
    yield bridge, probe, ex
    ex.shutdown()
    bridge.destroy_node()
    probe.node.destroy_node()
    rclpy.try_shutdown()


def newest_stamp(probe):
    return conv.stamp_ns(probe.truth[-1].header.stamp)


def test_lockstep_advances_exactly_dt_per_command(graph):
    bridge, probe, ex = graph
    assert newest_stamp(probe) == 0
    stamps = [0]
    for k in range(5):
        probe.cmd.publish(conv.twist_from_action(SPEC, [0.4, 0.2]))
        assert spin_until(ex, lambda: newest_stamp(probe) > stamps[-1])
        stamps.append(newest_stamp(probe))
    assert np.diff(stamps).tolist() == [40_000_000] * 5
    # while no command comes, time stands still: only re-publishes of the same stamp
    n = len(probe.truth)
    spin_until(ex, lambda: len(probe.truth) >= n + 2, timeout=2.0)
    assert len(probe.truth) >= n + 1 and newest_stamp(probe) == stamps[-1]
    assert max(probe.clock) == stamps[-1]
    # every command was applied at the state it answered
    assert [conv.stamp_ns(m.header.stamp) for m in probe.applied] == stamps[:-1]
    assert all(abs(m.twist.linear.x - 0.4) < 1e-12 for m in probe.applied)


def patch_hue(sim, material: str) -> int:
    """OpenCV hue (0..179) of a patch material's colour in the MJCF."""
    rgb = sim.model.mat_rgba[sim.model.material(material).id][:3]
    bgr = np.uint8([[[round(c * 255) for c in rgb[::-1]]]])
    return int(cv2.cvtColor(bgr, cv2.COLOR_BGR2HSV)[0, 0, 0])


def test_camera_shows_both_patches_at_the_ground_truth_pose(graph):
    bridge, probe, ex = graph
    assert spin_until(ex, lambda: probe.images)
    img = conv.bgr_from_image(probe.images[-1])
    assert img.shape == (240, 320, 3)
    state = conv.state_from_odometry(SPEC, probe.truth[-1])
    np.testing.assert_allclose(state[:3], START[:3], atol=0.01)
    sim = bridge.session.sim
    hsv = cv2.cvtColor(img, cv2.COLOR_BGR2HSV)
    centres = []
    for world, material in zip(sim.patch_positions(), ("patch_front", "patch_rear")):
        dh = np.abs(hsv[..., 0].astype(int) - patch_hue(sim, material))
        mask = (np.minimum(dh, 180 - dh) < 8) & (hsv[..., 1] > 120) & (hsv[..., 2] > 60)
        ys, xs = np.nonzero(mask)
        assert len(xs) > 5, f"{material} not visible in the image"
        u, v = sim.project(world)
        assert abs(xs.mean() - u) < 2.0 and abs(ys.mean() - v) < 2.0, material
        centres.append((xs.mean(), ys.mean()))
    # and where the ground truth puts the robot: the patches straddle its projected centre
    u, v = sim.project(np.array([state[0], state[1], sim.patch_positions()[0, 2]]))
    mid = np.mean(centres, axis=0)
    assert np.hypot(mid[0] - u, mid[1] - v) < 3.0


def test_nan_command_is_rejected_and_the_safe_action_applied(graph):
    bridge, probe, ex = graph
    probe.cmd.publish(conv.twist_from_action(SPEC, [float("nan"), 0.5]))
    assert spin_until(ex, lambda: probe.applied)
    applied = probe.applied[-1].twist
    assert (applied.linear.x, applied.angular.z) == (0.0, 0.0)
    assert spin_until(ex, lambda: any(
        kv.key == "rejected" and kv.value == "1" for d in probe.diag for s in d.status
        for kv in s.values))
    # out-of-bounds values are clipped, not passed through
    probe.cmd.publish(conv.twist_from_action(SPEC, [3.0, -0.5]))
    assert spin_until(ex, lambda: len(probe.applied) == 2)
    assert probe.applied[-1].twist.linear.x == 1.0 and probe.applied[-1].twist.angular.z == -0.5
