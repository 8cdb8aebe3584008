"""The latent node's online worker falls behind by at most ``queue_size`` transitions: beyond,
the oldest queued one is dropped and counted (``online_dropped`` in /diagnostics), the newest
are the ones observed, and stop() still observes everything left in the queue."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import numpy as np
import pytest
from adnode_ros.dynamics import load_model
from adnode_ros.training.online.worker import OnlineLearningSettings, OnlineWorker

MODEL = Path(__file__).resolve().parents[2] / "models" / "quadrotor" / "adnode_p2"
QUEUE = 8


@pytest.fixture
def worker():
    model = load_model(MODEL, robot="quadrotor")
    settings = OnlineLearningSettings(enabled=True, low=(-5.0, 0.0, 0.0), high=(5.0, 0.0, 0.0),
                                      queue_size=QUEUE)
    w = OnlineWorker(model, settings)
    yield w
    w.stop()


def transition(k: int, nx: int, nu: int):
    """A transition whose first state component carries its index k."""
    x = np.zeros(nx)
    x[0] = k
    return x, np.zeros(nu), x.copy()


def test_a_full_queue_drops_the_oldest_and_counts_them(worker):
    spec = worker.model.spec
    entered, release = threading.Event(), threading.Event()
    seen: list[int] = []

    def slow_observe(state, action, next_state):   # the worker stuck in an update
        seen.append(int(state[0]))
        entered.set()
        release.wait(10)
        return False

    worker.estimator.observe = slow_observe
    worker.submit(*transition(0, spec.nx, spec.nu))
    assert entered.wait(10), "the worker never took the first transition"
    extra = 5
    for k in range(1, QUEUE + extra + 1):
        worker.submit(*transition(k, spec.nx, spec.nu))
    diag = worker.diagnostics()
    assert (diag["online_queued"], diag["online_dropped"]) == (QUEUE, extra)
    assert worker.submitted == QUEUE + extra + 1
    release.set()
    worker.stop()
    # the one being observed, then the QUEUE newest: 1 … extra were dropped
    assert seen == [0, *range(extra + 1, QUEUE + extra + 1)]
    assert worker.samples == QUEUE + 1 and worker.queued == 0


def test_nothing_is_dropped_while_the_worker_keeps_up(worker):
    spec = worker.model.spec
    for k in range(3 * QUEUE):
        worker.submit(*transition(k, spec.nx, spec.nu))
        deadline = time.monotonic() + 10
        while worker.queued and time.monotonic() < deadline:
            time.sleep(0.01)
        assert worker.queued == 0
    assert worker.dropped == 0 and worker.submitted == 3 * QUEUE


def test_queue_size_must_be_positive():
    with pytest.raises(ValueError, match="queue_size must be >= 1"):
        OnlineLearningSettings(queue_size=0)
