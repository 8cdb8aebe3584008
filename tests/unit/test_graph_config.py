"""The node graphs of ``adnode graph`` and the launch files: every executable exists, every
params file has its node's section and fills that node's settings exactly, and the launch
files build the graphs :data:`GRAPHS` describes."""

from __future__ import annotations

import ast
import importlib.util
from pathlib import Path

import pytest
import yaml
from adnode_ros.control.latent_core import LatentNodeSettings
from adnode_ros.control.mppi import MPPISettings
from adnode_ros.control.planner_core import PlannerNodeSettings
from adnode_ros.graph import (
    BRIDGE_WAITS,
    FASTDDS_PROFILE_ENV,
    GRAPHS,
    WAIT_FOR_LATENT,
    config_dir,
    graph_env,
    graph_nodes,
    has_driver_choice,
    parse_node_params,
    start_graph,
)
from adnode_ros.hardware.sphero_driver_core import SpheroDriverSettings
from adnode_ros.perception.state_estimator import StateEstimatorSettings
from adnode_ros.settings import flat_fields, from_mapping
from adnode_ros.training.online.worker import OnlineLearningSettings

LAUNCH_DIR = Path(__file__).resolve().parents[2] / "src/adnode_ros/launch"
#: Node -> the settings classes its parameters fill, with their name prefixes.
NODE_SETTINGS = {
    "mppi_planner": ((MPPISettings, ""), (PlannerNodeSettings, "")),
    "latent_inference": ((LatentNodeSettings, ""), (OnlineLearningSettings, "online_learning.")),
    "sphero_driver": ((SpheroDriverSettings, ""),),
}


def flatten(params: dict, prefix: str = "") -> dict:
    """Nested ros__parameters as the dotted names ROS gives them."""
    out = {}
    for key, value in params.items():
        if isinstance(value, dict):
            out.update(flatten(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def node_params(files: tuple[str, ...], node: str) -> dict:
    """The parameters ``node`` gets from ``files`` (later files win)."""
    params: dict = {}
    for name in files:
        doc = yaml.safe_load((config_dir() / name).read_text())
        assert node in doc and "ros__parameters" in doc[node], f"{name} has no {node} section"
        params.update(flatten(doc[node]["ros__parameters"]))
    return params


@pytest.mark.parametrize("graph", sorted(GRAPHS))
def test_every_node_exists_and_its_params_files_fill_its_settings(graph):
    for node in GRAPHS[graph]:
        assert importlib.util.find_spec(f"adnode_ros.nodes.{node.executable}") is not None
        params = node_params(node.params_files, node.executable)
        if node.executable not in NODE_SETTINGS:
            continue
        left = dict(params)
        for cls, prefix in NODE_SETTINGS[node.executable]:
            names = {prefix + name for name, _, _, _ in flat_fields(cls)}
            mine = {k[len(prefix):]: left.pop(k) for k in list(left) if k in names}
            from_mapping(cls, mine, source=f"{graph}/{node.executable}")
        assert not left, f"{node.executable}: parameters no settings class declares: {left}"


def test_both_robots_planner_files_agree_with_the_bridge():
    for graph in ("sim_diffdrive", "sim_quadrotor"):
        nodes = {n.executable: n for n in GRAPHS[graph]}
        bridge = node_params(nodes["sim_bridge"].params_files, "sim_bridge")
        planner = node_params(nodes["mppi_planner"].params_files, "mppi_planner")
        latent = node_params(nodes["latent_inference"].params_files, "latent_inference")
        assert planner["robot"] == bridge["robot"] == latent["robot"]
        assert planner["lockstep_wait_s"] == bridge.get("lockstep_wait_s", 1.0)
        assert planner["model_path"] == latent["model_path"]
        assert planner["mode"] == bridge["mode"] == "lockstep"


def test_the_recorder_runs_only_when_recording():
    assert "bag_recorder" not in {n.executable for n in graph_nodes("sim_diffdrive")}
    assert "bag_recorder" in {n.executable for n in graph_nodes("sim_diffdrive", record=True)}
    with pytest.raises(ValueError, match="unknown graph"):
        graph_nodes("no_such_graph")


def test_the_sphero_graph_drives_the_driver_in_realtime_on_the_wall_clock():
    nodes = {n.executable: n for n in GRAPHS["sphero"]}
    assert set(nodes) == {"sphero_driver", "camera_driver", "camera_blob_tracker",
                          "state_estimator", "texture_labeler", "random_driver",
                          "latent_inference", "mppi_planner", "bag_recorder"}
    assert not any(n.params.get("use_sim_time") for n in nodes.values())
    estimator = node_params(nodes["state_estimator"].params_files, "state_estimator")
    estimator.update(nodes["state_estimator"].params)
    settings = from_mapping(StateEstimatorSettings, estimator, source="sphero/state_estimator")
    assert (settings.mode, settings.fps, settings.frames_per_step) == ("live", 60.0, 4)
    planner = node_params(nodes["mppi_planner"].params_files, "mppi_planner")
    assert {**planner, **nodes["mppi_planner"].params}["mode"] == "realtime"
    assert nodes["camera_driver"].params["fps"] == 60.0
    recorded = nodes["bag_recorder"].params["topics"]
    # what `adnode train sphero --state-topic /robot/odom` reads, and the texture labels (the
    # only /sim/ topic: texture_labeler publishes it on hardware too), no simulator topics
    assert {"/robot/odom", "/cmd_applied", "/sim/env_factors"} <= set(recorded)
    assert not any(t.startswith("/sim/") for t in set(recorded) - {"/sim/env_factors"})


@pytest.mark.parametrize("graph", ["sphero", "sim_sphero"])
def test_the_sphero_graphs_drive_by_random_driver_or_by_the_planner(graph):
    collect = {n.executable for n in graph_nodes(graph)}
    plan = {n.executable for n in graph_nodes(graph, driver="mppi")}
    assert "random_driver" in collect and not collect & {"latent_inference", "mppi_planner"}
    assert {"latent_inference", "mppi_planner"} <= plan and "random_driver" not in plan
    assert collect - {"random_driver"} == plan - {"latent_inference", "mppi_planner"}
    assert "texture_labeler" in collect   # labels /robot/pose on hardware and on the stand-in
    nodes = {n.executable: n for n in GRAPHS[graph]}
    recorder = node_params(nodes["bag_recorder"].params_files, "bag_recorder")
    planner = {**node_params(nodes["mppi_planner"].params_files, "mppi_planner"),
               **nodes["mppi_planner"].params}
    latent = node_params(nodes["latent_inference"].params_files, "latent_inference")
    assert recorder["robot"] == planner["robot"] == latent["robot"] == "sphero"
    assert planner["model_path"] == latent["model_path"] == "models/sphero/adnode_p2"
    assert planner["mode"] == ("realtime" if graph == "sphero" else "lockstep")
    assert MPPISettings.preset("sphero_goal") == from_mapping(
        MPPISettings, {k: v for k, v in planner.items()
                       if k in {name for name, _, _, _ in flat_fields(MPPISettings)}})


def test_only_the_diffdrive_and_sphero_graphs_have_a_driver_choice():
    with pytest.raises(ValueError, match="no driver choice"):
        graph_nodes("sim_quadrotor", driver="mppi")
    with pytest.raises(ValueError, match="unknown driver"):
        graph_nodes("sim_sphero", driver="joystick")


def test_unknown_override_starts_nothing(tmp_path):
    with pytest.raises(ValueError, match="no node"):
        start_graph("sim_quadrotor", tmp_path, {"camera_blob_tracker": {"min_area_px": 3}})
    assert not list(tmp_path.glob("*.log"))


def test_graph_env_points_at_the_shipped_fastdds_profile(monkeypatch):
    monkeypatch.delenv(FASTDDS_PROFILE_ENV, raising=False)
    profile = Path(graph_env()[FASTDDS_PROFILE_ENV])
    assert profile.is_file() and "segment_size" in profile.read_text()
    assert graph_env({FASTDDS_PROFILE_ENV: "mine.xml"})[FASTDDS_PROFILE_ENV] == "mine.xml"


@pytest.mark.parametrize("graph", sorted(GRAPHS))
def test_launch_file_builds_the_graph_of_the_same_name(graph):
    source = (LAUNCH_DIR / f"{graph}.launch.py").read_text()
    tree = ast.parse(source)
    names = {n.name for n in tree.body if isinstance(n, ast.FunctionDef)}
    assert "generate_launch_description" in names
    calls = [n for n in ast.walk(tree) if isinstance(n, ast.Call)
             and getattr(n.func, "id", "") == "launch_description"]
    assert [c.args[0].value for c in calls] == [graph]


def test_node_params_files_are_read_after_the_graphs_own(tmp_path, monkeypatch):
    mine = tmp_path / "my_tracker.yaml"
    mine.write_text("camera_blob_tracker:\n  ros__parameters:\n    patch_height_m: 0.07\n")
    started = []

    class Recorder:   # each node as started, on its own or in the graph's node container
        def __init__(self, node, params=None, log_dir=None, env=None, params_file=None,
                     composed=None):
            for name, _, files in composed or [(node, params, params_file)]:
                started.append((name, [Path(f) for f in files]))
            self.node = node

    monkeypatch.setattr("adnode_ros.launching.NodeProcess", Recorder)
    start_graph("sphero", tmp_path, params_files=parse_node_params(
        [f"camera_blob_tracker={mine}"]))
    files = dict(started)["camera_blob_tracker"]
    assert files[-1] == mine and files[0].name == "camera_blob_tracker.yaml"
    assert dict(started)["sphero_driver"][-1].name == "sphero_driver.yaml"
    with pytest.raises(ValueError, match="no node"):
        start_graph("sphero", tmp_path, params_files={"sim_bridge": [str(mine)]})
    with pytest.raises(ValueError, match="not found"):
        start_graph("sphero", tmp_path, params_files={"sphero_driver": ["nope.yaml"]})
    with pytest.raises(ValueError, match="NODE=FILE"):
        parse_node_params(["camera_blob_tracker"])
    assert parse_node_params(["a=x.yaml", "a=y.yaml"]) == {"a": ["x.yaml", "y.yaml"]}


def test_the_diffdrive_graph_drives_by_the_planner_unless_told_random():
    plan = {n.executable for n in graph_nodes("sim_diffdrive")}
    assert plan == {n.executable for n in graph_nodes("sim_diffdrive", driver="mppi")}
    assert {"latent_inference", "mppi_planner"} <= plan and "random_driver" not in plan
    collect = graph_nodes("sim_diffdrive", record=True, driver="random")
    names = [n.executable for n in collect]
    assert "random_driver" in names and not set(names) & {"latent_inference", "mppi_planner"}
    driver = next(n for n in collect if n.executable == "random_driver")
    assert node_params(driver.params_files, "random_driver")["robot"] == "diffdrive"
    # the recorder waits for a publisher of every topic: no latent without the latent node
    recorder = [n for n in collect if n.executable == "bag_recorder"]
    assert len(recorder) == 1
    topics = recorder[0].params["topics"]
    assert "/robot/latent" not in topics and "/cmd_vel" in topics
    yaml_topics = node_params(recorder[0].params_files, "bag_recorder")["topics"]
    assert set(topics) == set(yaml_topics) - {"/robot/latent"} | {"/cmd_vel"}
    # with the planner: the params file's topics, the latent included
    mppi = [n for n in graph_nodes("sim_diffdrive", record=True) if n.executable == "bag_recorder"]
    assert len(mppi) == 1 and "topics" not in mppi[0].params
    assert "/robot/latent" in yaml_topics


def test_a_recording_graph_makes_the_bridge_wait_for_the_recorder(tmp_path, monkeypatch):
    started = {}

    class Recorder:   # each node as started, on its own or in the graph's node container
        def __init__(self, node, params=None, log_dir=None, env=None, params_file=None,
                     composed=None):
            for name, own, _ in composed or [(node, params, params_file)]:
                started[name] = own
            self.node = node

    monkeypatch.setattr("adnode_ros.launching.NodeProcess", Recorder)
    start_graph("sim_diffdrive", tmp_path, record=True, driver="random")
    assert started["sim_bridge"]["wait_for_recorder"] is True
    started.clear()
    start_graph("sim_diffdrive", tmp_path)
    assert "wait_for_recorder" not in started["sim_bridge"]
    started.clear()
    start_graph("sim_diffdrive", tmp_path, {"sim_bridge": {"wait_for_recorder": False}},
                record=True)
    assert started["sim_bridge"]["wait_for_recorder"] is False


def test_the_bridge_of_a_planning_graph_waits_for_the_latent_node():
    """Driver mppi: the bridge's first state waits for latent_inference's subscriptions (its
    history needs step 0's pair); the demo and Table 4 add the goal_monitor to the same list."""
    waits = node_params((WAIT_FOR_LATENT,), "sim_bridge")["wait_for_subscribers"]
    assert tuple(waits) == BRIDGE_WAITS == ("latent_inference",)
    for graph in ("sim_diffdrive", "sim_quadrotor", "sim_sphero"):
        bridge = next(n for n in graph_nodes(graph, driver="mppi" if has_driver_choice(graph)
                                             else None) if n.executable == "sim_bridge")
        assert WAIT_FOR_LATENT in bridge.params_files, graph
        if has_driver_choice(graph):
            collect = next(n for n in graph_nodes(graph, driver="random")
                           if n.executable == "sim_bridge")
            assert WAIT_FOR_LATENT not in collect.params_files, graph
