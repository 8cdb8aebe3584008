"""The rollouts a step keeps for the markers (``MPPI.keep_rollouts``): they leave the step
unchanged, are the step's own samples with their costs, alone and in a batch, and become a
MarkerArray whose lines and colours follow them."""

import numpy as np
import pytest
import torch
from adnode_ros.control.mppi import MPPI, FunctionMotionModel, GoalCritic, MPPISettings
from adnode_ros.control.mppi.optimizer import plan_batch
from adnode_ros.data.messages import rollout_colours, state_positions
from adnode_ros.robots import ROBOT_NAMES, get_robot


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


def test_rollout_markers_hold_one_line_per_rollout_and_the_optimal_one():
    from adnode_ros.node_support import rclpy_messages as conv
    from visualization_msgs.msg import Marker

    spec = get_robot("quadrotor")
    rollouts = np.zeros((5, 4, spec.nx))
    rollouts[..., 6] = 1.0
    rollouts[..., 2] = np.arange(4)        # z rises along each rollout
    rollouts[:, :, 0] = np.arange(5)[:, None]
    msg = conv.rollout_markers(spec, rollouts, np.arange(5.0), rollouts[0], 123, "odom")
    assert msg.markers[0].action == Marker.DELETEALL
    lines = [m for m in msg.markers if m.ns == conv.ROLLOUTS_NS]
    assert [m.id for m in lines] == list(range(5))
    assert all(len(m.points) == 4 and m.type == Marker.LINE_STRIP for m in lines)
    assert [p.z for p in lines[2].points] == [0.0, 1.0, 2.0, 3.0]
    assert lines[3].points[0].x == 3.0
    assert lines[0].color.g > lines[0].color.r and lines[4].color.r > lines[4].color.g
    (optimal,) = [m for m in msg.markers if m.ns == conv.OPTIMAL_NS]
    assert len(optimal.points) == 4 and optimal.header.stamp.nanosec == 123
