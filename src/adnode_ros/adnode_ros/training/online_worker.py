"""Online learning form (b) in a background thread, for a node that must keep answering.

The worker trains a private copy of the model with :class:`PredictionErrorUpdater` (the
adaptive module only, one torch thread) on the samples the node submits; after each update it
offers the adapted adaptive-module weights, which the node copies into its inference model
between two latents (:meth:`OnlineWorker.take_weights`). Node thread and worker share only a
queue and one lock-protected dict, so a latent is never computed from half-updated weights and
never waits for an update.
"""

from __future__ import annotations

import copy
import queue
import threading
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from adnode_ros.dynamics.base import DynamicsModel
from adnode_ros.dynamics.checkpoint import save_model
from adnode_ros.settings import setting
from adnode_ros.training.online import OnlineSettings, PredictionErrorUpdater

#: How long the worker blocks on an empty queue before checking for stop, s.
POLL_S = 0.1


@dataclass(frozen=True)
class OnlineLearningSettings:
    """``online_learning.*`` parameters of the latent node (form (b), no privileged data)."""

    enabled: bool = setting(False, "adapt the adaptive module online from prediction errors")
    period_steps: int = setting(25, "control steps (samples) between two updates")
    buffer_size: int = setting(10_000, "replay buffer capacity, samples")
    lr: float = setting(1e-3, "Adam learning rate")
    explore_prob: float = setting(0.1, "exploration probability; the planner applies it "
                                  "(its explore_prob parameter), recorded in the checkpoint")
    batch_size: int = setting(128, "samples per gradient step (updates start once the buffer "
                              "holds this many)")
    steps_per_update: int = setting(20, "gradient steps per update")
    seed: int = setting(0, "seed of the replay sampling")
    output_path: str = setting("", "checkpoint directory the adapted model is saved to on "
                               "shutdown; empty = <model_path>_online")

    def __post_init__(self) -> None:
        if min(self.period_steps, self.buffer_size, self.batch_size,
               self.steps_per_update) < 1:
            raise ValueError("period_steps, buffer_size, batch_size and steps_per_update must "
                             "be >= 1")
        if not self.lr > 0.0 or not 0.0 <= self.explore_prob <= 1.0:
            raise ValueError("lr must be > 0 and explore_prob in [0, 1]")

    def updater_settings(self) -> OnlineSettings:
        """The :class:`OnlineSettings` of the updater (form (b), horizon 1)."""
        return OnlineSettings(buffer_size=self.buffer_size, batch_size=self.batch_size,
                              lr=self.lr, period_steps=self.period_steps,
                              steps_per_update=self.steps_per_update,
                              explore_prob=self.explore_prob)


class OnlineWorker:
    """Background form-(b) updates of a copy of ``model`` (module docstring).

    Args:
        model: the node's inference model (not modified by the worker).
        settings: the online-learning settings.
    """

    def __init__(self, model: DynamicsModel, settings: OnlineLearningSettings) -> None:
        self.settings = settings
        self.model = copy.deepcopy(model)
        self.updater = PredictionErrorUpdater(self.model, settings.updater_settings(),
                                              seed=settings.seed)
        ids = {id(p) for p in self.model.adaptive_parameters()}
        self._names = [n for n, p in self.model.named_parameters() if id(p) in ids]
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self._lock = threading.Lock()
        self._offer: dict[str, torch.Tensor] | None = None
        self._stop = threading.Event()
        #: Samples submitted by the node, and added to the replay buffer so far.
        self.submitted = 0
        self.samples = 0
        self.losses: list[float] = []
        self.error: str = ""
        self._thread = threading.Thread(target=self._run, name="online_learning", daemon=True)
        self._thread.start()

    def submit(self, history: np.ndarray, state: np.ndarray, action: np.ndarray,
               next_state: np.ndarray) -> None:
        """Queue one observation: history [M, nx+nu], x_k [nx], u_k [nu], x_{k+1} [nx]."""
        self.submitted += 1
        self._queue.put((history, state, action, next_state))

    def take_weights(self) -> dict[str, torch.Tensor] | None:
        """The adaptive-module weights of the newest update not yet taken (name -> tensor)."""
        with self._lock:
            offer, self._offer = self._offer, None
        return offer

    @property
    def updates(self) -> int:
        """Updates done so far."""
        return self.updater.updates

    def _run(self) -> None:
        torch.set_num_threads(1)
        while not self._stop.is_set():
            try:
                item = self._queue.get(timeout=POLL_S)
            except queue.Empty:
                continue
            try:
                self._add(item)
                # drain what queued up during the last update, but only that much: a producer
                # faster than this loop must not keep it from ever reaching an update
                for _ in range(self._queue.qsize()):
                    self._add(self._queue.get_nowait())
            except queue.Empty:
                pass
            except ValueError as exc:   # a malformed sample: report, keep learning
                self.error = str(exc)
                continue
            if self.updater.due():
                try:
                    self.losses.append(self.updater.update())
                except RuntimeError as exc:   # reported in the node's diagnostics
                    self.error = f"update failed: {exc}"
                    continue
                weights = {n: self.model.get_parameter(n).detach().clone()
                           for n in self._names}
                with self._lock:
                    self._offer = weights

    def _add(self, item: tuple[np.ndarray, ...]) -> None:
        history, state, action, next_state = item
        self.updater.add(history, state, action, next_state)
        self.samples += 1

    def stop(self, save_to: str | Path | None = None, training: dict | None = None) -> Path | None:
        """Stop the thread; with ``save_to``, save the adapted model there (a checkpoint
        directory) and return its path."""
        self._stop.set()
        self._thread.join()
        if save_to is None:
            return None
        info = {"online_learning": {"form": "b", "samples": self.samples,
                                    "updates": self.updates, "losses": self.losses,
                                    "settings": {k: getattr(self.settings, k) for k in
                                                 self.settings.__dataclass_fields__}},
                **(training or {})}
        return save_model(self.model, save_to, training=info)
