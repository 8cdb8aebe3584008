"""The MPPI optimiser against hand-derived numbers: a double integrator's known optimum, the
λ → 0 limit, warm start, bounds, seeding, z conditioning, and a goal-reaching closed loop."""

import math

import numpy as np
import pytest
import torch
from adnode_ros.control.mppi import (
    MPPI,
    DynamicsMotionModel,
    FunctionMotionModel,
    GoalCritic,
    MPPISettings,
)
from adnode_ros.dynamics import create_model

F64 = torch.float64


def double_integrator(dt):
    """Exact zero-order-hold double integrator: state [p, v], action [a] (m/s²)."""
    def step(x, u):
        a = u[:, 0]
        return torch.stack([x[:, 0] + dt * x[:, 1] + 0.5 * dt * dt * a, x[:, 1] + dt * a], 1)
    return step


class QuadraticCritic:
    """J = Σ_{k=0}^{H} (p_k² + q_v v_k²) + ρ Σ_{k<H} u_k²."""

    def __init__(self, q_v, rho):
        self.q_v, self.rho = q_v, rho

    def prepare(self, state, time):
        pass

    def __call__(self, states, actions):
        return ((states[..., 0] ** 2 + self.q_v * states[..., 1] ** 2).sum(-1)
                + self.rho * (actions[..., 0] ** 2).sum(-1))


class ActionCritic:
    """J = Σ_k (u_k − target)² (needs no rollout to compute by hand); records the actions."""

    def __init__(self, target):
        self.target = target
        self.seen = []

    def prepare(self, state, time):
        pass

    def __call__(self, states, actions):
        self.seen.append(actions.clone())
        return ((actions - self.target) ** 2).sum(dim=(1, 2))


class FixedNoise:
    """Injects the same ε every iteration."""

    def __init__(self, eps):
        self.eps = eps

    def sample(self):
        return self.eps

    def reset(self, seed):
        pass


def msd_settings(**kw):
    """A one-action robot (the msd spec: nu = 1) with wide bounds for the analytic problems."""
    base = {"robot": "msd", "action_low": (-100.0,), "action_high": (100.0,), "dtype": "float64"}
    return MPPISettings(**{**base, **kw})


def test_one_step_optimum_in_closed_form():
    # p1 = p0 + v0 dt + c u with c = dt²/2; J = p0² + p1² + ρu² -> u* = −(p0 + v0 dt) c / (c² + ρ)
    dt, rho, p0, v0 = 0.5, 0.01, 1.0, 0.0
    c = 0.5 * dt * dt
    u_star = -(p0 + v0 * dt) * c / (c * c + rho)  # −4.878 m/s²
    s = msd_settings(horizon=1, num_samples=1000, lambda_=1e-2, noise_sigma=(2.0,),
                     iterations=20, warm_start=False)
    planner = MPPI(s, FunctionMotionModel(double_integrator(dt)), QuadraticCritic(0.0, rho))
    result = planner.plan(np.array([p0, v0]))
    assert u_star == pytest.approx(-4.878, abs=1e-3)
    assert result.action.item() == pytest.approx(u_star, abs=0.05)


def test_converges_to_the_finite_horizon_optimum():
    # X = Φ x0 + Γ U (stacked p_k, v_k for k = 1..H); J = ‖X‖²_Q + ρ‖U‖² + const
    # -> U* = −(ΓᵀQΓ + ρI)⁻¹ ΓᵀQΦ x0
    dt, horizon, q_v, rho = 0.2, 6, 0.1, 0.05
    x0 = np.array([1.0, -0.5])
    a = np.array([[1.0, dt], [0.0, 1.0]])
    b = np.array([0.5 * dt * dt, dt])
    phi = np.vstack([np.linalg.matrix_power(a, k + 1) for k in range(horizon)])
    gamma = np.zeros((2 * horizon, horizon))
    for k in range(horizon):
        for j in range(k + 1):
            gamma[2 * k:2 * k + 2, j] = np.linalg.matrix_power(a, k - j) @ b
    q = np.diag(np.tile([1.0, q_v], horizon))
    u_star = -np.linalg.solve(gamma.T @ q @ gamma + rho * np.eye(horizon),
                              gamma.T @ q @ phi @ x0)
    errors = []
    for iterations in (1, 40):
        s = msd_settings(horizon=horizon, num_samples=2000, lambda_=0.1, noise_sigma=(1.0,),
                         iterations=iterations, warm_start=False, seed=3)
        planner = MPPI(s, FunctionMotionModel(double_integrator(dt)),
                       QuadraticCritic(q_v, rho))
        result = planner.plan(x0)
        errors.append(np.abs(result.sequence[:, 0].numpy() - u_star).max())
    assert errors[1] < 0.1 and errors[0] > 0.3
    assert result.action.item() == pytest.approx(u_star[0], abs=0.05)  # u*[0] = −1.822


def test_tiny_lambda_picks_the_best_clipped_sample():
    n, horizon, target = 64, 3, 3.0
    eps = torch.randn(n, horizon, 1, generator=torch.Generator().manual_seed(0),
                      dtype=F64) * 30.0
    s = MPPISettings(robot="msd", horizon=horizon, num_samples=n, lambda_=1e-12,
                     noise_sigma=(30.0,), dtype="float64")
    critic = ActionCritic(target)
    planner = MPPI(s, FunctionMotionModel(double_integrator(0.05)), critic, FixedNoise(eps))
    result = planner.plan(np.zeros(2))
    samples = eps.clamp(-20.0, 20.0)  # the msd bounds; the mean starts at the nominal 0
    best = int(((samples - target) ** 2).sum(dim=(1, 2)).argmin())
    assert torch.equal(result.sequence, samples[best])
    assert result.effective_samples.item() == pytest.approx(1.0)
    assert result.min_cost.item() == pytest.approx(float(((samples[best] - target) ** 2).sum()))


def test_warm_start_shifts_by_one_step_and_reset_clears_it():
    s = msd_settings(horizon=5, num_samples=200, noise_sigma=(1.0,))
    planner = MPPI(s, FunctionMotionModel(double_integrator(0.1)), QuadraticCritic(0.0, 0.1))
    result = planner.plan(np.array([1.0, 0.0]))
    seq = result.sequence
    assert torch.equal(planner.mean, torch.cat([seq[1:], seq[-1:]]))
    planner.reset()
    assert torch.equal(planner.mean, torch.zeros(5, 1, dtype=F64))


def test_without_warm_start_each_step_starts_from_the_nominal():
    eps = torch.randn(100, 4, 1, generator=torch.Generator().manual_seed(1), dtype=F64)
    results = {}
    for warm in (False, True):
        s = msd_settings(horizon=4, num_samples=100, noise_sigma=(1.0,), warm_start=warm)
        planner = MPPI(s, FunctionMotionModel(double_integrator(0.1)),
                       QuadraticCritic(0.0, 0.1), FixedNoise(eps))
        results[warm] = [planner.plan(np.array([1.0, 0.0])).sequence for _ in range(2)]
    assert torch.equal(results[False][0], results[False][1])
    assert not torch.equal(results[True][0], results[True][1])


def test_bounds_are_never_exceeded():
    s = MPPISettings.preset("diffdrive_goal", noise_sigma=(100.0, 100.0), num_samples=64)
    inner = GoalCritic.from_settings(s, (0.0, 0.0))
    seen = []

    class Recording:
        def prepare(self, state, time):
            inner.prepare(state, time)

        def __call__(self, states, actions):
            seen.append(actions.clone())
            return inner(states, actions)

    planner = MPPI(s, FunctionMotionModel(unicycle), Recording())
    for _ in range(5):
        result = planner.plan(np.array([0.5, 0.2, 1.0, 0.0, 0.0, 0.0]))
        assert result.action.abs().max() <= 1.0
        assert result.sequence.abs().max() <= 1.0
    assert torch.stack(seen).abs().max() == 1.0  # samples were clipped, not discarded


def test_same_seed_same_command_different_seed_different():
    def commands(seed, steps=3):
        s = msd_settings(horizon=5, num_samples=100, noise_sigma=(1.0,), seed=seed)
        planner = MPPI(s, FunctionMotionModel(double_integrator(0.1)),
                       QuadraticCritic(0.0, 0.1))
        return planner, torch.stack([planner.plan(np.array([1.0, 0.0])).action
                                     for _ in range(steps)])

    planner, a = commands(5)
    _, b = commands(5)
    _, c = commands(6)
    assert torch.equal(a, b)
    assert not torch.allclose(a, c)
    planner.reset(seed=5)
    assert torch.equal(planner.plan(np.array([1.0, 0.0])).action, a[0])


def test_trajectory_is_the_rollout_of_the_sequence():
    dt = 0.1
    s = msd_settings(horizon=4, num_samples=50, noise_sigma=(1.0,))
    planner = MPPI(s, FunctionMotionModel(double_integrator(dt)), QuadraticCritic(0.0, 0.1))
    result = planner.plan(np.array([1.0, 0.5]))
    x = torch.tensor([[1.0, 0.5]], dtype=F64)
    expected = [x[0]]
    for u in result.sequence:
        x = double_integrator(dt)(x, u[None])
        expected.append(x[0])
    torch.testing.assert_close(result.trajectory, torch.stack(expected))


def test_non_finite_state_is_rejected():
    s = msd_settings(horizon=2, num_samples=4, noise_sigma=(1.0,))
    planner = MPPI(s, FunctionMotionModel(double_integrator(0.1)), QuadraticCritic(0.0, 0.1))
    with pytest.raises(ValueError, match="finite"):
        planner.plan(np.array([float("nan"), 0.0]))


def test_one_z_conditions_every_rollout_of_a_learned_model():
    model = create_model("diffdrive", "adnode_p2")
    history = torch.tensor([[0.01 * k, 0.0, 0.0, 0.1, 0.0, 0.0, 0.1, 0.0]
                            for k in range(model.history_len)])[None]   # [1, M, nx+nu]
    with torch.no_grad():
        z = model.encode_history(history)
    assert z.shape == (1, model.nz)
    motion = DynamicsMotionModel(model)
    actions = torch.zeros(8, 3, 2)
    state = torch.zeros(6)
    with torch.no_grad():
        broadcast = motion.rollout(state, actions, z).clone()
        per_sample = motion.rollout(state, actions, z.expand(8, -1))
    assert broadcast.shape == (8, 4, 6)
    torch.testing.assert_close(broadcast, per_sample)
    with pytest.raises(ValueError, match="latent"):
        motion.rollout(state, actions, None)
    with pytest.raises(ValueError, match=r"\[1, nz\]"):
        motion.rollout(state, actions, z.expand(3, -1))
    s = MPPISettings.preset("diffdrive_goal", num_samples=16)
    result = MPPI(s, motion, GoalCritic.from_settings(s, (0.0, 0.0))).plan(state, z)
    assert result.action.shape == (2,) and result.trajectory.shape == (21, 6)
    assert 1.0 <= result.effective_samples.item() <= 16.0


DT = 0.04  # s, diff-drive control period
TURN_RATE = 3.0  # rad/s at u_turn = 1
RESPONSE = 0.2  # per-step first-order approach of speed and turn rate to the command


def unicycle(x, u):
    """Unicycle x' = v cos θ, y' = v sin θ, θ' = ω on the diff-drive state [x, y, θ, ẋ, ẏ, ω],
    with speed v and turn rate ω following u_forward and TURN_RATE·u_turn with a first-order
    lag (time constant ≈ 0.18 s), as the real robot's PID does."""
    v_prev = x[:, 3] * torch.cos(x[:, 2]) + x[:, 4] * torch.sin(x[:, 2])
    v = v_prev + RESPONSE * (u[:, 0] - v_prev)
    w = x[:, 5] + RESPONSE * (TURN_RATE * u[:, 1] - x[:, 5])
    th = x[:, 2] + w * DT
    return torch.stack([x[:, 0] + v * torch.cos(th) * DT, x[:, 1] + v * torch.sin(th) * DT, th,
                        v * torch.cos(th), v * torch.sin(th), w], 1)


@pytest.mark.parametrize("start", [(1.0, 0.5, 0.3), (-1.0, -0.7, -2.5)])
def test_goal_reaching_closed_loop_converges(start):
    """J1 with the paper's goal preset drives the unicycle from the arena boundary (facing
    anywhere) to within 1 cm of the goal inside the 150-step budget, and it stays close."""
    s = MPPISettings.preset("diffdrive_goal", seed=1)
    planner = MPPI(s, FunctionMotionModel(unicycle), GoalCritic.from_settings(s, (0.0, 0.0)))
    x = torch.tensor([[*start, 0.0, 0.0, 0.0]])
    dist = []
    for _ in range(150):
        x = unicycle(x, planner.plan(x[0]).action[None])
        dist.append(math.hypot(x[0, 0].item(), x[0, 1].item()))
    assert min(dist) < 0.01
    assert max(dist[-10:]) < 0.02
