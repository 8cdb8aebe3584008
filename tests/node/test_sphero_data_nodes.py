"""In-process rclpy tests of the Sphero data-collection nodes: texture_labeler labels poses by
stamp, random_driver answers each odometry stamp once and closes a lock-step loop with the
stand-in's sim_bridge."""

from __future__ import annotations

import numpy as np
from adnode_ros.node_support import rclpy_messages as conv
from adnode_ros.nodes.random_driver import RandomDriverNode
from adnode_ros.nodes.sim_bridge import SimBridge
from adnode_ros.nodes.texture_labeler import TextureLabelerNode
from adnode_ros.robots import get_robot
from adnode_ros.robots.sphero import state_from_pose_velocity
from geometry_msgs.msg import PoseStamped, Twist, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

SPEC = get_robot("sphero")


def spin_until(ros, predicate, timeout: float = 20) -> bool:
    return ros.spin_until(predicate, timeout, poll_s=0.05)


def test_texture_labeler_publishes_the_friction_under_each_pose(ros):
    ros.add(TextureLabelerNode(parameter_overrides=[Parameter("layout", value="layout1")]))
    probe = ros.probe("probe", listen={"/sim/env_factors": JointState},
                      publish={"/robot/pose": PoseStamped})
    got = probe.got["/sim/env_factors"]
    assert spin_until(ros, lambda: probe.linked("/robot/pose"))
    poses = [((-1.0, 0.2), 16_666_667, 0.5), ((0.0, 0.0), 33_333_333, 0.2),
             ((0.4, 0.4), 50_000_000, 0.2)]
    for (x, y), stamp, _ in poses:
        msg = PoseStamped()
        msg.header.stamp = conv.stamp_msg(stamp)
        msg.pose.position.x, msg.pose.position.y = x, y
        msg.pose.orientation.w = 1.0
        probe.send("/robot/pose", msg)
    assert spin_until(ros, lambda: len(got) == len(poses))
    assert [conv.stamp_ns(m.header.stamp) for m in got] == [p[1] for p in poses]
    assert [list(m.name) for m in got] == [["friction"]] * 3
    assert [list(m.position) for m in got] == [[p[2]] for p in poses]


def test_random_driver_answers_each_odometry_stamp_once(ros):
    ros.add(RandomDriverNode(parameter_overrides=[Parameter("seed", value=4)]))
    probe = ros.probe("probe", listen={"/cmd_vel": Twist}, publish={"/robot/odom": Odometry})
    cmds = probe.got["/cmd_vel"]
    assert spin_until(ros, lambda: probe.linked("/robot/odom", "/cmd_vel"))
    state = state_from_pose_velocity(0.0, 0.0, 0.3, 0.0, 0.0)
    for stamp in (0, 66_666_667, 66_666_667, 133_333_333):   # one lock-step re-publish
        probe.send("/robot/odom", conv.odometry(SPEC, state, stamp))
    assert spin_until(ros, lambda: len(cmds) == 3)
    spin_until(ros, lambda: len(cmds) > 3, timeout=0.5)
    assert len(cmds) == 3
    acts = np.array([conv.action_from_twist(SPEC, c) for c in cmds])
    assert np.all(np.abs(acts[:, 0]) <= 1.0) and np.all(np.abs(acts[:, 1]) <= np.pi / 4)
    assert np.all(acts == acts[0])   # held for hold_steps (5)


def test_random_driver_runs_the_stand_in_in_lock_step(ros):
    bridge = ros.add(SimBridge(parameter_overrides=[
        Parameter("robot", value="sphero"), Parameter("layout", value="layout1"),
        Parameter("random_start", value=True), Parameter("seed", value=2),
        Parameter("camera_enabled", value=False), Parameter("lockstep_wait_s", value=0.3)]))
    ros.add(RandomDriverNode(parameter_overrides=[Parameter("layout", value="layout1")]))
    probe = ros.probe("probe", listen={"/cmd_applied": TwistStamped})
    applied = probe.got["/cmd_applied"]
    assert spin_until(ros, lambda: len(applied) >= 60, timeout=60.0)
    stamps = [conv.stamp_ns(m.header.stamp) for m in applied[:60]]
    assert stamps == [k * 66_666_667 for k in range(60)]   # one command per step, none lost
    assert bridge.session.counts["rejected"] == 0 and bridge.session.counts["clipped"] == 0
    table = bridge.session.sim.layout.table
    assert table.contains(bridge.session.current.state[:2], margin=0.1)
