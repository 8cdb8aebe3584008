"""``adnode bag plot``: the shipped sample bags of every robot (and a bag with the latent
topic) give both figures, read back as images of the stated content; a bag without commands or
without a robot is one error naming what is missing, and the bag is left as it was."""

from __future__ import annotations

from pathlib import Path

import matplotlib.image as mpimg
import numpy as np
import pytest
from adnode_ros.cli import main as adnode
from adnode_ros.data import messages as m
from adnode_ros.data.bag_io import BagError, BagWriter
from adnode_ros.data.bag_plot import plot_bag, read_signals
from adnode_ros.robots import get_robot
from test_bag_io import write_bag

BAGS = Path(__file__).resolve().parents[2] / "bags"


@pytest.mark.parametrize("name, robot", [("quadrotor_sample", "quadrotor"),
                                         ("diffdrive_sample", "diffdrive"),
                                         ("sphero_test", "sphero"), ("msd_sample", "msd")])
def test_the_sample_bags_plot_through_the_cli(tmp_path, capsys, name, robot):
    before = sorted(p.name for p in (BAGS / name).iterdir())
    assert adnode(["bag", "plot", str(BAGS / name), "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    for figure in ("trajectory.png", "signals.png"):
        assert f"wrote {tmp_path / figure}" in out
        image = mpimg.imread(tmp_path / figure)
        assert image.ndim == 3 and image.shape[0] > 300 and np.ptp(image[..., :3]) > 0.5
    assert sorted(p.name for p in (BAGS / name).iterdir()) == before
    signals = read_signals(BAGS / name)
    assert signals.spec.name == robot and signals.env is not None
    assert np.all(np.diff(signals.states.t) > 0) and signals.states.t[0] == 0.0


def test_the_latent_panel_comes_from_robot_latent(tmp_path):
    bag = write_bag(tmp_path / "bag")
    signals = read_signals(bag)
    assert signals.latent is not None and signals.latent.values.shape[1] == 8
    assert signals.state_topic == m.GROUND_TRUTH_TOPIC
    paths = plot_bag(bag)   # default folder beside the bag
    assert [p.name for p in paths] == ["trajectory.png", "signals.png"]
    assert all(p.parent == tmp_path / "bag_plots" and p.is_file() for p in paths)


def test_a_bag_without_commands_or_robot_says_what_is_missing(tmp_path):
    spec = get_robot("diffdrive")
    with BagWriter(tmp_path / "states_only", robot="diffdrive") as bag:
        bag.add_connection(m.GROUND_TRUTH_TOPIC, m.ODOMETRY)
        bag.write(m.GROUND_TRUTH_TOPIC, 0, m.state_to_odometry(spec, np.zeros(6), 0))
    with pytest.raises(BagError, match="/cmd_applied"):
        plot_bag(tmp_path / "states_only")
    with BagWriter(tmp_path / "no_robot") as bag:
        bag.add_connection(m.GROUND_TRUTH_TOPIC, m.ODOMETRY)
    with pytest.raises(BagError, match="records no robot"):
        plot_bag(tmp_path / "no_robot")
    assert not (tmp_path / "no_robot_plots").exists()
