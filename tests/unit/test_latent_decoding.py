"""The latent decoding of history models: ``nearest`` puts z̃ on the latent support g(anchors),
``raw`` leaves it; the setting lives in the checkpoint and in the evaluation's episode key."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from adnode_ros.dynamics import (
    CheckpointError,
    create_model,
    derive_model,
    load_model,
    save_model,
    save_with_decoding,
)
from adnode_ros.dynamics.config import ModelConfig
from adnode_ros.eval.table_records import checkpoint_digest
from adnode_ros.robots.diffdrive import NON_SLIPPERY, SLIPPERY
from adnode_ros.training.phase2 import GRID_ANCHORS, latent_anchors

TEXTURES = (NON_SLIPPERY * 2, SLIPPERY * 2)


def p2(decoding: str = "nearest", kind: str = "adnode_p2"):
    torch.manual_seed(0)
    base = create_model("diffdrive", kind)
    return derive_model(base, kind, latent_decoding=decoding, latent_anchors=TEXTURES).eval()


def test_distinct_training_factors_are_the_anchors():
    env = np.array([TEXTURES[i % 2] for i in range(100)])
    assert latent_anchors(env) == tuple(sorted(TEXTURES))


def test_a_continuous_range_gives_a_grid_over_it():
    rng = np.random.default_rng(0)
    env = np.zeros((500, 3))
    env[:, 0] = rng.uniform(-1, 1, 500)
    anchors = np.array(latent_anchors(env))
    assert len(anchors) == GRID_ANCHORS
    assert anchors[:, 0].min() == pytest.approx(env[:, 0].min())
    assert anchors[:, 0].max() == pytest.approx(env[:, 0].max())
    assert np.all(anchors[:, 1:] == 0.0)


@pytest.mark.parametrize("kind", ["adnode_p2", "mlp_p2"])
def test_nearest_returns_a_point_of_the_support(kind):
    model = p2("nearest", kind)
    history = torch.randn(16, model.history_len, model.spec.nx + model.spec.nu)
    with torch.no_grad():
        support = model.latent_support()
        z = model.latent(history=history)
        raw = model.encode_history(history)
    assert support.shape == (2, model.nz)
    distance = torch.cdist(z, support).min(dim=1).values
    assert torch.all(distance == 0.0)
    nearest = torch.cdist(raw, support).argmin(dim=1)
    assert torch.equal(z, support[nearest])


def test_raw_returns_h_unchanged_and_a_missing_input_is_named():
    model = p2("raw")
    history = torch.randn(4, model.history_len, model.spec.nx + model.spec.nu)
    with torch.no_grad():
        assert torch.equal(model.latent(history=history), model.encode_history(history))
    with pytest.raises(ValueError, match="'history', which was not given"):
        model.latent(env=torch.zeros(1, model.spec.ne))


def test_bad_decoding_settings_are_refused():
    with pytest.raises(ValueError, match="unknown latent_decoding"):
        ModelConfig("adnode_p2", "diffdrive", latent_decoding="closest")
    with pytest.raises(ValueError, match="needs latent_anchors"):
        ModelConfig("adnode_p2", "diffdrive", latent_decoding="nearest")
    with pytest.raises(ValueError, match="cadm has none"):
        ModelConfig("cadm", "diffdrive", latent_decoding="nearest", latent_anchors=TEXTURES)
    with pytest.raises(ValueError, match="6 environment factors"):
        ModelConfig("adnode_p2", "diffdrive", latent_anchors=((1.0, 2.0),))


def test_the_setting_round_trips_and_keys_the_episodes(tmp_path):
    save_model(p2("nearest"), tmp_path / "p2")
    loaded = load_model(tmp_path / "p2", robot="diffdrive")
    assert loaded.config.latent_decoding == "nearest"
    assert loaded.config.latent_anchors == tuple(tuple(a) for a in TEXTURES)
    save_with_decoding(tmp_path / "p2", "raw", tmp_path / "p2_raw")
    raw = load_model(tmp_path / "p2_raw", robot="diffdrive")
    assert raw.config.latent_decoding == "raw"
    for a, b in zip(loaded.state_dict().values(), raw.state_dict().values()):
        assert torch.equal(a, b)
    config = json.loads((tmp_path / "p2_raw" / "config.json").read_text())
    assert config["training"]["derived_from"] == str(tmp_path / "p2")
    assert checkpoint_digest(tmp_path / "p2") != checkpoint_digest(tmp_path / "p2_raw")


def test_a_raw_digest_is_the_weights_digest_as_before(tmp_path):
    import hashlib

    save_model(p2("raw"), tmp_path / "p2")
    weights = hashlib.sha256((tmp_path / "p2" / "model.pt").read_bytes()).hexdigest()[:16]
    assert checkpoint_digest(tmp_path / "p2") == weights


def test_nearest_needs_a_stored_support(tmp_path):
    save_model(create_model("diffdrive", "adnode_p2"), tmp_path / "old")
    with pytest.raises(CheckpointError, match="needs latent_anchors"):
        save_with_decoding(tmp_path / "old", "nearest", tmp_path / "new")
    save_model(create_model("diffdrive", "cadm"), tmp_path / "cadm")
    with pytest.raises(CheckpointError, match="cadm has none"):
        save_with_decoding(tmp_path / "cadm", "nearest", tmp_path / "x")


def test_the_kept_support_follows_a_change_of_g():
    model = p2("nearest")
    with torch.no_grad():
        before = model.latent_support().clone()
        assert model.latent_support() is model.latent_support()   # kept between calls
        model.env_encoder[0].weight.add_(0.5)                      # g changes in place
        after = model.latent_support()
        assert not torch.equal(before, after)
        assert torch.equal(after, model.encode_env(model.latent_anchors))
    # with autograd it is computed afresh (a training step may change g)
    assert model.latent_support().requires_grad


def test_adnode_eval_decoding_compares_both_decodings(tmp_path, capsys):
    from pathlib import Path

    from adnode_ros.cli import main

    repo = Path(__file__).resolve().parents[2]
    torch.manual_seed(0)
    save_model(create_model("diffdrive", "adnode_p1"), tmp_path / "adnode_p1")
    save_model(p2("nearest"), tmp_path / "adnode_p2")
    out = tmp_path / "decoding.md"
    assert main(["eval", "decoding", str(tmp_path / "adnode_p2"), "--data",
                 str(repo / "bags" / "diffdrive_sample"), "--out", str(out)]) == 0
    text = out.read_text()
    assert f"| {tmp_path / 'adnode_p2'} | raw |" in text
    assert f"| {tmp_path / 'adnode_p2'} | nearest |" in text
    assert "(true latent; split 0)" in text
