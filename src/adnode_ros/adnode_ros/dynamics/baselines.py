"""The paper's baselines, all predicting the next state as a normalised one-step change
(x_{k+1} = x_k + Δ, angles wrapped, quaternion renormalised).

    MLPDynamics  mlp_p1: main net 3×64 on (x, u, z = g(e)), privileged encoder 2×64.
                 mlp_p2: the same main net with a history encoder 2×64 (z = h(history));
                 the privileged encoder is kept from Phase 1.
    CaDMDynamics context encoder 1×64 on the history, forward and backward models 2×128
                 (Lee et al., context-aware dynamics).
    MetaDynamics variational context encoder (shared 2×64 trunk, mean and log-variance heads),
                 forward model 2×128; inference uses the mean.
"""

from __future__ import annotations

from collections.abc import Iterator

import torch
from torch import nn

from adnode_ros.dynamics.base import DynamicsModel
from adnode_ros.dynamics.config import ModelConfig
from adnode_ros.dynamics.networks import VariationalContextEncoder, history_encoder, mlp


class _DeltaDynamics(DynamicsModel):
    """A model whose transition network predicts the normalised one-step change."""

    def _transition_net(self) -> nn.Module:
        """The network predicting the normalised one-step change."""
        raise NotImplementedError

    def step(self, state: torch.Tensor, action: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        """[B, nx], [B, nu], [B, nz] -> next state [B, nx]."""
        self._check_step(state, action, z)
        delta = self.norm.delta(self._transition_net()(self._transition_input(state, action, z)))
        return self.layout.canonical(state + delta)

    def euler_transition(self) -> tuple[nn.Module, int]:
        """(transition network, 1): one increment x + delta(out)."""
        return self._transition_net(), 1

    def _history_mlp(self, hidden: tuple[int, ...]) -> nn.Module:
        c = self.config
        return history_encoder("mlp", c.history_len, self._history_channels(), hidden, c.nz)


class MLPDynamics(_DeltaDynamics):
    """MLP Phase 1 / Phase 2 baseline (see module docstring)."""

    def __init__(self, config: ModelConfig) -> None:
        if config.kind not in ("mlp_p1", "mlp_p2"):
            raise ValueError(f"MLPDynamics cannot be a {config.kind!r}")
        super().__init__(config)
        self.main_net = mlp(self._transition_in_dim(), config.main_hidden, self.spec.nx)
        self.env_encoder = mlp(self.spec.ne, config.env_hidden, config.nz)
        self.history_encoder = (self._history_mlp(config.history_hidden)
                                if config.kind == "mlp_p2" else None)

    def encode_env(self, env: torch.Tensor) -> torch.Tensor:
        """Privileged encoder: env [B, ne] -> z [B, nz]."""
        self._check("env", env, 2, self.spec.ne)
        return self.env_encoder(self.norm.env(env))

    def encode_history(self, history: torch.Tensor) -> torch.Tensor:
        """History encoder (mlp_p2 only): [B, M, nx+nu] -> [B, nz]."""
        if self.history_encoder is None:
            return super().encode_history(history)
        return self.history_encoder(self._history_input(history))

    def adaptive_parameters(self) -> Iterator[nn.Parameter]:
        return iter(()) if self.history_encoder is None else self.history_encoder.parameters()

    def transition_parameters(self) -> Iterator[nn.Parameter]:
        return self.main_net.parameters()

    def _transition_net(self) -> nn.Module:
        return self.main_net


class CaDMDynamics(_DeltaDynamics):
    """Context-aware dynamics model (see module docstring)."""

    def __init__(self, config: ModelConfig) -> None:
        super().__init__(config)
        self.context_encoder = self._history_mlp(config.history_hidden)
        self.forward_model = mlp(self._transition_in_dim(), config.main_hidden, self.spec.nx)
        self.backward_model = mlp(self._transition_in_dim(), config.backward_hidden,
                                  self.spec.nx)

    def encode_history(self, history: torch.Tensor) -> torch.Tensor:
        """Context encoder: [B, M, nx+nu] -> z [B, nz]."""
        return self.context_encoder(self._history_input(history))

    def backward_step(self, next_state: torch.Tensor, action: torch.Tensor,
                      z: torch.Tensor) -> torch.Tensor:
        """Backward model: x_{k+1} [B, nx], u_k [B, nu], z [B, nz] -> predicted x_k [B, nx]."""
        self._check_step(next_state, action, z)
        delta = self.norm.delta(self.backward_model(self._transition_input(next_state, action,
                                                                            z)))
        return self.layout.canonical(next_state - delta)

    def adaptive_parameters(self) -> Iterator[nn.Parameter]:
        return self.context_encoder.parameters()

    def transition_parameters(self) -> Iterator[nn.Parameter]:
        yield from self.forward_model.parameters()
        yield from self.backward_model.parameters()

    def _transition_net(self) -> nn.Module:
        return self.forward_model


class MetaDynamics(_DeltaDynamics):
    """Meta-learning baseline with a variational context encoder (see module docstring)."""

    def __init__(self, config: ModelConfig) -> None:
        super().__init__(config)
        self.context_encoder = VariationalContextEncoder(
            config.history_len, self._history_channels(), config.history_hidden, config.nz)
        self.forward_model = mlp(self._transition_in_dim(), config.main_hidden, self.spec.nx)

    def encode_history_distribution(self, history: torch.Tensor
                                    ) -> tuple[torch.Tensor, torch.Tensor]:
        """q(z | history): [B, M, nx+nu] -> (mean [B, nz], log-variance [B, nz])."""
        return self.context_encoder(self._history_input(history))

    def encode_history(self, history: torch.Tensor) -> torch.Tensor:
        """The mean of q(z | history) [B, nz] (what inference uses)."""
        return self.encode_history_distribution(history)[0]

    def adaptive_parameters(self) -> Iterator[nn.Parameter]:
        return self.context_encoder.parameters()

    def transition_parameters(self) -> Iterator[nn.Parameter]:
        return self.forward_model.parameters()

    def _transition_net(self) -> nn.Module:
        return self.forward_model
