"""Process faults in the running diff-drive graph (lock-step, one endless episode): ``kill -9``
of the planner, then of the latent node, each restarted a few seconds later. The other nodes
keep running throughout; while the planner is dead the bridge waits (lock-step: no step is
applied twice or skipped), while the latent node is dead the planner's watchdog answers each
step with the safe command, and after each restart the loop plans again. Every step is applied
exactly once, 40 ms apart. Recovery times (wall s) are printed (docs/reliability.md)."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy
from adnode_ros.dynamics import CheckpointError, load_model
from adnode_ros.graph import (
    FASTDDS_PROFILE_ENV,
    FASTDDS_UDP_LOOPBACK_PROFILE,
    GRAPHS,
    config_dir,
    graph_env,
    start_graph,
    stop_graph,
)
from adnode_ros.launching import NodeProcess
from ros_testing import CommandProbe

REPO = Path(__file__).resolve().parents[2]
MODEL = REPO / "models/diffdrive/adnode_p2"
STEP_NS = 40_000_000
LOCKSTEP_WAIT_S = 0.25
#: Steps driven before the first kill, and after each restart before the next fault.
STEPS_BETWEEN = 15
DEAD_S = 3.0
#: Wall seconds a restarted node may take to load (torch, the checkpoint) and match.
RESTART_TIMEOUT_S = 90.0
OVERRIDES = {
    "sim_bridge": {"camera_width": 320, "camera_height": 240, "lockstep_wait_s": LOCKSTEP_WAIT_S,
                   "initial_state": [0.8, 0.4, 3.0, 0.0, 0.0, 0.0], "episode_steps": 0},
    "latent_inference": {"model_path": str(MODEL)},
    "mppi_planner": {"model_path": str(MODEL), "lockstep_wait_s": LOCKSTEP_WAIT_S,
                     "num_samples": 128, "publish_planned_path": False},
}


def restart(name: str, log_dir: Path, env: dict[str, str]) -> NodeProcess:
    node = next(n for n in GRAPHS["sim_diffdrive"] if n.executable == name)
    return NodeProcess(name, {**node.params, **OVERRIDES[name]}, log_dir=log_dir, env=env,
                       params_file=[config_dir() / f for f in node.params_files])


def test_killing_and_restarting_the_planner_and_the_latent_node(tmp_path, domain):
    try:
        load_model(MODEL, robot="diffdrive")
    except CheckpointError as exc:
        pytest.skip(f"the shipped checkpoint does not load with this code: {exc}")
    # UDP on loopback, no shared memory: a kill -9'd Fast DDS participant leaves its shared-
    # memory segments and port locks behind (eProsima/Fast-DDS#1144, #5469); in one CI run a
    # node started after such a kill then hung in its teardown. The faults tested here are the
    # nodes', over the transport a split graph uses between hosts.
    env = graph_env({"ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET",
                     FASTDDS_PROFILE_ENV: str(config_dir() / FASTDDS_UDP_LOOPBACK_PROFILE)})
    os.environ.update(env)   # the probe's participant too (before rclpy.init)
    rclpy.init()
    probe = CommandProbe("restart_probe")
    # one process per node (adnode graph --separate): the faults tested are single nodes'
    procs = start_graph("sim_diffdrive", tmp_path, OVERRIDES, env=env, compose=False)
    by_name = {p.node: p for p in procs}
    logs = ", ".join(str(tmp_path / f"{p.node}.log") for p in procs)
    recovery: dict[str, float] = {}
    (tmp_path / "restarted").mkdir()
    try:
        assert probe.spin_until(lambda: len(probe.applied) >= STEPS_BETWEEN, 180.0), \
            f"the graph did not start stepping; logs {logs}"
        for name in ("mppi_planner", "latent_inference"):
            victim = by_name[name]
            os.killpg(victim.proc.pid, signal.SIGKILL)
            assert victim.wait(10) == -signal.SIGKILL
            killed = time.monotonic()
            probe.spin_for(DEAD_S)
            others = [p for p in by_name.values() if p is not victim]
            assert all(p.proc.poll() is None for p in others), \
                {p.node: p.proc.returncode for p in others}
            dead_steps = [a for at, _, a in probe.applied if at > killed + 0.5]
            if name == "mppi_planner":   # lock-step: the bridge waits for a command
                assert not dead_steps, dead_steps
            else:   # the watchdog answers each step with the safe command
                assert len(dead_steps) >= 2 and all(a == (0.0, 0.0) for a in dead_steps)
            restarted = time.monotonic()
            by_name[name] = restart(name, tmp_path / "restarted", env)
            assert probe.spin_until(lambda t=restarted: probe.planned_after(t) is not None
                                    and probe.steps_after(t) >= STEPS_BETWEEN,
                                    RESTART_TIMEOUT_S), \
                f"no planned steps after restarting {name}; logs in {tmp_path}"
            recovery[name] = probe.planned_after(restarted) - restarted
            assert by_name[name].proc.poll() is None
        probe.spin_for(0.5)
    finally:
        codes = stop_graph(list(by_name.values()))
        probe.close()
        rclpy.try_shutdown()
    assert all(code == 0 for code in codes.values()), (codes, {
        name: by_name[name].log_tail(30) for name, code in codes.items() if code != 0})
    stamps = [s for _, s, _ in probe.applied]
    # every step applied exactly once and none skipped, through both faults
    assert np.all(np.diff(stamps) == STEP_NS), np.unique(np.diff(stamps))
    print(f"\nrestarts: {len(stamps)} steps applied once each, 40 ms apart; first planned "
          f"command {recovery['mppi_planner']:.1f} s after restarting the planner, "
          f"{recovery['latent_inference']:.1f} s after restarting the latent node (process "
          f"start, imports and model load included)")
