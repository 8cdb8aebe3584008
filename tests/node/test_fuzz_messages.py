"""Fuzzing the rclpy side with hypothesis: node_support/rclpy_messages.py and the callbacks of the running
planner, tracker and estimator nodes fed generated messages (any floats, NaN/Inf, any stamps,
labels, image sizes and encodings). A callback never raises (an exception there would end the
node's spin), and what the planner publishes is always a finite command within its bounds; the
conversions raise nothing but ValueError. Examples per run: conversions 200, planner 200,
tracker 150, estimator 150."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from adnode_ros.control.planner_core import StepMatcher
from adnode_ros.dynamics import create_model, save_model
from adnode_ros.node_support import rclpy_messages as conv
from adnode_ros.nodes.camera_blob_tracker import CameraBlobTracker
from adnode_ros.nodes.mppi_planner import MPPIPlanner
from adnode_ros.nodes.state_estimator import StateEstimatorNode
from adnode_ros.robots import ROBOT_NAMES, get_robot
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped, Twist
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from nav_msgs.msg import Odometry, Path
from rclpy.parameter import Parameter
from sensor_msgs.msg import CameraInfo, Image, JointState

FUZZ = {"deadline": None, "suppress_health_check": [HealthCheck.too_slow,
                                                    HealthCheck.function_scoped_fixture]}
SPEC = get_robot("diffdrive")
NZ = 8
INT32_MAX, UINT32_MAX = 2**31 - 1, 2**32 - 1

floats = st.floats(allow_nan=True, allow_infinity=True, width=64)
#: Mostly sane values, sometimes anything.
coords = st.one_of(st.floats(-2.0, 2.0), floats)
stamps = st.builds(lambda sec, nsec: Time(sec=sec, nanosec=nsec),
                   st.one_of(st.integers(0, 1000), st.integers(-INT32_MAX - 1, INT32_MAX)),
                   st.one_of(st.integers(0, 999_999_999), st.integers(0, UINT32_MAX)))


class Recorder:
    """Stands in for a publisher: keeps what is published."""

    def __init__(self) -> None:
        self.sent: list = []

    def publish(self, msg) -> None:
        self.sent.append(msg)

    def get_subscription_count(self) -> int:
        return 1


@st.composite
def odometry(draw) -> Odometry:
    msg = Odometry()
    msg.header.stamp = draw(stamps)
    msg.header.frame_id = draw(st.sampled_from(["odom", "", "map"]))
    p, o, t = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist
    p.x, p.y, p.z = draw(coords), draw(coords), draw(coords)
    o.x, o.y, o.z, o.w = (draw(coords) for _ in range(4))
    t.linear.x, t.linear.y, t.linear.z = (draw(coords) for _ in range(3))
    t.angular.x, t.angular.y, t.angular.z = (draw(coords) for _ in range(3))
    return msg


@st.composite
def latent(draw) -> JointState:
    msg = JointState()
    msg.header.stamp = draw(stamps)
    good = [f"z{i}" for i in range(NZ)] + ["history_complete"]
    if draw(st.booleans()):   # well formed (values anything finite or not)
        msg.name = good
        msg.position = draw(st.lists(st.one_of(st.floats(-3, 3), floats), min_size=NZ,
                                     max_size=NZ)) + [draw(st.sampled_from([0.0, 1.0]))]
        return msg
    msg.name = draw(st.one_of(st.just(good), st.lists(st.text(max_size=6), max_size=10)))
    msg.position = draw(st.lists(st.one_of(st.floats(-3, 3), floats, st.sampled_from([0.0, 1.0])),
                                 min_size=len(msg.name), max_size=len(msg.name)))
    return msg


@st.composite
def step(draw) -> tuple[Odometry, JointState]:
    """Odometry and a latent of the same stamp (so the planner plans on them)."""
    odom, lat = draw(odometry()), draw(latent())
    if draw(st.booleans()):   # a plausible state, so the planner plans on it
        state = np.array([draw(st.floats(-1.0, 1.0)) for _ in range(SPEC.nx)])
        odom = conv.odometry(SPEC, state, 0)
        odom.header.stamp = draw(stamps)
    lat.header.stamp = odom.header.stamp
    return odom, lat


@st.composite
def goal(draw) -> PoseStamped:
    msg = PoseStamped()
    msg.pose.position.x, msg.pose.position.y = draw(coords), draw(coords)
    return msg


@st.composite
def path(draw) -> Path:
    msg = Path()
    for _ in range(draw(st.integers(0, 5))):
        ps = PoseStamped()
        ps.pose.position.x, ps.pose.position.y = draw(coords), draw(coords)
        msg.poses.append(ps)
    return msg


@st.composite
def image(draw) -> Image:
    msg = Image()
    msg.header.stamp = draw(stamps)
    msg.width = draw(st.one_of(st.integers(0, 64), st.integers(0, UINT32_MAX)))
    msg.height = draw(st.one_of(st.integers(0, 64), st.integers(0, UINT32_MAX)))
    msg.step = draw(st.one_of(st.just(3 * msg.width), st.integers(0, UINT32_MAX)))
    msg.encoding = draw(st.sampled_from(["bgr8", "rgb8", "mono8", "16UC1", "", "bgra8"]))
    size = draw(st.one_of(st.just(min(msg.height * msg.step, 20_000)), st.integers(0, 2000)))
    msg.data = draw(st.binary(min_size=size, max_size=size))
    return msg


@st.composite
def camera_info(draw) -> CameraInfo:
    msg = CameraInfo()
    msg.width, msg.height = draw(st.integers(0, 2000)), draw(st.integers(0, 2000))
    msg.distortion_model = draw(st.sampled_from(["plumb_bob", "", "fisheye", "rational_poly"]))
    msg.d = draw(st.lists(coords, max_size=8))
    msg.k = draw(st.lists(coords, min_size=9, max_size=9))
    msg.r = draw(st.lists(coords, min_size=9, max_size=9))
    msg.p = draw(st.lists(coords, min_size=12, max_size=12))
    return msg


@st.composite
def pose(draw) -> PoseStamped:
    msg = PoseStamped()
    msg.header.stamp = draw(stamps)
    msg.pose.position.x, msg.pose.position.y = draw(coords), draw(coords)
    o = msg.pose.orientation
    o.x, o.y, o.z, o.w = (draw(coords) for _ in range(4))
    return msg


@settings(max_examples=200, **FUZZ)
@given(robot=st.sampled_from(ROBOT_NAMES), odom=odometry(),
       action=st.lists(floats, min_size=0, max_size=5), stamp_ns=st.integers(-10**19, 10**19),
       img=image())
def test_conversions_raise_only_value_errors(robot, odom, action, stamp_ns, img):
    spec = get_robot(robot)
    state = conv.state_from_odometry(spec, odom)
    assert state.shape == (spec.nx,)   # may be non-finite: the nodes check (planner, latent)
    try:
        checked = conv.checked_state_from_odometry(spec, odom)
    except ValueError:   # NaN/Inf or an orientation that is not a unit quaternion
        o = odom.pose.pose.orientation
        quaternion = np.array([o.x, o.y, o.z, o.w])
        assert not np.all(np.isfinite(state)) or not np.all(np.isfinite(quaternion)) \
            or abs(np.linalg.norm(quaternion) - 1.0) > 1e-3 or not math.isfinite(
                odom.pose.pose.position.z) or not np.all(np.isfinite(
                    [odom.twist.twist.linear.z, odom.twist.twist.angular.x,
                     odom.twist.twist.angular.y]))
    else:
        assert checked.shape == (spec.nx,) and np.all(np.isfinite(checked))
    try:
        twist = conv.twist_from_action(spec, np.array(action))
    except ValueError:
        pass
    else:
        got = conv.action_from_twist(spec, twist)
        want = np.array(action[:spec.nu], dtype=float)
        np.testing.assert_array_equal(got[:len(want)], want)
    try:
        back = conv.stamp_ns(conv.stamp_msg(stamp_ns))
    except ValueError:
        assert not 0 <= stamp_ns <= conv.MAX_STAMP_NS
    else:
        assert back == stamp_ns
    try:
        arr = conv.bgr_from_image(img)
    except ValueError:
        pass
    else:
        assert arr.shape == (img.height, img.width, 3)


@pytest.fixture(scope="module")
def nodes(tmp_path_factory, ros_module):
    """The three nodes (never spun: the tests call their callbacks), each publisher replaced by
    a Recorder."""
    path = tmp_path_factory.mktemp("model") / "adnode_p2"
    torch.manual_seed(0)
    save_model(create_model("diffdrive", "adnode_p2"), path)
    planner = ros_module.add(MPPIPlanner(parameter_overrides=[Parameter(k, value=v) for k, v in {
        "model_path": str(path), "mode": "realtime", "use_sim_time": True, "num_samples": 64,
        "horizon": 5}.items()]))   # no /clock: the node clock is 0, so no stamp is stale
    tracker = ros_module.add(CameraBlobTracker())
    estimator = ros_module.add(StateEstimatorNode())
    recorders = {}
    for node, names in ((planner, ("pub_cmd", "pub_path", "pub_diag")),
                        (tracker, ("pub_pose", "pub_diag")), (estimator, ("pub_odom",))):
        for name in names:
            recorders[(node.get_name(), name)] = Recorder()
            setattr(node, name, recorders[(node.get_name(), name)])
    return planner, tracker, estimator, recorders


@settings(max_examples=200, **FUZZ)
@given(inputs=st.lists(st.one_of(st.tuples(st.just("step"), step()),
                                 st.tuples(st.just("odom"), odometry()),
                                 st.tuples(st.just("latent"), latent()),
                                 st.tuples(st.just("goal"), goal()),
                                 st.tuples(st.just("plan"), path())), min_size=1, max_size=6))
def test_the_planner_takes_any_input_and_commands_within_bounds(nodes, inputs):
    planner, _, _, recorders = nodes
    cmds = recorders[("mppi_planner", "pub_cmd")]
    start = len(cmds.sent)
    planner.session.matcher = StepMatcher(None)   # each example from fresh stamps (realtime matcher)
    callbacks = {"odom": planner._on_odom, "latent": planner._on_latent,
                 "goal": planner._on_goal, "plan": planner._on_plan}
    for kind, msg in inputs:
        if kind == "step":
            planner._on_odom(msg[0])
            planner._on_latent(msg[1])
        else:
            callbacks[kind](msg)
    planner._check_staleness()
    low, high = planner.session.core.low, planner.session.core.high
    for twist in cmds.sent[start:]:
        assert isinstance(twist, Twist)
        a = conv.action_from_twist(SPEC, twist)
        assert np.all(np.isfinite(a)) and np.all(a >= low) and np.all(a <= high), a
    goal_xy = planner.session.core.mppi.critic
    for attr in ("goal",):
        if hasattr(goal_xy, attr):
            g = getattr(goal_xy, attr).cpu().numpy()
            assert np.all(np.isfinite(g)) and np.max(np.abs(g)) <= planner.settings.goal_limit_m


@settings(max_examples=150, **FUZZ)
@given(frames=st.lists(st.one_of(st.tuples(st.just("image"), image()),
                                 st.tuples(st.just("info"), camera_info())),
                       min_size=1, max_size=4))
def test_the_tracker_takes_any_frame_and_publishes_finite_poses(nodes, frames):
    _, tracker, _, recorders = nodes
    poses = recorders[("camera_blob_tracker", "pub_pose")]
    start = len(poses.sent)
    for kind, msg in frames:
        (tracker._on_image if kind == "image" else tracker._on_info)(msg)
    for p in poses.sent[start:]:
        assert all(math.isfinite(v) for v in (p.pose.position.x, p.pose.position.y))
    assert tracker.counts["frames"] >= tracker.counts["poses"]


@settings(max_examples=150, **FUZZ)
@given(poses=st.lists(pose(), min_size=1, max_size=6))
def test_the_estimator_takes_any_pose_and_publishes_finite_odometry(nodes, poses):
    _, _, estimator, recorders = nodes
    out = recorders[("state_estimator", "pub_odom")]
    start = len(out.sent)
    for msg in poses:
        estimator._on_pose(msg)
    for odom in out.sent[start:]:
        assert np.all(np.isfinite(conv.state_from_odometry(SPEC, odom)))


def test_a_step_at_the_end_of_time_and_invalid_stamps_are_survived(nodes):
    """Stamps hypothesis rarely draws: the last representable time (the planned path's later
    poses would overflow builtin_interfaces/Time) and stamps that are not times."""
    planner, _, estimator, recorders = nodes
    planner.session.matcher = StepMatcher(None)
    cmds = recorders[("mppi_planner", "pub_cmd")]
    latent_msg = JointState(name=[f"z{i}" for i in range(NZ)] + ["history_complete"],
                            position=[0.0] * NZ + [1.0])
    invalid = planner.session.counts["invalid_stamps"], estimator.counts["invalid_stamp"]
    for stamp in (Time(sec=INT32_MAX, nanosec=999_999_999), Time(sec=3, nanosec=UINT32_MAX),
                  Time(sec=-5, nanosec=0)):
        n = len(cmds.sent)
        odom = conv.odometry(SPEC, np.array([0.1, 0.2, 0.3, 0.1, 0.0, 0.0]), 0)
        odom.header.stamp = latent_msg.header.stamp = stamp
        planner._on_odom(odom)
        planner._on_latent(latent_msg)
        estimator._on_pose(PoseStamped(header=odom.header))
        valid = stamp.sec >= 0 and stamp.nanosec < 1_000_000_000
        assert len(cmds.sent) == n + valid
    assert planner.session.counts["invalid_stamps"] - invalid[0] == 4   # odometry and latent, twice
    assert estimator.counts["invalid_stamp"] - invalid[1] == 2
