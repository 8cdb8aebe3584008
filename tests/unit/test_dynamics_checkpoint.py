"""One checkpoint format for every kind: round trip, and a clear CheckpointError for every
way a checkpoint can be wrong."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest
import torch
from adnode_ros.dynamics import (
    KINDS,
    CheckpointError,
    create_model,
    load_model,
    read_config,
    save_model,
    windows_digest,
)
from adnode_ros.dynamics.checkpoint import FORMAT_VERSION

sys.path.insert(0, str(Path(__file__).parent))  # the helpers below, however pytest imports
from test_dynamics_interface import fitted_model, latent, random_windows


@pytest.mark.parametrize("robot", ("diffdrive", "quadrotor"))
@pytest.mark.parametrize("kind", KINDS)
def test_round_trip_gives_equal_outputs(tmp_path, robot, kind):
    model = fitted_model(robot, kind)
    with torch.no_grad():  # make the buffers non-trivial so a lost buffer shows
        model.norm.delta_std.mul_(1.7)
    w = random_windows(robot, n=5, horizon=3, seed=4)
    digest = windows_digest(w)
    path = save_model(model, tmp_path / kind, training={"profile": "quick"}, data_digest=digest)
    loaded = load_model(path, robot=robot)
    assert (loaded.kind, loaded.robot, loaded.training) == (kind, robot, False)
    x, u = torch.as_tensor(w.state), torch.as_tensor(w.actions)
    with torch.no_grad():
        torch.testing.assert_close(loaded.rollout(x, u, latent(loaded, w)),
                                   model.rollout(x, u, latent(model, w)), rtol=0, atol=0)
    config = read_config(path)
    assert config["format_version"] == FORMAT_VERSION
    assert config["data_digest"] == digest and config["training"] == {"profile": "quick"}
    assert config["model"]["nz"] == 8 and config["model"]["solver"] == "euler"
    assert sorted(p.name for p in path.iterdir()) == ["config.json", "model.pt"]


def test_digest_changes_with_data():
    assert windows_digest(random_windows("msd", seed=0)) != \
        windows_digest(random_windows("msd", seed=1))
    assert windows_digest(random_windows("msd", seed=0)) == \
        windows_digest(random_windows("msd", seed=0))


@pytest.fixture
def checkpoint(tmp_path):
    return save_model(fitted_model("diffdrive", "adnode_p2"), tmp_path / "ckpt")


def _edit_config(path, **changes):
    cfg = json.loads((path / "config.json").read_text())
    for key, value in changes.items():
        if key in cfg["model"]:
            cfg["model"][key] = value
        else:
            cfg[key] = value
    (path / "config.json").write_text(json.dumps(cfg))


def test_missing_directory(tmp_path):
    with pytest.raises(CheckpointError, match="not a checkpoint directory"):
        load_model(tmp_path / "nope")


@pytest.mark.parametrize("name", ["model.pt", "config.json"])
def test_missing_file(checkpoint, name):
    (checkpoint / name).unlink()
    with pytest.raises(CheckpointError, match=f"{name}: missing"):
        load_model(checkpoint)


def test_truncated_weights(checkpoint):
    data = (checkpoint / "model.pt").read_bytes()
    (checkpoint / "model.pt").write_bytes(data[: len(data) // 2])
    with pytest.raises(CheckpointError, match="model.pt: corrupt or truncated"):
        load_model(checkpoint)


def test_garbage_weights(checkpoint):
    (checkpoint / "model.pt").write_bytes(b"not a torch file at all")
    with pytest.raises(CheckpointError, match="model.pt: corrupt or truncated"):
        load_model(checkpoint)


def test_pickled_object_is_refused_by_weights_only(checkpoint):
    torch.save({"w": torch.zeros(1), "evil": _Unsafe()}, checkpoint / "model.pt")
    with pytest.raises(CheckpointError, match="model.pt: .*not a plain tensor state_dict"):
        load_model(checkpoint)


class _Unsafe:
    pass


def test_malformed_json(checkpoint):
    (checkpoint / "config.json").write_text('{"robot": "diffdrive", ')
    with pytest.raises(CheckpointError, match="config.json: malformed JSON"):
        load_model(checkpoint)


def test_unknown_kind(checkpoint):
    _edit_config(checkpoint, kind="transformer")
    with pytest.raises(CheckpointError, match="unknown model kind 'transformer'"):
        load_model(checkpoint)


def test_wrong_robot(checkpoint):
    with pytest.raises(CheckpointError, match="for robot 'diffdrive', not 'quadrotor'"):
        load_model(checkpoint, robot="quadrotor")


def test_shape_mismatch(checkpoint):
    _edit_config(checkpoint, main_hidden=[32, 32])
    with pytest.raises(CheckpointError, match="weights do not fit the adnode_p2 architecture"):
        load_model(checkpoint)


def test_weights_of_another_kind(tmp_path):
    path = save_model(fitted_model("diffdrive", "adnode_p2"), tmp_path / "p2")
    torch.save(create_model("diffdrive", "adnode_p1").state_dict(), path / "model.pt")
    with pytest.raises(CheckpointError, match="Missing key"):
        load_model(path)


def test_unsupported_format_version(checkpoint):
    _edit_config(checkpoint, format_version=99)
    with pytest.raises(CheckpointError, match="format_version 99"):
        load_model(checkpoint)


def test_checkpoint_error_is_a_value_error():
    assert issubclass(CheckpointError, ValueError)
