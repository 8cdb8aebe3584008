"""The diff-drive graph split over two hosts (issue 20): ``adnode graph sim_diffdrive --part
robot`` (sim_bridge, camera_blob_tracker, state_estimator, bag_recorder) and ``--part planner``
(latent_inference, mppi_planner) as two separate ``adnode graph`` processes, each its own
process group, joined by DDS. A seeded lock-step goal episode gives exactly the ``/cmd_applied``
sequence (stamps and actions, as recorded by the robot part's bag) and the ground-truth states
of the single-host graph (``adnode graph sim_diffdrive``, the same params files):

* on one host with shared memory disabled (config/fastdds_udp_loopback.xml: UDPv4 on
  127.0.0.1 only; no node process maps a Fast DDS shared-memory segment): always runs;
* in two Linux network namespaces joined by a veth pair (each with a default route on it, as
  a LAN host has), discovery by multicast and ROS_STATIC_PEERS (config/graph_two_hosts.env's
  settings), the graph's own profile (config/fastdds_graph.xml) in both: the messages
  cross the veth, and less than one camera frame per step does (the camera stays on the robot
  side). Needs root and ``ip`` (iproute2); skips elsewhere.
"""

from __future__ import annotations

import json
import os
import random
import re
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import yaml
from adnode_ros.data.bag_io import BagReader
from adnode_ros.graph import FASTDDS_UDP_LOOPBACK_PROFILE, config_dir
from adnode_ros.launching import ros_value
from ros_testing import free_domain, wait_for_log

REPO = Path(__file__).resolve().parents[2]
MODEL = str(REPO / "models/diffdrive/adnode_p2")
STEPS = 30
SEED = 3
START = (1.0, 0.5, 1.5707963267948966)
GOAL = (0.0, 0.0)
CAMERA = (320, 240)
LOCKSTEP_WAIT_S = 1.0
#: The model's history length: the first M steps are warm-up.
HISTORY_M = 5
#: Wall seconds a goal run may take, start-up included (a loaded 2-core machine).
RUN_TIMEOUT_S = 240.0
STOP_TIMEOUT_S = 90.0
NODE_PARAMS = {
    "sim_bridge": {"field": "radial", "seed": SEED, "initial_state": [*START, 0.0, 0.0, 0.0],
                   "episode_steps": STEPS, "episodes": 1, "lockstep_wait_s": LOCKSTEP_WAIT_S,
                   "camera_width": CAMERA[0], "camera_height": CAMERA[1],
                   # the monitor decides the run from every step's ground truth: the bridge
                   # waits until it has matched it (discovery over UDP can take seconds)
                   "wait_for_subscribers": ["latent_inference", "goal_monitor"]},
    "latent_inference": {"model_path": MODEL},
    "mppi_planner": {"model_path": MODEL, "warmup_seed": SEED, "task": "goal",
                     "goal": list(GOAL), "lockstep_wait_s": LOCKSTEP_WAIT_S},
}
PART_NODES = {None: tuple(NODE_PARAMS), "robot": ("sim_bridge",),
              "planner": ("latent_inference", "mppi_planner")}
STARTED = re.compile(r"^graph sim_diffdrive(?: \(\w+ part\))?: started (.*?); logs in",
                     re.MULTILINE)
SHM_SEGMENT = "/dev/shm/fastrtps_"


@dataclass
class Host:
    """Where one part runs: its command prefix (``ip netns exec NS``) and environment."""

    prefix: list[str]
    env: dict[str, str]


@dataclass(frozen=True)
class Episode:
    """What one goal run gave: ``/cmd_applied`` as (stamp ns, u_forward, u_turn) rows in bag
    order, the monitor's ground-truth states [T, nx] and every node's pid (by part)."""

    applied: list[tuple[int, float, float]]
    states: np.ndarray
    pids: dict[str, dict[str, int]]
    #: The first step with a complete latent history (M = 5 when no pair was lost).
    history_from: int


def write_node_params(folder: Path) -> dict[str, Path]:
    """One params file per node holding this test's settings (read after the graph's own)."""
    folder.mkdir(parents=True, exist_ok=True)
    out = {}
    for node, params in NODE_PARAMS.items():
        out[node] = folder / f"{node}.yaml"
        out[node].write_text(yaml.safe_dump({node: {"ros__parameters": params}}))
    return out


def applied_commands(bag: Path) -> list[tuple[int, float, float]]:
    with BagReader(bag) as reader:
        return [(1_000_000_000 * m.header.stamp.sec + m.header.stamp.nanosec,
                 m.twist.linear.x, m.twist.angular.z)
                for _, _, m in reader.messages(["/cmd_applied"])]


def _stop(proc: subprocess.Popen, timeout: float) -> None:
    """SIGINT to the process group (Ctrl-C of that ``adnode graph``), SIGKILL if it hangs."""
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGINT)
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


def _log_tail(path: Path, lines: int = 15) -> str:
    return "\n".join(path.read_text(errors="replace").splitlines()[-lines:]) \
        if path.exists() else ""


#: The last line each planner-part node logs once constructed (subscriptions made).
UP_LINES = {"latent_inference": "online learning", "mppi_planner": "waiting for the first"}


def wait_until_up(log_dir: Path, proc: subprocess.Popen, log: Path) -> None:
    deadline = time.monotonic() + RUN_TIMEOUT_S
    exited = lambda: "" if proc.poll() is None else \
        f"the planner part exited:\n{_log_tail(log)}"   # noqa: E731
    for node, line in UP_LINES.items():   # in the part's node container's log (the default)
        assert wait_for_log(log_dir / "node_container.log", rf"\[{node}\]: .*{line}",
                            deadline - time.monotonic(), exited, poll_s=0.2, regex=True), \
            f"the planner part did not come up; logs {log_dir}"


def history_complete_from(bag: Path) -> int:
    """The first stamp's step (40 ms) whose /robot/latent says the history is complete."""
    with BagReader(bag) as reader:
        return min(round((1_000_000_000 * m.header.stamp.sec + m.header.stamp.nanosec) / 4e7)
                   for _, _, m in reader.messages(["/robot/latent"]) if m.position[-1] == 1.0)


def goal_episode(out: Path, parts: dict[str | None, Host], monitor: Host,
                 graph_args: tuple[str, ...] = ()) -> Episode:
    """One lock-step goal episode: each part (None: the whole graph) started as its own
    ``adnode graph`` process group (with ``graph_args``) on its host, the goal_monitor beside
    the robot part. The planner part is stopped first, the robot part (its recorder last)
    after it."""
    files = write_node_params(out / "params")
    bag = out / "bag"
    record = out / "goal_run.npz"
    monitor_cmd = [*monitor.prefix, sys.executable, "-m", "adnode_ros.nodes.goal_monitor",
                   "--ros-args"]
    for key, value in {"goal": list(GOAL), "tolerance_m": 0.01, "max_steps": STEPS,
                       "record_path": str(record)}.items():
        monitor_cmd += ["-p", f"{key}:={ros_value(value)}"]
    procs: dict[str | None, subprocess.Popen] = {}
    logs: dict[str | None, Path] = {}
    started = time.monotonic()
    mon_log = out / "goal_monitor.log"
    try:
        with open(mon_log, "w") as log:
            mon = subprocess.Popen(monitor_cmd, stdout=log, stderr=subprocess.STDOUT,
                                   env={**os.environ, **monitor.env}, start_new_session=True)
        # the planner part first, up before the robot part starts (as on two hosts, where the
        # workstation waits for the robot): a bridge stepping before it has matched the latent
        # node's /cmd_applied subscription loses step 0's pair from the latent's history
        for part in sorted(parts, key=lambda p: p != "planner"):
            if part == "robot" and "planner" in procs:
                wait_until_up(out / "logs_planner", procs["planner"], logs["planner"])
            cmd = [*parts[part].prefix, sys.executable, "-m", "adnode_ros.cli", "graph",
                   "sim_diffdrive", "--log-dir", str(out / f"logs_{part or 'all'}")]
            cmd += ["--part", part] if part else []
            cmd += graph_args
            cmd += ["--record", str(bag)] if part in (None, "robot") else []
            for node in PART_NODES[part]:
                cmd += ["--node-params", f"{node}={files[node]}"]
            logs[part] = out / f"graph_{part or 'all'}.log"
            with open(logs[part], "w") as log:
                procs[part] = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT,
                                               env={**os.environ, **parts[part].env},
                                               start_new_session=True)
        while mon.poll() is None:
            dead = [p for p, proc in procs.items() if proc.poll() is not None]
            assert not dead, f"part {dead[0]} exited early:\n{_log_tail(logs[dead[0]])}"
            assert time.monotonic() - started < RUN_TIMEOUT_S, \
                f"the goal run was not decided in {RUN_TIMEOUT_S} s (the monitor missed " \
                f"steps?); logs in {out}"
            time.sleep(0.5)
        assert mon.returncode == 0, _log_tail(mon_log)
        pids = {}
        for part, path in logs.items():
            found = STARTED.search(path.read_text())
            assert found, _log_tail(path)
            pids[str(part)] = {name: int(pid) for name, pid in
                               re.findall(r"(\w+) \(pid (\d+)\)", found.group(1))}
            assert all(Path(f"/proc/{pid}").exists() for pid in pids[str(part)].values())
        shm = {f"{part} {name}": sum(SHM_SEGMENT in line for line in
                                     Path(f"/proc/{pid}/maps").read_text().splitlines())
               for part, per_part in pids.items() for name, pid in per_part.items()}
        (out / "shm_segments.json").write_text(json.dumps(shm))
    finally:
        for part in sorted(procs, key=lambda p: p != "planner"):
            _stop(procs[part], STOP_TIMEOUT_S)
        _stop(mon, 10.0)
    for part, proc in procs.items():
        assert proc.returncode == 0, f"part {part}: exit {proc.returncode}\n" \
            f"{_log_tail(logs[part])}"
    run = np.load(record)
    return Episode(applied_commands(bag), run["states_0"], pids, history_complete_from(bag))


def check_episode(split: Episode, single: Episode) -> None:
    """Every step applied once, as on one host: the same /cmd_applied rows, bit for bit."""
    # no (state, action) pair lost to the latent node in either run (M = 5 warm-up steps)
    assert (single.history_from, split.history_from) == (HISTORY_M, HISTORY_M), \
        "a /cmd_applied of the first steps did not reach the latent node (single host, split)"
    stamps = [s for s, _, _ in single.applied]
    assert len(single.applied) == STEPS, len(single.applied)
    assert np.all(np.diff(stamps) == 40_000_000), stamps
    assert split.applied == single.applied, next(
        (i, a, b) for i, (a, b) in enumerate(zip(split.applied, single.applied)) if a != b) \
        if len(split.applied) == len(single.applied) else (len(split.applied), STEPS)
    assert np.array_equal(split.states, single.states)


@pytest.fixture(scope="module")
def single_host(tmp_path_factory) -> Episode:
    """The reference: the whole graph in one ``adnode graph``, one process per node
    (``--separate``; shared memory, localhost)."""
    out = tmp_path_factory.mktemp("single_host")
    domain = free_domain(random.Random(f"{os.getpid()}-split-single"))
    env = {"ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    return goal_episode(out, {None: Host([], env)}, Host([], env), graph_args=("--separate",))


def test_split_graph_over_udp_on_loopback_equals_the_single_host_graph(single_host, tmp_path):
    domain = free_domain(random.Random(f"{os.getpid()}-split-loopback"))
    # SUBNET, not LOCALHOST: with LOCALHOST rmw_fastrtps adds its own shared-memory transport
    # (see the profile); the profile binds every socket to 127.0.0.1
    env = {"ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET",
           "FASTRTPS_DEFAULT_PROFILES_FILE": str(config_dir() / FASTDDS_UDP_LOOPBACK_PROFILE)}
    split = goal_episode(tmp_path, {"robot": Host([], dict(env)),
                                    "planner": Host([], dict(env))}, Host([], dict(env)))
    # each part's pipeline nodes in its own node container (the tracker and estimator; the
    # latent node and planner)
    assert set(split.pids["robot"]) == {"sim_bridge", "node_container", "bag_recorder"}
    assert set(split.pids["planner"]) == {"node_container"}
    shm = json.loads((tmp_path / "shm_segments.json").read_text())
    assert not any(shm.values()), f"shared memory in use: {shm}"
    check_episode(split, single_host)


def test_the_graph_with_its_pipeline_in_one_container_equals_the_single_host_graph(
        single_host, tmp_path):
    """``adnode graph`` (the default): tracker, estimator, latent and planner in one node
    container (one process, one executor) apply the same commands as one process per node."""
    domain = free_domain(random.Random(f"{os.getpid()}-composed"))
    env = {"ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    composed = goal_episode(tmp_path, {None: Host([], env)}, Host([], env))
    assert set(composed.pids["None"]) == {"sim_bridge", "node_container", "bag_recorder"}
    logs = tmp_path / "logs_all"
    log = (logs / "node_container.log").read_text()
    assert "[latent_inference]" in log and "[mppi_planner]" in log, log
    assert not any((logs / f"{node}.log").exists() for node in (
        "camera_blob_tracker", "state_estimator", "latent_inference", "mppi_planner"))
    check_episode(composed, single_host)


# -- two network namespaces -----------------------------------------------------------------
def _ip(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["ip", *args], capture_output=True, text=True, check=False)


@dataclass(frozen=True)
class Namespaces:
    robot: str
    planner: str
    robot_if: str
    planner_if: str
    robot_ip: str = "10.231.7.1"
    planner_ip: str = "10.231.7.2"


@pytest.fixture()
def namespaces() -> Iterator[Namespaces]:
    """Two network namespaces (loopback up in each) joined by a veth pair, removed afterwards
    whatever happens (deleting a namespace deletes its end of the pair)."""
    tag = f"{os.getpid() % 100000}"
    ns = Namespaces(f"adn{tag}r", f"adn{tag}p", f"adr{tag}", f"adp{tag}")
    try:
        made = _ip("netns", "add", ns.robot)
        if made.returncode != 0:
            pytest.skip(f"ip netns add failed: {made.stderr.strip()}")
        steps = [("netns", "add", ns.planner),
                 ("link", "add", ns.robot_if, "type", "veth", "peer", "name", ns.planner_if),
                 ("link", "set", ns.robot_if, "netns", ns.robot),
                 ("link", "set", ns.planner_if, "netns", ns.planner),
                 ("-n", ns.robot, "addr", "add", f"{ns.robot_ip}/24", "dev", ns.robot_if),
                 ("-n", ns.planner, "addr", "add", f"{ns.planner_ip}/24", "dev", ns.planner_if),
                 ("-n", ns.robot, "link", "set", "lo", "up"),
                 ("-n", ns.planner, "link", "set", "lo", "up"),
                 ("-n", ns.robot, "link", "set", ns.robot_if, "up"),
                 ("-n", ns.planner, "link", "set", ns.planner_if, "up"),
                 # a default route, as a host on a LAN has: multicast discovery (and its
                 # loop-back to the nodes of the same host) goes out on the veth
                 ("-n", ns.robot, "route", "add", "default", "dev", ns.robot_if),
                 ("-n", ns.planner, "route", "add", "default", "dev", ns.planner_if)]
        for step in steps:
            done = _ip(*step)
            assert done.returncode == 0, f"ip {' '.join(step)}: {done.stderr.strip()}"
        yield ns
    finally:
        for name in (ns.robot, ns.planner):
            _ip("netns", "del", name)
        _ip("link", "del", ns.robot_if)   # only if it never moved into a namespace
        assert ns.robot not in _ip("netns", "list").stdout


def veth_bytes(netns: str, dev: str) -> tuple[int, int]:
    """(received, sent) bytes of ``dev`` in ``netns``."""
    stats = json.loads(_ip("-n", netns, "-j", "-s", "link", "show", "dev", dev).stdout)
    return stats[0]["stats64"]["rx"]["bytes"], stats[0]["stats64"]["tx"]["bytes"]


@pytest.mark.skipif(os.geteuid() != 0,
                    reason="network namespaces need root (ip netns add); CI runs as root")
@pytest.mark.skipif(shutil.which("ip") is None,
                    reason="no `ip` command (iproute2; scripts/setup.sh installs it as root)")
def test_split_graph_in_two_network_namespaces_equals_the_single_host_graph(
        single_host, namespaces, tmp_path):
    ns = namespaces
    domain = free_domain(random.Random(f"{os.getpid()}-split-netns"))
    base = {"ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET",
            "FASTRTPS_DEFAULT_PROFILES_FILE": str(config_dir() / "fastdds_graph.xml")}
    robot = Host(["ip", "netns", "exec", ns.robot],
                 {**base, "ROS_STATIC_PEERS": ns.planner_ip})
    planner = Host(["ip", "netns", "exec", ns.planner],
                   {**base, "ROS_STATIC_PEERS": ns.robot_ip})
    split = goal_episode(tmp_path, {"robot": robot, "planner": planner}, robot)
    received, sent = veth_bytes(ns.planner, ns.planner_if)
    frame_bytes = CAMERA[0] * CAMERA[1] * 3
    print(f"planner namespace: received {received} B, sent {sent} B over the veth "
          f"({STEPS} steps; one {CAMERA[0]}x{CAMERA[1]} frame is {frame_bytes} B)")
    # odometry, clock, applied commands and env factors reached the planner over the veth,
    # latents and commands came back; the camera stayed on the robot's side
    assert received > 0 and sent > 0
    assert received < STEPS * frame_bytes, received
    check_episode(split, single_host)
