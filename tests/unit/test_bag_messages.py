"""Message adapters: arrays <-> Odometry / Twist / TwistStamped / JointState, through CDR."""

from __future__ import annotations

import numpy as np
import pytest
from adnode_ros.data import messages as m
from adnode_ros.robots import get_robot

TS = m.jazzy_typestore()
STAMP_NS = 12_345_678_901

STATES = {
    "diffdrive": np.array([0.3, -0.2, 2.5, 0.1, -0.05, 0.7]),
    "quadrotor": np.concatenate([[0.1, -0.2, 0.3, 0.4, -0.5, 0.6],
                                 np.array([0.9, 0.1, -0.2, 0.3]) / np.linalg.norm(
                                     [0.9, 0.1, -0.2, 0.3])]),
    "msd": np.array([0.25, -1.5]),
}


def cdr_round_trip(msg, msgtype: str):
    return TS.deserialize_cdr(TS.serialize_cdr(msg, msgtype), msgtype)


@pytest.mark.parametrize("robot", list(STATES))
def test_state_round_trip_through_odometry(robot: str) -> None:
    spec = get_robot(robot)
    msg = cdr_round_trip(m.state_to_odometry(spec, STATES[robot], STAMP_NS), m.ODOMETRY)
    assert msg.header.frame_id == "odom" and msg.child_frame_id == "base_link"
    assert m.header_stamp_ns(msg) == STAMP_NS
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (12, 345_678_901)
    np.testing.assert_allclose(m.odometry_to_state(spec, msg), STATES[robot], atol=1e-15)


def test_diffdrive_twist_is_in_base_link() -> None:
    """REP-105: a robot heading +y (θ = π/2) moving along +y has twist.linear.x = speed."""
    spec = get_robot("diffdrive")
    msg = m.state_to_odometry(spec, [0.0, 0.0, np.pi / 2, 0.0, 0.4, 0.2], 0)
    lin, ang = msg.twist.twist.linear, msg.twist.twist.angular
    np.testing.assert_allclose([lin.x, lin.y, lin.z, ang.z], [0.4, 0.0, 0.0, 0.2], atol=1e-15)
    q = msg.pose.pose.orientation
    np.testing.assert_allclose([q.z, q.w], [np.sin(np.pi / 4), np.cos(np.pi / 4)])


@pytest.mark.parametrize("robot, action, fields", [
    ("diffdrive", [0.5, -0.25], {"linear.x": 0.5, "angular.z": -0.25}),
    ("quadrotor", [1.5, 0.1, -0.2, 0.3],
     {"linear.z": 1.5, "angular.x": 0.1, "angular.y": -0.2, "angular.z": 0.3}),
    ("msd", [-7.0], {"linear.x": -7.0}),
])
def test_action_round_trip_and_layout(robot: str, action: list[float],
                                      fields: dict[str, float]) -> None:
    spec = get_robot(robot)
    stamped = cdr_round_trip(m.action_to_twist_stamped(spec, action, STAMP_NS), m.TWIST_STAMPED)
    plain = cdr_round_trip(m.action_to_twist(spec, action), m.TWIST)
    assert m.header_stamp_ns(stamped) == STAMP_NS and stamped.header.frame_id == "base_link"
    for msg in (stamped, plain):
        np.testing.assert_array_equal(m.twist_to_action(spec, msg), action)
    twist = plain
    for name in m.TWIST_FIELDS:
        group, axis = name.split(".")
        assert getattr(getattr(twist, group), axis) == fields.get(name, 0.0), name


@pytest.mark.parametrize("robot", list(STATES))
def test_env_round_trip_with_labels(robot: str) -> None:
    spec = get_robot(robot)
    env = np.arange(1, spec.ne + 1) * 0.75
    msg = cdr_round_trip(m.env_to_joint_state(spec, env, STAMP_NS), m.JOINT_STATE)
    assert list(msg.name) == list(spec.env_factor_labels)
    assert m.header_stamp_ns(msg) == STAMP_NS
    np.testing.assert_array_equal(m.joint_state_to_env(spec, msg), env)


def test_env_labels_in_another_order_are_reordered() -> None:
    spec = get_robot("quadrotor")
    env = m.joint_fields_to_env(spec, ["wind_z", "wind_x", "wind_y"], [3.0, 1.0, 2.0])
    np.testing.assert_array_equal(env, [1.0, 2.0, 3.0])


def test_latent_round_trip() -> None:
    z = np.linspace(-1.0, 1.0, 8)
    for complete in (True, False):
        msg = cdr_round_trip(m.latent_to_joint_state(z, complete, STAMP_NS), m.JOINT_STATE)
        assert list(msg.name) == [f"z{i}" for i in range(8)] + ["history_complete"]
        assert msg.position[-1] == (1.0 if complete else 0.0)
        z_back, complete_back = m.joint_state_to_latent(msg, nz=8)
        np.testing.assert_array_equal(z_back, z)
        assert complete_back is complete


@pytest.mark.parametrize("call, match", [
    (lambda: m.state_to_odometry(get_robot("msd"), [np.nan, 0.0], 0), "NaN"),
    (lambda: m.state_to_odometry(get_robot("msd"), [0.0, 0.0, 0.0], 0), r"shape \[2\]"),
    (lambda: m.state_to_odometry(get_robot("msd"), [0.0, 0.0], -1), ">= 0"),
    (lambda: m.action_to_twist(get_robot("diffdrive"), [0.1]), r"shape \[2\]"),
    (lambda: m.action_to_twist(get_robot("diffdrive"), [0.1, np.inf]), "NaN or Inf"),
    (lambda: m.twist_fields_to_action(get_robot("msd"), [np.nan, 0, 0], [0, 0, 0]), "NaN"),
    (lambda: m.odom_fields_to_state(get_robot("diffdrive"), [0, 0, 0], [0, 0, 0, 0],
                                    [0, 0, 0], [0, 0, 0]), "zero quaternion"),
    (lambda: m.joint_fields_to_env(get_robot("quadrotor"), ["wind_x", "wind_y", "gust"],
                                   [0, 0, 0]), "do not match"),
    (lambda: m.joint_fields_to_env(get_robot("msd"), ["mass"], [1.0, 2.0]), r"shape \[1\]"),
    (lambda: m.env_to_joint_state(get_robot("msd"), [np.nan], 0), "NaN"),
    (lambda: m.joint_fields_to_latent(["z0", "z1", "history_complete"], [0, 0, 1], nz=8),
     "do not match"),
    (lambda: m.joint_fields_to_latent(["z0", "done"], [0, 1]), "do not match"),
    (lambda: m.joint_fields_to_latent(["z0", "history_complete"], [0, 0.5]), "0.0 or 1.0"),
    (lambda: m.latent_to_joint_fields([0.0, np.nan], True), "NaN"),
    (lambda: m.odometry_to_state(get_robot("msd"), m.action_to_twist(get_robot("msd"), [1.0])),
     "expected a nav_msgs/msg/Odometry"),
])
def test_bad_input_is_a_clear_value_error(call, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        call()


@pytest.mark.parametrize("quaternion, match", [
    ((0.0, 0.0, np.inf, 1.0), "NaN or Inf"),
    ((np.nan, 0.0, 0.0, 1.0), "NaN or Inf"),
    ((0.0, 0.0, 0.0, 0.0), "zero quaternion"),
    ((0.0, 0.0, 0.0, 0.5), r"norm 0\.5 is outside 1 ± 0\.001"),
    ((0.0, 0.0, 0.6 * 1.0015, 0.8 * 1.0015), "not a unit quaternion"),
    ((0.0, 0.0, 0.0, 1.0011), "not a unit quaternion"),
])
def test_odometry_orientation_must_be_a_unit_quaternion(quaternion, match: str) -> None:
    spec = get_robot("diffdrive")
    with pytest.raises(m.QuaternionError, match=match):
        m.odom_fields_to_state(spec, [0, 0, 0], quaternion, [0, 0, 0], [0, 0, 0])
    msg = m.state_to_odometry(spec, [0.1, 0.2, 0.3, 0.0, 0.0, 0.0], 0)
    o = msg.pose.pose.orientation
    o.x, o.y, o.z, o.w = quaternion
    with pytest.raises(ValueError, match=match):
        m.odometry_to_state(spec, msg)


@pytest.mark.parametrize("scale", [1.0 - 9e-4, 1.0 + 9e-4])
def test_a_quaternion_within_the_tolerance_is_accepted(scale: float) -> None:
    spec = get_robot("diffdrive")
    q = scale * np.array([0.0, 0.0, np.sin(0.4), np.cos(0.4)])
    state = m.odom_fields_to_state(spec, [0.1, 0.2, 0.0], q, [0, 0, 0], [0, 0, 0])
    assert state[2] == pytest.approx(0.8, abs=1e-12)


def test_a_state_whose_orientation_is_not_unit_is_not_written() -> None:
    quadrotor = get_robot("quadrotor")
    state = STATES["quadrotor"].copy()
    state[6:10] *= 1.01
    with pytest.raises(ValueError, match="not a unit quaternion"):
        m.state_to_odometry(quadrotor, state, 0)
