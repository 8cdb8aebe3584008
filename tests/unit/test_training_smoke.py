"""Seconds-long training of every model kind on synthetic mass-spring-damper data
(x'' = (F − k x − b ẋ)/m, k = 5 N/m, b = 1 N·s/m, the mass as the environment factor):
losses fall, the entry point is seeded, and bad inputs are clear errors."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import torch
from adnode_ros.data.windows import Trajectory, make_windows
from adnode_ros.dynamics import KINDS
from adnode_ros.training import TrainSettings, plot_losses, train_model
from adnode_ros.training.loop import WindowTensors, rollout_windows
from adnode_ros.training.losses import normalized_state_mse
from scipy.linalg import expm

DT, K, B, M, H = 0.05, 5.0, 1.0, 5, 10


def msd_trajectory(mass: float, rng: np.random.Generator, steps: int = 50) -> Trajectory:
    """Exact zero-order-hold trajectory; the force is redrawn every 10 steps in [-10, 10] N."""
    aug = np.zeros((3, 3))
    aug[:2, :2] = [[0.0, 1.0], [-K / mass, -B / mass]]
    aug[1, 2] = 1.0 / mass
    phi = expm(aug * DT)
    forces = np.repeat(rng.uniform(-10, 10, (steps // 10 + 1, 1)), 10, axis=0)[:steps]
    x = np.zeros((steps + 1, 2))
    x[0] = rng.uniform(-1, 1, 2)
    for t in range(steps):
        x[t + 1] = phi[:2, :2] @ x[t] + phi[:2, 2] * forces[t, 0]
    return Trajectory(x, forces, np.full((steps + 1, 1), mass),
                      np.arange(steps + 1) * int(DT * 1e9))


def msd_windows(masses, seed: int):
    rng = np.random.default_rng(seed)
    return make_windows([msd_trajectory(m, rng) for m in masses], M, H)


def tiny_settings(kind: str) -> TrainSettings:
    s = TrainSettings.for_profile("msd", kind, "quick")
    return replace(
        s, phase1=replace(s.phase1, curriculum=(1, 4, H), epochs_per_stage=3, batch_size=128),
        phase2=replace(s.phase2, epochs=6, batch_size=64),
        mlp_p1=replace(s.mlp_p1, horizon=H, epochs=3, lr=1e-3),
        mlp_p2=replace(s.mlp_p2, epochs=3, lr=1e-3),
        cadm=replace(s.cadm, horizon=H, epochs=3, lr=1e-3),
        meta=replace(s.meta, horizon=H, epochs=3, lr=1e-3))


@pytest.fixture(scope="module")
def data():
    rng = np.random.default_rng(0)
    return msd_windows(rng.uniform(2, 8, 40), 1), msd_windows(rng.uniform(2, 8, 10), 2)


@pytest.fixture(scope="module")
def trained(data):
    """Every kind, trained once; Phase 2 / fixed kinds start from the Phase 1 models."""
    train, val = data
    torch.set_num_threads(2)
    out = {}
    for kind in ("adnode_p1", "mlp_p1", "cadm", "meta"):
        out[kind] = train_model(kind, "msd", train, val, tiny_settings(kind), seed=0,
                                progress=False)
    for kind, base in (("adnode_p2", "adnode_p1"), ("fixed_node", "adnode_p1"),
                       ("mlp_p2", "mlp_p1")):
        out[kind] = train_model(kind, "msd", train, val, tiny_settings(kind), seed=0,
                                progress=False, phase1_model=out[base][0])
    return out


def first_last(history, key):
    return history[key][0], history[key][-1]


def test_every_kind_trains_and_its_loss_falls(trained):
    assert set(trained) == set(KINDS)
    for kind, (model, history) in trained.items():
        assert model.kind == kind and not model.training
        assert all(np.isfinite(v).all() for v in history.values())
    h = trained["adnode_p1"][1]
    first, last = first_last(h, "phase1/val_full")  # the rollout loss at H = 10
    assert last < 0.5 * first
    assert h["phase1/horizon"] == [1.0] * 3 + [4.0] * 3 + [10.0] * 3
    assert h["phase1/lr"][0] == pytest.approx(1e-3) and h["phase1/lr"][-1] == pytest.approx(1e-4)
    first, last = first_last(trained["adnode_p2"][1], "phase2/train")  # z̃ regression
    assert last < 0.7 * first
    assert trained["adnode_p2"][1]["phase2/val"][-1] < trained["adnode_p2"][1]["phase2/val"][0]
    for kind, key in (("mlp_p1", "mlp_p1/val"), ("mlp_p2", "mlp_p2/train"),
                      ("cadm", "cadm/train"), ("meta", "meta/train")):
        first, last = first_last(trained[kind][1], key)
        assert last < first, kind
    assert trained["fixed_node"][1] == {}


def test_adnode_beats_predicting_no_change(trained, data):
    """The 10-step rollout of the Phase 1 NODE is far better than holding the state."""
    model = trained["adnode_p1"][0]
    val = WindowTensors.from_windows(data[1], "cpu")
    with torch.no_grad():
        err = normalized_state_mse(model, rollout_windows(model, val), val.future)
        hold = normalized_state_mse(model, val.state[:, None].expand_as(val.future), val.future)
    assert err < 0.1 * hold


def test_phase2_and_fixed_node_share_the_phase1_state_net(trained):
    p1 = trained["adnode_p1"][0].state_dict()
    for kind in ("adnode_p2", "fixed_node"):
        sd = trained[kind][0].state_dict()
        for key, value in p1.items():
            torch.testing.assert_close(sd[key], value, rtol=0, atol=0)
    assert trained["fixed_node"][0].latent_source == "env0"
    mlp1, mlp2 = trained["mlp_p1"][0].state_dict(), trained["mlp_p2"][0].state_dict()
    for key in (k for k in mlp1 if k.startswith("main_net")):
        torch.testing.assert_close(mlp2[key], mlp1[key], rtol=0, atol=0)


def test_seeded_training_is_reproducible(data):
    train, val = data
    s = replace(tiny_settings("adnode_p1"),
                phase1=replace(tiny_settings("adnode_p1").phase1, curriculum=(1, 2),
                               epochs_per_stage=1))
    _, a = train_model("adnode_p1", "msd", train, val, s, seed=3, progress=False)
    _, b = train_model("adnode_p1", "msd", train, val, s, seed=3, progress=False)
    _, c = train_model("adnode_p1", "msd", train, val, s, seed=4, progress=False)
    assert a == b and a != c


def test_p2_trains_its_phase1_when_none_is_given(data):
    train, val = data
    s = tiny_settings("adnode_p2")
    s = replace(s, phase1=replace(s.phase1, curriculum=(1,), epochs_per_stage=1),
                phase2=replace(s.phase2, epochs=1))
    model, history = train_model("adnode_p2", "msd", train, val, s, seed=0, progress=False)
    assert model.kind == "adnode_p2"
    assert len(history["phase1/train"]) == 1 and len(history["phase2/train"]) == 1


def test_bad_inputs_are_clear_errors(data, trained):
    train, val = data
    with pytest.raises(ValueError, match="settings are for adnode_p1/msd, not cadm/msd"):
        train_model("cadm", "msd", train, val, tiny_settings("adnode_p1"), seed=0)
    with pytest.raises(ValueError, match="needs windows with 20 future steps"):
        train_model("adnode_p1", "msd", train, val,
                    TrainSettings.for_profile("msd", "adnode_p1", "quick"), seed=0)
    with pytest.raises(ValueError, match="must start from a adnode_p1/fixed_node model"):
        train_model("adnode_p2", "msd", train, val, tiny_settings("adnode_p2"), seed=0,
                    phase1_model=trained["mlp_p1"][0])


def test_plot_losses_writes_a_png(trained, tmp_path):
    for kind in ("adnode_p2", "cadm"):
        out = plot_losses(trained[kind][1], tmp_path / f"{kind}.png", title=kind)
        assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(ValueError, match="empty loss history"):
        plot_losses({}, tmp_path / "none.png")
