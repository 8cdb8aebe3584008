"""The one dynamics interface every model kind implements (docs/architecture.md, "One dynamics
interface").

Shapes: B batch, M history length, H horizon, nx state, nu action, ne environment factors,
nz latent. All tensors are float32 on the model's device.

    encode_env(env [B, ne]) -> z [B, nz]              privileged variants (and the teacher g)
    encode_history(history [B, M, nx+nu]) -> z [B, nz]  history variants
    step(state [B, nx], action [B, nu], z [B, nz]) -> next_state [B, nx]
    rollout(state [B, nx], actions [B, H, nu], z [B, nz] or [B, H, nz]) -> states [B, H, nx]

    latent(history=..., env=..., env0=...) -> z [B, nz]   what every consumer calls

``latent`` (with ``latent_input``, the input it reads, and ``latent_is_held``) is the one
place that picks the encoder by ``model.latent_source`` — ``env``
(encode_env(e_k) each step), ``env0`` (the fixed NODE: encode_env(e₀) once at the episode
start, held for the whole episode) or ``history`` (encode_history of the last M pairs each
step) — and applies the checkpoint's latent decoding (``config.latent_decoding``: ``raw`` or
``nearest``, the nearest point of the latent support g(anchors); :meth:`decode_latent`).
``encode_history`` stays the raw, differentiable h for training. ``uses_env`` /
``uses_history`` say which inputs ``latent`` needs. adnode_p2 and mlp_p2 keep their Phase 1
encoder g, so ``encode_env`` works on them too (the teacher of online learning form (a)); a
kind without an encoder raises :class:`MissingEncoderError` naming the kind.
"""

from __future__ import annotations

from collections.abc import Iterator

import torch
from torch import nn

from adnode_ros.data.windows import WindowSet
from adnode_ros.dynamics.config import LATENT_SOURCE, ModelConfig
from adnode_ros.dynamics.features import StateLayout
from adnode_ros.dynamics.normalization import Normalization
from adnode_ros.robots.registry import get_robot
from adnode_ros.robots.spec import RobotSpec


class MissingEncoderError(NotImplementedError):
    """Raised when a model is asked for an encoder it does not have."""


class DynamicsModel(nn.Module):
    """Base class: normalisation, feature map, shape checks and rollout; subclasses provide
    the networks, :meth:`step` and whichever encoders they have."""

    def __init__(self, config: ModelConfig) -> None:
        super().__init__()
        self.config = config
        self.spec: RobotSpec = get_robot(config.robot)
        self.norm = Normalization(StateLayout(self.spec), self.spec.nu, self.spec.ne)
        anchors = torch.tensor(config.latent_anchors, dtype=torch.float32)
        self.register_buffer("latent_anchors", anchors.reshape(-1, self.spec.ne),
                             persistent=False)   # in config.json, not in model.pt

    # -- what consumers read -------------------------------------------------------------
    @property
    def kind(self) -> str:
        return self.config.kind

    @property
    def robot(self) -> str:
        return self.config.robot

    @property
    def nz(self) -> int:
        return self.config.nz

    @property
    def history_len(self) -> int:
        return self.config.history_len

    @property
    def latent_source(self) -> str:
        return LATENT_SOURCE[self.kind]

    @property
    def uses_env(self) -> bool:
        return self.latent_source in ("env", "env0")

    @property
    def uses_history(self) -> bool:
        return self.latent_source == "history"

    @property
    def device(self) -> torch.device:
        return self.norm.state_scale.device

    @property
    def dtype(self) -> torch.dtype:
        """The dtype of the weights (float32 as trained; ``.double()`` makes it float64)."""
        return self.norm.feature_mean.dtype

    @property
    def layout(self) -> StateLayout:
        return self.norm.layout

    # -- the interface ---------------------------------------------------------------------
    def encode_env(self, env: torch.Tensor) -> torch.Tensor:
        """Environment factors [B, ne] -> z [B, nz]."""
        raise MissingEncoderError(
            f"model kind {self.kind!r} has no environment encoder (encode_env); its latent "
            f"comes from {self.latent_source!r}")

    def encode_history(self, history: torch.Tensor) -> torch.Tensor:
        """History of M (state, action) pairs [B, M, nx+nu] -> z [B, nz]."""
        raise MissingEncoderError(
            f"model kind {self.kind!r} has no history encoder (encode_history); its latent "
            f"comes from {self.latent_source!r}")

    @property
    def latent_is_held(self) -> bool:
        """Whether the latent is fixed for a whole episode (the fixed NODE's g(e₀)): a
        consumer may compute it once per episode."""
        return self.latent_source == "env0"

    def latent_input(self, *, history=None, env=None, env0=None):
        """Of the inputs given, the one :meth:`latent` reads (None when it was not given)."""
        return {"history": history, "env": env, "env0": env0}[self.latent_source]

    def latent_of(self, given: torch.Tensor) -> torch.Tensor:
        """:meth:`latent` of the one input it reads (what :meth:`latent_input` picked)."""
        return self.latent(**{self.latent_source: given})

    def latent(self, *, history: torch.Tensor | None = None, env: torch.Tensor | None = None,
               env0: torch.Tensor | None = None) -> torch.Tensor:
        """The deployment latent z from whichever input ``latent_source`` names: ``history``
        [B, M, nx+nu] → [B, nz], decoded by :meth:`decode_latent`; ``env`` (e_k) [B, ne] →
        [B, nz] or, per step, [B, H, ne] → [B, H, nz]; ``env0`` (e at the episode start)
        [B, ne] → [B, nz]. Pass every input the caller has: the others are not read. Raises
        ValueError when the input the model needs is missing."""
        given = self.latent_input(history=history, env=env, env0=env0)
        if given is None:
            raise ValueError(f"{self.kind}: its latent comes from {self.latent_source!r}, "
                             f"which was not given")
        if self.uses_history:
            return self.decode_latent(self.encode_history(given))
        if given.dim() == 3:   # per-step factors [B, H, ne]
            b, h, ne = given.shape
            return self.encode_env(given.reshape(b * h, ne)).reshape(b, h, -1)
        return self.encode_env(given)

    def latent_support(self) -> torch.Tensor:
        """g(anchors) [K, nz]: the Phase 1 latents of the training factors (K may be 0).
        Without autograd it is computed once and kept until a tensor ``encode_env`` reads
        changes (g's weights and the normalisation buffers: their in-place version counters and
        storage, so an optimiser step, ``load_state_dict`` or ``.to()`` refreshes it)."""
        if self.latent_anchors.shape[0] == 0:
            return self.latent_anchors.new_zeros(0, self.nz)
        if torch.is_grad_enabled():
            return self.encode_env(self.latent_anchors)
        g = getattr(self, "env_encoder", self)
        key = tuple((t._version, t.data_ptr()) for t in (*g.parameters(), *self.norm.buffers(),
                                                         self.latent_anchors))
        cached = self.__dict__.get("_support_cache")
        if cached is None or cached[0] != key:
            cached = (key, self.encode_env(self.latent_anchors))
            self.__dict__["_support_cache"] = cached
        return cached[1]

    def nearest_factors(self, z: torch.Tensor) -> torch.Tensor | None:
        """The training factors (``latent_anchors`` [K, ne]) whose Phase 1 latent g(e) is
        nearest each row of ``z`` [B, nz] (what a latent says of the environment: the live
        view's decoded texture or wind), [B, ne]; None for a model without anchors."""
        support = self.latent_support()
        if support.shape[0] == 0:
            return None
        distance = (z.to(support.dtype)[:, None, :] - support[None]).square().sum(dim=-1)
        return self.latent_anchors[distance.argmin(dim=-1)]

    def decode_latent(self, z: torch.Tensor) -> torch.Tensor:
        """``raw``: z unchanged; ``nearest``: each row replaced by the nearest (Euclidean)
        point of :meth:`latent_support`."""
        if self.config.latent_decoding == "raw":
            return z
        support = self.latent_support()
        distance = (z.to(support.dtype)[:, None, :] - support[None]).square().sum(dim=-1)
        return support[distance.argmin(dim=-1)].to(z.dtype)

    def step(self, state: torch.Tensor, action: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        """One control step: state [B, nx], action [B, nu], z [B, nz] -> next state [B, nx]."""
        raise NotImplementedError

    def euler_transition(self) -> tuple[nn.Module, int] | None:
        """(network, S) when :meth:`step` is exactly S explicit increments
        x ← x + norm.delta(network(_transition_input(x, u, z))) / S followed by
        ``layout.canonical`` (what a fused MPPI rollout reproduces); None otherwise. ``step``
        stays the reference."""
        return None

    def rollout(self, state: torch.Tensor, actions: torch.Tensor,
                z: torch.Tensor) -> torch.Tensor:
        """Predict H steps: state [B, nx], actions [B, H, nu], z held [B, nz] or per step
        [B, H, nz] -> states x_{k+1} … x_{k+H} [B, H, nx]."""
        self._check("actions", actions, 3, self.spec.nu)
        per_step = z.dim() == 3
        out = []
        x = state
        for i in range(actions.shape[1]):
            x = self.step(x, actions[:, i], z[:, i] if per_step else z)
            out.append(x)
        return torch.stack(out, dim=1)

    # -- what training and online learning use ---------------------------------------------
    def fit_normalization(self, windows: WindowSet) -> None:
        """Fit the input/output statistics on training windows."""
        self.norm.fit(windows)

    def adaptive_parameters(self) -> Iterator[nn.Parameter]:
        """Parameters of the history encoder (the adaptive module φ); empty if none."""
        return iter(())

    def transition_parameters(self) -> Iterator[nn.Parameter]:
        """Parameters of the state net / main / forward network (θ)."""
        raise NotImplementedError

    # -- helpers for subclasses --------------------------------------------------------------
    def _check(self, name: str, t: torch.Tensor, dims: int, last: int) -> None:
        if t.dim() != dims or t.shape[-1] != last:
            raise ValueError(f"{self.kind}: {name} must have {dims} dims with last size {last}, "
                             f"got shape {tuple(t.shape)}")

    def _check_step(self, state: torch.Tensor, action: torch.Tensor, z: torch.Tensor) -> None:
        self._check("state", state, 2, self.spec.nx)
        self._check("action", action, 2, self.spec.nu)
        self._check("z", z, 2, self.nz)

    def _transition_input(self, state: torch.Tensor, action: torch.Tensor,
                          z: torch.Tensor) -> torch.Tensor:
        """[normalised features, normalised action, z] -> [B, F + nu + nz]."""
        return torch.cat([self.norm.features(state), self.norm.action(action), z], dim=-1)

    def _history_input(self, history: torch.Tensor) -> torch.Tensor:
        """History [B, M, nx+nu] -> normalised per-pair features [B, M, F + nu]."""
        self._check("history", history, 3, self.spec.nx + self.spec.nu)
        if history.shape[1] != self.history_len:
            raise ValueError(f"{self.kind}: history must hold M = {self.history_len} pairs, "
                             f"got {history.shape[1]}")
        nx = self.spec.nx
        return torch.cat([self.norm.history(history[..., :nx]),
                          self.norm.action(history[..., nx:])], dim=-1)

    def _history_channels(self) -> int:
        return self.layout.history_dim + self.spec.nu

    def _transition_in_dim(self) -> int:
        return self.layout.feature_dim + self.spec.nu + self.nz
