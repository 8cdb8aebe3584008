"""MPPI settings: the paper's presets, the shipped params files, validation, device fallback."""

import dataclasses
import math
from pathlib import Path

import pytest
import torch
from adnode_ros.control.mppi import PRESETS, MPPISettings
from adnode_ros.settings import SettingsError, from_mapping

CONFIG = Path(__file__).resolve().parents[2] / "src" / "adnode_ros" / "config"

# (robot, H, N, λ, σ) from the paper's appendix "Implementation Details of MPC" (msd:
# docs/architecture.md;
# quadrotor: the paper's H and N, our λ and σ_yaw, see settings.py)
PAPER = {
    "diffdrive_goal": ("diffdrive", 20, 500, 1e-2, (0.1, 0.1)),
    "diffdrive_path": ("diffdrive", 15, 800, 1e-4, (0.5, 0.3)),
    "quadrotor": ("quadrotor", 40, 4096, 0.3, (0.25, 0.7, 0.7, 0.1)),
    "msd": ("msd", 20, 500, 1e-2, (5.0,)),
}


@pytest.mark.parametrize("name", sorted(PAPER))
def test_presets_are_the_papers(name):
    s = MPPISettings.preset(name)
    assert (s.robot, s.horizon, s.num_samples, s.lambda_, s.noise_sigma) == PAPER[name]
    assert s.warm_start and s.dtype == "float32" and s.iterations == 1


def test_defaults_are_the_goal_preset_and_bounds_come_from_the_spec():
    assert MPPISettings() == MPPISettings.preset("diffdrive_goal")
    assert MPPISettings(robot="quadrotor", noise_sigma=(0.1,) * 4).bounds == (
        (-9.8, -20.0, -20.0, -2.0), (30.0, 20.0, 20.0, 2.0))
    # the quadrotor preset keeps the samples in the training data's action range
    assert MPPISettings.preset("quadrotor").bounds == ((-2.0, -2.0, -2.0, -0.5),
                                                       (2.0, 2.0, 2.0, 0.5))
    s = MPPISettings.preset("msd", action_low=(-5.0,), action_high=(5.0,))
    assert s.bounds == ((-5.0,), (5.0,))


def test_a_preset_is_its_params_file(tmp_path, monkeypatch):
    """The preset is read from its file (one definition): a changed file changes the preset."""
    import adnode_ros.control.mppi.settings as mppi_settings
    (tmp_path / "mppi_msd.yaml").write_text((CONFIG / "mppi_msd.yaml").read_text().replace(
        "num_samples: 500", "num_samples: 77"))
    monkeypatch.setattr(mppi_settings, "package_config_dir", lambda: tmp_path)
    mppi_settings._preset_file.cache_clear()
    try:
        assert MPPISettings.preset("msd").num_samples == 77
    finally:
        mppi_settings._preset_file.cache_clear()


def test_every_params_file_is_a_preset():
    """Every MPPI preset file (mppi_<preset>.yaml) is a preset; the planner node's own files
    (mppi_planner_<robot>.yaml: model, task, timeouts) are not presets."""
    files = [p.stem for p in CONFIG.glob("mppi_*.yaml") if not p.stem.startswith("mppi_planner_")]
    assert sorted(files) == sorted(f"mppi_{name}" for name in PRESETS)


@pytest.mark.parametrize("mapping, words", [
    ({"noise_sigma": [0.1]}, ["noise_sigma", "2 values"]),
    ({"lambda_": 0.0}, ["lambda_"]),
    ({"horizon": 0}, ["horizon"]),
    ({"dtype": "float16"}, ["dtype"]),
    ({"device": "tpu"}, ["device"]),
    ({"action_low": [0.0]}, ["action_low"]),
    ({"action_low": [1.0, 1.0], "action_high": [0.0, 0.0]}, ["exceeds"]),
    ({"goal_critic.w_heading": -1.0}, ["weights", "w_heading"]),
    ({"goal_critic": {"slow_radius": 0.0}}, ["slow_radius", "> 0"]),
    ({"path_critic.w_quaternion": 1.0}, ["path_critic.w_quaternion", "path_critic.w_position"]),
    ({"w_heading": 0.5}, ["unknown", "w_heading"]),
    ({"quadrotor_critic": 5.0}, ["quadrotor_critic", "mapping"]),
    ({"robot": "tank"}, ["tank"]),
])
def test_bad_settings_name_the_parameter(mapping, words):
    with pytest.raises(SettingsError) as err:
        from_mapping(MPPISettings, mapping, source="mppi.yaml")
    for w in ["mppi.yaml", *words]:
        assert w in str(err.value)


def test_unknown_preset():
    with pytest.raises(ValueError, match="diffdrive_goal"):
        MPPISettings.preset("fast")


@pytest.mark.skipif(torch.cuda.is_available(), reason="checks the CPU fallback")
def test_cuda_falls_back_to_cpu_with_a_warning():
    with pytest.warns(RuntimeWarning, match="CUDA"):
        assert MPPISettings(device="cuda").torch_device == torch.device("cpu")


@pytest.mark.parametrize("sphero, diffdrive, also", [("sphero_goal", "diffdrive_goal",
                                                       {"lambda_"}),
                                                      ("sphero_path", "diffdrive_path",
                                                       {"lambda_", "noise_sigma"})])
def test_sphero_presets_are_the_diffdrive_ones_with_the_turn_bound(sphero, diffdrive, also):
    """The paper gives no Sphero MPPI values: ours are the diff-drive task's, on the Sphero,
    with u_turn bounded to ±0.3 rad per step and the temperature (and the path's σ) chosen on
    the in-process Table 4 loop (settings.py)."""
    s, d = MPPISettings.preset(sphero), MPPISettings.preset(diffdrive)
    assert s.bounds == ((-1.0, -0.3), (1.0, 0.3))
    assert 0.3 < math.pi / 4   # inside the robot's own bound
    differs = {f.name for f in dataclasses.fields(s) if getattr(s, f.name) != getattr(d, f.name)}
    assert differs == {"robot", "action_low", "action_high"} | also
