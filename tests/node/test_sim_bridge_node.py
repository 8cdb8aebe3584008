"""In-process rclpy test of the sim_bridge: lock-step timing, camera contents, NaN rejection."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from adnode_ros.node_support import rclpy_messages as conv
from adnode_ros.nodes.sim_bridge import SimBridge
from adnode_ros.robots import get_robot
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Image

SPEC = get_robot("diffdrive")
START = (0.3, -0.2, 0.7, 0.0, 0.0, 0.0)
TRUTH, IMAGES, APPLIED, CMD = "/sim/ground_truth", "/camera/image_raw", "/cmd_applied", \
    "/cmd_vel"


def spin_until(ros, predicate, timeout: float = 20) -> bool:
    return ros.spin_until(predicate, timeout, poll_s=0.05)


@pytest.fixture()
def graph(ros):
    bridge = ros.add(SimBridge(parameter_overrides=[
        Parameter("robot", value="diffdrive"), Parameter("field", value="radial"),
        Parameter("initial_state", value=list(START)), Parameter("camera_width", value=320),
        Parameter("camera_height", value=240), Parameter("lockstep_wait_s", value=0.3)]))
    # the test node: records what the bridge publishes and sends commands
    probe = ros.probe("probe", listen={TRUTH: Odometry, IMAGES: Image, APPLIED: TwistStamped,
                                       "/clock": Clock, "/diagnostics": DiagnosticArray},
                      publish={CMD: Twist})
    assert spin_until(ros, lambda: probe.linked(CMD) and probe.got[TRUTH]), \
        "bridge and probe never discovered each other"
    return bridge, probe


def newest_stamp(probe):
    return conv.stamp_ns(probe.got[TRUTH][-1].header.stamp)


def test_lockstep_advances_exactly_dt_per_command(graph, ros):
    bridge, probe = graph
    truth, applied = probe.got[TRUTH], probe.got[APPLIED]
    assert newest_stamp(probe) == 0
    stamps = [0]
    for k in range(5):
        probe.send(CMD, conv.twist_from_action(SPEC, [0.4, 0.2]))
        assert spin_until(ros, lambda: newest_stamp(probe) > stamps[-1])
        stamps.append(newest_stamp(probe))
    assert np.diff(stamps).tolist() == [40_000_000] * 5
    # while no command comes, time stands still: only re-publishes of the same stamp
    n = len(truth)
    spin_until(ros, lambda: len(truth) >= n + 2, timeout=2.0)
    assert len(truth) >= n + 1 and newest_stamp(probe) == stamps[-1]
    assert max(conv.stamp_ns(m.clock) for m in probe.got["/clock"]) == stamps[-1]
    # every command was applied at the state it answered
    assert [conv.stamp_ns(m.header.stamp) for m in applied] == stamps[:-1]
    assert all(abs(m.twist.linear.x - 0.4) < 1e-12 for m in applied)


def patch_hue(sim, material: str) -> int:
    """OpenCV hue (0..179) of a patch material's colour in the MJCF."""
    rgb = sim.model.mat_rgba[sim.model.material(material).id][:3]
    bgr = np.uint8([[[round(c * 255) for c in rgb[::-1]]]])
    return int(cv2.cvtColor(bgr, cv2.COLOR_BGR2HSV)[0, 0, 0])


def test_camera_shows_both_patches_at_the_ground_truth_pose(graph, ros):
    bridge, probe = graph
    assert spin_until(ros, lambda: probe.got[IMAGES])
    img = conv.bgr_from_image(probe.got[IMAGES][-1])
    assert img.shape == (240, 320, 3)
    state = conv.state_from_odometry(SPEC, probe.got[TRUTH][-1])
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


def test_nan_command_is_rejected_and_the_safe_action_applied(graph, ros):
    bridge, probe = graph
    got_applied = probe.got[APPLIED]
    probe.send(CMD, conv.twist_from_action(SPEC, [float("nan"), 0.5]))
    assert spin_until(ros, lambda: got_applied)
    applied = got_applied[-1].twist
    assert (applied.linear.x, applied.angular.z) == (0.0, 0.0)
    assert spin_until(ros, lambda: any(
        kv.key == "rejected" and kv.value == "1" for d in probe.got["/diagnostics"]
        for s in d.status for kv in s.values))
    # out-of-bounds values are clipped, not passed through
    probe.send(CMD, conv.twist_from_action(SPEC, [3.0, -0.5]))
    assert spin_until(ros, lambda: len(got_applied) == 2)
    assert got_applied[-1].twist.linear.x == 1.0 and got_applied[-1].twist.angular.z == -0.5


def test_a_named_subscriber_that_reports_an_unmatched_input_holds_the_first_state(ros):
    """wait_for_subscribers: the named node subscribes to /cmd_applied (matched), but its
    summary says its /clock, which the bridge publishes, has no publisher yet: no state
    goes out until it names only inputs nobody publishes (discovery is per pair of
    participants; node_support/start_gate.py)."""
    from adnode_ros.node_support.runtime import INPUTS_WITHOUT_PUBLISHER
    from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

    latent = ros.probe("latent_inference", listen={APPLIED: TwistStamped},
                       publish={"/diagnostics": DiagnosticArray})
    ros.add(SimBridge(parameter_overrides=[
        Parameter("robot", value="diffdrive"), Parameter("camera_width", value=64),
        Parameter("camera_height", value=48), Parameter("lockstep_wait_s", value=0.3),
        Parameter("wait_for_subscribers", value=["latent_inference"])]))
    truth = ros.probe("truth_probe", listen={TRUTH: Odometry})

    def report(unmatched: str) -> None:
        latent.send("/diagnostics", DiagnosticArray(status=[DiagnosticStatus(
            name="latent_inference", values=[KeyValue(key=INPUTS_WITHOUT_PUBLISHER,
                                                      value=unmatched)])]))

    assert spin_until(ros, lambda: latent.linked("/diagnostics", APPLIED))
    for _ in range(10):   # 2 s of reports that an input is not matched
        report("/clock")
        ros.spin_for(0.2)
    assert not truth.got[TRUTH] and not latent.got[APPLIED]
    report("/goal_pose")   # an input nobody publishes does not hold it
    assert spin_until(ros, lambda: truth.got[TRUTH], timeout=10)
