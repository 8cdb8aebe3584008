"""One YAML reader (settings.read_yaml) behind every settings, params, scenario, layout and
calibration file: a file that is not YAML, or is missing, or is not text, gives one error
family (SettingsError) naming the file, what it is meant to be and, for bad YAML, the line."""

from __future__ import annotations

from functools import partial

import pytest
from adnode_ros.eval.scenario import load_scenario
from adnode_ros.perception.calibration import read_points
from adnode_ros.perception.camera import read_calibration_yaml
from adnode_ros.robots.sphero import read_layout
from adnode_ros.settings import SettingsError, read_ros_params_file, read_yaml

READERS = {
    "scenario file": load_scenario,
    "layout file": read_layout,
    "calibration file": read_calibration_yaml,
    "points file": read_points,
    "params file": partial(read_ros_params_file, node_name="sim_bridge"),
}


@pytest.mark.parametrize("what", sorted(READERS))
def test_every_reader_names_the_file_and_the_line_of_bad_yaml(tmp_path, what):
    bad = tmp_path / "bad.yaml"
    bad.write_text("a: [1, 2\nb: 3\n")
    with pytest.raises(SettingsError, match=r"bad\.yaml: not valid YAML: .* line \d+, column"):
        READERS[what](bad)


@pytest.mark.parametrize("what", sorted(READERS))
def test_every_reader_names_a_missing_or_binary_file(tmp_path, what):
    with pytest.raises(SettingsError, match=f"missing.yaml: cannot read {what}"):
        READERS[what](tmp_path / "missing.yaml")
    binary = tmp_path / "binary.yaml"
    binary.write_bytes(b"\xff\xfe\x00\x81")
    with pytest.raises(SettingsError, match=f"binary.yaml: cannot read {what}"):
        READERS[what](binary)


def test_read_yaml_returns_the_document(tmp_path):
    good = tmp_path / "good.yaml"
    good.write_text("a: [1, 2]\n")
    assert read_yaml(good, "test file") == {"a": [1, 2]}
