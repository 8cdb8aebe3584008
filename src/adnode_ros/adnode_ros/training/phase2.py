"""AD-NODE Phase 2: the Phase 1 state net and environment encoder g are frozen; the
adaptive module h learns to map the M pairs before step k to z_k = g(e_k) (MSE)."""

from __future__ import annotations

import torch

from adnode_ros.dynamics.base import DynamicsModel
from adnode_ros.dynamics.registry import derive_model
from adnode_ros.training.loop import LossHistory, WindowTensors, fit_epochs
from adnode_ros.training.losses import latent_mse
from adnode_ros.training.settings import Phase2Settings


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
                 progress: bool = True) -> DynamicsModel:
    """An adnode_p2 model from a trained adnode_p1 (or fixed_node) one. Records per epoch
    ``train`` / ``val`` (latent MSE) and ``val_full`` (rollout MSE on the full window with
    z̃ held, through the frozen state net)."""
    model = derive_model(phase1_model, "adnode_p2")
    params = freeze_all_but_adaptive(model)
    model.eval()  # frozen parts stay in eval mode; run_epoch switches only h to train

    fit_epochs(model, lambda w: latent_regression_loss(model, w), params, train, val, epochs=settings.epochs,
               batch_size=settings.batch_size, lr=settings.lr, horizon=1, generator=generator,
               history=history, stage="phase2", train_modules=[model.adaptive_module],
               progress=progress)
    model.eval()
    for p in model.parameters():
        p.requires_grad_(True)
    return model
