"""Input/output normalisation statistics, fitted on training windows and stored as buffers so
they travel with ``state_dict`` (and so with every checkpoint)."""

from __future__ import annotations

import torch
from torch import nn

from adnode_ros.data.windows import WindowSet
from adnode_ros.dynamics.features import StateLayout

#: A standard deviation below this is treated as 1 (the component is constant in the data).
MIN_STD = 1e-6


class Normalization(nn.Module):
    """Per-component mean and standard deviation of what the networks read and predict.

    Buffers (float32):
        feature_mean / feature_std [F]: state features (``StateLayout.features``).
        history_mean / history_std [F_h]: history state features
            (``StateLayout.history_features``).
        action_mean / action_std [nu]: actions.
        env_mean / env_std [ne]: privileged environment factors.
        delta_mean / delta_std [nx]: one-step state change x_{k+1} − x_k (angles wrapped); a
            NODE's derivative statistics are these divided by dt.
        state_scale [nx]: standard deviation of each raw state component; losses divide
            state errors by it ("MSE on normalised states").
        fitted: 1 once :meth:`fit` ran.
    """

    def __init__(self, layout: StateLayout, nu: int, ne: int) -> None:
        super().__init__()
        nx, nf = layout.nx, layout.feature_dim
        for name, n in (("feature", nf), ("history", layout.history_dim), ("action", nu),
                        ("env", ne), ("delta", nx)):
            self.register_buffer(f"{name}_mean", torch.zeros(n))
            self.register_buffer(f"{name}_std", torch.ones(n))
        self.register_buffer("state_scale", torch.ones(nx))
        self.register_buffer("fitted", torch.zeros((), dtype=torch.bool))
        self.layout = layout  # only non-persistent buffers: adds nothing to state_dict

    @torch.no_grad()
    def fit(self, windows: WindowSet) -> None:
        """Compute every statistic from training windows (on this module's device)."""
        dev = self.feature_mean.device
        t = lambda a: torch.as_tensor(a, dtype=torch.float32, device=dev)
        state, future, actions, env = (t(windows.state), t(windows.future),
                                       t(windows.actions), t(windows.env))
        nx = state.shape[-1]
        states = torch.cat([state, future.reshape(-1, nx)])
        prev = torch.cat([state[:, None], future[:, :-1]], dim=1)
        stats = {"feature": self.layout.features(states),
                 "history": self.layout.history_features(
                     torch.cat([state[:, None], future], dim=1)).reshape(
                         -1, self.layout.history_dim),
                 "action": actions.reshape(-1, actions.shape[-1]),
                 "env": env.reshape(-1, env.shape[-1]),
                 "delta": self.layout.difference(future, prev).reshape(-1, nx)}
        for name, x in stats.items():
            getattr(self, f"{name}_mean").copy_(x.mean(0))
            getattr(self, f"{name}_std").copy_(_safe_std(x))
        self.state_scale.copy_(_safe_std(states))
        self.fitted.fill_(True)

    def features(self, state: torch.Tensor) -> torch.Tensor:
        """[..., nx] raw state -> [..., F] normalised features."""
        return (self.layout.features(state) - self.feature_mean) / self.feature_std

    def history(self, state: torch.Tensor) -> torch.Tensor:
        """[..., nx] raw past state -> [..., F_h] normalised history features."""
        return (self.layout.history_features(state) - self.history_mean) / self.history_std

    def action(self, action: torch.Tensor) -> torch.Tensor:
        """[..., nu] -> normalised actions."""
        return (action - self.action_mean) / self.action_std

    def env(self, env: torch.Tensor) -> torch.Tensor:
        """[..., ne] -> normalised environment factors."""
        return (env - self.env_mean) / self.env_std

    def delta(self, delta_normalised: torch.Tensor) -> torch.Tensor:
        """Network output [..., nx] -> state change x_{k+1} − x_k in state units."""
        return delta_normalised * self.delta_std + self.delta_mean

    def as_lists(self) -> dict[str, list[float]]:
        """The statistics as plain lists (for a checkpoint's human-readable config)."""
        return {k: v.tolist() for k, v in self.state_dict().items() if k != "fitted"}


def _safe_std(x: torch.Tensor) -> torch.Tensor:
    std = x.std(0, unbiased=False)
    return torch.where(std > MIN_STD, std, torch.ones_like(std))
