"""The shipped full-profile diff-drive checkpoints have learned the friction-dependent dynamics.

Held-out data (eval/switching.py): trajectories that switch texture N ↔ S once, at step 15,
under one random action held per trajectory. Windows start at step ≥ 20 and hold z for all 20
steps: Phase 1 uses g(e at the window start), Phase 2 its decoded latent of the M pairs before
the window, the fixed NODE g(e at trajectory step 0) (training.prediction.latent_for_windows).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
import torch
from adnode_ros.dynamics import load_model
from adnode_ros.eval.switching import constant_windows as make_constant_windows
from adnode_ros.eval.switching import switching_windows as make_switching_windows
from adnode_ros.training.prediction import latent_for_windows, prediction_errors

MODELS = Path(os.environ.get("ADNODE_TEST_MODELS", Path(__file__).resolve().parents[2] / "models")) / "diffdrive"


@pytest.fixture(scope="module")
def switching_windows():
    return make_switching_windows()


@pytest.fixture(scope="module")
def constant_windows():
    return make_constant_windows()


def model(kind: str):
    if not (MODELS / kind / "config.json").exists():
        pytest.fail(f"shipped checkpoint {MODELS / kind} is missing")
    return load_model(MODELS / kind, robot="diffdrive")


@pytest.fixture(scope="module")
def switching_rmse(switching_windows) -> dict[str, float]:
    """20-step position RMSE (m) of the three NODE kinds on the switching windows."""
    return {k: float(prediction_errors(model(k), switching_windows)["position"][-1])
            for k in ("adnode_p1", "adnode_p2", "fixed_node")}


def test_adnode_beats_the_fixed_node_after_a_texture_switch(switching_rmse):
    assert switching_rmse["adnode_p1"] < switching_rmse["fixed_node"], switching_rmse
    assert switching_rmse["adnode_p2"] < switching_rmse["fixed_node"], switching_rmse


def test_phase2_is_within_1_3x_of_phase1_after_a_texture_switch(switching_rmse):
    """With the shipped (nearest) decoding; the raw z̃ of the same weights measured 1.25x
    (results/decoding/diffdrive.md)."""
    assert switching_rmse["adnode_p2"] <= 1.3 * switching_rmse["adnode_p1"], switching_rmse


def test_phase2_latent_explains_the_phase1_latent(constant_windows):
    """h's own output z̃ (before the decoding) explains z = g(e) (R² ≥ 0.8), and the shipped
    nearest decoding names the true texture on ≥ 90 % of the constant-texture windows
    (measured 0.858 and 92.0 %)."""
    p2 = model("adnode_p2")
    history = torch.as_tensor(constant_windows.history)
    with torch.no_grad():
        z_true = p2.encode_env(torch.as_tensor(constant_windows.env[:, 0])).numpy()
        z_hat = p2.encode_history(history).numpy()
        z_decoded = latent_for_windows(p2, constant_windows).numpy()
    r2 = 1.0 - np.sum((z_hat - z_true) ** 2) / np.sum((z_true - z_true.mean(0)) ** 2)
    assert r2 >= 0.8, r2
    named = np.mean(np.all(np.isclose(z_decoded, z_true, atol=1e-5), axis=1))
    assert named >= 0.9, named


def test_shipped_history_models_decode_onto_the_training_latents():
    """adnode_p2, its seed rows and mlp_p2 ship the nearest decoding over the two training
    textures; adnode_p2_raw is the same weights with the paper's raw z̃."""
    for kind in ("adnode_p2", "adnode_p2_seed1", "adnode_p2_seed2", "mlp_p2"):
        m = model(kind)
        assert m.config.latent_decoding == "nearest", kind
        assert len(m.config.latent_anchors) == 2, kind
    raw, shipped = model("adnode_p2_raw"), model("adnode_p2")
    assert raw.config.latent_decoding == "raw"
    for name, value in shipped.state_dict().items():
        assert torch.equal(value, raw.state_dict()[name]), name
