"""The parts of a graph split over two hosts (``adnode graph <graph> --part robot|planner``):
the two parts are the whole graph, the planner part holds latent_inference and mppi_planner
only, the recorder and the camera stay in the robot part, no planner-part node subscribes to a
camera topic, and every bad combination is a clear error that starts nothing."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from adnode_ros.graph import (
    CROSSING_TOPICS,
    GRAPHS,
    PARTS,
    config_dir,
    graph_nodes,
    start_graph,
)

from adnode_ros import cli

NODES_DIR = Path(__file__).resolve().parents[2] / "src/adnode_ros/adnode_ros/nodes"
SPLIT = [("sim_diffdrive", None), ("sim_quadrotor", None), ("sim_sphero", "mppi"),
         ("sphero", "mppi")]


def subscribed_topics(executable: str) -> set[str]:
    """The topics a node's source subscribes to (string literals in create_subscription)."""
    source = (NODES_DIR / f"{executable}.py").read_text()
    return set(re.findall(r'create_subscription\(\s*\w+,\s*"([^"]+)"', source))


@pytest.mark.parametrize(("graph", "driver"), SPLIT)
def test_the_two_parts_are_the_whole_graph(graph, driver):
    whole = graph_nodes(graph, record=True, driver=driver)
    robot = graph_nodes(graph, record=True, driver=driver, part="robot")
    planner = graph_nodes(graph, driver=driver, part="planner")
    assert [n.executable for n in planner] == ["latent_inference", "mppi_planner"]
    # in the whole graph's order, each node in exactly one part
    assert [n for n in whole if n in robot or n in planner] == list(whole)
    assert len(robot) + len(planner) == len(whole)
    names = {n.executable for n in robot}
    assert "bag_recorder" in names
    assert names & {"sim_bridge", "sphero_driver"}
    if graph != "sim_quadrotor":
        assert {"camera_blob_tracker", "state_estimator"} <= names
    if graph == "sphero":
        assert {"sphero_driver", "camera_driver"} <= names


def test_the_camera_stays_on_the_robot_host():
    planner_inputs = set().union(*(subscribed_topics(n) for n in ("latent_inference",
                                                                  "mppi_planner")))
    assert "/robot/odom" in planner_inputs and "/cmd_applied" in planner_inputs
    assert not any(t.startswith("/camera") for t in planner_inputs)
    # what crosses (documented in graph.py and the README) covers every input of the planner
    # part that the robot part publishes
    assert {"/robot/odom", "/cmd_applied", "/sim/env_factors", "/clock"} <= set(CROSSING_TOPICS)
    assert not any(t.startswith("/camera") for t in CROSSING_TOPICS)


def test_without_a_part_the_graph_is_unchanged():
    for graph in GRAPHS:
        assert graph_nodes(graph, record=True) == graph_nodes(graph, True, None, None)


def test_bad_parts_are_clear_errors_that_start_nothing(tmp_path):
    with pytest.raises(ValueError, match="unknown part 'workstation'; choose one of robot, "
                                         "planner"):
        graph_nodes("sim_diffdrive", part="workstation")
    # random_driver drives /cmd_vel on the robot: nothing to run on a planner host
    with pytest.raises(ValueError, match="sim_diffdrive with driver random has no parts"):
        graph_nodes("sim_diffdrive", driver="random", part="robot")
    with pytest.raises(ValueError, match="sim_sphero with driver random has no parts"):
        graph_nodes("sim_sphero", part="planner")   # the Sphero graphs' default driver
    with pytest.raises(ValueError, match="recorder runs in the robot part"):
        graph_nodes("sim_diffdrive", record=True, part="planner")
    with pytest.raises(ValueError, match="part planner has no node"):
        start_graph("sim_diffdrive", tmp_path, {"sim_bridge": {"seed": 1}}, part="planner")
    assert not list(tmp_path.glob("*.log"))
    assert set(PARTS) == {"robot", "planner"}


@pytest.mark.parametrize(("argv", "message"), [
    (["--part", "planner", "--record", "bag"], "recorder runs in the robot part"),
    (["--part", "robot", "--model", "m"], "--model needs the planner"),
    (["--part", "robot", "--driver", "random"], "has no parts"),
])
def test_the_graph_command_refuses_bad_parts(argv, message, tmp_path, capsys):
    assert cli.main(["graph", "sim_diffdrive", *argv, "--log-dir", str(tmp_path)]) == 1
    assert message in capsys.readouterr().err
    assert not list(tmp_path.glob("*.log"))


def test_an_unknown_part_is_refused_by_the_parser(capsys):
    with pytest.raises(SystemExit):
        cli.main(["graph", "sim_diffdrive", "--part", "laptop"])
    assert "invalid choice: 'laptop'" in capsys.readouterr().err


def test_the_profiles_for_two_hosts_and_for_udp_on_one_host():
    graph = (config_dir() / "fastdds_graph.xml").read_text()
    assert "<useBuiltinTransports>true</useBuiltinTransports>" in graph   # UDPv4 between hosts
    loopback = (config_dir() / "fastdds_udp_loopback.xml").read_text()
    assert "<useBuiltinTransports>false</useBuiltinTransports>" in loopback
    assert "SHM" not in loopback.split("-->")[-1] and "<address>127.0.0.1</address>" in loopback
    env = dict(line.split("=", 1) for line in
               (config_dir() / "graph_two_hosts.env").read_text().splitlines()
               if line and not line.startswith("#"))
    assert {"ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_STATIC_PEERS",
            "FASTRTPS_DEFAULT_PROFILES_FILE"} <= set(env)
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET"
