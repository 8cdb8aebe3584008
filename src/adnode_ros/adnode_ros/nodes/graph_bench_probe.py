"""graph_bench_probe: the measuring end of ``adnode bench graph`` (bench/graph.py).

In one process: the real ``bag_player`` node replaying the pre-rendered bag (with /clock), and
this probe node, which records the wall time (``time.monotonic``) at which the player publishes
every camera frame (keyed by the frame's header stamp), the wall time at which each
/robot/planned_path arrives (keyed by its stamp) and, for the hops in between, each
/robot/pose, /robot/odom and /robot/latent, and every /diagnostics status. It also
subscribes to /cmd_vel, the command a lock-step planner waits to have a consumer for. It waits
for the pipeline's publishers and for each pipeline node's summary to report its inputs matched
(:data:`PIPELINE_NODES`), writes ``<output>.playing`` when playback starts, plays the bag,
listens ``settle_s`` more, writes the JSON record to ``output`` and exits 0.
"""

from __future__ import annotations

import json
import pathlib
import struct
import sys
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, Twist
from nav_msgs.msg import Odometry, Path
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from adnode_ros.bench.graph import IMAGE_TOPIC, GraphProbeSettings
from adnode_ros.node_support import rclpy_messages as conv
from adnode_ros.node_support.parameters import declare_settings, reject_unknown_parameters
from adnode_ros.node_support.runtime import (
    LOCKSTEP_QOS,
    inputs_matched,
    note_input_reports,
    run_node,
)
from adnode_ros.nodes.bag_player import BagPlayer
from adnode_ros.settings import SettingsError

#: Topics whose publishers must exist before playing: the pipeline is up.
PIPELINE_TOPICS = ("/robot/pose", "/robot/odom", "/robot/latent", "/robot/planned_path")
POLL_S = 0.05
#: The hops between the frame and the plan whose arrival is recorded too.
HOPS = {"/robot/pose": PoseStamped, "/robot/odom": Odometry, "/robot/latent": JointState}
#: The nodes whose periodic /diagnostics summary must report their inputs matched before playing
#: (INPUTS_WITHOUT_PUBLISHER, read by runtime.inputs_matched as the bridge's start gate reads
#: it: every input the graph publishes, the player's camera and /cmd_applied included, has a
#: publisher matched). A node announces its publishers before its model is loaded; discovery is
#: per pair of participants, so the probe seeing a publisher and a subscription does not mean
#: they have matched each other (a loaded machine's CI run: the latent node's /robot/odom
#: matched the estimator only after the bag had played, 0 of 21 frames planned); a count of
#: subscriptions is no proof either (the live view subscribes to the same topics).
PIPELINE_NODES = ("camera_blob_tracker", "state_estimator", "latent_inference", "mppi_planner")


def cdr_header_stamp_ns(data: bytes) -> int:
    """The header stamp (ns) of a CDR-serialised message whose first field is a
    std_msgs/Header (4-byte encapsulation, then int32 sec and uint32 nanosec)."""
    little = data[1] == 1  # CDR_LE
    sec, nanosec = struct.unpack("<iI" if little else ">iI", bytes(data[4:12]))
    return sec * conv.NS_PER_S + nanosec


class _TimedPublisher:
    """Wraps the player's image publisher: records (stamp, wall time) of each publish."""

    def __init__(self, publisher, record: list) -> None:
        self.publisher = publisher
        self.record = record

    def publish(self, data) -> None:
        self.publisher.publish(data)
        self.record.append((cdr_header_stamp_ns(data), time.monotonic()))

    def __getattr__(self, name):
        return getattr(self.publisher, name)


class GraphBenchProbe(Node):
    """The probe (module docstring); :meth:`run` does the whole measurement."""

    def __init__(self, **node_kwargs) -> None:
        super().__init__("graph_bench_probe", **node_kwargs)
        self.settings = declare_settings(self, GraphProbeSettings)
        reject_unknown_parameters(self)
        self.frames: list[tuple[int, float]] = []
        self.paths: list[tuple[int, float]] = []
        #: Receipt (stamp, wall s) of the intermediate hops, per topic.
        self.hops: dict[str, list[tuple[int, float]]] = {t: [] for t in HOPS}
        for topic, msgtype in HOPS.items():
            self.create_subscription(msgtype, topic, self._hop(self.hops[topic]), LOCKSTEP_QOS)
        self.diagnostics: dict[str, list[dict[str, str]]] = {}
        #: Each node's latest ``inputs_without_publisher`` (runtime.note_input_reports).
        self.input_reports: dict[str, str] = {}
        self.create_subscription(Path, "/robot/planned_path", self._on_path, LOCKSTEP_QOS)
        self.create_subscription(Twist, "/cmd_vel", lambda _msg: None, LOCKSTEP_QOS)
        self.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics,
                                 LOCKSTEP_QOS)

    @staticmethod
    def _hop(record: list):
        return lambda msg: record.append((conv.stamp_ns(msg.header.stamp), time.monotonic()))

    def _on_path(self, msg: Path) -> None:
        self.paths.append((conv.stamp_ns(msg.header.stamp), time.monotonic()))

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            self.diagnostics.setdefault(status.name, []).append(
                {kv.key: kv.value for kv in status.values})
        note_input_reports(msg, self.input_reports)

    def _pipeline_up(self) -> bool:
        return all(self.count_publishers(t) > 0 for t in PIPELINE_TOPICS) and all(
            self._matched(node) for node in PIPELINE_NODES)

    def _matched(self, node: str) -> bool:
        """Whether ``node``'s latest summary reports its inputs matched
        (:func:`~adnode_ros.node_support.runtime.inputs_matched`)."""
        return inputs_matched(self.input_reports.get(node),
                              lambda topic: self.count_publishers(topic) > 0)

    def run(self) -> None:
        s = self.settings
        player = BagPlayer(use_global_arguments=False, parameter_overrides=[
            Parameter("bag", value=s.bag), Parameter("rate", value=s.rate),
            Parameter("clock", value=True), Parameter("wait_for_subscribers_s", value=30.0)])
        executor = SingleThreadedExecutor()
        executor.add_node(self)
        spinner = threading.Thread(target=executor.spin, daemon=True)
        spinner.start()
        try:
            deadline = time.monotonic() + s.startup_timeout_s
            while not self._pipeline_up():
                if time.monotonic() > deadline:
                    raise SettingsError(f"node {self.get_name()}: the pipeline's publishers "
                                        f"({', '.join(PIPELINE_TOPICS)}) did not all appear, "
                                        f"or its nodes ({', '.join(PIPELINE_NODES)}) did not "
                                        "all report their inputs matched, within "
                                        f"{s.startup_timeout_s} s")
                time.sleep(POLL_S)
            time.sleep(s.start_delay_s)
            player.publishers_by_topic[IMAGE_TOPIC] = _TimedPublisher(
                player.publishers_by_topic[IMAGE_TOPIC], self.frames)
            pathlib.Path(s.output + ".playing").write_text("playing\n")
            cpu0, wall0 = time.process_time(), time.monotonic()
            player.play()
            time.sleep(s.settle_s)
            cpu, wall = time.process_time() - cpu0, time.monotonic() - wall0
        finally:
            executor.shutdown()
            player.destroy_node()
        record = {"frames": self.frames, "paths": list(self.paths), "hops": self.hops,
                  "diagnostics": self.diagnostics, "probe_cpu_s": cpu, "probe_wall_s": wall,
                  "published": player.published}
        tmp = pathlib.Path(s.output + ".tmp")
        tmp.write_text(json.dumps(record))
        tmp.replace(s.output)


def main(args=None) -> int:
    """Entry point: 0 when the record is written, 2 for bad parameters or a pipeline that
    never came up."""
    return run_node(GraphBenchProbe, args, run=GraphBenchProbe.run)


if __name__ == "__main__":
    sys.exit(main())
