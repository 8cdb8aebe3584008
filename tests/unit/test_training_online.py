"""Online learning, both forms: (a) Algorithm 1 regresses a perturbed adaptive module back
to g(e); (b) prediction-error updates (no privileged information) cut the one-step error on
held-out data from a mass outside the training range."""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch
from adnode_ros.dynamics import MissingEncoderError
from adnode_ros.training import (
    LatentRegressionUpdater,
    OnlineSettings,
    PredictionErrorUpdater,
    ReplayBuffer,
    train_model,
)

sys.path.insert(0, str(Path(__file__).parent))  # the helpers below, however pytest imports
from test_training_smoke import msd_windows, tiny_settings

SETTINGS = OnlineSettings(buffer_size=2000, batch_size=64, lr=1e-3, period_steps=10,
                          steps_per_update=25)


@pytest.fixture(scope="module")
def adnode_p2():
    rng = np.random.default_rng(10)
    train, val = msd_windows(rng.uniform(2, 8, 40), 11), msd_windows(rng.uniform(2, 8, 8), 12)
    torch.set_num_threads(2)
    model, _ = train_model("adnode_p2", "msd", train, val, tiny_settings("adnode_p2"), seed=0,
                           progress=False)
    return model


def fresh_copy(model):
    copy = type(model)(model.config)
    copy.load_state_dict(model.state_dict())
    return copy.eval()


def test_a_latent_regression_repairs_a_perturbed_adaptive_module(adnode_p2):
    model = fresh_copy(adnode_p2)
    torch.manual_seed(0)
    with torch.no_grad():
        for p in model.adaptive_module.parameters():
            p.add_(0.3 * torch.randn_like(p))
    state_net = {k: v.clone() for k, v in model.state_dict().items()
                 if not k.startswith("adaptive_module")}
    rng = np.random.default_rng(20)
    seen, held_out = msd_windows(rng.uniform(2, 8, 12), 21), msd_windows(rng.uniform(2, 8, 6), 22)
    updater = LatentRegressionUpdater(model, SETTINGS, seed=0)
    before = updater.evaluate(history=held_out.history, env=held_out.env[:, 0])
    for k in range(len(seen)):  # one control step at a time, as in Algorithm 1
        updater.add(seen.history[k], seen.env[k, 0])
        if updater.due():
            updater.update()
    after = updater.evaluate(history=held_out.history, env=held_out.env[:, 0])
    assert updater.updates >= 3
    assert after < 0.5 * before
    for k, v in model.state_dict().items():  # g and the state net stay frozen
        if k in state_net:
            torch.testing.assert_close(v, state_net[k], rtol=0, atol=0)


@pytest.mark.parametrize("update_state_net", [False, True])
def test_b_prediction_error_updates_adapt_to_an_unseen_mass(adnode_p2, update_state_net):
    model = fresh_copy(adnode_p2)
    seen, held_out = msd_windows([12.0] * 12, 31), msd_windows([12.0] * 6, 32)
    settings = replace(SETTINGS, update_state_net=update_state_net)
    updater = PredictionErrorUpdater(model, settings, seed=0)
    rows = {"history": held_out.history, "state": held_out.state,
            "actions": held_out.actions[:, :1], "future": held_out.future[:, :1]}
    before = updater.evaluate(**rows)
    updater.add(seen.history, seen.state, seen.actions[:, 0], seen.future[:, 0])  # a batch
    assert updater.ready() and len(updater.buffer) == len(seen)
    losses = [updater.update() for _ in range(4)]
    after = updater.evaluate(**rows)
    assert after < 0.7 * before, (before, after, losses)


def test_b_multi_step_horizon(adnode_p2):
    model = fresh_copy(adnode_p2)
    seen, held_out = msd_windows([12.0] * 12, 41), msd_windows([12.0] * 6, 42)
    updater = PredictionErrorUpdater(model, replace(SETTINGS, horizon=3), seed=0)
    rows = {"history": held_out.history, "state": held_out.state,
            "actions": held_out.actions[:, :3], "future": held_out.future[:, :3]}
    before = updater.evaluate(**rows)
    for k in range(len(seen)):
        updater.add(seen.history[k], seen.state[k], seen.actions[k, :3], seen.future[k, :3])
    for _ in range(3):
        updater.update()
    assert updater.evaluate(**rows) < before


def test_due_follows_the_period_and_the_buffer_is_a_ring():
    buffer = ReplayBuffer(3, {"a": (2,)})
    for i in range(5):
        buffer.add(a=np.full(2, float(i)))
    assert len(buffer) == 3
    assert sorted(buffer._data["a"][:, 0].tolist()) == [2.0, 3.0, 4.0]
    with pytest.raises(ValueError, match="NaN"):
        buffer.add(a=np.array([np.nan, 0.0]))
    with pytest.raises(ValueError, match="expected shape"):
        buffer.add(a=np.zeros(3))


def test_ready_due_and_update_errors(adnode_p2):
    model = fresh_copy(adnode_p2)
    settings = replace(SETTINGS, batch_size=4, period_steps=3, steps_per_update=1)
    updater = LatentRegressionUpdater(model, settings)
    with pytest.raises(RuntimeError, match="holds 0 samples"):
        updater.update()
    w = msd_windows([3.0], 50)
    flags = []
    for k in range(8):
        updater.add(w.history[k], w.env[k, 0])
        flags.append(updater.due())
        if flags[-1]:
            updater.update()
    assert flags == [False, False, False, True, False, False, True, False]


def test_models_without_the_needed_encoder_say_so(adnode_p2):
    from adnode_ros.dynamics import create_model

    with pytest.raises(MissingEncoderError, match="adnode_p1"):
        PredictionErrorUpdater(create_model("msd", "adnode_p1"))
    with pytest.raises(MissingEncoderError, match="cadm"):
        LatentRegressionUpdater(create_model("msd", "cadm"))
    PredictionErrorUpdater(create_model("msd", "cadm"))  # form (b) works for any history model


def test_a_batch_larger_than_the_buffer_keeps_the_newest_rows():
    buffer = ReplayBuffer(4, {"a": (1,)})
    buffer.add(a=np.zeros((2, 1)))
    assert buffer.add(a=np.arange(6.0)[:, None]) == 6
    assert len(buffer) == 4 and sorted(buffer._data["a"][:, 0].tolist()) == [2.0, 3.0, 4.0, 5.0]
