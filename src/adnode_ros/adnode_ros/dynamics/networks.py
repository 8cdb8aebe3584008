"""Network building blocks: MLPs, the history encoders (flattened-history MLP, 1D-CNN) and the
variational context encoder of the meta-learning baseline."""

from __future__ import annotations

import torch
from torch import nn


def mlp(in_dim: int, hidden: tuple[int, ...], out_dim: int, dropout: float = 0.0) -> nn.Sequential:
    """Linear → ReLU (→ Dropout) for each hidden width, then a linear output layer."""
    layers: list[nn.Module] = []
    for width in hidden:
        layers += [nn.Linear(in_dim, width), nn.ReLU()]
        if dropout > 0:
            layers.append(nn.Dropout(dropout))
        in_dim = width
    layers.append(nn.Linear(in_dim, out_dim))
    return nn.Sequential(*layers)


class HistoryMLP(nn.Module):
    """MLP on the flattened history: [B, M, C] -> [B, out_dim]."""

    def __init__(self, history_len: int, channels: int, hidden: tuple[int, ...], out_dim: int,
                 dropout: float = 0.0) -> None:
        super().__init__()
        self.net = mlp(history_len * channels, hidden, out_dim, dropout)

    def forward(self, history: torch.Tensor) -> torch.Tensor:
        return self.net(history.flatten(1))


class HistoryCNN(nn.Module):
    """The paper's quadrotor adaptive module: three Conv1d layers over time (kernels 5, 3, 3,
    'same' padding, ReLU + dropout) with the C state/action features as input channels, then
    the flattened features through two linear layers (ReLU + dropout between them).

    [B, M, C] -> [B, out_dim].
    """

    KERNELS = (5, 3, 3)

    def __init__(self, history_len: int, channels: int, conv_channels: int,
                 hidden: tuple[int, ...], out_dim: int, dropout: float = 0.0) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        c_in = channels
        for k in self.KERNELS:
            layers += [nn.Conv1d(c_in, conv_channels, k, padding=k // 2), nn.ReLU(),
                       nn.Dropout(dropout)]
            c_in = conv_channels
        self.conv = nn.Sequential(*layers)
        self.head = mlp(conv_channels * history_len, hidden, out_dim, dropout)

    def forward(self, history: torch.Tensor) -> torch.Tensor:
        return self.head(self.conv(history.transpose(1, 2)).flatten(1))


class VariationalContextEncoder(nn.Module):
    """Meta-learning baseline's context encoder: a shared 2×64 ReLU trunk on the flattened
    history with two linear heads for the mean and log-variance of q(z | history).

    [B, M, C] -> (mean [B, nz], log_var [B, nz]).
    """

    def __init__(self, history_len: int, channels: int, hidden: tuple[int, ...],
                 nz: int) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        in_dim = history_len * channels
        for width in hidden:
            layers += [nn.Linear(in_dim, width), nn.ReLU()]
            in_dim = width
        self.trunk = nn.Sequential(*layers)
        self.mean = nn.Linear(in_dim, nz)
        self.log_var = nn.Linear(in_dim, nz)

    def forward(self, history: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        h = self.trunk(history.flatten(1))
        return self.mean(h), self.log_var(h)


def history_encoder(history_net: str, history_len: int, channels: int, hidden: tuple[int, ...],
                    out_dim: int, conv_channels: int = 32, dropout: float = 0.0) -> nn.Module:
    """A history encoder [B, M, C] -> [B, out_dim]: ``mlp`` (flattened) or ``cnn`` (1D-CNN)."""
    if history_net == "cnn":
        return HistoryCNN(history_len, channels, conv_channels, hidden, out_dim, dropout)
    return HistoryMLP(history_len, channels, hidden, out_dim, dropout)
