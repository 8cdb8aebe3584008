"""Sphero models from the sim stand-in: bags recorded through the camera pipeline (state from
/robot/odom) train models that predict 10 steps ahead at most 1/1.5 of a constant-velocity
predictor's position error on held-out stand-in episodes; ``adnode collect sphero`` and
``adnode train sphero`` run end to end.

The shipped models (models/sphero, ``scripts/train_models.sh sphero full models/sphero``) are
checked on the shipped held-out bag (bags/sphero_test, other seed and seed stream); the full
retraining from a fresh collection runs with ``ADNODE_SLOW_TESTS=1`` (~5 min).
"""

from __future__ import annotations

import json
import os
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch
from adnode_ros.cli import main as adnode
from adnode_ros.collect.sphero import SpheroCollectSettings, collect_sphero
from adnode_ros.data.dataset import read_trajectories
from adnode_ros.data.windows import WindowSet, make_windows
from adnode_ros.dynamics import load_model
from adnode_ros.robots.sphero import DT
from adnode_ros.training.prediction import predict_windows

REPO = Path(__file__).resolve().parents[2]
MODELS = REPO / "models" / "sphero"
TEST_BAG = REPO / "bags" / "sphero_test"
SLOW = os.environ.get("ADNODE_SLOW_TESTS") == "1"
HORIZON, M = 10, 5
#: The issue's bar: the learnt 10-step position error at most 1/1.5 of constant velocity's.
MIN_RATIO = 1.5
#: The wrong texture's label must cost at least this factor in the 10-step error.
WRONG_TEXTURE_RATIO = 1.3


def odom_windows(bag: Path) -> WindowSet:
    return make_windows(read_trajectories([bag], "sphero", state_topic="/robot/odom",
                                          progress=False), M, HORIZON)


def position_rmse(pred: np.ndarray, w: WindowSet) -> np.ndarray:
    """RMS position error [H] (m) over windows of predictions [B, H, ≥2]."""
    return np.sqrt(np.mean(np.sum((pred[..., :2] - w.future[..., :2]) ** 2, axis=-1), axis=0))


def constant_velocity(w: WindowSet) -> np.ndarray:
    """x_{k+j} = x_k + j·dt·v_k: predicted positions [B, H, 2]."""
    steps = DT * np.arange(1, HORIZON + 1)[None, :, None]
    return w.state[:, None, :2] + steps * w.state[:, None, 4:6]


def test_shipped_models_beat_constant_velocity_on_held_out_stand_in_episodes():
    torch.set_num_threads(1)
    w = odom_windows(TEST_BAG)
    assert len(w) > 400
    np.testing.assert_allclose(np.unique(w.env), [0.2, 0.5])   # both textures
    cv = position_rmse(constant_velocity(w), w)
    for kind in ("adnode_p1", "adnode_p2", "fixed_node"):
        model = load_model(MODELS / kind, robot="sphero")
        err = position_rmse(predict_windows(model, w, HORIZON), w)
        assert err[-1] * MIN_RATIO <= cv[-1], (kind, err[-1], cv[-1])
        cfg = json.loads((MODELS / kind / "config.json").read_text())
        assert "sphero_train" in " ".join(cfg["training"]["bags"])


def test_a_model_told_the_wrong_texture_predicts_measurably_worse():
    """The stand-in's textures matter to a model (sim/sphero.py): adnode_p1 given the other
    texture's label on the held-out episodes predicts 10 steps ahead at least
    WRONG_TEXTURE_RATIO × worse than given the right one."""
    torch.set_num_threads(1)
    w = odom_windows(TEST_BAG)
    model = load_model(MODELS / "adnode_p1", robot="sphero")
    right = position_rmse(predict_windows(model, w, HORIZON), w)
    labels = np.unique(w.env)
    swapped = np.where(w.env == labels[0], labels[1], labels[0])
    wrong = position_rmse(predict_windows(model, replace(w, env=swapped, env0=swapped[:, 0]),
                                          HORIZON), w)
    assert wrong[-1] >= WRONG_TEXTURE_RATIO * right[-1], (wrong[-1], right[-1])


def test_collect_and_train_sphero_from_the_command_line(tmp_path):
    bag = tmp_path / "sphero_small"
    assert adnode(["collect", "sphero", "--out", str(bag), "--trajectories", "2", "--steps", "40",
                   "--camera-size", "320", "240", "--seed", "3"]) == 0
    trajectories = read_trajectories([bag], "sphero", state_topic="/robot/odom", progress=False)
    assert len(trajectories) == 4 and all(t.length == 40 for t in trajectories)
    # every state carries the texture_labeler's label: bare table 0.5, then all paper 0.2
    assert [float(t.env[0, 0]) for t in trajectories] == [0.5, 0.5, 0.2, 0.2]
    truth = read_trajectories([bag], "sphero", progress=False)
    err = np.concatenate([t.states[:, :2] - g.states[:, :2] for t, g in zip(trajectories, truth)])
    assert np.sqrt(np.mean(np.sum(err ** 2, axis=1))) < 3e-3   # camera pipeline vs truth, m
    out = tmp_path / "models"
    assert adnode(["train", "sphero", "--model", "adnode_p1", "adnode_p2", "--data", str(bag),
                   "--out", str(out), "--profile", "quick", "--threads", "1",
                   "--state-topic", "/robot/odom"]) == 0
    for kind in ("adnode_p1", "adnode_p2"):
        model = load_model(out / kind, robot="sphero")
        assert model.robot == "sphero" and model.history_len == 5


@pytest.mark.skipif(not SLOW, reason="collects ~4000 pairs and trains (~5 min); set "
                    "ADNODE_SLOW_TESTS=1")
def test_a_fresh_stand_in_bag_trains_a_model_that_beats_constant_velocity(tmp_path):
    torch.set_num_threads(1)
    small = {"camera_width": 320, "camera_height": 240}
    collect_sphero(tmp_path / "train", SpheroCollectSettings(episodes=20, seed=5, **small),
                   progress=False)
    collect_sphero(tmp_path / "test", SpheroCollectSettings(episodes=3, seed=6, test_set=True,
                                                            **small), progress=False)
    assert adnode(["train", "sphero", "--model", "adnode_p1", "--data", str(tmp_path / "train"),
                   "--out", str(tmp_path / "models"), "--threads", "1",
                   "--state-topic", "/robot/odom"]) == 0
    w = odom_windows(tmp_path / "test")
    model = load_model(tmp_path / "models" / "adnode_p1", robot="sphero")
    err = position_rmse(predict_windows(model, w, HORIZON), w)
    cv = position_rmse(constant_velocity(w), w)
    assert err[-1] * MIN_RATIO <= cv[-1], (err[-1], cv[-1])
