"""The Sphero stand-in's collection graph as processes (sim_bridge, camera_blob_tracker,
state_estimator, texture_labeler, random_driver, bag_recorder) in lock-step: the recorded bag
pairs every estimated state with its applied action and its texture label, the states track the
ground truth, and it trains with ``adnode train sphero --state-topic /robot/odom``."""

from __future__ import annotations

import time

import numpy as np
import pytest
from adnode_ros.cli import main as adnode
from adnode_ros.data.bag_io import BagReader
from adnode_ros.data.dataset import read_trajectories
from adnode_ros.graph import graph_nodes, start_graph, stop_graph
from ros_testing import wait_for_log

EPISODE_STEPS = 50
EPISODES = 4
#: Wall seconds the two episodes may take on a loaded 2-core machine.
RUN_TIMEOUT_S = 240.0


def exited(processes) -> str:
    dead = [p.node for p in processes if p.proc.poll() is not None]
    return f"node(s) exited early: {dead}" if dead else ""


def test_the_collection_graph_records_a_bag_that_trains(tmp_path):
    assert {n.executable for n in graph_nodes("sim_sphero", record=True)} == {
        "sim_bridge", "camera_blob_tracker", "state_estimator", "texture_labeler",
        "random_driver", "bag_recorder"}
    bag = tmp_path / "sim_sphero_bag"
    logs = tmp_path / "logs"
    processes = start_graph("sim_sphero", logs, {
        "sim_bridge": {"episode_steps": EPISODE_STEPS, "episodes": EPISODES,
                       "camera_width": 320, "camera_height": 240, "layout": "layout1"},
        "texture_labeler": {"layout": "layout1"}, "random_driver": {"layout": "layout1"},
        "bag_recorder": {"output": str(bag)}}, record=True)
    try:
        done = wait_for_log(logs / "sim_bridge.log", "all episodes done", RUN_TIMEOUT_S,
                            exited=lambda: exited(processes))
        time.sleep(2.0)   # the recorder's last split
    finally:
        codes = stop_graph(processes)
    assert done, (logs / "sim_bridge.log").read_text()[-2000:]
    assert all(c == 0 for c in codes.values()), codes
    with BagReader(bag) as reader:
        assert reader.robot == "sphero"
        assert "/camera/image_raw" not in reader.topics
    odom = read_trajectories([bag], "sphero", state_topic="/robot/odom", progress=False)
    truth = read_trajectories([bag], "sphero", progress=False, privileged=False)
    # one trajectory per episode, every step paired with its action and label; the recorder
    # subscribes once it discovers the topics (about 1.5 s here, ~20 steps: the lock-step loop
    # runs at ~13 steps/s), so the first episodes may be cut or missing, and cut differently
    # on each topic (a first episode may be a trajectory on one topic and too short on the
    # other): the complete episodes pair up
    assert min(len(odom), len(truth)) >= EPISODES - 1
    assert [t.length for t in odom[-2:]] == [EPISODE_STEPS] * 2
    assert all(t.length <= EPISODE_STEPS for t in odom)
    assert len(odom) - len(truth) in (-1, 0, 1)
    for t in odom:
        g = next(g for g in truth if np.intersect1d(t.stamps_ns, g.stamps_ns).size)
        common, it, ig = np.intersect1d(t.stamps_ns, g.stamps_ns, return_indices=True)
        assert len(common) >= min(t.length, g.length)
        np.testing.assert_array_equal(t.actions[it[:-1]], g.actions[ig[:-1]])
        err = t.states[it, :2] - g.states[ig, :2]
        assert np.sqrt(np.mean(np.sum(err ** 2, axis=1))) < 3e-3   # camera pipeline vs truth
        assert set(np.unique(t.env).tolist()) <= {0.2, 0.5}
        assert np.all(np.abs(t.actions[:, 1]) <= np.pi / 4 + 1e-9)
    out = tmp_path / "models"
    assert adnode(["train", "sphero", "--model", "adnode_p1", "--data", str(bag), "--out",
                   str(out), "--profile", "quick", "--threads", "1", "--val-fraction", "0.5",
                   "--state-topic", "/robot/odom"]) == 0
    assert (out / "adnode_p1" / "config.json").is_file()


def test_layout_option_is_for_the_sphero_graph_only():
    with pytest.raises(SystemExit):
        adnode(["graph", "sim_sphero", "--layout"])
    assert adnode(["graph", "sim_diffdrive", "--layout", "layout1"]) == 1
