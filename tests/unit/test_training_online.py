"""Online learning form (a): Algorithm 1 regresses a perturbed adaptive module back to g(e), and
with replayed training-distribution windows it keeps answering the training factors while it
learns a new one (form (b), the factor estimator, is tests/unit/test_env_estimator.py)."""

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


def test_a_with_replayed_training_windows_keeps_answering_the_training_masses(adnode_p2):
    """Adapting on one mass outside the training range only: without replay h answers every
    history with that mass's latent; with the training windows replayed its error on training
    masses stays far lower, and it still learns the new mass."""
    rng = np.random.default_rng(60)
    new = msd_windows([12.0] * 12, 61)
    training, held_out = msd_windows(rng.uniform(2, 8, 20), 62), msd_windows(rng.uniform(2, 8, 6),
                                                                            63)
    errors = {}
    for name, prior in (("plain", None),
                        ("replay", {"history": training.history, "env": training.env[:, 0]})):
        model = fresh_copy(adnode_p2)
        torch.manual_seed(0)
        updater = LatentRegressionUpdater(model, replace(SETTINGS, steps_per_update=60), seed=0,
                                          prior=prior)
        updater.add(new.history, new.env[:, 0])
        for _ in range(6):
            updater.update()
        errors[name] = (updater.evaluate(history=held_out.history, env=held_out.env[:, 0]),
                        updater.evaluate(history=new.history, env=new.env[:, 0]))
    untouched = LatentRegressionUpdater(fresh_copy(adnode_p2), SETTINGS)
    new_before = untouched.evaluate(history=new.history, env=new.env[:, 0])
    assert errors["replay"][0] < 0.5 * errors["plain"][0], errors
    assert errors["replay"][1] < 0.5 * new_before, (errors, new_before)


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

    with pytest.raises(ValueError, match="'adnode_p1' has no adaptive module"):
        LatentRegressionUpdater(create_model("msd", "adnode_p1"))
    with pytest.raises(MissingEncoderError, match="cadm"):
        LatentRegressionUpdater(create_model("msd", "cadm"))


def test_a_batch_larger_than_the_buffer_keeps_the_newest_rows():
    buffer = ReplayBuffer(4, {"a": (1,)})
    buffer.add(a=np.zeros((2, 1)))
    assert buffer.add(a=np.arange(6.0)[:, None]) == 6
    assert len(buffer) == 4 and sorted(buffer._data["a"][:, 0].tolist()) == [2.0, 3.0, 4.0, 5.0]
