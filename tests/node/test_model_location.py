"""Where the planner and the latent node find model_path (issue 15): an explicit models_dir
stands for the models/ folder of the shipped params files; without it a relative path (and the
bag_player's sample bag) is found from any working directory (the checkout here, share/adnode_ros once installed:
tests/system/test_colcon_build.py); a missing one names every place looked in."""

from __future__ import annotations

import pytest
import torch
from adnode_ros.dynamics import create_model, save_model
from adnode_ros.node_support.model_location import SOURCE_ROOT, resolve_shipped_path
from adnode_ros.nodes.bag_player import BagPlayer
from adnode_ros.nodes.latent_inference import LatentInference
from adnode_ros.nodes.mppi_planner import MPPIPlanner
from adnode_ros.settings import SettingsError
from rclpy.parameter import Parameter

FAST_MPPI = {"num_samples": 16, "horizon": 3, "robot": "diffdrive"}


@pytest.fixture()
def models_dir(tmp_path):
    path = tmp_path / "my_models"
    torch.manual_seed(0)
    save_model(create_model("diffdrive", "adnode_p2"), path / "diffdrive" / "adnode_p2")
    return path


def params(**values):
    return [Parameter(k, value=v) for k, v in values.items()]


@pytest.mark.parametrize("node_class, extra", [(MPPIPlanner, FAST_MPPI), (LatentInference, {})])
def test_models_dir_stands_for_the_models_folder(ros, models_dir, tmp_path, monkeypatch,
                                                 node_class, extra):
    monkeypatch.chdir(tmp_path)   # no models/ here
    node = node_class(parameter_overrides=params(
        model_path="models/diffdrive/adnode_p2", models_dir=str(models_dir), **extra))
    try:
        assert node.model_dir == models_dir / "diffdrive" / "adnode_p2"
    finally:
        node.destroy_node()


def test_a_relative_model_path_is_found_outside_the_working_directory(ros, tmp_path,
                                                                      monkeypatch):
    monkeypatch.chdir(tmp_path)
    node = MPPIPlanner(parameter_overrides=params(model_path="models/diffdrive/adnode_p2",
                                                  **FAST_MPPI))
    try:   # the editable install's checkout (colcon's share/ is tested with the build)
        assert node.model_dir == SOURCE_ROOT / "models" / "diffdrive" / "adnode_p2"
    finally:
        node.destroy_node()


def test_the_working_directory_comes_first(tmp_path, monkeypatch, models_dir):
    monkeypatch.chdir(models_dir)
    assert resolve_shipped_path("diffdrive/adnode_p2", "model_path") == \
        models_dir / "diffdrive" / "adnode_p2"
    assert resolve_shipped_path(str(models_dir), "model_path") == models_dir


def test_a_missing_model_names_every_place_looked_in(ros, models_dir, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SettingsError) as err:
        MPPIPlanner(parameter_overrides=params(model_path="models/diffdrive/nope",
                                               models_dir=str(models_dir), **FAST_MPPI))
    text = str(err.value)
    assert "node mppi_planner: model_path 'models/diffdrive/nope' not found" in text
    assert str(models_dir / "diffdrive" / "nope") in text and "\n" not in text
    with pytest.raises(SettingsError) as err:
        resolve_shipped_path("models/diffdrive/nope", "model_path")
    assert str(tmp_path / "models/diffdrive/nope") in str(err.value)
    assert str(SOURCE_ROOT / "models/diffdrive/nope") in str(err.value)


def test_the_bag_player_finds_the_sample_bag_of_its_params_file_elsewhere(ros, tmp_path,
                                                                          monkeypatch):
    monkeypatch.chdir(tmp_path)
    player = BagPlayer(parameter_overrides=params(bag="bags/diffdrive_sample"))
    try:
        assert player.bag.path == SOURCE_ROOT / "bags" / "diffdrive_sample"
    finally:
        player.bag.close()
        player.destroy_node()
    with pytest.raises(SettingsError, match="bags/nope"):   # as given: the reader's error
        BagPlayer(parameter_overrides=params(bag="bags/nope"))
