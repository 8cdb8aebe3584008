"""The shipped full-profile diff-drive checkpoints have learned the friction-dependent dynamics.

Held-out data generated here: trajectories that switch texture N ↔ S once, at step 15, under one
random action held per trajectory. Windows start at step ≥ 20 and hold z for all 20 steps:
Phase 1 uses g(e at the window start), Phase 2 h(the M pairs before the window), the fixed NODE
g(e at trajectory step 0) (eval.prediction.latent_for_windows).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
import torch

from adnode_ros.data.windows import Trajectory, WindowSet
from adnode_ros.dynamics import load_model
from adnode_ros.eval.prediction import latent_for_windows, prediction_errors
from adnode_ros.sim.diffdrive import DiffDriveSim
from adnode_ros.sim.friction_fields import make_field

MODELS = Path(os.environ.get("ADNODE_TEST_MODELS", Path(__file__).resolve().parents[2] / "models")) / "diffdrive"
SWITCH_STEP, FIRST_WINDOW, HORIZON, M, LENGTH = 15, 20, 20, 5, 50  # 50 pairs, as collected
N_TRAJ = 24


def held_out_trajectory(seed: int, t_before: float, t_after: float) -> Trajectory:
    rng = np.random.default_rng([seed, 7919])
    sim = DiffDriveSim(field=make_field("switch", t_before=t_before, t_after=t_after,
                                        switch_step=SWITCH_STEP))
    start = np.array([rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5), rng.uniform(-np.pi, np.pi),
                      0.0, 0.0, 0.0])
    action = np.array([rng.uniform(0.2, 0.8) * rng.choice([-1, 1]), rng.uniform(-0.8, 0.8)])
    states, env = [sim.reset(seed, start)], [sim.env_factors()]
    for _ in range(LENGTH):
        states.append(sim.step(action))
        env.append(sim.env_factors())
    return Trajectory(np.array(states), np.tile(action, (LENGTH, 1)), np.array(env),
                      np.arange(LENGTH + 1) * 40_000_000)


def windows_from(trajs: list[Trajectory], first: int) -> WindowSet:
    parts: dict[str, list] = {f: [] for f in WindowSet.__dataclass_fields__}
    for i, tr in enumerate(trajs):
        pairs = np.concatenate([tr.states[:-1], tr.actions], axis=1)
        for k in range(first, tr.length - HORIZON + 1):
            parts["history"].append(pairs[k - M:k])
            parts["state"].append(tr.states[k])
            parts["actions"].append(tr.actions[k:k + HORIZON])
            parts["future"].append(tr.states[k + 1:k + HORIZON + 1])
            parts["env"].append(tr.env[k:k + HORIZON])
            parts["env0"].append(tr.env[0])
            parts["traj_index"].append(i)
    return WindowSet(**{f: np.array(v, dtype=np.float32 if f != "traj_index" else int)
                        for f, v in parts.items()})


@pytest.fixture(scope="module")
def switching_windows() -> WindowSet:
    trajs = [held_out_trajectory(1000 + i, *((0.0, 1.0) if i % 2 else (1.0, 0.0)))
             for i in range(N_TRAJ)]
    return windows_from(trajs, FIRST_WINDOW)


@pytest.fixture(scope="module")
def constant_windows() -> WindowSet:
    trajs = [held_out_trajectory(2000 + i, float(i % 2), float(i % 2)) for i in range(N_TRAJ)]
    return windows_from(trajs, M)


def model(kind: str):
    if not (MODELS / kind / "config.json").exists():
        pytest.fail(f"shipped checkpoint {MODELS / kind} is missing")
    return load_model(MODELS / kind, robot="diffdrive")


@pytest.fixture(scope="module")
def switching_rmse(switching_windows) -> dict[str, float]:
    """20-step position RMSE (m) of the three NODE kinds on the switching windows."""
    return {k: float(prediction_errors(model(k), switching_windows)["position"][-1])
            for k in ("adnode_p1", "adnode_p2", "fixed_node")}


def test_adnode_beats_the_fixed_node_after_a_texture_switch(switching_rmse):
    assert switching_rmse["adnode_p1"] < switching_rmse["fixed_node"], switching_rmse
    assert switching_rmse["adnode_p2"] < switching_rmse["fixed_node"], switching_rmse


@pytest.mark.xfail(strict=True, reason=(
    "known shortfall of the shipped models (issue 3): Phase 2 is 1.33x Phase 1 on the "
    "switching windows (0.081 vs 0.061 m), mostly in the windows whose history spans the "
    "switch; strict, so it fails as soon as a retrained model meets the 1.3x target"))
def test_phase2_is_within_1_3x_of_phase1_after_a_texture_switch(switching_rmse):
    assert switching_rmse["adnode_p2"] <= 1.3 * switching_rmse["adnode_p1"], switching_rmse


def test_phase2_latent_explains_the_phase1_latent(constant_windows):
    p2 = model("adnode_p2")
    with torch.no_grad():
        z_true = p2.encode_env(torch.as_tensor(constant_windows.env[:, 0])).numpy()
        z_hat = latent_for_windows(p2, constant_windows).numpy()
    r2 = 1.0 - np.sum((z_hat - z_true) ** 2) / np.sum((z_true - z_true.mean(0)) ** 2)
    assert r2 >= 0.8, r2
