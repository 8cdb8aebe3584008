"""`adnode collect` → `adnode bag info` → `adnode train` (quick) → `adnode eval model`, end to
end on a small mass-spring-damper data set (a seconds-long smoke run of the real pipeline)."""

from __future__ import annotations

import json

import pytest
from adnode_ros.cli import main
from adnode_ros.dynamics import load_model


@pytest.fixture(scope="module")
def bags(tmp_path_factory):
    root = tmp_path_factory.mktemp("cli")
    assert main(["collect", "msd", "--out", str(root / "train"), "--trajectories", "12",
                 "--seed", "0"]) == 0
    assert main(["collect", "msd", "--out", str(root / "test"), "--trajectories", "4",
                 "--seed", "1", "--test-set"]) == 0
    return root


def test_bag_info_lists_the_live_graph_topics(bags, capsys):
    assert main(["bag", "info", str(bags / "train")]) == 0
    out = capsys.readouterr().out
    for topic in ("/sim/ground_truth", "/cmd_applied", "/sim/env_factors", "/cmd"):
        assert topic in out
    assert "robot msd" in out and "612 messages" not in out  # counts are real, not a template
    assert "/cmd_applied                 geometry_msgs/msg/TwistStamped       600" in out


def test_train_and_eval_model(bags, capsys):
    models = bags / "models"
    assert main(["train", "msd", "--model", "adnode_p1", "adnode_p2", "fixed_node",
                 "--data", str(bags / "train"), "--out", str(models), "--profile", "quick",
                 "--threads", "1"]) == 0
    for kind in ("adnode_p1", "adnode_p2", "fixed_node"):
        model = load_model(models / kind, robot="msd")
        assert model.kind == kind
        config = json.loads((models / kind / "config.json").read_text())
        assert config["training"]["profile"] == "quick" and config["data_digest"]
    assert (models / "adnode_p1" / "losses.png").stat().st_size > 1000
    out_dir = bags / "pred"
    assert main(["eval", "model", "msd", "--data", str(bags / "test"), "--models", str(models),
                 "--out", str(out_dir)]) == 0
    table = (out_dir / "prediction_errors.md").read_text()
    assert all(k in table for k in ("adnode_p1", "adnode_p2", "fixed_node"))
    assert (out_dir / "prediction_errors.png").stat().st_size > 1000


def test_bad_inputs_give_one_line_errors(bags, tmp_path, capsys):
    assert main(["bag", "info", str(tmp_path / "nope")]) != 0
    assert "nope" in capsys.readouterr().err
    assert main(["train", "diffdrive", "--model", "adnode_p1", "--data",
                 str(bags / "train"), "--out", str(tmp_path / "m"), "--profile", "quick"]) != 0
    assert "msd" in capsys.readouterr().err  # a bag of another robot is named as such
