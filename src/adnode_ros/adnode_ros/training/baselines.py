"""Training of the baselines that are not a rollout curriculum: MLP Phase 2, CaDM and the
meta-learning model (MLP Phase 1 is :func:`~adnode_ros.training.phase1.
train_rollout_curriculum` with one fixed-horizon stage at a constant rate)."""

from __future__ import annotations

import torch

from adnode_ros.dynamics.base import DynamicsModel
from adnode_ros.dynamics.baselines import CaDMDynamics, MetaDynamics
from adnode_ros.training.loop import LossHistory, WindowTensors, fit_epochs
from adnode_ros.training.losses import kl_to_standard_normal, normalized_state_mse
from adnode_ros.training.phase2 import (
    derive_history_model,
    freeze_all_but_adaptive,
    latent_regression_loss,
)
from adnode_ros.training.settings import CaDMSettings, MetaSettings, MLPPhase2Settings


def transitions(w: WindowTensors, z: torch.Tensor
                ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """The window's H observed transitions flattened for teacher-forced one-step losses:
    (x_i [B·H, nx], u_i [B·H, nu], x_{i+1} [B·H, nx], z held [B·H, nz])."""
    b, h, nu = w.actions.shape
    states = torch.cat([w.state[:, None], w.future], dim=1)
    nx = states.shape[-1]
    return (states[:, :-1].reshape(b * h, nx), w.actions.reshape(b * h, nu),
            states[:, 1:].reshape(b * h, nx), z[:, None].expand(b, h, z.shape[-1]).reshape(b * h, -1))


def cadm_loss(model: CaDMDynamics, w: WindowTensors, backward_weight: float) -> torch.Tensor:
    """Forward + backward_weight × backward one-step MSE (normalised states), z = h(history)."""
    x, u, x_next, z = transitions(w, model.encode_history(w.history))
    forward = normalized_state_mse(model, model.step(x, u, z), x_next)
    backward = normalized_state_mse(model, model.backward_step(x_next, u, z), x)
    return forward + backward_weight * backward


def meta_loss(model: MetaDynamics, w: WindowTensors, kl_weight: float) -> torch.Tensor:
    """One-step forward MSE with z ~ q(z | history) (the mean in eval mode) + kl_weight × KL."""
    mean, log_var = model.encode_history_distribution(w.history)
    z = mean + torch.randn_like(mean) * (0.5 * log_var).exp() if model.training else mean
    x, u, x_next, z = transitions(w, z)
    return (normalized_state_mse(model, model.step(x, u, z), x_next)
            + kl_weight * kl_to_standard_normal(mean, log_var))


def train_mlp_phase2(phase1_model: DynamicsModel, train: WindowTensors, val: WindowTensors,
                     settings: MLPPhase2Settings, generator: torch.Generator,
                     history: LossHistory, progress: bool = True, *, decoding: str = "raw",
                     val_rollout: WindowTensors | None = None) -> DynamicsModel:
    """An mlp_p2 model from a trained mlp_p1: main net and privileged encoder frozen, a new
    history encoder regressing z = g(e_k) as AD-NODE's Phase 2 does, on the same history
    windows and with the same latent decoding (the backbone is then the only difference
    between the two)."""
    model = derive_history_model(phase1_model, "mlp_p2", train, decoding)
    params = freeze_all_but_adaptive(model)
    fit_epochs(model, lambda w: latent_regression_loss(model, w), params, train, val,
               epochs=settings.epochs, batch_size=settings.batch_size, lr=settings.lr,
               horizon=1, generator=generator, history=history, stage="mlp_p2",
               train_modules=[model.history_encoder], progress=progress,
               val_rollout=val_rollout)
    for p in model.parameters():
        p.requires_grad_(True)
    return model


def train_jointly(model: CaDMDynamics | MetaDynamics, train: WindowTensors,
                  val: WindowTensors, settings: CaDMSettings | MetaSettings,
                  generator: torch.Generator, history: LossHistory,
                  progress: bool = True) -> None:
    """Train every network of a CaDM (by :func:`cadm_loss`) or meta-learning model (by
    :func:`meta_loss`) jointly."""
    if isinstance(model, CaDMDynamics):
        stage, loss = "cadm", lambda w: cadm_loss(model, w, settings.backward_weight)
    else:
        stage, loss = "meta", lambda w: meta_loss(model, w, settings.kl_weight)
    fit_epochs(model, loss, list(model.parameters()), train, val, epochs=settings.epochs,
               batch_size=settings.batch_size, lr=settings.lr, horizon=settings.horizon,
               generator=generator, history=history, stage=stage, progress=progress)
