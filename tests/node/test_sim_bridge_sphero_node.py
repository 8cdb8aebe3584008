"""In-process rclpy test of the sim_bridge as the Sphero stand-in: 60 fps camera frames on the
frame grid, state in the Sphero layout, the command mapping applied, no env factors."""

from __future__ import annotations

import numpy as np
import pytest
from adnode_ros.node_support import rclpy_messages as conv
from adnode_ros.nodes.sim_bridge import SimBridge
from adnode_ros.robots import get_robot
from adnode_ros.robots.sphero import heading_of, yaw_to_heading_deg
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.parameter import Parameter
from sensor_msgs.msg import Image

SPEC = get_robot("sphero")
TRUTH, IMAGES, APPLIED = "/sim/ground_truth", "/camera/image_raw", "/cmd_applied"


def spin_until(ros, predicate, timeout: float = 20) -> bool:
    return ros.spin_until(predicate, timeout, poll_s=0.05)


@pytest.fixture()
def graph(ros):
    bridge = ros.add(SimBridge(parameter_overrides=[
        Parameter("robot", value="sphero"), Parameter("layout", value="layout1"),
        Parameter("initial_state", value=[-1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0]),
        Parameter("camera_fps", value=60.0), Parameter("camera_width", value=160),
        Parameter("camera_height", value=120), Parameter("lockstep_wait_s", value=0.3)]))
    probe = ros.probe("probe", listen={TRUTH: Odometry, IMAGES: Image, APPLIED: TwistStamped},
                      publish={"/cmd_vel": Twist})
    assert spin_until(ros, lambda: probe.linked("/cmd_vel") and probe.got[TRUTH])
    return bridge, probe


def test_sphero_bridge_steps_four_frames_per_command_in_the_sphero_layout(graph, ros):
    bridge, probe = graph
    got = {"truth": probe.got[TRUTH], "images": probe.got[IMAGES],
           "applied": probe.got[APPLIED]}
    assert bridge.pub_env is None and probe.count_publishers("/sim/env_factors") == 0
    stamps = [0]
    for _ in range(6):
        probe.send("/cmd_vel", conv.twist_from_action(SPEC, [0.6, 0.1]))
        assert spin_until(ros, lambda: conv.stamp_ns(got["truth"][-1].header.stamp)
                          > stamps[-1])
        stamps.append(conv.stamp_ns(got["truth"][-1].header.stamp))
        # the step's last frame (the tracker's keep-last-10 queue must not overflow)
        assert spin_until(ros, lambda: any(conv.stamp_ns(m.header.stamp) == stamps[-1]
                                           for m in got["images"]))
    frame_ns = [round(k * 1e9 / 60) for k in range(0, 25, 4)]
    assert stamps == frame_ns
    image_stamps = sorted({conv.stamp_ns(m.header.stamp) for m in got["images"]})
    assert image_stamps == [round(k * 1e9 / 60) for k in range(25)]   # every frame, 60 fps
    state = conv.state_from_odometry(SPEC, got["truth"][-1])
    np.testing.assert_allclose(state, bridge.session.current.state, atol=1e-9)
    assert state[0] > -1.0 and np.hypot(state[2], state[3]) == pytest.approx(1.0)
    assert [conv.stamp_ns(m.header.stamp) for m in got["applied"]] == stamps[:-1]
    # the applied action is the action; the Sphero command went through the driver's mapping
    assert got["applied"][-1].twist.linear.x == pytest.approx(0.6)
    # u_turn relative to the heading at the last command's state (not integrated over six)
    before = next(m for m in got["truth"] if conv.stamp_ns(m.header.stamp) == stamps[-2])
    measured = yaw_to_heading_deg(float(heading_of(conv.state_from_odometry(SPEC, before))))
    last = bridge.session.sim.last_command
    assert last.speed == 153 and last.heading == round(measured - np.degrees(0.1)) % 360
    assert last.heading != round(-6 * np.degrees(0.1)) % 360
