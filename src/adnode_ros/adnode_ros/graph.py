"""The node graphs ``adnode graph`` starts and the launch files describe: which executables,
with which params files from ``config/`` and which parameter overrides.

``adnode graph <name>`` is what ``ros2 launch adnode_ros <name>.launch.py`` does on a full ROS 2
install (the PyPI wheels have no launch system): every node runs as its own process in its own
process group (launching.py); Ctrl-C sends SIGINT to every group and waits for clean exits.
The launch files in ``launch/`` read :data:`GRAPHS`, so both start the same graph.

The Sphero graphs (``sphero`` on hardware, ``sim_sphero`` on the stand-in) have two drivers of
``/cmd_vel``: ``random`` (data collection: random_driver) and ``mppi`` (latent_inference +
mppi_planner over a trained model); ``driver`` picks one (default :data:`DEFAULT_DRIVER`).
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from adnode_ros.launching import NodeProcess

PACKAGE = "adnode_ros"
#: The source tree's config/ (editable installs and the repository).
SOURCE_CONFIG = Path(__file__).resolve().parents[1] / "config"
#: Wall seconds a stopped node gets to exit after SIGINT before SIGKILL.
STOP_TIMEOUT_S = 10.0
#: How often ``run_graph`` checks that every node is still running, s.
WATCH_PERIOD_S = 0.5
SIM_TIME = {"use_sim_time": True}
#: The Sphero BOLT's rates (DESIGN.md "Rates"): a 60 fps camera, a command every 4 frames.
SPHERO_FPS = 60.0
SPHERO_DT_S = 4 / 60
#: What the sphero graph records (no simulator topics; the texture labels, the driver's
#: battery and the camera).
SPHERO_TOPICS = ["/robot/odom", "/robot/pose", "/cmd_applied", "/cmd_vel", "/sim/env_factors",
                 "/robot/latent", "/sphero/battery", "/camera/image_raw", "/camera/camera_info"]
#: The Sphero stand-in's graph: one texture layout for the bridge, the labeler and the random
#: driver, and what it records (no camera frames: the estimated and true states).
SIM_SPHERO_LAYOUT = "bare_table"
#: Episodes of the collection graph, each from a random start (as `adnode collect sphero`).
SIM_SPHERO_EPISODE_STEPS = 100
SIM_SPHERO_TOPICS = ["/clock", "/robot/odom", "/robot/pose", "/cmd_applied", "/cmd_vel",
                     "/sim/ground_truth", "/sim/env_factors", "/robot/latent"]
#: Who drives /cmd_vel in a graph with a choice (the Sphero graphs): random_driver (data
#: collection) or latent_inference + mppi_planner (a trained model).
DRIVERS = ("random", "mppi")
DEFAULT_DRIVER = "random"
#: The Sphero graphs' planner: the MPPI preset (Table 4's goal task) and the node's own file.
SPHERO_PLANNER_FILES = ("mppi_sphero_goal.yaml", "mppi_planner_sphero.yaml")
#: Fast DDS profile with a shared-memory segment that holds camera frames (see the file).
FASTDDS_PROFILE = "fastdds_graph.xml"
FASTDDS_PROFILE_ENV = "FASTRTPS_DEFAULT_PROFILES_FILE"


@dataclass(frozen=True)
class GraphNode:
    """One node of a graph: its executable, params files (names in config/) and overrides."""

    executable: str
    params_files: tuple[str, ...]
    params: Mapping[str, Any] = field(default_factory=dict)
    #: Started only when the graph records a bag.
    recorder: bool = False
    #: Started only with this driver of /cmd_vel (:data:`DRIVERS`); "" = always.
    driver: str = ""


GRAPHS: dict[str, tuple[GraphNode, ...]] = {
    "sim_diffdrive": (
        GraphNode("sim_bridge", ("sim_bridge.yaml",)),
        GraphNode("camera_blob_tracker", ("camera_blob_tracker.yaml",), SIM_TIME),
        GraphNode("state_estimator", ("state_estimator.yaml",), SIM_TIME),
        GraphNode("latent_inference", ("latent_inference.yaml",), SIM_TIME),
        GraphNode("mppi_planner", ("mppi_diffdrive_goal.yaml", "mppi_planner_diffdrive.yaml"),
                  SIM_TIME),
        GraphNode("bag_recorder", ("bag_recorder.yaml",), SIM_TIME, recorder=True),
    ),
    "sim_quadrotor": (
        GraphNode("sim_bridge", ("sim_bridge_quadrotor.yaml",)),
        GraphNode("latent_inference", ("latent_inference_quadrotor.yaml",), SIM_TIME),
        GraphNode("mppi_planner", ("mppi_quadrotor.yaml", "mppi_planner_quadrotor.yaml"),
                  SIM_TIME),
        GraphNode("bag_recorder", ("bag_recorder_quadrotor.yaml",), SIM_TIME, recorder=True),
    ),
    # The real Sphero BOLT: wall clock, live camera, sphero_driver in place of sim_bridge;
    # texture_labeler labels /robot/pose from the hand-labelled layout of your table (its
    # `layout` parameter). Driver random: random_driver collects data; driver mppi: latent +
    # realtime planner over models/sphero/adnode_p2 (or --model).
    "sphero": (
        GraphNode("sphero_driver", ("sphero_driver.yaml",)),
        GraphNode("camera_driver", ("camera_driver.yaml",), {"fps": SPHERO_FPS}),
        GraphNode("camera_blob_tracker", ("camera_blob_tracker.yaml",)),
        GraphNode("state_estimator", ("state_estimator.yaml",),
                  {"mode": "live", "fps": SPHERO_FPS, "control_dt_s": SPHERO_DT_S}),
        GraphNode("texture_labeler", ("texture_labeler.yaml",)),
        GraphNode("random_driver", ("random_driver.yaml",), driver="random"),
        GraphNode("latent_inference", ("latent_inference_sphero.yaml",), driver="mppi"),
        GraphNode("mppi_planner", SPHERO_PLANNER_FILES, {"mode": "realtime"}, driver="mppi"),
        GraphNode("bag_recorder", ("bag_recorder_sphero.yaml",), {"topics": SPHERO_TOPICS},
                  recorder=True),
    ),
    # The Sphero stand-in in lock-step: the camera pipeline's /robot/odom drives random_driver
    # (driver random: data collection) or latent_inference + mppi_planner (driver mppi: what
    # `adnode eval sphero` runs); texture_labeler labels /robot/pose (the bridge publishes no
    # env factors for the sphero); a bag trains `adnode train sphero --state-topic /robot/odom`.
    # The recorder subscribes as it discovers the topics (~1.5 s): the first steps may be lost.
    "sim_sphero": (
        GraphNode("sim_bridge", ("sim_bridge_sphero.yaml",),
                  {"layout": SIM_SPHERO_LAYOUT, "episode_steps": SIM_SPHERO_EPISODE_STEPS}),
        GraphNode("camera_blob_tracker", ("camera_blob_tracker.yaml",), SIM_TIME),
        GraphNode("state_estimator", ("state_estimator.yaml",),
                  {**SIM_TIME, "fps": SPHERO_FPS, "control_dt_s": SPHERO_DT_S}),
        GraphNode("texture_labeler", ("texture_labeler.yaml",),
                  {**SIM_TIME, "layout": SIM_SPHERO_LAYOUT}),
        GraphNode("random_driver", ("random_driver.yaml",),
                  {**SIM_TIME, "layout": SIM_SPHERO_LAYOUT}, driver="random"),
        GraphNode("latent_inference", ("latent_inference_sphero.yaml",), SIM_TIME,
                  driver="mppi"),
        GraphNode("mppi_planner", SPHERO_PLANNER_FILES, SIM_TIME, driver="mppi"),
        GraphNode("bag_recorder", ("bag_recorder_sphero.yaml",),
                  {**SIM_TIME, "topics": SIM_SPHERO_TOPICS}, recorder=True),
    ),
}


def parse_node_params(items: Sequence[str]) -> dict[str, list[str]]:
    """``NODE=FILE`` items (``adnode graph --node-params``) as {node: [files]}; ValueError
    naming a malformed item."""
    out: dict[str, list[str]] = {}
    for item in items:
        node, sep, path = item.partition("=")
        if not sep or not node or not path:
            raise ValueError(f"--node-params {item!r}: expected NODE=FILE, e.g. "
                             "camera_blob_tracker=my_tracker.yaml")
        out.setdefault(node, []).append(path)
    return out


def config_dir() -> Path:
    """config/ of the source tree, else share/adnode_ros/config of an installed package."""
    if SOURCE_CONFIG.is_dir():
        return SOURCE_CONFIG
    from ament_index_python.packages import get_package_share_directory
    return Path(get_package_share_directory(PACKAGE)) / "config"


def graph_env(env: Mapping[str, str] | None = None) -> dict[str, str]:
    """Environment additions of a graph's processes: ``env``, plus the Fast DDS profile
    unless the caller or the user's environment names one."""
    out = dict(env or {})
    if FASTDDS_PROFILE_ENV not in out and FASTDDS_PROFILE_ENV not in os.environ:
        out[FASTDDS_PROFILE_ENV] = str(config_dir() / FASTDDS_PROFILE)
    return out


def has_driver_choice(name: str) -> bool:
    """Whether graph ``name`` has nodes that run with one driver only (the Sphero graphs)."""
    return any(n.driver for n in GRAPHS.get(name, ()))


def graph_nodes(name: str, record: bool = False, driver: str | None = None
                ) -> tuple[GraphNode, ...]:
    """The nodes of graph ``name``: the recorder only with ``record``, driver-specific nodes
    only for ``driver`` (:data:`DRIVERS`; None = :data:`DEFAULT_DRIVER`)."""
    if name not in GRAPHS:
        raise ValueError(f"unknown graph {name!r}; choose one of {', '.join(GRAPHS)}")
    if driver is not None and driver not in DRIVERS:
        raise ValueError(f"unknown driver {driver!r}; choose one of {', '.join(DRIVERS)}")
    if driver is not None and not has_driver_choice(name):
        raise ValueError(f"graph {name} has no driver choice (the Sphero graphs have)")
    chosen = driver or DEFAULT_DRIVER
    return tuple(n for n in GRAPHS[name] if (record or not n.recorder)
                 and n.driver in ("", chosen))


def start_graph(name: str, log_dir: Path, overrides: Mapping[str, Mapping[str, Any]] = {},
                record: bool = False, env: Mapping[str, str] | None = None,
                driver: str | None = None,
                params_files: Mapping[str, Sequence[str | Path]] = {}) -> list[NodeProcess]:
    """Start every node of graph ``name`` as a process, logs in ``log_dir/<node>.log``.

    ``overrides`` maps an executable to ``-p`` parameters that win over its params files
    (e.g. ``{"sim_bridge": {"initial_state": [...]}}``); ``params_files`` maps an executable to
    further params files read after the graph's own (yours: a calibrated tracker, your robot's
    driver settings); a key naming no node of the graph is an error, and so is a missing file;
    ``driver`` as in :func:`graph_nodes`. Returns the processes in start order.
    """
    nodes = graph_nodes(name, record, driver)
    unknown = (set(overrides) | set(params_files)) - {n.executable for n in nodes}
    if unknown:
        raise ValueError(f"graph {name} has no node(s) {', '.join(sorted(unknown))}")
    missing = [str(f) for files in params_files.values() for f in files if not Path(f).is_file()]
    if missing:
        raise ValueError(f"params file(s) not found: {', '.join(missing)}")
    cfg = config_dir()
    log_dir.mkdir(parents=True, exist_ok=True)
    env = graph_env(env)
    started: list[NodeProcess] = []
    try:
        for node in nodes:
            files = [cfg / f for f in node.params_files]
            files += [Path(f) for f in params_files.get(node.executable, ())]
            started.append(NodeProcess(node.executable,
                                       {**node.params, **overrides.get(node.executable, {})},
                                       log_dir=log_dir, env=env, params_file=files))
    except BaseException:
        stop_graph(started)
        raise
    return started


def stop_graph(processes: list[NodeProcess], timeout: float = STOP_TIMEOUT_S) -> dict[str, int]:
    """SIGINT (Ctrl-C) to every node's process group once, then wait for all of them;
    SIGKILL whatever still runs after ``timeout`` s. Returns each node's exit code.

    One SIGINT only: a second one would interrupt a node's clean shutdown (saving a bag or
    an adapted checkpoint)."""
    for proc in processes:
        if proc.proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.proc.pid, signal.SIGINT)
    deadline = time.monotonic() + timeout
    for proc in processes:
        try:
            proc.proc.wait(max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.proc.pid, signal.SIGKILL)
            proc.proc.wait()
    return {proc.node: proc.proc.returncode for proc in processes}


def run_graph(name: str, log_dir: Path, overrides: Mapping[str, Mapping[str, Any]] = {},
              record: bool = False, driver: str | None = None,
              params_files: Mapping[str, Sequence[str | Path]] = {}) -> int:
    """Start graph ``name`` and run it until Ctrl-C or until a node exits; then stop every
    node. Returns 0 when every node exited cleanly."""
    processes = start_graph(name, log_dir, overrides, record, driver=driver,
                            params_files=params_files)
    print(f"graph {name}: started " + ", ".join(f"{p.node} (pid {p.proc.pid})"
                                               for p in processes)
          + f"; logs in {log_dir}; Ctrl-C stops it")
    failed = ""
    try:
        while not failed:
            time.sleep(WATCH_PERIOD_S)
            failed = next((p.node for p in processes if p.proc.poll() is not None), "")
    except KeyboardInterrupt:
        pass
    codes = stop_graph(processes)
    if failed:
        print(f"graph {name}: {failed} exited with {codes[failed]}; see "
              f"{log_dir / (failed + '.log')}")
    for proc in processes:   # the one-line errors of every node that stopped with one
        errors = [line for line in proc.log_path.read_text(errors="replace").splitlines()
                  if line.startswith("error:")] if proc.log_path.is_file() else []
        if errors:
            print(f"graph {name}: {proc.node}: {errors[-1]}")
    print("graph " + name + ": stopped; exit codes " +
          ", ".join(f"{n} {c}" for n, c in codes.items()))
    return 0 if not failed and all(c == 0 for c in codes.values()) else 1


def launch_description(name: str):
    """The ``launch.LaunchDescription`` of graph ``name`` for ``ros2 launch`` (full ROS 2
    installs only: imports launch and launch_ros). Argument ``record:=true`` adds the
    recorder, ``driver:=random|mppi`` picks the Sphero graphs' driver; the Fast DDS profile is
    set as :func:`graph_env` sets it."""
    from launch import LaunchDescription
    from launch.actions import DeclareLaunchArgument, SetEnvironmentVariable
    from launch.conditions import IfCondition
    from launch.substitutions import (
        EnvironmentVariable,
        EqualsSubstitution,
        LaunchConfiguration,
    )
    from launch_ros.actions import Node

    cfg = config_dir()
    actions = [
        DeclareLaunchArgument("record", default_value="false",
                              description="also run bag_recorder (bags/<date>)"),
        SetEnvironmentVariable(FASTDDS_PROFILE_ENV, EnvironmentVariable(
            FASTDDS_PROFILE_ENV, default_value=str(cfg / FASTDDS_PROFILE))),
    ]
    if has_driver_choice(name):
        actions.append(DeclareLaunchArgument("driver", default_value=DEFAULT_DRIVER,
                                             choices=list(DRIVERS),
                                             description="who drives /cmd_vel: random_driver "
                                             "(data collection) or mppi (latent + planner)"))
    for node in GRAPHS[name]:
        condition = None
        if node.recorder:
            condition = IfCondition(LaunchConfiguration("record"))
        elif node.driver:
            condition = IfCondition(EqualsSubstitution(LaunchConfiguration("driver"),
                                                       node.driver))
        actions.append(Node(
            package=PACKAGE, executable=node.executable, name=node.executable, output="screen",
            parameters=[str(cfg / f) for f in node.params_files] + [dict(node.params)],
            condition=condition))
    return LaunchDescription(actions)
