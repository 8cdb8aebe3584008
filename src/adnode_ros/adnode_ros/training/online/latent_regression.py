"""Online dynamics learning over experience replay: form (a) of the paper.

(a) :class:`LatentRegressionUpdater` — Algorithm 1 (Appendix "Online Dynamics Learning"): a
    replay buffer of (history, e_k) pairs; an update moves the adaptive module φ so that
    h(history) regresses to z_k = g(e_k), g frozen. Needs privileged e_k (simulation).
(b) Section 4.3, no privileged information, lives in :mod:`adnode_ros.training.online.env_estimator`
    (an estimate ê of the factors through the frozen g and state net, z̃ = g(ê)): updating
    h's weights on the prediction error let its latents leave g's image, where the state net
    was never trained, and the quadrotor flew off.

Form (a): ``add(...)`` each control step, ``due()`` says an update is due (buffer ready and
``period_steps`` samples added since the last one), ``update()`` runs ``steps_per_update``
Adam steps on random mini-batches and returns their mean loss. Exploration — a random action
with probability ``explore_prob`` instead of the planner's — is the caller's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from adnode_ros.dynamics.base import DynamicsModel
from adnode_ros.training.losses import latent_mse


@dataclass(frozen=True)
class OnlineSettings:
    """Online-learning settings (the paper gives no values; these are ours).

    Attributes:
        buffer_size: replay capacity in samples (oldest dropped first).
        batch_size: samples per gradient step; the buffer is ready once it holds this many.
        lr: Adam learning rate.
        period_steps: control steps (samples added) between updates.
        steps_per_update: gradient steps per update.
        explore_prob: probability that the caller applies a random action.
    """

    buffer_size: int = 10_000
    batch_size: int = 128
    lr: float = 1e-3
    period_steps: int = 25
    steps_per_update: int = 20
    explore_prob: float = 0.1


class ReplayBuffer:
    """A ring buffer of named float32 tensors with fixed per-sample shapes."""

    def __init__(self, capacity: int, shapes: dict[str, tuple[int, ...]],
                 device: str | torch.device = "cpu") -> None:
        if capacity < 1:
            raise ValueError(f"buffer capacity must be ≥ 1, got {capacity}")
        self.capacity = capacity
        self.shapes = shapes
        self._data = {k: torch.zeros((capacity, *s), device=device) for k, s in shapes.items()}
        self._next = 0
        self._size = 0

    def __len__(self) -> int:
        return self._size

    def add(self, **rows: torch.Tensor | np.ndarray) -> int:
        """Append one sample (each field of its shape) or a batch ([n, *shape]); returns the
        number of samples added."""
        if set(rows) != set(self.shapes):
            raise ValueError(f"replay buffer needs fields {sorted(self.shapes)}, got "
                             f"{sorted(rows)}")
        batch = {}
        for k, v in rows.items():
            t = torch.as_tensor(v, dtype=torch.float32, device=self._data[k].device)
            shape = self.shapes[k]
            if t.shape == shape:
                t = t[None]
            if t.shape[1:] != shape:
                raise ValueError(f"replay field {k!r}: expected shape {shape} or [n, *{shape}], "
                                 f"got {tuple(t.shape)}")
            if not torch.isfinite(t).all():
                raise ValueError(f"replay field {k!r} contains NaN or Inf")
            batch[k] = t
        n = {t.shape[0] for t in batch.values()}
        if len(n) != 1:
            raise ValueError(f"replay fields disagree in batch size: {sorted(n)}")
        count = n.pop()
        kept = min(count, self.capacity)  # of a batch larger than the buffer, the newest
        idx = (self._next + torch.arange(kept)) % self.capacity
        for k, t in batch.items():
            self._data[k][idx.to(t.device)] = t[count - kept:]
        self._next = (self._next + kept) % self.capacity
        self._size = min(self._size + kept, self.capacity)
        return count

    def sample(self, batch_size: int, generator: torch.Generator) -> dict[str, torch.Tensor]:
        """``batch_size`` samples drawn uniformly with replacement."""
        idx = torch.randint(self._size, (batch_size,), generator=generator)
        idx = idx.to(next(iter(self._data.values())).device)
        return {k: v[idx] for k, v in self._data.items()}


class _OnlineUpdater:
    """Shared buffer, optimiser and update loop; subclasses define the fields and the loss."""

    def __init__(self, model: DynamicsModel, settings: OnlineSettings,
                 shapes: dict[str, tuple[int, ...]], params: list[torch.nn.Parameter],
                 seed: int) -> None:
        if not params:
            raise ValueError(f"model kind {model.kind!r} has no adaptive module to update "
                             "online")
        self.model = model
        self.settings = settings
        self.buffer = ReplayBuffer(settings.buffer_size, shapes, model.device)
        self.params = params
        self.optimizer = torch.optim.Adam(params, lr=settings.lr)
        self.generator = torch.Generator().manual_seed(seed)
        self.updates = 0
        self._added_since_update = 0

    def _add(self, **rows: torch.Tensor | np.ndarray) -> None:
        self._added_since_update += self.buffer.add(**rows)

    def ready(self) -> bool:
        """The buffer holds at least one mini-batch."""
        return len(self.buffer) >= self.settings.batch_size

    def due(self) -> bool:
        """Ready, and ``period_steps`` samples have been added since the last update."""
        return self.ready() and self._added_since_update >= self.settings.period_steps

    def update(self) -> float:
        """``steps_per_update`` Adam steps on replayed mini-batches; returns the mean loss.
        The model is left in eval mode (it was used for planning)."""
        if not self.ready():
            raise RuntimeError(f"replay buffer holds {len(self.buffer)} samples; an update needs "
                               f"{self.settings.batch_size}")
        trainable = {id(p) for p in self.params}
        saved = [(p, p.requires_grad) for p in self.model.parameters()]
        for p, _ in saved:
            p.requires_grad_(id(p) in trainable)
        self.model.train()  # dropout in the 1D-CNN adaptive module; no other kind has any
        total = 0.0
        try:
            for _ in range(self.settings.steps_per_update):
                batch = self.buffer.sample(self.settings.batch_size, self.generator)
                loss = self._loss(batch)
                self.optimizer.zero_grad(set_to_none=True)
                loss.backward()
                self.optimizer.step()
                total += loss.item()
        finally:
            self.model.eval()
            for p, flag in saved:
                p.requires_grad_(flag)
        self.updates += 1
        self._added_since_update = 0
        return total / self.settings.steps_per_update

    @torch.no_grad()
    def evaluate(self, **rows: torch.Tensor) -> float:
        """This updater's loss on held-out samples (batched fields, no update)."""
        self.model.eval()
        batch = {k: torch.as_tensor(v, dtype=torch.float32, device=self.model.device)
                 for k, v in rows.items()}
        return float(self._loss(batch))

    def _loss(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        raise NotImplementedError


class LatentRegressionUpdater(_OnlineUpdater):
    """Form (a), Algorithm 1: regress h(history) to g(e_k) with g (and the state net) frozen.
    With ``prior`` (windows {"history": [n, M, nx+nu], "env": [n, ne]} of the training
    distribution), each step's loss adds the same regression on as many prior windows drawn
    from it, so h keeps the factors it was trained on (the adapted module is not a constant)."""

    def __init__(self, model: DynamicsModel, settings: OnlineSettings = OnlineSettings(),
                 seed: int = 0, prior: dict[str, np.ndarray] | None = None) -> None:
        spec = model.spec
        model.encode_env(torch.zeros(1, spec.ne, device=model.device))  # has g, or says so
        shapes = {"history": (model.history_len, spec.nx + spec.nu), "env": (spec.ne,)}
        super().__init__(model, settings, shapes, list(model.adaptive_parameters()), seed)
        self.prior: ReplayBuffer | None = None
        if prior is not None:
            self.prior = ReplayBuffer(len(prior["env"]), shapes, model.device)
            self.prior.add(history=prior["history"], env=prior["env"])

    def add(self, history: torch.Tensor | np.ndarray, env: torch.Tensor | np.ndarray) -> None:
        """One pair (history [M, nx+nu], e_k [ne]) or a batch ([n, M, nx+nu], [n, ne])."""
        self._add(history=history, env=env)

    def _regression(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        with torch.no_grad():
            target = self.model.encode_env(batch["env"])
        return latent_mse(self.model.encode_history(batch["history"]), target)

    def _loss(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        loss = self._regression(batch)
        if self.prior is not None and self.model.training:   # updates, not evaluate()
            prior = self.prior.sample(len(batch["env"]), self.generator)
            loss = 0.5 * (loss + self._regression(prior))
        return loss
