"""Loss functions (all scalars, means over the batch)."""

from __future__ import annotations

import torch

from adnode_ros.dynamics.base import DynamicsModel


def normalized_state_mse(model: DynamicsModel, predicted: torch.Tensor,
                         target: torch.Tensor) -> torch.Tensor:
    """MSE of (predicted − target) / state_scale, angle errors wrapped: [..., nx] -> []."""
    err = model.layout.difference(predicted, target) / model.norm.state_scale
    return err.pow(2).mean()


def latent_mse(z_predicted: torch.Tensor, z_target: torch.Tensor) -> torch.Tensor:
    """MSE between latents [B, nz] -> [] (Phase 2's L2(z, z̃))."""
    return (z_predicted - z_target).pow(2).mean()


def kl_to_standard_normal(mean: torch.Tensor, log_var: torch.Tensor) -> torch.Tensor:
    """KL(N(mean, exp(log_var)) ‖ N(0, I)), summed over nz, mean over the batch: [B, nz] ->
    []."""
    return (-0.5 * (1.0 + log_var - mean.pow(2) - log_var.exp()).sum(-1)).mean()
