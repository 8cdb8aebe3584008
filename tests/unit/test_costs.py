"""Costs J1, J2, J3 and the mass-spring-damper cost against hand-computed values."""

import math

import numpy as np
import pytest
import torch
from adnode_ros.control.mppi import (
    GoalCritic,
    MPPISettings,
    MSDCritic,
    PathCritic,
    PlanarLayout,
    QuadrotorCritic,
)
from adnode_ros.control.mppi.critics import signed_speed
from adnode_ros.control.paths import (
    SPHERO_CIRCLE_RADIUS,
    CircleReference,
    HoverReference,
    sphero_circle_path,
    waypoint_path,
)
from adnode_ros.control.tasks import make_critic

PI = math.pi
F64 = torch.float64


def dd(x, y, theta, vx, vy):
    """A diff-drive state [x, y, θ, ẋ, ẏ, ω] (ω unused by the costs)."""
    return [x, y, theta, vx, vy, 0.0]


def goal_critic():
    return GoalCritic((0.0, 0.0), w_velocity=2.0, w_heading=0.5, goal_speed=0.6,
                      slow_radius=0.3, heading_fade_radius=0.05, dtype=F64)


def test_j1_by_hand():
    states = torch.tensor([[
        dd(1.0, 0.0, PI, -0.5, 0.0),  # d 1: v_ref 0.6, facing the goal, 0.5 m/s toward it
        dd(0.15, 0.0, PI / 2, 0.0, 0.0),  # d 0.15: v_ref 0.3, heading error −π/2, at rest
        dd(0.02, 0.0, 0.0, 0.1, 0.0),  # d 0.02: v_ref 0.04, error −π, heading weight × 0.4
    ]], dtype=F64)
    expected = (2.0 * 0.1 ** 2
                + 2.0 * 0.3 ** 2 + 0.5 * (PI / 2) ** 2
                + 2.0 * 0.06 ** 2 + 0.5 * 0.4 * PI ** 2)
    cost = goal_critic()(states, torch.zeros(1, 2, 2, dtype=F64))
    assert cost.shape == (1,)
    assert cost.item() == pytest.approx(expected, rel=1e-12)


def test_j1_reversing_away_costs_more_than_driving_to_the_goal():
    # both face the goal (θ = π from x = 1); one moves toward it, the other backs away
    states = torch.tensor([[dd(1.0, 0.0, PI, -0.5, 0.0)], [dd(1.0, 0.0, PI, 0.5, 0.0)]],
                          dtype=F64)
    cost = goal_critic()(states, torch.zeros(2, 0, 2, dtype=F64))
    assert cost.tolist() == pytest.approx([2.0 * 0.1 ** 2, 2.0 * 1.1 ** 2])


def test_j1_heading_is_wrapped():
    # θ = π − 0.1 and θ_pp = −π + 0.1 (goal just below the negative x axis): error 0.2 rad
    goal = (-1.0, -math.tan(0.1))
    critic = GoalCritic(goal, 0.0, 1.0, 0.6, 0.3, 0.05, dtype=F64)
    cost = critic(torch.tensor([[dd(0.0, 0.0, PI - 0.1, 0.0, 0.0)]], dtype=F64), None)
    assert cost.item() == pytest.approx(0.2 ** 2, rel=1e-9)


def test_j2_by_hand_on_a_straight_path():
    path = waypoint_path([(0.0, 0.0), (10.0, 0.0)])
    critic = PathCritic(path, horizon=2, dt=0.1, w_position=100.0, w_velocity=2.0,
                        w_heading=0.5, path_speed=0.5, dtype=F64)
    states = torch.tensor([[
        dd(1.0, 0.1, 0.1, 0.5, 0.0),  # closest point s = 1: ref (1, 0), heading 0
        dd(1.1, 0.0, -0.2, 0.3, 0.4),  # ref (1.05, 0); speed 0.5, forward
        dd(1.2, -0.1, 3.0, 0.0, 0.0),  # ref (1.1, 0); at rest
    ]], dtype=F64)
    critic.prepare(states[0, 0], time=0.0)
    np.testing.assert_allclose(critic.ref_xy, [[1.0, 0.0], [1.05, 0.0], [1.1, 0.0]],
                               atol=1e-12)
    expected = (100.0 * 0.01 + 0.5 * 0.01
                + 100.0 * 0.05 ** 2 + 0.5 * 0.04
                + 100.0 * (0.1 ** 2 + 0.1 ** 2) + 2.0 * 0.25 + 0.5 * 9.0)
    assert critic(states, None).item() == pytest.approx(expected, rel=1e-9)


def test_j2_reference_runs_around_a_corner():
    path = waypoint_path([(0.0, 0.0), (1.0, 0.0), (1.0, 1.0)])
    critic = PathCritic(path, horizon=3, dt=0.5, w_position=1.0, w_velocity=0.0,
                        w_heading=0.0, path_speed=0.4, dtype=F64)
    critic.prepare(torch.tensor(dd(0.6, -0.3, 0.0, 0.0, 0.0), dtype=F64), time=0.0)
    # closest s = 0.6; ahead 0, 0.2, 0.4, 0.6 m -> s = 0.6, 0.8, 1.0, 1.2
    np.testing.assert_allclose(critic.ref_xy, [[0.6, 0], [0.8, 0], [1.0, 0], [1.0, 0.2]],
                               atol=1e-12)
    assert critic.ref_heading[-1].item() == pytest.approx(PI / 2)


def quad(p, q, v=(0.0, 0.0, 0.0)):
    return [*p, *v, *q]


def test_j3_hover_by_hand():
    alpha = 0.6  # rad about x
    q_tilt = (math.cos(alpha / 2), math.sin(alpha / 2), 0.0, 0.0)
    critic = QuadrotorCritic(HoverReference((0.0, 0.0, 1.0)), horizon=2, dt=0.02,
                             w_position=10.0, w_quaternion=3.0, dtype=F64)
    states = torch.tensor([[
        quad((0.0, 0.0, 1.0), (1.0, 0.0, 0.0, 0.0)),
        quad((0.1, 0.2, 0.8), q_tilt),
        quad((0.0, 0.0, 1.0), [2.0 * c for c in q_tilt]),  # not unit: normalised first
    ]], dtype=F64)
    critic.prepare(states[0, 0], time=3.0)
    expected = 10.0 * (0.01 + 0.04 + 0.04) + 2 * 3.0 * math.sin(alpha / 2) ** 2
    assert critic(states, None).item() == pytest.approx(expected, rel=1e-9)


def test_j3_circle_is_time_indexed():
    dt = 0.02
    critic = QuadrotorCritic(CircleReference(), horizon=1, dt=dt, w_position=1.0,
                             w_quaternion=0.0, dtype=F64)
    critic.prepare(torch.zeros(10, dtype=F64), time=1.25)  # a quarter lap: p_ref = (0, 0.5, 0)
    phase = 2 * PI * (1.25 + dt) / 5.0
    np.testing.assert_allclose(
        critic.ref_pos, [[0.0, 0.5, 0.0], [0.5 * math.cos(phase), 0.5 * math.sin(phase), 0.0]],
        atol=1e-12)
    at_origin = torch.tensor([[quad((0, 0, 0), (1, 0, 0, 0))] * 2], dtype=F64)
    assert critic(at_origin, None).item() == pytest.approx(2 * 0.25)


def test_j3_velocity_term_uses_the_reference_velocity():
    dt = 0.02
    critic = QuadrotorCritic(CircleReference(), horizon=1, dt=dt, w_position=0.0,
                             w_quaternion=0.0, w_velocity=2.0, dtype=F64)
    critic.prepare(torch.zeros(10, dtype=F64), time=0.0)
    speed = 0.5 * 2 * PI / 5.0  # m/s along the circle
    phase = 2 * PI * dt / 5.0
    np.testing.assert_allclose(
        critic.ref_vel, [[0.0, speed, 0.0], [-speed * math.sin(phase), speed * math.cos(phase),
                                              0.0]], atol=1e-6)
    on_track = torch.tensor([[quad((0.5, 0, 0), (1, 0, 0, 0), v.tolist())
                              for v in critic.ref_vel]], dtype=F64)
    assert critic(on_track, None).item() == pytest.approx(0.0, abs=1e-9)
    at_rest = torch.tensor([[quad((0.5, 0, 0), (1, 0, 0, 0))] * 2], dtype=F64)
    assert critic(at_rest, None).item() == pytest.approx(2 * 2.0 * speed ** 2, rel=1e-6)
    hover = QuadrotorCritic(HoverReference((0.0, 0.0, 1.0)), horizon=1, dt=dt, w_position=0.0,
                            w_quaternion=0.0, w_velocity=3.0, dtype=F64)
    hover.prepare(torch.zeros(10, dtype=F64), time=2.0)
    moving = torch.tensor([[quad((0, 0, 1), (1, 0, 0, 0), (0.1, -0.2, 0.3))] * 2], dtype=F64)
    assert hover(moving, None).item() == pytest.approx(2 * 3.0 * 0.14)
    assert QuadrotorCritic(HoverReference((0.0, 0.0, 1.0)), horizon=1, dt=dt, w_position=0.0,
                           w_quaternion=0.0, dtype=F64)(moving, None).item() == 0.0


def test_msd_cost_by_hand_and_goal():
    states = torch.tensor([[[0.1, -0.5], [0.2, 0.0]]], dtype=F64)
    assert MSDCritic(100.0, 1.0)(states, None).item() == pytest.approx(
        100.0 * (0.01 + 0.04) + 0.25)
    assert MSDCritic(100.0, 1.0, goal=0.1)(states, None).item() == pytest.approx(
        100.0 * 0.01 + 0.25)


def test_costs_are_batched_per_sample():
    states = torch.tensor([[[0.0, 0.0]], [[1.0, 0.0]], [[0.0, 2.0]]], dtype=F64)
    assert MSDCritic(1.0, 1.0)(states, None).tolist() == [0.0, 1.0, 4.0]


# -- the Sphero: J1 / J2 through its heading vector (the same critics as the diff-drive) ------
def sphero_of(dd_states: torch.Tensor, scale: float = 1.0) -> torch.Tensor:
    """Diff-drive states [..., 6] as Sphero states [x, y, s·cos θ, s·sin θ, ẋ, ẏ]."""
    th = dd_states[..., 2]
    return torch.stack([dd_states[..., 0], dd_states[..., 1], scale * torch.cos(th),
                        scale * torch.sin(th), dd_states[..., 3], dd_states[..., 4]], dim=-1)


def random_dd_states(n: int = 64, steps: int = 7, seed: int = 0) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    s = torch.rand(n, steps, 6, generator=g, dtype=F64) * 2.0 - 1.0
    s[..., 2] *= PI
    return s


def test_planar_layouts_come_from_the_robot_specs():
    assert PlanarLayout.for_robot("diffdrive") == PlanarLayout(vx=3, vy=4, theta=2)
    assert PlanarLayout.for_robot("sphero") == PlanarLayout(vx=4, vy=5, theta=None,
                                                            cos_sin=(2, 3))
    with pytest.raises(ValueError, match="planar"):
        PlanarLayout.for_robot("quadrotor")
    with pytest.raises(ValueError, match="either"):
        PlanarLayout(theta=None)


@pytest.mark.parametrize("scale", [1.0, 0.7])
def test_sphero_j1_equals_the_diffdrive_j1_of_the_same_states(scale):
    """Same positions, velocities and headings: the same cost, also for a heading vector off
    the unit circle (a model's prediction before renormalising)."""
    dd_states = random_dd_states()
    dd = goal_critic()
    sphero = GoalCritic((0.0, 0.0), w_velocity=2.0, w_heading=0.5, goal_speed=0.6,
                        slow_radius=0.3, heading_fade_radius=0.05, dtype=F64,
                        layout=PlanarLayout.for_robot("sphero"))
    torch.testing.assert_close(sphero(sphero_of(dd_states, scale), None), dd(dd_states, None))


def test_sphero_j2_equals_the_diffdrive_j2_on_the_table4_circle():
    dd_states = random_dd_states(seed=1)
    path = sphero_circle_path()
    args = {"horizon": 6, "dt": 4 / 60, "w_position": 100.0, "w_velocity": 1.0,
            "w_heading": 0.5, "path_speed": 0.3, "dtype": F64}
    diffdrive = PathCritic(path, **args)
    sphero = PathCritic(path, **args, layout=PlanarLayout.for_robot("sphero"))
    x0 = torch.tensor(dd(0.1, 0.38, PI, 0.0, 0.0), dtype=F64)
    diffdrive.prepare(x0, 0.0)
    sphero.prepare(sphero_of(x0), 0.0)
    torch.testing.assert_close(sphero.ref_xy, diffdrive.ref_xy)
    torch.testing.assert_close(sphero(sphero_of(dd_states), None),
                               diffdrive(dd_states, None))


def test_sphero_reversing_is_negative_speed():
    # facing +x (cos 1, sin 0) while moving along −x: the signed speed is −0.5
    states = torch.tensor([[[0.0, 0.0, 1.0, 0.0, -0.5, 0.0]]], dtype=F64)
    assert signed_speed(states, PlanarLayout.for_robot("sphero")).item() == pytest.approx(-0.5)


def test_sphero_tasks_build_their_critics():
    goal = make_critic(MPPISettings.preset("sphero_goal"), "goal", (0.2, -0.1))
    assert isinstance(goal, GoalCritic) and goal.layout.cos_sin == (2, 3)
    circle = make_critic(MPPISettings.preset("sphero_path"), "sphero_circle")
    assert isinstance(circle, PathCritic) and circle.path.length == pytest.approx(
        2 * PI * SPHERO_CIRCLE_RADIUS, rel=1e-4)
    with pytest.raises(ValueError, match="does not run on sphero"):
        make_critic(MPPISettings.preset("sphero_path"), "stadium")
    with pytest.raises(ValueError, match="does not run on diffdrive"):
        make_critic(MPPISettings.preset("diffdrive_path"), "sphero_circle")
