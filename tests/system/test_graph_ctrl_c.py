"""Ctrl-C of a recording graph loses nothing (issue 15): ``adnode graph sim_diffdrive --driver
random --record BAG`` is stopped with SIGINT 20 times at random moments after it started
stepping. Every run's bag is complete and consistent:

* ``metadata.yaml``'s count per topic equals what rosbags' ``AnyReader`` and ``mcap_ros2``
  (each split file read on its own) decode, and every ``.mcap`` in the folder is listed;
* the graph stops the recorder last, so the bag holds exactly what sim_bridge and random_driver
  report having published per topic (0 lost), and what the recorder reports having written;
* the bridge waited for the recorder, so the first message of every topic is in the bag: the
  bridge's topics from their first send, the tracker's and estimator's from the episode's first
  frame (stamp 0).

Every fourth run is realtime instead of lock-step.
"""

from __future__ import annotations

import os
import random
import re
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import pytest
import rclpy
import yaml
from adnode_ros.data.messages import jazzy_typestore
from mcap_ros2.reader import read_ros2_messages
from ros_testing import CommandProbe, free_domain, wait_for_log
from rosbags.highlevel import AnyReader

#: The issue asks for 20; ADNODE_CTRL_C_RUNS may ask for more (a soak) or fewer (development).
RUNS = int(os.environ.get("ADNODE_CTRL_C_RUNS", "20"))
#: Random moment of the Ctrl-C: uniform in [0, MAX_DELAY_S] wall s after the bridge started
#: stepping (runs 0 and 1 at once).
MAX_DELAY_S = 2.5
SEED = 15
START_TIMEOUT_S = 120.0
STOP_TIMEOUT_S = 90.0
#: sim_bridge topics and their header-stamp field (None: Clock's own stamp).
BRIDGE_TOPICS = ("/clock", "/sim/ground_truth", "/sim/env_factors", "/cmd_applied",
                 "/camera/image_raw", "/camera/camera_info")
STAMPED_BY_OTHERS = ("/robot/pose", "/robot/odom")
BRIDGE = {"camera_width": 320, "camera_height": 240, "lockstep_wait_s": 0.25}
SENT = re.compile(r"^(?:sim_bridge|random_driver): sent (.*)$", re.MULTILINE)
CLOSED = re.compile(r"^bag_recorder: closed \S+: (.*)$", re.MULTILINE)
STOPPED = re.compile(r"^graph sim_diffdrive: stopped (.*) \(exit codes, in stop order\)$",
                     re.MULTILINE)


def counts_line(text: str) -> dict[str, int]:
    """``/a 3, /b 4`` as {"/a": 3, "/b": 4}."""
    return {t: int(n) for t, n in (item.rsplit(" ", 1) for item in text.split(", "))}


def bag_counts(bag: Path) -> tuple[dict[str, int], Counter, Counter, dict[str, int]]:
    """(metadata.yaml's counts, AnyReader's decoded counts, mcap_ros2's decoded counts, first
    header stamp (ns) per topic)."""
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    listed = {t["topic_metadata"]["name"]: t["message_count"]
              for t in info["topics_with_message_count"]}
    files = info["relative_file_paths"]
    assert sorted(files) == sorted(p.name for p in bag.glob("*.mcap")), \
        (files, sorted(p.name for p in bag.glob("*.mcap")))
    assert sum(f["message_count"] for f in info["files"]) == info["message_count"] \
        == sum(listed.values())
    rosbags_counts: Counter = Counter()
    first: dict[str, int] = {}
    with AnyReader([bag], default_typestore=jazzy_typestore()) as reader:
        for conn, _, data in reader.messages():
            msg = reader.deserialize(data, conn.msgtype)
            rosbags_counts[conn.topic] += 1
            stamp = msg.clock if conn.topic == "/clock" else getattr(msg, "header", None)
            stamp = getattr(stamp, "stamp", stamp)
            if stamp is not None:
                ns = stamp.sec * 1_000_000_000 + stamp.nanosec
                first[conn.topic] = min(first.get(conn.topic, ns), ns)
    mcap_counts: Counter = Counter()
    for name in files:
        for m in read_ros2_messages(str(bag / name)):
            assert m.ros_msg is not None
            mcap_counts[m.channel.topic] += 1
    return listed, rosbags_counts, mcap_counts, first


def bridge_files(tmp_path: Path) -> dict[str, Path]:
    """The bridge's params file per mode (small frames, a short lock-step wait)."""
    files = {}
    for mode in ("lockstep", "realtime"):
        files[mode] = tmp_path / f"bridge_{mode}.yaml"
        files[mode].write_text(yaml.safe_dump(
            {"sim_bridge": {"ros__parameters": {**BRIDGE, "mode": mode}}}))
    return files


def wait_for_applied(domain: int, steps: int, timeout: float) -> int:
    """Until the graph on ``domain`` has applied ``steps`` commands (/cmd_applied heard by a
    probe of its own), at most ``timeout`` wall s; how many were heard."""
    rclpy.init(domain_id=domain)
    try:
        probe = CommandProbe("ctrl_c_probe")
        probe.spin_until(lambda: len(probe.applied) >= steps, timeout)
        heard = len(probe.applied)
        probe.close()
    finally:
        rclpy.try_shutdown()
    return heard


def interrupted_run(tmp_path: Path, run: int, bridge: Path, delay: float, domains,
                    sigint=signal.SIG_DFL, after_steps: int = 0) -> tuple[dict[str, int], str]:
    """Start the recording graph with SIGINT's disposition ``sigint`` (SIG_IGN: as a shell
    starts a background job), send SIGINT ``delay`` s after it started stepping (with
    ``after_steps``: after that many commands were applied, then ``delay``), and check that it
    stopped cleanly with a complete bag; (what the bag lists per topic, the graph's output)."""
    bag, logs, out = tmp_path / f"bag{run}", tmp_path / f"logs{run}", tmp_path / f"out{run}"
    domain = free_domain(domains)
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain)}
    with out.open("w") as stdout:
        proc = subprocess.Popen(
            [sys.executable, "-m", "adnode_ros.cli", "graph", "sim_diffdrive", "--driver",
             "random", "--record", str(bag), "--log-dir", str(logs), "--node-params",
             f"sim_bridge={bridge}"],
            stdout=stdout, stderr=subprocess.STDOUT, env=env,
            preexec_fn=lambda: signal.signal(signal.SIGINT, sigint))
    try:
        assert wait_for_log(logs / "sim_bridge.log", "recorder ready", START_TIMEOUT_S,
                            exited=lambda: "" if proc.poll() is None
                            else f"the graph exited early: {proc.returncode}"), \
            f"no 'recorder ready' in {logs / 'sim_bridge.log'} within {START_TIMEOUT_S} s"
        if after_steps:   # a loaded machine may take seconds from "ready" to the first step
            assert wait_for_applied(domain, after_steps, START_TIMEOUT_S) >= after_steps, \
                f"run {run}: fewer than {after_steps} commands applied in {START_TIMEOUT_S} s"
        time.sleep(delay)
        proc.send_signal(signal.SIGINT)   # Ctrl-C
        rc = proc.wait(STOP_TIMEOUT_S)
    finally:
        if proc.poll() is None:
            proc.kill()
    text = out.read_text()
    logs_text = {p.stem: p.read_text(errors="replace") for p in logs.glob("*.log")}
    assert rc == 0, f"run {run}: exit {rc}\n{text}"
    # the recorder stopped last, after every other node had exited cleanly
    stopped = counts_line(STOPPED.search(text).group(1))
    assert list(stopped)[-1] == "bag_recorder" and set(stopped.values()) == {0}, text
    sent = counts_line(SENT.search(logs_text["sim_bridge"]).group(1)) \
        | counts_line(SENT.search(logs_text["random_driver"]).group(1))
    written = counts_line(CLOSED.search(logs_text["bag_recorder"]).group(1))
    listed, by_rosbags, by_mcap, first = bag_counts(bag)
    # what metadata.yaml counts is what both readers decode, and what the recorder wrote
    assert listed == dict(by_rosbags) | {t: 0 for t in listed if t not in by_rosbags}
    assert dict(by_rosbags) == dict(by_mcap)
    assert listed == written
    # 0 lost: the bag holds every message the bridge published
    assert {t: listed[t] for t in sent} == sent, \
        f"run {run} (Ctrl-C {delay:.2f} s in): bag {listed}, sent {sent}"
    assert sent["/clock"] >= 1
    # the first message of every topic: the episode starts at stamp 0 (in lock-step the
    # tracker and estimator answer the first frame, re-published until the loop runs)
    lockstep = "realtime" not in bridge.name
    for topic in BRIDGE_TOPICS + (STAMPED_BY_OTHERS if lockstep else ()):
        if listed.get(topic):
            assert first[topic] == 0, (run, topic, first[topic])
    return sent | {"messages": sum(listed.values()),
                   "splits": len(list(bag.glob("*.mcap")))}, text


def test_ctrl_c_at_random_moments_loses_nothing(tmp_path):
    rng = random.Random(SEED)
    domains = random.Random(f"{os.getpid()}-ctrl_c")
    files = bridge_files(tmp_path)
    report = []
    for run in range(RUNS):
        mode = "realtime" if run % 4 == 3 else "lockstep"
        delay = 0.0 if run < 2 else rng.uniform(0.0, MAX_DELAY_S)
        got, _ = interrupted_run(tmp_path, run, files[mode], delay, domains)
        report.append(f"{mode} {delay:.2f} s: {got['/cmd_applied']} steps, "
                      f"{got['messages']} messages, {got['splits']} splits")
    print("\n" + "\n".join(report))


def test_a_graph_started_with_sigint_ignored_stops_on_sigint(tmp_path):
    """A script's background job (``adnode graph … &``) starts with SIGINT ignored: the graph
    installs its own handler, so SIGINT stops it as Ctrl-C does, every node exits 0 and the
    bag is complete (interrupted_run's checks)."""
    domains = random.Random(f"{os.getpid()}-sigint-ignored")
    got, text = interrupted_run(tmp_path, 0, bridge_files(tmp_path)["lockstep"], 0.5, domains,
                                sigint=signal.SIG_IGN, after_steps=3)
    assert "stopping (the recorder last)" in text and got["/cmd_applied"] >= 1


if __name__ == "__main__":
    sys.exit(pytest.main([__file__, "-s"]))
