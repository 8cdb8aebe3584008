"""Online learning form (b) in a background thread, for a node that must keep answering.

The worker runs :class:`~adnode_ros.training.online.env_estimator.EnvEstimator` (the estimate ê of
the environment factors through the frozen g and state net, one torch thread) on a private copy
of the model, fed the transitions the node submits (no privileged topic); after each kept update
it offers z̃ = g(ê), which the node publishes from then on (:meth:`OnlineWorker.take_latent`).
Node thread and worker share only a bounded queue and one lock-protected slot, so a latent
never waits for an update; a worker slower than the odometry falls behind by at most
``queue_size`` transitions: beyond, the oldest queued one is dropped and counted
(``online_dropped`` in /diagnostics), since the estimate should follow the newest data. The estimate carries across the node's episodes (the robot stays where it is);
on shutdown the adapted checkpoint keeps it as the prior of the next run.
"""

from __future__ import annotations

import copy
import threading
from collections import deque
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from adnode_ros.dynamics.base import DynamicsModel
from adnode_ros.dynamics.checkpoint import save_model
from adnode_ros.settings import setting
from adnode_ros.training.online.env_estimator import EnvEstimator, EnvEstimatorSettings

#: How long the worker blocks on an empty queue before checking for stop, s.
POLL_S = 0.1


@dataclass(frozen=True)
class OnlineLearningSettings(EnvEstimatorSettings):
    """``online_learning.*`` parameters of the latent node (form (b), no privileged data): the
    estimator's settings and these."""

    enabled: bool = setting(False, "adapt the factor estimate ê online from prediction errors "
                            "(z̃ = g(ê))")
    explore_prob: float = setting(0.1, "exploration probability; the planner applies it "
                                  "(its explore_prob parameter), recorded in the checkpoint")
    output_path: str = setting("", "checkpoint directory the adapted model is saved to on "
                               "shutdown; empty = <model_path>_online")
    queue_size: int = setting(256, "transitions the worker may fall behind by; beyond, the "
                              "oldest queued one is dropped (counted as online_dropped)")

    def __post_init__(self) -> None:
        super().__post_init__()
        if not 0.0 <= self.explore_prob <= 1.0:
            raise ValueError("explore_prob must be in [0, 1]")
        if self.queue_size < 1:
            raise ValueError(f"queue_size must be >= 1, got {self.queue_size}")

    def output_for(self, model_path: str) -> Path:
        """Where the adapted checkpoint goes: ``output_path``, else ``model_path`` as given +
        ``_online`` (relative to the working directory)."""
        return Path(self.output_path) if self.output_path \
            else Path(model_path.rstrip("/") + "_online")


class OnlineWorker:
    """Background form-(b) estimation on a copy of ``model`` (module docstring).

    Args:
        model: the node's inference model (not modified by the worker).
        settings: the online-learning settings.
        adapted: an adapted checkpoint's estimator state (its prior is where ê starts unless
            ``settings.prior`` says otherwise).
    """

    def __init__(self, model: DynamicsModel, settings: OnlineLearningSettings,
                 adapted: dict | None = None) -> None:
        self.settings = settings
        self.model = copy.deepcopy(model)
        prior = None
        if adapted is not None and not settings.prior:
            prior = (np.asarray(adapted["prior_mean"], float),
                     np.asarray(adapted["prior_cov"], float))
        self.estimator = EnvEstimator(self.model, settings, prior)
        self._queue: deque = deque()
        self._queued = threading.Condition()   # guards _queue and dropped
        self._lock = threading.Lock()
        self._offer: np.ndarray | None = self._latent()
        self._stop = threading.Event()
        #: Samples submitted by the node, observed so far, and dropped (the queue was full).
        self.submitted = 0
        self.samples = 0
        self.dropped = 0
        self.error: str = ""
        self._thread = threading.Thread(target=self._run, name="online_learning", daemon=True)
        self._thread.start()

    def submit(self, state: np.ndarray, action: np.ndarray, next_state: np.ndarray) -> None:
        """Queue one transition: x_k [nx], u_k [nu], x_{k+1} [nx]; with ``queue_size`` already
        waiting, the oldest of them is dropped (counted in :attr:`dropped`)."""
        with self._queued:
            self.submitted += 1
            if len(self._queue) >= self.settings.queue_size:
                self._queue.popleft()
                self.dropped += 1
            self._queue.append((state, action, next_state))
            self._queued.notify()

    def _next(self, timeout: float | None) -> tuple | None:
        """The oldest queued transition, waiting up to ``timeout`` s (None: do not wait)."""
        with self._queued:
            if not self._queue and timeout is not None:
                self._queued.wait(timeout)
            return self._queue.popleft() if self._queue else None

    @property
    def queued(self) -> int:
        """Transitions waiting for the worker."""
        with self._queued:
            return len(self._queue)

    def take_latent(self) -> np.ndarray | None:
        """z̃ = g(ê) [nz] of the newest estimate not yet taken."""
        with self._lock:
            offer, self._offer = self._offer, None
        return offer

    @property
    def updates(self) -> int:
        """Kept updates so far."""
        return self.estimator.updates

    @property
    def estimate(self) -> np.ndarray:
        return self.estimator.estimate

    def diagnostics(self) -> dict[str, object]:
        """What /diagnostics reports of online learning."""
        return {"online_samples": self.samples, "online_updates": self.updates,
                "online_queued": self.queued, "online_dropped": self.dropped,
                "online_estimate": " ".join(f"{v:.4g}" for v in self.estimate),
                "online_error": self.error}

    def _latent(self) -> np.ndarray:
        return self.estimator.latent()[0].detach().cpu().double().numpy()

    def _run(self) -> None:
        torch.set_num_threads(1)
        while not self._stop.is_set():
            item = self._next(POLL_S)
            if item is None:
                continue
            try:
                kept = self.estimator.observe(*item)
            except ValueError as exc:   # a malformed sample: report, keep estimating
                self.error = str(exc)
                continue
            self.samples += 1
            if kept:
                latent = self._latent()
                with self._lock:
                    self._offer = latent

    def stop(self, save_to: str | Path | None = None, training: dict | None = None) -> Path | None:
        """Stop the thread (the queued transitions are observed first); with ``save_to``, save
        the model with the adapted estimate as its prior there and return its path."""
        self._stop.set()
        self._thread.join()
        while (item := self._next(None)) is not None:
            try:
                self.estimator.observe(*item)
                self.samples += 1
            except ValueError as exc:
                self.error = str(exc)
        if save_to is None:
            return None
        self.estimator.adopt()
        info = {"online_learning": {"form": "b", "samples": self.samples,
                                    "updates": self.updates,
                                    "rejected": self.estimator.rejected,
                                    "explore_prob": self.settings.explore_prob,
                                    "estimator": self.estimator.state()},
                **(training or {})}
        return save_model(self.model, save_to, training=info)
