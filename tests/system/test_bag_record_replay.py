"""sim_bridge + bag_recorder as processes: record a lock-step run driven from the test, open the
bag with BagReader and rosbags, replay it with bag_player (original stamps, /clock, loop
re-stamping), and kill -9 the recorder mid-run: the closed splits still read, `adnode bag info`
opens the bag and `adnode bag reindex` adds what the unfinished split holds."""

from __future__ import annotations

import os
import signal
import time

import numpy as np
import pytest
import rclpy
from adnode_ros.cli import main as cli_main
from adnode_ros.data.bag_io import BagReader
from adnode_ros.data.messages import jazzy_typestore
from adnode_ros.launching import NodeProcess
from adnode_ros.node_support import rclpy_messages as conv
from adnode_ros.node_support.runtime import LOCKSTEP_QOS
from adnode_ros.robots import get_robot
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
from ros_testing import ProbeNode
from rosbags.highlevel import AnyReader
from rosgraph_msgs.msg import Clock

SPEC = get_robot("diffdrive")
ACTION = (0.4, 0.3)
STEPS = 15
STEP_NS = 40_000_000
CAMERA = {"camera_width": 160, "camera_height": 120, "lockstep_wait_s": 0.25}
RECORDED = ["/clock", "/sim/ground_truth", "/cmd_applied", "/camera/image_raw",
            "/camera/camera_info"]
LOOP_GAP_S = 0.25
#: Wall time (s) the kill -9 test drives the loop before killing the recorder.
DRIVE_BEFORE_KILL_S = 2.6
#: What a killed recorder may lose: its open split (<= split_duration_s = 1 s) plus slack for
#: the split timer firing late on a busy machine, s.
MAX_LOST_S = 1.5
DISCOVERY_TIMEOUT_S = 30.0
#: Replayed bursts must not overflow a queue on a loaded machine: deep reliable queues.
PLAYER = {"wait_for_subscribers_s": DISCOVERY_TIMEOUT_S, "start_delay_s": 0.5,
          "queue_depth": 200}
#: The timing check replays at half speed and looks at the second half of the bag, after any
#: first samples a late-matching subscription had to recover.
TIMING_RATE = 0.5


class Probe(ProbeNode):
    """The test's node: drives the bridge and records what it hears."""

    def __init__(self) -> None:
        super().__init__("record_replay_probe")
        self.truth: list[tuple[float, Odometry]] = []
        self.applied: list[TwistStamped] = []
        self.clock: list[int] = []
        self.diag_counts: dict[str, str] = {}
        self.listen(Odometry, "/sim/ground_truth",
                    lambda m: self.truth.append((time.monotonic(), m)))
        self.listen(TwistStamped, "/cmd_applied", self.applied.append)
        self.listen(Clock, "/clock", lambda m: self.clock.append(conv.stamp_ns(m.clock)))
        self.listen(DiagnosticArray, "/diagnostics", self._on_diag, LOCKSTEP_QOS)
        self.cmd = self.node.create_publisher(Twist, "/cmd_vel", LOCKSTEP_QOS)

    def _on_diag(self, msg) -> None:
        for status in msg.status:
            if status.name == "bag_recorder":
                self.diag_counts = {kv.key: kv.value for kv in status.values}

    def newest_stamp(self) -> int:
        return conv.stamp_ns(self.truth[-1][1].header.stamp) if self.truth else -1

    def step(self) -> int:
        """Send one command and wait for the next state; its stamp (ns)."""
        before = self.newest_stamp()
        self.cmd.publish(conv.twist_from_action(SPEC, ACTION))
        assert self.spin_until(lambda: self.newest_stamp() > before), "the bridge did not step"
        return self.newest_stamp()

    def recorder_subscribed(self, topics) -> bool:
        return self.subscribed(topics, {"bag_recorder"})


@pytest.fixture()
def probe(domain):
    rclpy.init(domain_id=domain)
    probe = Probe()
    yield probe
    probe.close()
    rclpy.try_shutdown()


@pytest.fixture()
def processes():
    started: list[NodeProcess] = []
    yield started
    for proc in started:
        if proc.proc.poll() is None:
            proc.stop()


def start(processes, node: str, params: dict, tmp_path, domain: int) -> NodeProcess:
    proc = NodeProcess(node, params, log_dir=tmp_path, env={"ROS_DOMAIN_ID": str(domain)})
    processes.append(proc)
    return proc


def start_recording(processes, probe, tmp_path, domain, topics) -> NodeProcess:
    start(processes, "sim_bridge", CAMERA, tmp_path, domain)
    recorder = start(processes, "bag_recorder", {
        "use_sim_time": True, "topics": topics, "output": str(tmp_path / "bag"),
        "robot": "diffdrive"}, tmp_path, domain)
    assert probe.spin_until(lambda: probe.truth and probe.cmd.get_subscription_count() > 0
                            and probe.recorder_subscribed(topics),
                            timeout=DISCOVERY_TIMEOUT_S), \
        f"no discovery; recorder log:\n{(tmp_path / 'bag_recorder.log').read_text()}"
    # the graph shows the recorder's subscriptions before the bridge has matched them: wait
    # until it has recorded the ground truth the waiting bridge re-publishes
    assert probe.spin_until(lambda: int(probe.diag_counts.get("/sim/ground_truth", 0)) > 0,
                            timeout=DISCOVERY_TIMEOUT_S), probe.diag_counts
    return recorder


def header_stamps(bag: BagReader, topic: str) -> list[int]:
    """Header stamps (ns) of a topic's messages in log-time order."""
    sec_ns = 1_000_000_000
    return [msg.header.stamp.sec * sec_ns + msg.header.stamp.nanosec
            for _, _, msg in bag.messages([topic])]


def test_record_then_replay_with_original_stamps_clock_and_loop(probe, processes, tmp_path,
                                                                domain):
    recorder = start_recording(processes, probe, tmp_path, domain, RECORDED)
    stamps = [probe.step() for _ in range(STEPS)]
    assert np.diff(stamps).tolist() == [STEP_NS] * (STEPS - 1)
    # the recorder's diagnostics say when it has every step's applied command
    assert probe.spin_until(lambda: probe.diag_counts.get("/cmd_applied") == str(STEPS),
                            timeout=5.0), probe.diag_counts
    assert recorder.stop() == 0
    processes[0].stop()
    # the bridge is gone; take what it sent last before listening to the player
    assert probe.spin_until(lambda: probe.node.count_publishers("/sim/ground_truth") == 0)
    probe.spin_until(lambda: False, timeout=0.3)

    bag_path = tmp_path / "bag"
    with BagReader(bag_path) as bag:
        topics = bag.topics
        assert set(RECORDED) <= set(topics)
        assert topics["/camera/image_raw"].msgtype == "sensor_msgs/msg/Image"
        assert topics["/cmd_applied"].count == STEPS
        truth_stamps = header_stamps(bag, "/sim/ground_truth")
        truth_log = [t for _, _, t, _ in bag.raw_messages(["/sim/ground_truth"])]
        assert set(stamps) <= set(truth_stamps)
        assert bag.robot == "diffdrive"
        # log time = the recorder's sim-time clock, not wall time
        log_times = [t for _, _, t, _ in bag.raw_messages()]
        assert 0 <= min(log_times) and max(log_times) <= stamps[-1]
        info = bag.info()
        assert info["files"] and all((bag_path / f["path"]).is_file() for f in info["files"])
    with AnyReader([bag_path], default_typestore=jazzy_typestore()) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        assert counts["/cmd_applied"] == STEPS
        n = sum(1 for _ in reader.messages())
        assert n == sum(counts.values())

    # replay: the recorded ground truth and applied commands with their original stamps
    probe.truth.clear()
    probe.applied.clear()
    probe.clock.clear()
    player = start(processes, "bag_player", {
        "bag": str(bag_path), "topics": ["/sim/ground_truth", "/cmd_applied"],
        "rate": TIMING_RATE, **PLAYER}, tmp_path, domain)
    assert probe.spin_until(lambda: player.proc.poll() is not None, timeout=30.0)
    assert player.proc.returncode == 0, (tmp_path / "bag_player.log").read_text()
    assert probe.spin_until(lambda: len(probe.truth) >= len(truth_stamps), timeout=5.0)
    replayed = [conv.stamp_ns(m.header.stamp) for _, m in probe.truth]
    assert replayed == truth_stamps
    assert len(probe.applied) == STEPS
    assert probe.clock == sorted(probe.clock) and max(probe.clock) == max(log_times)
    # original timing at TIMING_RATE: wall spans = log-time spans / rate
    half = len(truth_log) // 2
    span_wall = probe.truth[-1][0] - probe.truth[half][0]
    span_log = (truth_log[-1] - truth_log[half]) / 1e9 / TIMING_RATE
    assert 0.6 * span_log <= span_wall <= 1.6 * span_log + 0.2, (span_wall, span_log)

    # loop: every pass re-stamped by the bag's duration + loop_gap_s, stamps monotonic
    probe.truth.clear()
    player = start(processes, "bag_player", {
        "bag": str(bag_path), "topics": ["/sim/ground_truth"], "loop": True, "rate": 2.0,
        "loop_gap_s": LOOP_GAP_S, **PLAYER}, tmp_path, domain)
    n = len(truth_stamps)
    assert probe.spin_until(lambda: len(probe.truth) >= 2 * n + 1, timeout=30.0)
    assert player.stop() == 0
    with BagReader(bag_path) as bag:
        info = bag.info()
    offset = info["end_ns"] - info["start_ns"] + round(LOOP_GAP_S * 1e9)
    looped = [conv.stamp_ns(m.header.stamp) for _, m in probe.truth]
    assert looped[:n] == truth_stamps
    assert looped[n:2 * n] == [s + offset for s in truth_stamps]
    assert looped[2 * n] == truth_stamps[0] + 2 * offset
    assert looped == sorted(looped)
    assert looped[n] - looped[n - 1] > 3 * STEP_NS   # each pass starts a new episode


def test_a_killed_recorder_keeps_its_closed_splits(probe, processes, tmp_path, domain):
    topics = ["/sim/ground_truth", "/cmd_applied", "/camera/image_raw"]
    recorder = start_recording(processes, probe, tmp_path, domain, topics)
    end = time.monotonic() + DRIVE_BEFORE_KILL_S
    while time.monotonic() < end:
        probe.step()
    os.killpg(recorder.proc.pid, signal.SIGKILL)
    killed_at = time.monotonic()
    assert recorder.wait(10) == -signal.SIGKILL
    bag_path = tmp_path / "bag"
    with BagReader(bag_path) as bag:
        info = bag.info()
        assert len(info["files"]) >= 2
        assert set(topics) <= set(bag.topics)
        recorded = header_stamps(bag, "/sim/ground_truth")
        assert sum(1 for _ in bag.messages()) == info["message_count"]
    with AnyReader([bag_path], default_typestore=jazzy_typestore()) as reader:
        assert sum(1 for _ in reader.messages()) == info["message_count"]
    # what was lost is at most the open split: states seen up to MAX_LOST_S before the kill
    # are in the bag
    seen_before = [conv.stamp_ns(m.header.stamp) for t, m in probe.truth
                   if t <= killed_at - MAX_LOST_S]
    assert seen_before and max(recorded) >= max(seen_before)
    unlisted = {p.name for p in bag_path.glob("*.mcap")} - {f["path"] for f in info["files"]}
    assert len(unlisted) <= 1   # the split that was open when the recorder died
    # `adnode bag info` opens it as it is; `adnode bag reindex` adds what the open split holds
    assert cli_main(["bag", "info", str(bag_path)]) == 0
    assert cli_main(["bag", "reindex", str(bag_path)]) == 0
    with BagReader(bag_path) as bag:
        reindexed = header_stamps(bag, "/sim/ground_truth")
        count = bag.info()["message_count"]
    with AnyReader([bag_path], default_typestore=jazzy_typestore()) as reader:
        assert sum(1 for _ in reader.messages()) == count >= info["message_count"]
    assert set(recorded) <= set(reindexed)
    first_seen: dict[int, float] = {}
    for t, m in probe.truth:
        first_seen.setdefault(conv.stamp_ns(m.header.stamp), t)
    lost_s = killed_at - first_seen[max(reindexed)]
    lost_states = sum(s > max(reindexed) for s in first_seen)
    print(f"\nkill -9 of the recorder: {info['message_count']} messages listed, {count} after "
          f"reindex; lost the last {lost_states} states = {lost_s:.2f} s of wall time before "
          f"the kill ({len(unlisted)} unfinished split)")
    assert lost_s <= MAX_LOST_S
