"""Shared training machinery: window tensors on a device, seeded mini-batch epochs, latents
for windows, and the loss-history record."""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass

import torch
from torch import nn
from tqdm.auto import tqdm

from adnode_ros.data.windows import WindowSet
from adnode_ros.dynamics.base import DynamicsModel
from adnode_ros.training.losses import normalized_state_mse

#: Loss history: "<stage>/<series>" -> one value per epoch (series: train, val, val_full,
#: horizon, lr, ...).
LossHistory = dict[str, list[float]]


@dataclass(frozen=True)
class WindowTensors:
    """A :class:`WindowSet` as float32 tensors on one device (same field shapes)."""

    history: torch.Tensor
    state: torch.Tensor
    actions: torch.Tensor
    future: torch.Tensor
    env: torch.Tensor
    env0: torch.Tensor

    @classmethod
    def from_windows(cls, windows: WindowSet, device: str | torch.device) -> WindowTensors:
        return cls(*(torch.as_tensor(getattr(windows, f), dtype=torch.float32, device=device)
                     for f in ("history", "state", "actions", "future", "env", "env0")))

    def __len__(self) -> int:
        return self.state.shape[0]

    @property
    def horizon(self) -> int:
        return self.future.shape[1]

    def batch(self, idx: torch.Tensor, horizon: int | None = None) -> WindowTensors:
        """Windows ``idx`` with the first ``horizon`` future steps (all if None)."""
        h = self.horizon if horizon is None else horizon
        return WindowTensors(self.history[idx], self.state[idx], self.actions[idx, :h],
                             self.future[idx, :h], self.env[idx, :h], self.env0[idx])


def window_latent(model: DynamicsModel, w: WindowTensors, per_step_env: bool = True
                  ) -> torch.Tensor:
    """The latent a model uses for windows: ``env`` kinds g(e) per step [B, H, nz] (or g(e_k)
    held [B, nz] if not ``per_step_env``), ``env0`` g(e₀) held [B, nz], ``history`` h(the M
    pairs before the window) held [B, nz]; :meth:`DynamicsModel.latent`, so a history latent
    is decoded as the model's config says."""
    return model.latent(history=w.history, env=w.env if per_step_env else w.env[:, 0],
                        env0=w.env0)


def rollout_windows(model: DynamicsModel, w: WindowTensors, per_step_env: bool = True
                    ) -> torch.Tensor:
    """Predicted x_{k+1} … x_{k+H} [B, H, nx] for every window."""
    return model.rollout(w.state, w.actions, window_latent(model, w, per_step_env))


def run_epoch(loss_fn: Callable[[WindowTensors], torch.Tensor], data: WindowTensors,
              batch_size: int, optimizer: torch.optim.Optimizer, generator: torch.Generator,
              modules: Iterable[nn.Module], horizon: int | None = None) -> float:
    """One pass over ``data`` in shuffled mini-batches (seeded by ``generator``); ``modules``
    are put in train mode. Returns the sample-weighted mean loss."""
    for m in modules:
        m.train()
    perm = torch.randperm(len(data), generator=generator).to(data.state.device)
    total, count = 0.0, 0
    for start in range(0, len(data), batch_size):
        idx = perm[start:start + batch_size]
        loss = loss_fn(data.batch(idx, horizon))
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        total += loss.item() * len(idx)
        count += len(idx)
    return total / max(count, 1)


@torch.no_grad()
def evaluate(loss_fn: Callable[[WindowTensors], torch.Tensor], data: WindowTensors,
             model: nn.Module, horizon: int | None = None, batch_size: int = 4096) -> float:
    """Sample-weighted mean of ``loss_fn`` over ``data`` with ``model`` in eval mode."""
    model.eval()
    total = 0.0
    for start in range(0, len(data), batch_size):
        idx = torch.arange(start, min(start + batch_size, len(data)), device=data.state.device)
        total += loss_fn(data.batch(idx, horizon)).item() * len(idx)
    return total / max(len(data), 1)


def record(history: LossHistory, stage: str, **values: float) -> None:
    """Append one epoch's values under ``<stage>/<name>``."""
    for name, value in values.items():
        history.setdefault(f"{stage}/{name}", []).append(float(value))


def fit_epochs(model: DynamicsModel, loss_fn: Callable[[WindowTensors], torch.Tensor],
               params: list[nn.Parameter], train: WindowTensors, val: WindowTensors, *,
               epochs: int, batch_size: int, lr: float, horizon: int,
               generator: torch.Generator, history: LossHistory, stage: str,
               train_modules: Iterable[nn.Module] | None = None,
               progress: bool = True, val_rollout: WindowTensors | None = None) -> None:
    """Adam at a constant ``lr`` on ``params`` for ``epochs`` epochs of ``loss_fn`` on windows
    cut to ``horizon`` steps. ``train_modules`` (default: the whole model) are in train mode
    during the epoch. Records per epoch ``train``, ``val`` (the same loss) and ``val_full``
    (rollout MSE over every future step of ``val_rollout``, default ``val``, with the model's
    deployment latent)."""
    if horizon > train.horizon:
        raise ValueError(f"{stage}: needs {horizon} future steps but the windows hold "
                         f"{train.horizon}")
    optimizer = torch.optim.Adam(params, lr=lr)
    modules = list(train_modules) if train_modules is not None else [model]
    full = lambda w: normalized_state_mse(model, rollout_windows(model, w), w.future)
    model.eval()
    bar = tqdm(range(epochs), desc=f"{model.robot} {stage}", disable=not progress, leave=False)
    for _ in bar:
        train_loss = run_epoch(loss_fn, train, batch_size, optimizer, generator, modules, horizon)
        val_loss = evaluate(loss_fn, val, model, horizon)
        record(history, stage, train=train_loss, val=val_loss,
               val_full=evaluate(full, val if val_rollout is None else val_rollout, model), lr=lr)
        bar.set_postfix(train=f"{train_loss:.3g}", val=f"{val_loss:.3g}")
    model.eval()
