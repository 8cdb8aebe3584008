"""AD-NODE Phase 1 (and the MLP Phase 1 baseline, which is the same loss with a single
fixed-horizon stage): the transition network and the environment encoder g learn jointly
from multi-step rollouts with z = g(e_i) at every step i, MSE on normalised states."""

from __future__ import annotations

import torch
from tqdm.auto import tqdm

from adnode_ros.dynamics.base import DynamicsModel
from adnode_ros.training.loop import (
    LossHistory,
    WindowTensors,
    evaluate,
    record,
    rollout_windows,
    run_epoch,
)
from adnode_ros.training.losses import normalized_state_mse


def rollout_loss(model: DynamicsModel, w: WindowTensors) -> torch.Tensor:
    """Rollout MSE over the window's future steps with the model's latent (see
    :func:`~adnode_ros.training.loop.window_latent`)."""
    return normalized_state_mse(model, rollout_windows(model, w), w.future)


def train_rollout_curriculum(model: DynamicsModel, train: WindowTensors, val: WindowTensors,
                             curriculum: tuple[int, ...], epochs_per_stage: int,
                             batch_size: int, lr_start: float, lr_end: float,
                             generator: torch.Generator, history: LossHistory, stage: str,
                             progress: bool = True) -> None:
    """Train every parameter of ``model`` by the rollout loss on horizons ``curriculum`` in
    turn (``epochs_per_stage`` each), Adam with the learning rate decayed exponentially from
    ``lr_start`` to ``lr_end`` over all epochs. Records, per epoch, ``train`` and ``val`` (at
    the stage's horizon), ``val_full`` (at the last stage's horizon), ``horizon`` and ``lr``."""
    h_full = max(curriculum)
    if h_full > train.horizon:
        raise ValueError(f"{stage}: the curriculum needs {h_full} future steps but the windows "
                         f"hold {train.horizon}")
    total = len(curriculum) * epochs_per_stage
    optimizer = torch.optim.Adam(model.parameters(), lr=lr_start)
    gamma = (lr_end / lr_start) ** (1.0 / max(total - 1, 1))
    scheduler = torch.optim.lr_scheduler.ExponentialLR(optimizer, gamma)
    loss_fn = lambda w: rollout_loss(model, w)
    bar = tqdm(total=total, desc=f"{model.robot} {stage}", disable=not progress, leave=False)
    for horizon in curriculum:
        for _ in range(epochs_per_stage):
            lr = optimizer.param_groups[0]["lr"]
            train_loss = run_epoch(loss_fn, train, batch_size, optimizer, generator, [model],
                                   horizon)
            val_loss = evaluate(loss_fn, val, model, horizon)
            val_full = val_loss if horizon == h_full else evaluate(loss_fn, val, model, h_full)
            record(history, stage, train=train_loss, val=val_loss, val_full=val_full,
                   horizon=horizon, lr=lr)
            scheduler.step()
            bar.set_postfix(H=horizon, train=f"{train_loss:.3g}", val=f"{val_loss:.3g}")
            bar.update()
    bar.close()
    model.eval()
