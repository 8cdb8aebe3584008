"""AD-NODE Phase 2: the Phase 1 state net and environment encoder g are frozen; the
adaptive module h learns to map the M pairs before step k to z_k = g(e_k) (MSE).

The regression runs on every history window of each trajectory (every step k with M pairs
before it and an action at it), not only on the steps the 20-step prediction windows start
at: the loss needs no future states. The checkpoint also stores the latent support of the
``nearest`` decoding (:func:`latent_anchors`) and the decoding the settings name.
"""

from __future__ import annotations

import numpy as np
import torch

from adnode_ros.dynamics.base import DynamicsModel
from adnode_ros.dynamics.registry import derive_model
from adnode_ros.training.loop import LossHistory, WindowTensors, fit_epochs
from adnode_ros.training.losses import latent_mse
from adnode_ros.training.settings import Phase2Settings

#: Up to this many distinct training factor vectors are the anchors as they are (textures);
#: more (a continuous range: winds, masses) give a grid over the range instead.
MAX_DISCRETE_ANCHORS = 16
#: Points of that grid in all (split evenly over the factors that vary).
GRID_ANCHORS = 1024


def latent_anchors(env: np.ndarray) -> tuple[tuple[float, ...], ...]:
    """The environment factors whose g(e) form the latent support, from the training factors
    ``env`` [n, ne]: the distinct rows when there are at most :data:`MAX_DISCRETE_ANCHORS`,
    else a regular grid over each varying factor's [min, max] (the others at their value)
    with about :data:`GRID_ANCHORS` points."""
    env = np.asarray(env, dtype=np.float64).reshape(-1, np.shape(env)[-1])
    if len(env) == 0:
        raise ValueError("latent anchors need at least one training factor vector")
    distinct = np.unique(env.round(9), axis=0)
    if len(distinct) <= MAX_DISCRETE_ANCHORS:
        return tuple(tuple(float(x) for x in row) for row in distinct)
    low, high = env.min(axis=0), env.max(axis=0)
    varying = np.flatnonzero(high - low > 1e-9)
    per_axis = max(2, int(GRID_ANCHORS ** (1.0 / len(varying))))
    axes = [np.linspace(low[i], high[i], per_axis) if i in varying else np.array([low[i]])
            for i in range(env.shape[1])]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, env.shape[1])
    return tuple(tuple(float(x) for x in row) for row in grid)


def derive_history_model(phase1_model: DynamicsModel, kind: str, train: WindowTensors,
                         decoding: str) -> DynamicsModel:
    """``kind`` (adnode_p2 / mlp_p2) from its Phase 1 model, with the latent support of the
    training windows' factors and ``decoding``."""
    anchors = latent_anchors(train.env[:, 0].cpu().numpy())
    return derive_model(phase1_model, kind, latent_decoding=decoding, latent_anchors=anchors)


def freeze_all_but_adaptive(model: DynamicsModel) -> list[torch.nn.Parameter]:
    """Set requires_grad False on every parameter except the adaptive module's; returns those."""
    for p in model.parameters():
        p.requires_grad_(False)
    params = list(model.adaptive_parameters())
    for p in params:
        p.requires_grad_(True)
    return params


def latent_regression_loss(model: DynamicsModel, w: WindowTensors) -> torch.Tensor:
    """MSE between h(the M pairs before step k) and z_k = g(e_k), g frozen."""
    with torch.no_grad():
        target = model.encode_env(w.env[:, 0])
    return latent_mse(model.encode_history(w.history), target)


def train_phase2(phase1_model: DynamicsModel, train: WindowTensors, val: WindowTensors,
                 settings: Phase2Settings, generator: torch.Generator, history: LossHistory,
                 progress: bool = True, *, decoding: str = "raw",
                 val_rollout: WindowTensors | None = None) -> DynamicsModel:
    """An adnode_p2 model from a trained adnode_p1 (or fixed_node) one, trained on the history
    windows ``train`` / ``val``. Records per epoch ``train`` / ``val`` (latent MSE) and
    ``val_full`` (rollout MSE on ``val_rollout``'s full windows, default ``val``, with the
    decoded z̃ held, through the frozen state net)."""
    model = derive_history_model(phase1_model, "adnode_p2", train, decoding)
    params = freeze_all_but_adaptive(model)
    model.eval()  # frozen parts stay in eval mode; run_epoch switches only h to train

    fit_epochs(model, lambda w: latent_regression_loss(model, w), params, train, val,
               epochs=settings.epochs, batch_size=settings.batch_size, lr=settings.lr,
               horizon=1, generator=generator, history=history, stage="phase2",
               train_modules=[model.adaptive_module], progress=progress,
               val_rollout=val_rollout)
    model.eval()
    for p in model.parameters():
        p.requires_grad_(True)
    return model
