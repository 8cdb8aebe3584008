"""Motion models: roll N control sequences out from the current state.

``DynamicsMotionModel`` wraps anything with the dynamics interface's ``step(state [B, nx],
action [B, nu], z [B, nz]) -> next_state [B, nx]`` (every learned model, see
:mod:`adnode_ros.dynamics.base`); ``FunctionMotionModel`` wraps a plain callable
``f(state [N, nx], action [N, nu]) -> next_state [N, nx]`` (an oracle or an analytic model in
tests). Both write into a preallocated [N, H+1, nx] buffer whose row 0 is the current state.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

import torch

from adnode_ros.control.mppi.fused import FusedRollout, unsupported_reason

StepFunction = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]


class StepModel(Protocol):
    """What :class:`DynamicsMotionModel` needs from a dynamics model."""

    def step(self, state: torch.Tensor, action: torch.Tensor,
             z: torch.Tensor) -> torch.Tensor: ...


class MotionModel(Protocol):
    """What the optimiser calls once per iteration."""

    def rollout(self, state: torch.Tensor, actions: torch.Tensor,
                z: torch.Tensor | None) -> torch.Tensor:
        """state [nx] (or one per sample, [N, nx]: a batch of episodes), actions [N, H, nu],
        z [1, nz] / [N, nz] / None -> states [N, H+1, nx] (row 0 = ``state``). The returned tensor may be a reused buffer and need not be
        contiguous (index it; do not ``view`` it)."""
        ...


class _BufferedRollout:
    """Shared part: one [N, H+1, nx] output buffer per (shape, dtype, device), allocated once (the
    optimiser rolls out N samples and then its single mean sequence every step)."""

    def __init__(self) -> None:
        self._buffers: dict[tuple, torch.Tensor] = {}

    def _buffer(self, state: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        n, h, _ = actions.shape
        key = (n, h + 1, state.shape[-1], actions.dtype, actions.device)
        states = self._buffers.get(key)
        if states is None:
            states = self._buffers[key] = torch.empty(key[:3], dtype=actions.dtype,
                                                      device=actions.device)
        states[:, 0] = state
        return states


class DynamicsMotionModel(_BufferedRollout):
    """Rollouts through a dynamics model's ``step``; one z conditions every sample and step.

    A model whose step is an MLP with explicit increments (``euler_transition``: AD-NODE and
    fixed NODE with Euler, the MLP, CaDM and meta baselines) takes the fused path
    (:class:`~adnode_ros.control.mppi.fused.FusedRollout`), which computes the same states up
    to float rounding; it runs when gradients are off (MPPI plans under ``no_grad``) and the
    actions have the model's dtype and device, else the per-step ``model.step`` reference runs.

    Args:
        model: an object with ``step(state, action, z)`` (a ``DynamicsModel``), on the same
            device and dtype as the planner.
        fused: None = the fused path where the model supports it; False = always the per-step
            reference; True = the fused path, ValueError if the model does not support it.
    """

    def __init__(self, model: StepModel, fused: bool | None = None) -> None:
        super().__init__()
        self.model = model
        self.fused: FusedRollout | None = None
        if fused is not False:
            reason = unsupported_reason(model)
            if reason is None:
                self.fused = FusedRollout(model)
            elif fused:
                raise ValueError(f"fused rollout requested but {reason}")

    def warm_up(self, num_samples: int, horizon: int, dtype: torch.dtype,
                device: torch.device) -> None:
        """Prepare the fused path for [N, H] rollouts (and the [1, H] of the mean) so the
        first control step is not slow; nothing for the reference path."""
        if self.fused is not None:
            self.fused.warm_up(num_samples, horizon, dtype, device)

    def rollout(self, state: torch.Tensor, actions: torch.Tensor,
                z: torch.Tensor | None) -> torch.Tensor:
        """state [nx] or [N, nx], actions [N, H, nu], z [1, nz] (broadcast) or [N, nz] ->
        [N, H+1, nx] (the fused path returns a non-contiguous view of its buffer)."""
        if z is None:
            raise ValueError("a dynamics model needs a latent z [1, nz] or [N, nz]; compute it "
                             "once per control step with encode_env / encode_history")
        n = actions.shape[0]
        if z.dim() != 2 or z.shape[0] not in (1, n):
            raise ValueError(f"z must have shape [1, nz] or [{n}, nz], got {tuple(z.shape)}")
        if (self.fused is not None and not torch.is_grad_enabled()
                and z.shape[1] == self.fused.nz and actions.shape[2] == self.fused.nu
                and state.shape in ((self.fused.nx,), (n, self.fused.nx))
                and self.fused.matches(actions, z)):
            return self.fused.rollout(state, actions, z)
        states = self._buffer(state, actions)
        z = z.expand(n, -1)
        x = states[:, 0]
        for k in range(actions.shape[1]):
            x = self.model.step(x, actions[:, k], z)
            states[:, k + 1] = x
        return states


class FunctionMotionModel(_BufferedRollout):
    """Rollouts through a plain batched step ``f(state [N, nx], action [N, nu]) -> [N, nx]``;
    z is ignored (an oracle knows its environment)."""

    def __init__(self, step: StepFunction) -> None:
        super().__init__()
        self.step = step

    def rollout(self, state: torch.Tensor, actions: torch.Tensor,
                z: torch.Tensor | None = None) -> torch.Tensor:
        """state [nx] or [N, nx], actions [N, H, nu] -> states [N, H+1, nx]."""
        states = self._buffer(state, actions)
        x = states[:, 0]
        for k in range(actions.shape[1]):
            x = self.step(x, actions[:, k])
            states[:, k + 1] = x
        return states
