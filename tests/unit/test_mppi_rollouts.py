"""The rollouts a step keeps for the markers (``MPPI.keep_rollouts``): they leave the step
unchanged, are the step's own samples with their costs, alone and in a batch, and become a
MarkerArray whose lines and colours follow them."""

import numpy as np
import pytest
import torch
from adnode_ros.control.mppi import MPPI, FunctionMotionModel, GoalCritic, MPPISettings
from adnode_ros.control.mppi.optimizer import plan_batch
from adnode_ros.data.messages import jazzy_typestore, rollout_colours, state_positions
from adnode_ros.robots import ROBOT_NAMES, get_robot

TS = jazzy_typestore()


def unicycle(dt):
    def step(x, u):
        th = x[:, 2] + dt * u[:, 1]
        v = u[:, 0]
        return torch.stack([x[:, 0] + dt * v * torch.cos(th), x[:, 1] + dt * v * torch.sin(th),
                            th, v * torch.cos(th), v * torch.sin(th), u[:, 1]], 1)
    return step


class RecordingCritic(GoalCritic):
    """J1, remembering the last rollouts and costs it saw."""

    def __call__(self, states, actions):
        cost = super().__call__(states, actions)
        self.states, self.cost = states.clone(), cost.clone()
        return cost


def planner(seed=0, critic=None):
    s = MPPISettings.preset("diffdrive_goal", horizon=6, num_samples=40, dtype="float64")
    critic = critic or GoalCritic.from_settings(s, (0.5, 0.2))
    mppi = MPPI(s, FunctionMotionModel(unicycle(0.04)), critic)
    mppi.reset(seed=seed)
    return mppi


STATE = np.array([-0.3, 0.1, 0.4, 0.0, 0.0, 0.0])


def test_kept_rollouts_are_the_steps_samples_and_leave_the_step_unchanged():
    plain, keeping = planner(), planner(critic=RecordingCritic.from_settings(
        MPPISettings.preset("diffdrive_goal", dtype="float64"), (0.5, 0.2)))
    keeping.keep_rollouts = 7
    for _ in range(3):
        a, b = plain.plan(STATE), keeping.plan(STATE)
        assert a.rollouts is None and a.rollout_costs is None
        assert torch.equal(a.action, b.action) and torch.equal(a.sequence, b.sequence)
        assert b.rollouts.shape == (7, 7, 6) and b.rollout_costs.shape == (7,)
        critic = keeping.critic
        torch.testing.assert_close(b.rollouts, critic.states[:7], rtol=0, atol=0)
        torch.testing.assert_close(b.rollout_costs, critic.cost[:7], rtol=0, atol=0)
    keeping.keep_rollouts = 1000   # more than N: all of them
    assert keeping.plan(STATE).rollouts.shape[0] == 40


def test_a_batch_keeps_each_planners_own_rollouts():
    planners = [planner(seed) for seed in (1, 2)]
    alone = [planner(seed) for seed in (1, 2)]
    planners[1].motion_model = planners[0].motion_model
    planners[0].keep_rollouts, planners[1].keep_rollouts = 3, 0
    alone[0].keep_rollouts = 3
    batch = plan_batch(planners, np.stack([STATE, STATE]), None, [0.0, 0.0])
    first = alone[0].plan(STATE)
    assert batch[1].rollouts is None
    torch.testing.assert_close(batch[0].rollouts, first.rollouts)
    torch.testing.assert_close(batch[0].rollout_costs, first.rollout_costs)


@pytest.mark.parametrize("robot", ROBOT_NAMES)
def test_state_positions_are_the_odometry_positions(robot):
    spec = get_robot(robot)
    rng = np.random.default_rng(0)
    states = rng.normal(size=(4, 3, spec.nx))
    if spec.quaternion_slice:
        lo, hi = spec.quaternion_slice
        states[..., lo:hi] /= np.linalg.norm(states[..., lo:hi], axis=-1, keepdims=True)
    expected = np.array([[spec.state_to_odom(x)[0] for x in row] for row in states])
    np.testing.assert_allclose(state_positions(spec, states), expected)


def test_rollout_colours_run_from_green_to_red_with_the_cost():
    rgb = rollout_colours([3.0, 1.0, 2.0])
    np.testing.assert_allclose(rgb[1], (0.1, 0.8, 0.2))
    np.testing.assert_allclose(rgb[0], (0.9, 0.15, 0.1))
    np.testing.assert_allclose(rgb[2], (0.5, 0.475, 0.15))
    assert np.all(rollout_colours([1.0, np.nan]) == rollout_colours([0.0, 0.0]))


def rclpy_markers(spec, rollouts, costs, trajectory, stamp, frame):
    """The reference: the same MarkerArray built as rclpy messages."""
    from adnode_ros.data import marker_cdr as mc
    from adnode_ros.node_support import rclpy_messages as conv
    from geometry_msgs.msg import Point
    from visualization_msgs.msg import Marker, MarkerArray

    def line(ns, marker_id, points, rgba, width):
        m = Marker(ns=ns, id=marker_id, type=Marker.LINE_STRIP, action=Marker.ADD)
        m.header.stamp, m.header.frame_id = conv.stamp_msg(stamp), frame
        m.scale.x = width
        m.color.r, m.color.g, m.color.b, m.color.a = (float(v) for v in rgba)
        m.points = [Point(x=float(x), y=float(y), z=float(z)) for x, y, z in points]
        return m

    clear = Marker(action=Marker.DELETEALL)
    clear.header.stamp, clear.header.frame_id = conv.stamp_msg(stamp), frame
    out = MarkerArray(markers=[clear])
    for k, (points, rgb) in enumerate(zip(state_positions(spec, rollouts),
                                          rollout_colours(costs), strict=True)):
        out.markers.append(line(mc.ROLLOUTS_NS, k, points, (*rgb, mc.ROLLOUT_ALPHA),
                                mc.ROLLOUT_WIDTH_M))
    if trajectory is not None:
        out.markers.append(line(mc.OPTIMAL_NS, 0, state_positions(spec, trajectory),
                                mc.OPTIMAL_RGBA, mc.OPTIMAL_WIDTH_M))
    return out


@pytest.mark.parametrize("robot, k, h", [("quadrotor", 5, 4), ("diffdrive", 32, 21),
                                         ("sphero", 1, 1), ("msd", 0, 3)])
def test_the_marker_cdr_is_the_message_rclpy_would_serialise(robot, k, h):
    from adnode_ros.data.marker_cdr import rollout_markers_cdr
    from rclpy.serialization import deserialize_message, serialize_message
    from visualization_msgs.msg import MarkerArray

    spec = get_robot(robot)
    rng = np.random.default_rng(k)
    rollouts = rng.normal(size=(k, h, spec.nx))
    costs = rng.uniform(0, 5, size=k)
    for trajectory in (rollouts[0] if k else rng.normal(size=(h, spec.nx)), None):
        ours = rollout_markers_cdr(spec, rollouts, costs, trajectory, 1_234_567_891, "odom")
        reference = rclpy_markers(spec, rollouts, costs, trajectory, 1_234_567_891, "odom")
        theirs = serialize_message(reference)   # (its padding bytes are not zeroed)
        assert len(ours) == len(theirs)
        back = deserialize_message(ours, MarkerArray)
        assert back == deserialize_message(theirs, MarkerArray)   # float32 colours rounded
        decoded = TS.deserialize_cdr(ours, "visualization_msgs/msg/MarkerArray")   # the view's
        assert [len(m.points) for m in decoded.markers] == [len(m.points) for m in back.markers]
        assert len(back.markers) == 1 + k + (trajectory is not None)
        if k:
            assert back.markers[1].points[-1].x == state_positions(spec, rollouts)[0, -1, 0]
