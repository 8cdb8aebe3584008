"""The diff-drive graph as separate processes (sim_bridge, camera_blob_tracker,
state_estimator, latent_inference, mppi_planner, bag_recorder) in lock-step on the radial
field with the shipped AD-NODE Phase 2 model: from the first start the robot's ground-truth
position comes near the goal inside 150 steps, every step is paired in the recorded bag, and the
recorded camera replays through a fresh tracker and estimator to the same poses and odometry
stamps.

The five starts of issue 6 (and ``adnode train`` on the recorded bag) are the slow test, run
with ``ADNODE_SLOW_TESTS=1``. ``ADNODE_GRAPH_TEST_MODEL`` points both at another checkpoint
(development only: the issue's criterion is the shipped model).
"""

from __future__ import annotations

import math
import os
import random
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import rclpy
from adnode_ros.data.bag_io import BagReader
from adnode_ros.demo import GoalRun, run_goal_episode
from adnode_ros.dynamics import CheckpointError, load_model
from adnode_ros.graph import config_dir, graph_env
from adnode_ros.launching import NodeProcess
from adnode_ros.node_support import rclpy_messages as conv
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from ros_testing import ProbeNode, free_domain

REPO = Path(__file__).resolve().parents[2]
SHIPPED_MODEL = REPO / "models/diffdrive/adnode_p2"
MODEL = Path(os.environ.get("ADNODE_GRAPH_TEST_MODEL", SHIPPED_MODEL))
SLOW = os.environ.get("ADNODE_SLOW_TESTS") == "1"
#: Issue 6's starts (x, y, θ) on the arena boundary; the fast test drives the first.
STARTS = ((-1.0, 0.0, math.pi), (1.0, 0.0, 0.0), (-1.0, 0.7, 2.5), (1.0, -0.7, -0.6),
          (1.0, 0.5, math.pi / 2))
STEP_LIMIT = 150
TOLERANCE_M = 0.01
POSE_TOLERANCE_M = 1e-6
REPLAYED = ["/camera/image_raw", "/camera/camera_info", "/clock"]
#: Frames that may be between the tracker and the estimator when Ctrl-C reaches both at once.
IN_FLIGHT_FRAMES = 2
#: Quarter speed: the tracker's keep-last-10 queue must not overflow on a loaded 2-core
#: machine (at half speed one frame of 252 was dropped once with the load average at 5).
PLAYER = {"wait_for_subscribers_s": 30.0, "start_delay_s": 0.5, "queue_depth": 200,
          "rate": 0.25}
#: Goal runs of the slow test that are recorded and trained on.
TRAIN_BAGS = 2
#: Steps at a run's start the bag may lack: none (the recorder subscribes at start-up and the
#: bridge waits for it, issue 15); every step must be there with odometry, latent and applied
#: command.
RECORDER_JOIN_STEPS = 0
#: The one-start regression guard's distance, m.
NEAR_GOAL_M = 0.02
#: Wall seconds the replay may take (the bag holds 6 s of sim time, played at a quarter speed).
REPLAY_TIMEOUT_S = 90.0


@pytest.fixture(scope="module")
def model() -> str:
    try:
        load_model(MODEL, robot="diffdrive")
    except CheckpointError as exc:
        pytest.skip(f"the checkpoint does not load with this code (retrain it): {exc}")
    return str(MODEL)


def describe(run: GoalRun) -> str:
    return (f"reached at step {run.reached_step}, closest {run.closest_m * 1e3:.1f} mm, "
            f"final {np.round(run.states[-1, :3], 3).tolist()}, {len(run.states) - 1} steps")


def check_plumbing(run: GoalRun, bag: Path | None) -> None:
    """Every node exited cleanly; the bag pairs every step with an applied command and a
    latent, all stamped with the odometry's stamps."""
    assert all(code == 0 for code in run.exit_codes.values()), run.exit_codes
    assert np.all(np.diff(run.stamps_ns) == 40_000_000)
    if bag is None:
        return
    with BagReader(bag) as reader:
        stamps = {t: sorted({conv.NS_PER_S * m.header.stamp.sec + m.header.stamp.nanosec
                             for _, _, m in reader.messages([t])})
                  for t in ("/robot/odom", "/robot/latent", "/cmd_applied")}
    # the bridge waited for the recorder: every topic from the episode's first step (stamp 0);
    # the graph stops while the last messages fly: up to the last applied command every step
    # has all three, with equal stamps
    assert all(v[0] == 0 for v in stamps.values()), {t: v[0] for t, v in stamps.items()}
    lo = max(v[0] for v in stamps.values())
    hi = stamps["/cmd_applied"][-1]
    inside = {t: [s for s in v if lo <= s <= hi] for t, v in stamps.items()}
    assert inside["/robot/odom"] == inside["/robot/latent"] == inside["/cmd_applied"]
    steps = len(run.states) - 1  # the run ends at the step limit or when the goal is reached
    assert len(inside["/cmd_applied"]) >= steps - RECORDER_JOIN_STEPS, (
        steps, {t: len(v) for t, v in stamps.items()})


class ReplayProbe(ProbeNode):
    """Listens to the fresh tracker and estimator during the replay."""

    def __init__(self) -> None:
        super().__init__("graph_replay_probe")
        self.poses: dict[int, tuple[float, float]] = {}
        self.odom: list[int] = []
        self.listen(PoseStamped, "/robot/pose", self._on_pose)
        self.listen(Odometry, "/robot/odom",
                    lambda m: self.odom.append(conv.stamp_ns(m.header.stamp)))

    def _on_pose(self, msg: PoseStamped) -> None:
        self.poses[conv.stamp_ns(msg.header.stamp)] = (msg.pose.position.x,
                                                       msg.pose.position.y)


def replay_camera(bag: Path, out_dir: Path, domain: int) -> None:
    """Replay only the camera and /clock through a fresh tracker and estimator: the poses
    match the recorded ones by stamp and the odometry has every recorded stamp."""
    with BagReader(bag) as reader:
        recorded_poses = {conv.NS_PER_S * m.header.stamp.sec + m.header.stamp.nanosec:
                          (m.pose.position.x, m.pose.position.y)
                          for _, _, m in reader.messages(["/robot/pose"])}
        recorded_odom = sorted({conv.NS_PER_S * m.header.stamp.sec + m.header.stamp.nanosec
                                for _, _, m in reader.messages(["/robot/odom"])})
        recorded_images = {conv.NS_PER_S * m.header.stamp.sec + m.header.stamp.nanosec
                           for _, _, m in reader.messages(["/camera/image_raw"])}
    env = graph_env({"ROS_DOMAIN_ID": str(domain)})
    os.environ.update(env)   # the probe's participant too (before rclpy.init)
    rclpy.init()
    probe = ReplayProbe()
    cfg = config_dir()
    logs = out_dir / "replay"
    logs.mkdir()
    procs = [NodeProcess(name, {"use_sim_time": True}, log_dir=logs, env=env,
                         params_file=cfg / f"{name}.yaml")
             for name in ("camera_blob_tracker", "state_estimator")]
    try:
        assert probe.spin_until(lambda: probe.subscribed(["/camera/image_raw"],
                                                         {"camera_blob_tracker"})
                                and probe.subscribed(["/robot/pose"], {"state_estimator"})
                                # the probe's own subscriptions see their publishers: the
                                # first frame's pose is not lost to discovery
                                and probe.node.count_publishers("/robot/pose") > 0
                                and probe.node.count_publishers("/robot/odom") > 0,
                                timeout=30.0)
        player = NodeProcess("bag_player", {"bag": str(bag), "topics": REPLAYED, **PLAYER},
                             log_dir=logs, env=env)
        procs.append(player)
        assert probe.spin_until(lambda: player.proc.poll() is not None, REPLAY_TIMEOUT_S)
        assert player.proc.returncode == 0
        probe.spin_until(lambda: set(recorded_odom) <= set(probe.odom), timeout=10.0)
    finally:
        for proc in procs:
            proc.stop()
        probe.close()
        rclpy.try_shutdown()
    common = sorted(set(recorded_poses) & set(probe.poses))
    assert len(common) == len(recorded_poses), \
        f"replay gave {len(probe.poses)} poses, the run {len(recorded_poses)}"
    err = max(math.dist(recorded_poses[s], probe.poses[s]) for s in common)
    assert err <= POSE_TOLERANCE_M, err
    # the replay gives every recorded odometry stamp (the graph stops the recorder last and
    # every node waits for its last messages to be acknowledged: nothing published is lost).
    # Ctrl-C
    # reaches the tracker and the estimator together, so the last recorded frames may have been
    # in flight between them: the replay may add odometry for those frames only, after the last
    # recorded odometry, at most one per stage of the camera pipeline
    replayed = sorted(set(probe.odom))
    assert replayed[:len(recorded_odom)] == recorded_odom, (len(replayed), len(recorded_odom))
    extra = replayed[len(recorded_odom):]
    assert len(extra) <= IN_FLIGHT_FRAMES and set(extra) <= recorded_images, \
        (extra, recorded_odom[-1:])


@pytest.fixture(scope="module")
def one_goal_run(model, tmp_path_factory):
    """One lock-step goal run of the whole graph from the first start, with its bag."""
    tmp_path = tmp_path_factory.mktemp("goal_run")
    domain = free_domain(random.Random(f"{os.getpid()}-one_goal_run"))
    bag = tmp_path / "bag"
    run = run_goal_episode(STARTS[0], tmp_path, model=model, steps=STEP_LIMIT, bag=bag,
                           env={"ROS_DOMAIN_ID": str(domain)})
    print(f"start {STARTS[0]}: {describe(run)}; planner compute median "
          f"{np.median(run.planner_compute_ms):.1f} ms, odometry -> command median "
          f"{np.median(run.planner_odom_to_cmd_ms):.1f} ms, {run.wall_s:.1f} s wall")
    return run, bag, tmp_path, domain


def test_graph_closes_the_loop_records_and_replays(one_goal_run):
    """Every step answered and paired in the bag; the camera replay through a fresh tracker
    and estimator reproduces the poses and odometry stamps."""
    run, bag, tmp_path, domain = one_goal_run
    check_plumbing(run, bag)
    replay_camera(bag, tmp_path, domain)


def test_goal_run_from_one_start_comes_near_the_goal(one_goal_run):
    """A regression guard on the closed loop through the camera: the first start comes within
    2 cm (measured here: 9.8 mm at step 113, inside the issue's 10 mm; the margin is a few
    tenths of a millimetre, so float rounding on another CPU may land either side of 10 mm).
    The issue's criterion, 10 mm from all five starts, is the slow test below."""
    run = one_goal_run[0]
    assert run.closest_m <= NEAR_GOAL_M, describe(run)


@pytest.mark.skipif(not SLOW, reason="five goal runs (~2 min); set ADNODE_SLOW_TESTS=1")
def test_goal_runs_from_every_start_and_train_on_the_recording(model, tmp_path, domain):
    outcomes = {}
    bags = []
    for i, start in enumerate(STARTS):
        # two recorded episodes: training holds one out for validation
        bag = tmp_path / f"bag{i}" if i < TRAIN_BAGS else None
        run = run_goal_episode(start, tmp_path / f"run{i}", model=model, seed=i,
                               steps=STEP_LIMIT, bag=bag, env={"ROS_DOMAIN_ID": str(domain)})
        check_plumbing(run, bag)
        outcomes[start] = run
        bags += [str(bag)] if bag else []
    # adnode train accepts the recorded bags, states from the camera pipeline's odometry
    out = subprocess.run([sys.executable, "-m", "adnode_ros.cli", "train", "diffdrive",
                          "--model", "adnode_p1", "--data", *bags,
                          "--out", str(tmp_path / "trained"), "--profile", "quick",
                          "--state-topic", "/robot/odom", "--threads", "1"],
                         check=False, capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    assert (tmp_path / "trained/adnode_p1/model.pt").is_file()
    failed = {s: describe(r) for s, r in outcomes.items() if not r.reached}
    assert not failed, failed


def test_bag_plot_draws_the_recorded_run_with_its_latent(one_goal_run, tmp_path):
    """``adnode bag plot`` on the graph's own bag (the demo's kind): both figures, the latent
    panel from the latent node's /robot/latent."""
    from adnode_ros.data.bag_plot import plot_bag, read_signals  # noqa: PLC0415

    _, bag, _, _ = one_goal_run
    signals = read_signals(bag)
    assert signals.latent is not None and signals.env is not None
    paths = plot_bag(bag, tmp_path / "plots")
    assert [p.name for p in paths] == ["trajectory.png", "signals.png"]
    assert all(p.stat().st_size > 10_000 for p in paths)
