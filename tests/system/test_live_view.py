"""``adnode graph sim_diffdrive --view``: a client speaking the Foxglove WebSocket protocol
connects to the live view of the running lock-step graph, gets the advertised channels,
subscribes to the rollouts and the pose and decodes what they carry; it matches what the graph
published on ROS (the probe hears the same topics): the rollout count and horizon, the pose of
each stamp."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import rclpy
import yaml
from adnode_ros.data.messages import header_stamp_ns, jazzy_typestore
from adnode_ros.node_support import rclpy_messages as conv
from adnode_ros.robots import get_robot
from adnode_ros.viewer.client import FoxgloveClient, free_port
from geometry_msgs.msg import PoseStamped
from ros_testing import ProbeNode
from visualization_msgs.msg import MarkerArray

REPO = Path(__file__).resolve().parents[2]
#: The planner's shipped marker defaults (config: PlannerNodeSettings) and horizon (preset).
ROLLOUTS, HORIZON = 32, 20
ROLLOUT_MESSAGES, POSES = 4, 40
START_TIMEOUT_S = 180.0


class Heard(ProbeNode):
    """What the graph published on ROS: poses and rollout markers by stamp."""

    def __init__(self) -> None:
        super().__init__("live_view_probe")
        self.poses: dict[int, PoseStamped] = {}
        self.rollouts: dict[int, MarkerArray] = {}
        self.listen(PoseStamped, "/robot/pose",
                    lambda m: self.poses.setdefault(conv.stamp_ns(m.header.stamp), m))
        self.listen(MarkerArray, "/mppi/rollouts", lambda m: self.rollouts.setdefault(
            conv.stamp_ns(m.markers[0].header.stamp), m))


def test_a_foxglove_client_sees_the_graphs_pose_and_rollouts(tmp_path, domain):
    port = free_port()
    files = {"sim_bridge": {"camera_width": 320, "camera_height": 240, "lockstep_wait_s": 0.25},
             "mppi_planner": {"num_samples": 128, "lockstep_wait_s": 0.25}}
    args = []
    for node, params in files.items():
        path = tmp_path / f"{node}.yaml"
        path.write_text(yaml.safe_dump({node: {"ros__parameters": params}}))
        args += ["--node-params", f"{node}={path}"]
    rclpy.init(domain_id=domain)
    heard = Heard()
    out = tmp_path / "graph.out"
    with out.open("w") as stdout:
        graph = subprocess.Popen(
            [sys.executable, "-m", "adnode_ros.cli", "graph", "sim_diffdrive", "--view",
             str(port), *args, "--log-dir", str(tmp_path / "logs")],
            stdout=stdout, stderr=subprocess.STDOUT, env={**os.environ,
                                                          "ROS_DOMAIN_ID": str(domain)},
            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    client = None
    try:
        client = FoxgloveClient("127.0.0.1", port, topics=[
            "/mppi/rollouts", "/robot/pose", "/view/latent", "/view/planner"],
            connect_timeout_s=START_TIMEOUT_S)
        assert heard.spin_until(
            lambda: len(client.messages("/mppi/rollouts")) >= ROLLOUT_MESSAGES
            and len(client.messages("/robot/pose")) >= POSES or graph.poll() is not None,
            START_TIMEOUT_S), (client.counts(), out.read_text())
        heard.spin_for(1.0)   # the probe hears what the client got last
        channels = dict(client.channels)
        got = {t: client.messages(t) for t in ("/mppi/rollouts", "/robot/pose", "/view/latent",
                                               "/view/planner")}
    finally:
        if client is not None:
            client.close()
        graph.send_signal(signal.SIGINT)
        try:
            graph.wait(90)
        finally:
            if graph.poll() is None:
                graph.kill()
        heard.close()
        rclpy.try_shutdown()
    ts = jazzy_typestore()
    # the advertised channels: the graph's topics as CDR with their ROS 2 schemas, the
    # derived ones beside them
    for topic, msgtype in (("/robot/pose", "geometry_msgs/msg/PoseStamped"),
                           ("/mppi/rollouts", "visualization_msgs/msg/MarkerArray"),
                           ("/robot/planned_path", "nav_msgs/msg/Path"),
                           ("/view/trail", "nav_msgs/msg/Path"),
                           ("/view/camera", "sensor_msgs/msg/CompressedImage")):
        assert channels[topic]["encoding"] == "cdr", channels[topic]
        assert channels[topic]["schemaName"] == msgtype
        assert channels[topic]["schema"].startswith(ts.generate_msgdef(msgtype, 2)[0][:40])
    assert channels["/view/planner"]["encoding"] == "json"
    assert channels["/view/latent"]["encoding"] == "json"
    # the rollouts: the planner's count and horizon, and exactly what it published
    compared = 0
    for received in got["/mppi/rollouts"]:
        msg = ts.deserialize_cdr(received.payload, "visualization_msgs/msg/MarkerArray")
        lines = [m for m in msg.markers if m.ns == "mppi_rollouts"]
        assert len(lines) == ROLLOUTS and all(len(m.points) == HORIZON + 1 for m in lines)
        stamp = header_stamp_ns(msg.markers[0])
        if stamp in heard.rollouts:
            ros = {m.id: m for m in heard.rollouts[stamp].markers if m.ns == "mppi_rollouts"}
            assert all([(p.x, p.y, p.z) for p in m.points]
                       == [(p.x, p.y, p.z) for p in ros[m.id].points] for m in lines)
            compared += 1
    assert compared >= ROLLOUT_MESSAGES - 1
    # the pose of each stamp the probe heard too
    matched = 0
    for received in got["/robot/pose"]:
        msg = ts.deserialize_cdr(received.payload, "geometry_msgs/msg/PoseStamped")
        ros = heard.poses.get(header_stamp_ns(msg))
        if ros is None:
            continue
        assert (msg.pose.position.x, msg.pose.position.y, msg.pose.orientation.z) == \
            (ros.pose.position.x, ros.pose.position.y, ros.pose.orientation.z)
        matched += 1
    assert matched >= POSES // 2, (matched, len(got["/robot/pose"]), len(heard.poses))
    # the derived JSON: the planner's step sources and times, the latent and what it decodes to
    planner = [json.loads(r.payload) for r in got["/view/planner"]]
    assert {p["source"] for p in planner} >= {"plan"}
    assert all(p["compute_ms"] > 0 for p in planner if p["source"] == "plan")
    latent = [json.loads(r.payload) for r in got["/view/latent"]]
    complete = [z for z in latent if z["history_complete"]]
    assert complete and all(len(z["z"]) == 8 for z in latent)
    labels = set(get_robot("diffdrive").env_factor_labels)
    assert all(set(z["decoded"]) == labels for z in complete)
    # the true factors from the first /sim/env_factors the view took on (the two topics match
    # their publishers each in its own time at start-up)
    known = next((i for i, z in enumerate(complete) if z["true"]), len(complete))
    assert known <= len(complete) // 2 and all(set(z["true"]) == labels
                                                for z in complete[known:]), complete[:known + 1]
    text = out.read_text()
    assert "live_view (pid" in text, text

