"""AD-NODE and the fixed NODE: a state net f(x, u, z) predicting the time derivative of the
state, integrated over one control period with ``torchdiffeq.odeint`` (action and z held over
the step), an environment encoder g(e) -> z and, for Phase 2, an adaptive module
h(history) -> z̃.

Kinds:
    adnode_p1   z = g(e_k) every step (privileged; Phase 1 network).
    fixed_node  the same network, z = g(e₀) computed once at the episode start and held
                (consumers call ``encode_env`` once on e₀).
    adnode_p2   z̃ = h(last M pairs) every step, through the frozen Phase 1 state net; g is
                kept as the regression teacher (online learning form (a)).
"""

from __future__ import annotations

from collections.abc import Iterator

import torch
from torch import nn
from torchdiffeq import odeint

from adnode_ros.dynamics.base import DynamicsModel
from adnode_ros.dynamics.config import NODE_KINDS, ModelConfig
from adnode_ros.dynamics.networks import history_encoder, mlp


class NodeDynamics(DynamicsModel):
    """Neural-ODE dynamics (see module docstring)."""

    def __init__(self, config: ModelConfig) -> None:
        if config.kind not in NODE_KINDS:
            raise ValueError(f"NodeDynamics cannot be a {config.kind!r}")
        super().__init__(config)
        spec = self.spec
        self.state_net = mlp(self._transition_in_dim(), config.main_hidden, spec.nx)
        self.env_encoder = mlp(spec.ne, config.env_hidden, config.nz)
        self.adaptive_module: nn.Module | None = None
        if config.kind == "adnode_p2":
            self.adaptive_module = history_encoder(
                config.history_net, config.history_len, self._history_channels(),
                config.history_hidden, config.nz, config.conv_channels, config.dropout)
        self.register_buffer("t_span", torch.tensor([0.0, spec.dt]), persistent=False)

    def encode_env(self, env: torch.Tensor) -> torch.Tensor:
        """z = g(e): env [B, ne] -> z [B, nz]."""
        self._check("env", env, 2, self.spec.ne)
        return self.env_encoder(self.norm.env(env))

    def encode_history(self, history: torch.Tensor) -> torch.Tensor:
        """z̃ = h(history): [B, M, nx+nu] -> [B, nz] (adnode_p2 only)."""
        if self.adaptive_module is None:
            return super().encode_history(history)
        return self.adaptive_module(self._history_input(history))

    def vector_field(self, state: torch.Tensor, action: torch.Tensor,
                     z: torch.Tensor) -> torch.Tensor:
        """dx/dt [B, nx] in state units per second: the state net's normalised output scaled
        by the one-step-change statistics divided by dt."""
        out = self.state_net(self._transition_input(state, action, z))
        return self.norm.delta(out) / self.spec.dt

    def step(self, state: torch.Tensor, action: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        """x_{k+1} = ODESolve(f(·, u_k, z), x_k, 0 → dt), angles wrapped, quaternion
        renormalised: [B, nx], [B, nu], [B, nz] -> [B, nx]."""
        self._check_step(state, action, z)
        options = {"step_size": self.spec.dt / self.config.solver_substeps}
        traj = odeint(lambda _t, x: self.vector_field(x, action, z), state,
                      self.t_span.to(state.dtype), method=self.config.solver, options=options)
        return self.layout.canonical(traj[-1])

    def euler_transition(self) -> tuple[nn.Module, int] | None:
        """(state net, substeps) for the Euler solver: each substep of h = dt/S adds
        h·delta(out)/dt = delta(out)/S; None for midpoint / rk4."""
        if self.config.solver != "euler":
            return None
        return self.state_net, self.config.solver_substeps

    def adaptive_parameters(self) -> Iterator[nn.Parameter]:
        return iter(()) if self.adaptive_module is None else self.adaptive_module.parameters()

    def transition_parameters(self) -> Iterator[nn.Parameter]:
        return self.state_net.parameters()
