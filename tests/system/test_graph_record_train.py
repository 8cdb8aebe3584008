"""``adnode graph sim_diffdrive --driver random --record BAG`` records training data from the
live diff-drive graph (random_driver's data-collection actions through the camera pipeline), and
``adnode train diffdrive --model adnode_p1 --data BAG --state-topic /robot/odom --profile quick``
trains on that bag (issue 15). The bag is one trajectory (one endless episode)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys

import rclpy
import yaml
from adnode_ros.data.bag_io import BagReader
from ros_testing import CommandProbe

#: Steps recorded: a few hundred, so a held-out time segment still holds whole windows of
#: history 5 + horizon 20.
STEPS = 250
START_TIMEOUT_S = 300.0


def test_a_bag_recorded_by_the_random_driver_graph_trains(tmp_path, domain):
    bridge = tmp_path / "bridge.yaml"
    bridge.write_text(yaml.safe_dump({"sim_bridge": {"ros__parameters": {
        "camera_width": 320, "camera_height": 240, "lockstep_wait_s": 0.25}}}))
    bag = tmp_path / "bag"
    rclpy.init(domain_id=domain)
    probe = CommandProbe("record_train_probe")
    out = tmp_path / "graph.out"
    with out.open("w") as stdout:
        graph = subprocess.Popen(
            [sys.executable, "-m", "adnode_ros.cli", "graph", "sim_diffdrive", "--driver",
             "random", "--record", str(bag), "--log-dir", str(tmp_path / "logs"),
             "--node-params", f"sim_bridge={bridge}"],
            stdout=stdout, stderr=subprocess.STDOUT,
            env={**os.environ, "ROS_DOMAIN_ID": str(domain)},
            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        probe.spin_until(lambda: len(probe.applied) >= STEPS or graph.poll() is not None,
                         START_TIMEOUT_S)
        assert len(probe.applied) >= STEPS, out.read_text()
        graph.send_signal(signal.SIGINT)
        assert graph.wait(90) == 0, out.read_text()
    finally:
        if graph.poll() is None:
            graph.kill()
        probe.close()
        rclpy.try_shutdown()
    with BagReader(bag) as reader:
        topics = reader.topics
    assert topics["/cmd_applied"].count >= STEPS
    assert topics["/robot/odom"].count >= STEPS and topics["/sim/env_factors"].count >= STEPS
    trained = subprocess.run(
        [sys.executable, "-m", "adnode_ros.cli", "train", "diffdrive", "--model", "adnode_p1",
         "--data", str(bag), "--state-topic", "/robot/odom", "--profile", "quick",
         "--out", str(tmp_path / "trained"), "--threads", "1"],
        check=False, capture_output=True, text=True, timeout=600)
    # one trajectory: training validates on a held-out time segment (data/dataset.py)
    assert trained.returncode == 0, trained.stderr[-2000:]
    assert (tmp_path / "trained/adnode_p1/model.pt").is_file()
