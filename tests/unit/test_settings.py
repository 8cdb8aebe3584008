"""Settings dataclasses from mappings and ROS params files: values, unknown keys, bad types."""

import pytest
from adnode_ros.settings import SettingsError, from_mapping, from_ros_params_file
from adnode_ros.sim.session import SimBridgeSettings


def test_from_mapping_converts_and_checks():
    s = from_mapping(SimBridgeSettings, {"robot": "msd", "mass": 3, "initial_state": [0.5, 0]})
    assert s.mass == 3.0 and isinstance(s.mass, float)
    assert s.initial_state == (0.5, 0.0)


@pytest.mark.parametrize("mapping, words", [
    ({"bogus": 1}, ["unknown", "bogus"]),
    ({"seed": "three"}, ["seed", "integer"]),
    ({"seed": 1.5}, ["seed", "integer"]),
    ({"camera_enabled": "yes"}, ["camera_enabled", "true/false"]),
    ({"mass": float("nan")}, ["mass", "NaN"]),
    ({"robot": "tank"}, ["unknown robot", "tank"]),
    ({"mode": "fast"}, ["mode"]),
    ({"initial_state": [1.0, 2.0]}, ["initial_state", "6 values"]),
])
def test_bad_values_name_the_parameter(mapping, words):
    with pytest.raises(SettingsError) as err:
        from_mapping(SimBridgeSettings, mapping, source="test.yaml")
    assert "test.yaml" in str(err.value)
    for w in words:
        assert w in str(err.value)


def test_ros_params_file(tmp_path):
    f = tmp_path / "p.yaml"
    f.write_text("/**:\n  ros__parameters:\n    seed: 4\n"
                 "sim_bridge:\n  ros__parameters:\n    robot: quadrotor\n    wind_x: 0.5\n")
    s = from_ros_params_file(SimBridgeSettings, f, "sim_bridge")
    assert (s.robot, s.seed, s.wind_x) == ("quadrotor", 4, 0.5)
    f.write_text("sim_bridge: [1, 2\n")
    with pytest.raises(SettingsError, match="not valid YAML"):
        from_ros_params_file(SimBridgeSettings, f, "sim_bridge")


def test_shipped_params_files_are_valid():
    """Every config/*.yaml the package ships parses into its node's settings."""
    from pathlib import Path

    from adnode_ros.sim.session import SimBridgeSettings as Bridge

    config = Path(__file__).resolve().parents[2] / "src" / "adnode_ros" / "config"
    files = sorted(config.glob("sim_bridge*.yaml"))
    assert files, f"no sim_bridge params files in {config}"
    for f in files:
        from_ros_params_file(Bridge, f, "sim_bridge")
