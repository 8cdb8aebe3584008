"""The fused MPPI rollout computes what the straightforward reference computes: the per-step
``model.step`` rollout (``DynamicsMotionModel(model, fused=False)``).

With the same injected noise tensor, rollout states and costs agree within 1e-4 relative, for
every shipped diff-drive kind, the quadrotor AD-NODE P2 and the Sphero models (heading vector
renormalised), in float32 and in float64 with
λ = 1e-4 (where the MPPI weights collapse onto one sample, so a changed cost would change the
plan); weight updates reach the fused path; what it does not support runs the reference.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path
from unittest import mock

import pytest
import torch
from adnode_ros.control.mppi import (
    MPPI,
    DynamicsMotionModel,
    GoalCritic,
    MPPISettings,
    MSDCritic,
    PathCritic,
    QuadrotorCritic,
)
from adnode_ros.control.mppi import fused as fused_module
from adnode_ros.control.mppi.fused import unsupported_reason
from adnode_ros.control.paths import CircleReference, sphero_circle_path, stadium_path
from adnode_ros.dynamics import create_model
from adnode_ros.dynamics.checkpoint import load_model
from adnode_ros.dynamics.registry import build_model

MODELS = Path(__file__).resolve().parents[2] / "models"
DIFFDRIVE_KINDS = ("adnode_p1", "adnode_p2", "fixed_node", "mlp_p1", "mlp_p2", "cadm", "meta")
REL = 1e-4


class FixedNoise:
    """Injects the same ε [N, H, nu] every iteration."""

    def __init__(self, eps: torch.Tensor) -> None:
        self.eps = eps

    def sample(self) -> torch.Tensor:
        return self.eps

    def reset(self, seed: int) -> None:
        pass


def assert_rel_close(actual: torch.Tensor, expected: torch.Tensor, rel: float = REL) -> None:
    """Element-wise within ``rel`` relative, with an absolute floor of ``rel`` × the largest
    magnitude of ``expected`` (components that pass through zero)."""
    scale = float(expected.abs().max())
    torch.testing.assert_close(actual, expected, rtol=rel, atol=rel * max(scale, 1e-12))


def start_state(robot: str, dtype: torch.dtype) -> torch.Tensor:
    """A moving, turning (diff-drive) or tilted (quadrotor) state off the origin."""
    if robot == "diffdrive":
        values = [0.4, -0.3, 2.9, 0.25, -0.1, 0.8]
    elif robot == "sphero":
        values = [0.5, 0.1, math.cos(2.2), math.sin(2.2), -0.2, 0.3, 0.4]
    elif robot == "quadrotor":
        q = torch.tensor([0.95, 0.1, -0.2, 0.15])
        values = [0.1, -0.2, 0.3, 0.2, 0.0, -0.1, *(q / q.norm()).tolist()]
    else:
        values = [0.3, -0.2]
    return torch.tensor(values, dtype=dtype)


def critic_for(settings: MPPISettings):
    if settings.robot == "sphero":
        return (PathCritic.from_settings(settings, sphero_circle_path())
                if settings.horizon == 15 else GoalCritic.from_settings(settings, (0.0, 0.0)))
    if settings.robot == "quadrotor":
        return QuadrotorCritic.from_settings(settings, CircleReference())
    if settings.robot == "msd":
        return MSDCritic.from_settings(settings)
    if settings.horizon == 15:
        return PathCritic.from_settings(settings, stadium_path())
    return GoalCritic.from_settings(settings, (0.0, 0.0))


def latent(model, n: int, dtype: torch.dtype, seed: int = 3) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    return (0.5 * torch.randn(n, model.nz, generator=g)).to(dtype)


def compare_rollouts(model, settings: MPPISettings, z: torch.Tensor) -> None:
    """Fused vs reference rollout of one noise tensor: states and the critic's costs."""
    dtype = settings.torch_dtype
    spec = model.spec
    g = torch.Generator().manual_seed(7)
    low, high = (torch.tensor(b, dtype=dtype) for b in settings.bounds)
    sigma = torch.tensor(settings.noise_sigma, dtype=dtype)
    eps = torch.randn(settings.num_samples, settings.horizon, spec.nu, generator=g,
                      dtype=dtype) * sigma
    actions = torch.clamp(eps, low, high)
    x0 = start_state(model.robot, dtype)
    fast, ref = DynamicsMotionModel(model), DynamicsMotionModel(model, fused=False)
    assert fast.fused is not None and ref.fused is None
    critic = critic_for(settings)
    critic.prepare(x0, 0.3)
    with torch.no_grad():
        states_ref = ref.rollout(x0, actions, z).clone()
        states_fast = fast.rollout(x0, actions, z).clone()
        assert_rel_close(states_fast, states_ref)
        assert_rel_close(critic(states_fast, actions), critic(states_ref, actions))
        # a second call reuses every buffer and gives the same numbers
        assert_rel_close(fast.rollout(x0, actions, z), states_fast, rel=1e-12)


def compare_plans(model, settings: MPPISettings, z: torch.Tensor, steps: int = 3) -> None:
    """Fused vs reference MPPI over a few warm-started steps with the same injected noise."""
    dtype = settings.torch_dtype
    g = torch.Generator().manual_seed(11)
    sigma = torch.tensor(settings.noise_sigma, dtype=dtype)
    eps = torch.randn(settings.num_samples, settings.horizon, model.spec.nu, generator=g,
                      dtype=dtype) * sigma
    planners = [MPPI(settings, DynamicsMotionModel(model, fused=f), critic_for(settings),
                     FixedNoise(eps)) for f in (None, False)]
    x0 = start_state(model.robot, dtype)
    for k in range(steps):
        fast, ref = (p.plan(x0, z, time=0.04 * k) for p in planners)
        assert_rel_close(fast.min_cost, ref.min_cost)
        assert_rel_close(fast.sequence, ref.sequence)
        assert_rel_close(fast.action, ref.action)
        assert_rel_close(fast.trajectory, ref.trajectory)
        assert_rel_close(fast.effective_samples, ref.effective_samples)
        x0 = ref.trajectory[1]


@pytest.mark.parametrize("kind", DIFFDRIVE_KINDS)
def test_shipped_diffdrive_kinds_take_the_fused_path_and_agree(kind):
    model = load_model(MODELS / "diffdrive" / kind)
    assert unsupported_reason(model) is None
    for preset in ("diffdrive_goal", "diffdrive_path"):
        settings = MPPISettings.preset(preset, num_samples=96)
        compare_rollouts(model, settings, latent(model, 1, torch.float32))
        compare_rollouts(model, settings, latent(model, settings.num_samples, torch.float32))
    compare_plans(model, MPPISettings.preset("diffdrive_goal", num_samples=96),
                  latent(model, 1, torch.float32))


@pytest.mark.parametrize("kind", ["adnode_p2", "fixed_node"])
def test_sphero_heading_vector_is_renormalised_as_model_step_does(kind):
    """The Sphero carries θ as (cos θ, sin θ); the fused rollout renormalises the pair after
    every step as ``model.step`` does, so both presets' rollouts, costs and plans agree."""
    model = load_model(MODELS / "sphero" / kind)
    assert unsupported_reason(model) is None
    for preset in ("sphero_goal", "sphero_path"):
        settings = MPPISettings.preset(preset, num_samples=96)
        compare_rollouts(model, settings, latent(model, 1, torch.float32))
        compare_plans(model, settings, latent(model, 1, torch.float32))
    fast = DynamicsMotionModel(model)
    actions = torch.rand(32, 20, 2, generator=torch.Generator().manual_seed(2)) * 1.6 - 0.8
    with torch.no_grad():
        states = fast.rollout(start_state("sphero", torch.float32), actions,
                              latent(model, 1, torch.float32))
    torch.testing.assert_close(torch.hypot(states[..., 2], states[..., 3]),
                               torch.ones(32, 21), rtol=0, atol=1e-5)


def test_quadrotor_adnode_p2_agrees_in_rollouts_and_plans():
    model = load_model(MODELS / "quadrotor" / "adnode_p2")
    settings = MPPISettings.preset("quadrotor", num_samples=128)
    compare_rollouts(model, settings, latent(model, 1, torch.float32))
    compare_rollouts(model, settings, latent(model, settings.num_samples, torch.float32))
    compare_plans(model, settings, latent(model, 1, torch.float32), steps=2)


@pytest.mark.parametrize(("robot", "preset"), [("diffdrive", "diffdrive_goal"),
                                               ("diffdrive", "diffdrive_path"),
                                               ("quadrotor", "quadrotor")])
def test_float64_with_tiny_lambda_gives_the_same_plan(robot, preset):
    """λ = 1e-4 in float64: the weights sit on (nearly) one sample, so the plans agree only if
    the costs rank the samples the same; they agree to float64 rounding."""
    model = load_model(MODELS / robot / "adnode_p2").double()
    settings = MPPISettings.preset(preset, num_samples=128, lambda_=1e-4, dtype="float64")
    z = latent(model, 1, torch.float64)
    compare_rollouts(model, settings, z)
    compare_plans(model, settings, z, steps=3)
    g = torch.Generator().manual_seed(5)
    eps = torch.randn(settings.num_samples, settings.horizon, model.spec.nu, generator=g,
                      dtype=torch.float64)
    fast, ref = (MPPI(settings, DynamicsMotionModel(model, fused=f), critic_for(settings),
                      FixedNoise(eps)).plan(start_state(robot, torch.float64), z)
                 for f in (None, False))
    assert float(ref.effective_samples) < 2.0  # the weights did collapse
    torch.testing.assert_close(fast.sequence, ref.sequence, rtol=1e-10, atol=1e-10)


def test_msd_and_euler_substeps_agree():
    """No angles or quaternion (msd), and S = 3 Euler substeps inside one control step."""
    msd = load_model(MODELS / "msd" / "adnode_p2")
    compare_rollouts(msd, MPPISettings.preset("msd", num_samples=64), latent(msd, 1,
                                                                              torch.float32))
    base = load_model(MODELS / "diffdrive" / "adnode_p1")
    sub = build_model(replace(base.config, solver_substeps=3))
    sub.load_state_dict(base.state_dict())
    sub.eval()
    settings = MPPISettings.preset("diffdrive_goal", num_samples=64)
    compare_rollouts(sub, settings, latent(sub, 1, torch.float32))
    with torch.no_grad():  # the substeps matter: one step of 3 differs from one step of 1
        x0 = start_state("diffdrive", torch.float32)[None]
        u, z = torch.tensor([[0.8, -0.6]]), latent(sub, 1, torch.float32)
        assert not torch.allclose(sub.step(x0, u, z), base.step(x0, u, z), rtol=1e-5)


def test_weight_updates_reach_the_fused_path():
    """An in-place optimiser-style update and a load_state_dict both refold the weights."""
    model = load_model(MODELS / "diffdrive" / "adnode_p2")
    settings = MPPISettings.preset("diffdrive_goal", num_samples=32)
    z = latent(model, 1, torch.float32)
    compare_rollouts(model, settings, z)
    fast = DynamicsMotionModel(model)
    x0 = start_state("diffdrive", torch.float32)
    actions = torch.full((32, 20, 2), 0.3)
    with torch.no_grad():
        before = fast.rollout(x0, actions, z).clone()
        model.state_net[0].weight.mul_(1.1)
        model.norm.delta_std.mul_(0.9)
        after = fast.rollout(x0, actions, z).clone()
        assert not torch.allclose(before, after)
        assert_rel_close(after, DynamicsMotionModel(model, fused=False).rollout(x0, actions, z))
        model.load_state_dict(load_model(MODELS / "diffdrive" / "adnode_p2").state_dict())
        assert_rel_close(fast.rollout(x0, actions, z), before)


def test_unsupported_models_and_contexts_run_the_reference():
    rk4 = create_model("diffdrive", "adnode_p1", solver="rk4")
    assert "explicit increments" in unsupported_reason(rk4)
    assert DynamicsMotionModel(rk4).fused is None
    with pytest.raises(ValueError, match="fused rollout requested"):
        DynamicsMotionModel(rk4, fused=True)
    model = load_model(MODELS / "diffdrive" / "adnode_p1")
    motion = DynamicsMotionModel(model, fused=True)
    x0 = start_state("diffdrive", torch.float32)
    actions = torch.zeros(4, 3, 2)
    z = latent(model, 1, torch.float32)
    with mock.patch.object(model, "step", wraps=model.step) as step:
        with torch.no_grad():
            motion.rollout(x0, actions, z)
            assert step.call_count == 0  # the fused path
            with pytest.raises(ValueError, match="last size 8"):  # a wrong latent: the
                motion.rollout(x0, actions, torch.zeros(1, 5))  # model's own error
            with pytest.raises(RuntimeError, match="dtype"):  # not the model's dtype: the
                motion.rollout(x0.double(), actions.double(), z.double())  # model's error
            assert step.call_count == 2
        with torch.enable_grad():  # gradients wanted: the differentiable reference runs
            assert motion.rollout(x0, actions, z).requires_grad
            assert step.call_count == 5


def test_the_loop_runs_under_torchscript_and_as_plain_python_alike():
    """The loop is scripted here (torch 2.13); its plain-Python fallback computes the same."""
    model = load_model(MODELS / "quadrotor" / "adnode_p2")
    scripted = DynamicsMotionModel(model)
    assert scripted.fused.scripted
    plain = DynamicsMotionModel(model)
    plain.fused.loop = fused_module._rollout_loop
    x0 = start_state("quadrotor", torch.float32)
    g = torch.Generator().manual_seed(2)
    actions = torch.randn(16, 6, 4, generator=g)
    z = latent(model, 1, torch.float32)
    with torch.no_grad():
        torch.testing.assert_close(plain.rollout(x0, actions, z), scripted.rollout(x0, actions, z),
                                   rtol=0, atol=0)


def test_warm_up_changes_nothing_the_planner_computes():
    """MPPI warms the fused path up at construction (no noise drawn, nothing kept): a planner
    built twice plans the same first step."""
    model = load_model(MODELS / "diffdrive" / "adnode_p2")
    settings = MPPISettings.preset("diffdrive_goal", num_samples=64)
    z = latent(model, 1, torch.float32)
    x0 = start_state("diffdrive", torch.float32)
    first = MPPI(settings, DynamicsMotionModel(model), critic_for(settings)).plan(x0, z)
    motion = DynamicsMotionModel(model)
    motion.warm_up(64, 20, torch.float64, torch.device("cpu"))  # not the model's dtype: no-op
    again = MPPI(settings, motion, critic_for(settings)).plan(x0, z)
    torch.testing.assert_close(again.sequence, first.sequence, rtol=0, atol=0)
    torch.testing.assert_close(again.trajectory, first.trajectory, rtol=0, atol=0)
