"""Every model kind behind the same interface: shapes, dtype, device, batched vs looped
equality, determinism in eval mode, missing encoders, and the NODE's Euler identity."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from adnode_ros.data.windows import WindowSet
from adnode_ros.dynamics import KINDS, DynamicsModel, MissingEncoderError, create_model
from adnode_ros.dynamics.config import default_config
from adnode_ros.eval.table_summary import read_paper_results
from adnode_ros.robots.registry import get_robot

ROBOTS = ("diffdrive", "quadrotor", "msd")


def random_states(spec, n: int, rng: np.random.Generator) -> np.ndarray:
    """States [n, nx] with angles in [-π, π) and unit quaternions."""
    x = rng.normal(size=(n, spec.nx))
    for i in spec.angle_indices:
        x[:, i] = rng.uniform(-math.pi, math.pi, n)
    if spec.quaternion_slice is not None:
        s, e = spec.quaternion_slice
        x[:, s:e] /= np.linalg.norm(x[:, s:e], axis=1, keepdims=True)
    return x


def random_windows(robot: str, n: int = 64, horizon: int = 4, seed: int = 0) -> WindowSet:
    """Shape-correct windows with physically valid states (not a trajectory: only for fitting
    normalisation and exercising shapes)."""
    spec, rng = get_robot(robot), np.random.default_rng(seed)
    m = spec.history_len
    hist_states = random_states(spec, n * m, rng).reshape(n, m, spec.nx)
    history = np.concatenate([hist_states, rng.normal(size=(n, m, spec.nu))], axis=2)
    future = random_states(spec, n * horizon, rng).reshape(n, horizon, spec.nx)
    env = rng.uniform(0.5, 2.0, size=(n, horizon, spec.ne))
    f32 = lambda a: a.astype(np.float32)
    return WindowSet(f32(history), f32(random_states(spec, n, rng)),
                     f32(rng.normal(size=(n, horizon, spec.nu))), f32(future), f32(env),
                     f32(env[:, 0]), np.zeros(n, dtype=int))


def fitted_model(robot: str, kind: str, device: str = "cpu") -> DynamicsModel:
    torch.manual_seed(0)
    model = create_model(robot, kind, device=device)
    model.fit_normalization(random_windows(robot))
    return model.eval()


def latent(model: DynamicsModel, w: WindowSet, device: str = "cpu") -> torch.Tensor:
    if model.uses_history:
        return model.encode_history(torch.as_tensor(w.history, device=device))
    return model.encode_env(torch.as_tensor(w.env0, device=device))


def test_kinds_are_the_paper_results_keys():
    results = read_paper_results()
    assert set(KINDS) == set(results["diffdrive_env1"]["goal_success_pct"])


@pytest.mark.parametrize("robot", ROBOTS)
@pytest.mark.parametrize("kind", KINDS)
def test_interface(robot, kind):
    model = fitted_model(robot, kind)
    spec = model.spec
    assert (model.kind, model.robot, model.nz) == (kind, robot, 8)
    assert model.uses_env != model.uses_history
    assert model.latent_source == {"fixed_node": "env0", "adnode_p1": "env",
                                   "mlp_p1": "env"}.get(kind, "history")
    w = random_windows(robot, n=6, horizon=5, seed=1)
    z = latent(model, w)
    assert z.shape == (6, 8) and z.dtype == torch.float32
    x, u = torch.as_tensor(w.state), torch.as_tensor(w.actions)
    with torch.no_grad():
        nxt = model.step(x, u[:, 0], z)
        assert nxt.shape == (6, spec.nx) and nxt.dtype == torch.float32
        assert nxt.device.type == "cpu" and torch.isfinite(nxt).all()
        # batched vs one-at-a-time
        looped = torch.cat([model.step(x[i:i + 1], u[i:i + 1, 0], z[i:i + 1]) for i in range(6)])
        torch.testing.assert_close(nxt, looped, rtol=1e-5, atol=1e-6)
        z_looped = torch.cat([latent(model, w.subset(np.array([i]))) for i in range(6)])
        torch.testing.assert_close(z, z_looped, rtol=1e-5, atol=1e-6)
        # rollout: z held == z repeated per step == stepping by hand; eval is deterministic
        traj = model.rollout(x, u, z)
        assert traj.shape == (6, 5, spec.nx)
        torch.testing.assert_close(traj, model.rollout(x, u, z[:, None].expand(6, 5, 8)))
        torch.testing.assert_close(traj[:, 0], nxt)
        torch.testing.assert_close(traj, model.rollout(x, u, latent(model, w)), rtol=0, atol=0)


@pytest.mark.parametrize("kind", KINDS)
def test_missing_encoder_is_a_clear_error(kind):
    model = fitted_model("msd", kind)
    w = random_windows("msd", n=2)
    if model.uses_history and kind != "adnode_p2" and kind != "mlp_p2":
        with pytest.raises(MissingEncoderError, match=kind):
            model.encode_env(torch.as_tensor(w.env0))
    if not model.uses_history:
        with pytest.raises(MissingEncoderError, match=kind):
            model.encode_history(torch.as_tensor(w.history))


def test_wrong_shapes_are_rejected():
    model = fitted_model("diffdrive", "adnode_p2")
    with pytest.raises(ValueError, match="history must hold M = 5"):
        model.encode_history(torch.zeros(2, 4, 8))
    with pytest.raises(ValueError, match="state"):
        model.step(torch.zeros(2, 5), torch.zeros(2, 2), torch.zeros(2, 8))


@pytest.mark.parametrize("robot", ("msd", "diffdrive"))
@pytest.mark.parametrize("kind", ("adnode_p1", "adnode_p2", "fixed_node"))
def test_euler_one_step_is_x_plus_dt_f(robot, kind):
    """x_{k+1} = x_k + dt · f(x_k, u_k, z) with f in state units per second, f computed by
    hand from the state net's raw output and the stored derivative statistics."""
    model = fitted_model(robot, kind)
    spec, norm = model.spec, model.norm
    w = random_windows(robot, n=8, seed=2)
    x = torch.as_tensor(w.state)
    if spec.angle_indices:  # keep θ + dt·θ̇ inside [-π, π) so wrapping does not enter
        x[:, 2] = x[:, 2].clamp(-2.5, 2.5)
    u, z = torch.as_tensor(w.actions[:, 0]), torch.randn(8, 8)
    with torch.no_grad():
        feats = model.layout.features(x)
        net_in = torch.cat([(feats - norm.feature_mean) / norm.feature_std,
                            (u - norm.action_mean) / norm.action_std, z], dim=1)
        f = (model.state_net(net_in) * norm.delta_std + norm.delta_mean) / spec.dt
        torch.testing.assert_close(model.step(x, u, z), x + spec.dt * f, rtol=1e-6, atol=1e-6)
        torch.testing.assert_close(model.vector_field(x, u, z), f)


def test_other_solvers_integrate_more_than_one_evaluation():
    from dataclasses import replace

    from adnode_ros.dynamics import build_model

    euler = fitted_model("msd", "adnode_p1")
    rk4 = build_model(replace(default_config("msd", "adnode_p1"), solver="rk4")).eval()
    rk4.load_state_dict(euler.state_dict())
    x, u, z = torch.randn(4, 2), torch.randn(4, 1), torch.randn(4, 8)
    with torch.no_grad():
        assert not torch.allclose(euler.step(x, u, z), rk4.step(x, u, z))


def test_quaternion_renormalised_and_angles_wrapped():
    quad = fitted_model("quadrotor", "adnode_p1")
    w = random_windows("quadrotor", n=16, seed=3)
    with torch.no_grad():
        out = quad.rollout(torch.as_tensor(w.state), torch.as_tensor(w.actions) * 10,
                           quad.encode_env(torch.as_tensor(w.env0)))
    torch.testing.assert_close(out[..., 6:10].norm(dim=-1), torch.ones(16, 4))
    dd = fitted_model("diffdrive", "mlp_p1")
    x = torch.zeros(3, 6)
    x[:, 2] = torch.tensor([3.1, -3.1, 0.0])
    with torch.no_grad():
        out = dd.rollout(x, torch.ones(3, 30, 2), torch.full((3, 8), 5.0))
    assert (out[..., 2] >= -math.pi).all() and (out[..., 2] < math.pi).all()


def test_angles_enter_as_sin_cos():
    model = fitted_model("diffdrive", "adnode_p1")
    x = torch.zeros(1, 6)
    x2 = x.clone()
    x2[0, 2] = 2 * math.pi - 1e-4  # the same heading, one turn on
    x[0, 2] = -1e-4
    u, z = torch.zeros(1, 2), torch.zeros(1, 8)
    with torch.no_grad():
        torch.testing.assert_close(model.vector_field(x, u, z), model.vector_field(x2, u, z))


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device")
@pytest.mark.parametrize("kind", KINDS)
def test_runs_on_cuda(kind):
    model = fitted_model("quadrotor", kind, device="cuda")
    w = random_windows("quadrotor", n=4)
    z = latent(model, w, device="cuda")
    out = model.rollout(torch.as_tensor(w.state, device="cuda"),
                        torch.as_tensor(w.actions, device="cuda"), z)
    assert out.device.type == "cuda" and out.shape == (4, 4, 10)
