"""The evaluation harness and the graph run one loop (issue 16): a seeded Table 1 goal episode
through ``EpisodeRunner`` and through the lock-step ROS nodes — sim_bridge (ground truth on
/robot/odom: no camera), latent_inference and mppi_planner with the graph's params files, in
one process — gives the same ``/cmd_applied`` sequence, warm-up and planned steps alike."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from adnode_ros.dynamics import load_model
from adnode_ros.eval.episode import EpisodeRunner
from adnode_ros.eval.scenario import load_scenario
from adnode_ros.node_support import rclpy_messages as conv
from adnode_ros.nodes.latent_inference import LatentInference
from adnode_ros.nodes.mppi_planner import MPPIPlanner
from adnode_ros.nodes.sim_bridge import SimBridge
from adnode_ros.robots import get_robot
from geometry_msgs.msg import TwistStamped
from rclpy.parameter import Parameter

REPO = Path(__file__).resolve().parents[2]
CONFIG = REPO / "src/adnode_ros/config"
MODEL = REPO / "models/diffdrive/adnode_p2"
SCENARIO = CONFIG / "scenarios/table1_goal_radial.yaml"
SEED = 3
#: Steps compared: the M = 5 warm-up steps and 15 planned ones.
STEPS = 20
PARAMS_FILES = ("mppi_diffdrive_goal.yaml", "mppi_planner_diffdrive.yaml",
                "latent_inference.yaml")


def evaluation_actions(scenario) -> np.ndarray:
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        model = load_model(MODEL, robot="diffdrive")
        result = EpisodeRunner(scenario, model, step_limit=STEPS).run(SEED, record=True)
    finally:
        torch.set_num_threads(threads)
    return result.actions


@pytest.fixture(scope="module")
def ros_init_args() -> list[str]:
    """The context's arguments: the graph's params files (keyed by node name), so that
    latent_inference and mppi_planner run with the graph's settings."""
    args = ["--ros-args"]
    for name in PARAMS_FILES:
        args += ["--params-file", str(CONFIG / name)]
    return args


def graph_actions(ros, scenario) -> np.ndarray:
    start = [float(v) for v in scenario.start_state(SEED)]
    ros.add(LatentInference(parameter_overrides=[Parameter("model_path", value=str(MODEL))]))
    ros.add(MPPIPlanner(parameter_overrides=[
        Parameter("model_path", value=str(MODEL)), Parameter("seed", value=SEED),
        Parameter("warmup_seed", value=SEED), Parameter("publish_planned_path", value=False)]))
    probe = ros.probe("equivalence_probe", listen={"/cmd_applied": TwistStamped})
    applied = probe.got["/cmd_applied"]
    ros.add(SimBridge(parameter_overrides=[
        Parameter("robot", value="diffdrive"), Parameter("field", value="radial"),
        Parameter("seed", value=SEED), Parameter("initial_state", value=start),
        Parameter("camera_enabled", value=False), Parameter("episode_steps", value=STEPS),
        Parameter("episodes", value=1),
        Parameter("wait_for_subscribers",
                  value=["latent_inference", "mppi_planner", "equivalence_probe"])]))
    assert ros.spin_until(lambda: len(applied) >= STEPS, timeout=120.0), \
        f"{len(applied)} of {STEPS} steps applied"
    ros.executor.shutdown()
    spec = get_robot("diffdrive")
    stamps = [conv.stamp_ns(m.header.stamp) for m in applied[:STEPS]]
    assert np.all(np.diff(stamps) == round(spec.dt * 1e9)), stamps
    return np.array([conv.action_from_twist(spec, m.twist) for m in applied[:STEPS]])


def test_the_evaluation_and_the_graph_apply_the_same_commands(ros):
    scenario = load_scenario(SCENARIO)
    assert scenario.warmup_steps == 5 and scenario.settings.seed == 0
    expected = evaluation_actions(scenario)
    got = graph_actions(ros, scenario)
    assert got.shape == expected.shape == (STEPS, 2)
    assert np.abs(expected[5:]).max() > 0.05   # planned commands, not only safe ones
    np.testing.assert_array_equal(got, expected)
