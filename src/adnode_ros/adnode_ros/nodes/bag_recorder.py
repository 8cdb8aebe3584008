"""bag_recorder: records chosen topics to a rosbag2 bag (MCAP, zstd chunks, metadata.yaml v9).

Every topic in ``topics`` is subscribed at start-up with its type from ``types`` (or the
project's own type of that topic), as a raw, reliable, keep-last ``queue_depth`` subscription,
so the CDR bytes go to the bag untouched and no message waits for discovery. Once every topic
has a matched publisher the recorder announces it on ``/bag_recorder/ready`` (std_msgs/String,
transient local: the recorded topics, space-separated); a lock-step sim_bridge started with
``wait_for_recorder`` publishes its first state only then, so the first message of every topic
is in the bag.

Log time: like rosbag2, a message is logged at its receive time on the node clock, i.e. sim time
(/clock) when ``use_sim_time`` is true and wall time otherwise; the message's header stamp is
left to the message. With sim time, messages received before the first /clock are logged at 0.

Nothing is written in a callback or a signal handler: callbacks queue the message and one writer
thread (data/bag_io.py ``QueuedBagWriter``) writes it and closes the open ``.mcap`` and rewrites
``metadata.yaml`` atomically every ``split_duration_s``, so a killed recorder (``kill -9``)
loses at most its open split. Ctrl-C (SIGINT) and SIGTERM are an orderly stop: the recorder
keeps taking what has arrived until none has come for ``drain_idle_s`` (at most
``drain_timeout_s``), then writes the queue out and closes the last split, so ``metadata.yaml``
counts exactly what readers decode. A second signal cuts the taking short, never the close.
"""

from __future__ import annotations

import sys
from datetime import datetime
from functools import partial
from pathlib import Path

import rclpy
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from std_msgs.msg import String

from adnode_ros.data.bag_io import BagError, BagWriter, QueuedBagWriter
from adnode_ros.data.record_replay import (
    RECORDER_READY_TOPIC,
    BagRecorderSettings,
    default_bag_name,
)
from adnode_ros.node_support.bag_qos import offered_qos, subscription_qos
from adnode_ros.node_support.orderly_stop import StopFlag, spin_until_signal
from adnode_ros.node_support.parameters import declare_settings, reject_unknown_parameters
from adnode_ros.node_support.runtime import (
    diagnostic_array,
    diagnostics_publisher,
    message_class,
    run_node,
    wall_now_s,
    wall_timer,
)
from adnode_ros.node_support.start_gate import READY_QOS
from adnode_ros.settings import SettingsError

#: How often the recorder checks that every topic has a matched publisher, wall s.
MATCH_CHECK_PERIOD_S = 0.05
#: How often it names the topics still without a publisher, wall s.
MATCH_WARN_PERIOD_S = 5.0
#: Wall seconds the writer gets to write out its queue at close.
CLOSE_TIMEOUT_S = 60.0


class BagRecorder(Node):
    """Records topics to a bag (see module docstring)."""

    def __init__(self, **node_kwargs) -> None:
        super().__init__("bag_recorder", **node_kwargs)
        self.settings = declare_settings(self, BagRecorderSettings)
        reject_unknown_parameters(self)
        s = self.settings
        self.writer: QueuedBagWriter | None = None
        classes = {}
        for topic, msgtype in s.topic_types().items():
            try:
                classes[topic] = message_class(msgtype)
            except ValueError as exc:
                raise SettingsError(f"node {self.get_name()}: cannot record {topic}: {exc}"
                                    ) from exc
        self.path = Path(s.output or default_bag_name(datetime.now()))
        bag = BagWriter(self.path, robot=s.robot or None, compression=s.compression)
        try:
            bag.open()
            qos = subscription_qos(s.queue_depth)
            for topic, msgtype in s.topic_types().items():
                bag.add_connection(topic, msgtype, [offered_qos(qos)])
        except (BagError, OSError) as exc:
            raise SettingsError(f"node {self.get_name()}: cannot create the bag: {exc}") from exc
        self.writer = QueuedBagWriter(bag, split_every_s=s.split_duration_s)
        self.received = dict.fromkeys(s.topics, 0)
        self.last_received_s = wall_now_s()
        self.ready = False
        self._warned_s = wall_now_s()
        self._recorded_subs = {
            topic: self.create_subscription(classes[topic], topic,
                                            partial(self._on_message, topic), qos, raw=True)
            for topic in s.topics}
        self.pub_ready = self.create_publisher(String, RECORDER_READY_TOPIC, READY_QOS)
        self.pub_diag = diagnostics_publisher(self, self._publish_diagnostics)
        self._match_timer = wall_timer(self, MATCH_CHECK_PERIOD_S, self._check_matched)
        self.get_logger().info(f"recording {', '.join(s.topics)} to {self.path}")

    def unmatched(self) -> list[str]:
        """The recorded topics without a matched publisher yet."""
        return [t for t, sub in self._recorded_subs.items() if sub.get_publisher_count() == 0]

    def _check_matched(self) -> None:
        missing = self.unmatched()
        if not missing:
            self.ready = True
            self.pub_ready.publish(String(data=" ".join(self.settings.topics)))
            self.get_logger().info(f"every topic has a publisher ({len(self.received)}); "
                                   f"announced on {RECORDER_READY_TOPIC}")
            self._match_timer.cancel()
        elif wall_now_s() - self._warned_s >= MATCH_WARN_PERIOD_S:
            self._warned_s = wall_now_s()
            self.get_logger().warn(f"no (reliable) publisher yet for {', '.join(missing)}; a "
                                   "waiting sim_bridge starts once every topic has one")

    def _on_message(self, topic: str, data: bytes) -> None:
        self.writer.put(topic, self.get_clock().now().nanoseconds, data)
        self.received[topic] += 1
        self.last_received_s = wall_now_s()

    def _publish_diagnostics(self) -> None:
        if self.writer.error is not None:   # a full disk, say: stop with the reason
            raise BagError(f"{self.path}: the bag writer failed: {self.writer.error}")
        missing = self.unmatched()
        level = DiagnosticStatus.WARN if missing else DiagnosticStatus.OK
        message = f"no publisher yet: {', '.join(missing)}" if missing else "ok"
        values = dict(self.received, bag=str(self.path), queued=self.writer.pending,
                      splits=self.writer.timed_splits, ready=self.ready)
        self.pub_diag.publish(diagnostic_array(self, level, message, values, summary=True))

    def destroy_node(self) -> None:
        """Write out the queue, close the last split and the final metadata.yaml, then the
        node."""
        if self.writer is not None:
            # printed, not logged: after a stop the context /rosout needs may be gone
            try:
                self.writer.close(CLOSE_TIMEOUT_S)
            except BagError as exc:
                print(f"error: {exc}", file=sys.stderr, flush=True)
            print(f"bag_recorder: closed {self.path}: "
                  + ", ".join(f"{t} {self.writer.written[t]}" for t in self.received),
                  file=sys.stderr, flush=True)
        super().destroy_node()


def drain(node: BagRecorder, executor: SingleThreadedExecutor, stop: StopFlag) -> None:
    """After a stop signal: keep taking what has arrived until the topics are quiet
    (``drain_idle_s``, at most ``drain_timeout_s``); a second signal ends that early."""
    s = node.settings
    stop_s = node.last_received_s = wall_now_s()
    while stop.count < 2 and rclpy.ok() and wall_now_s() - node.last_received_s < s.drain_idle_s \
            and wall_now_s() - stop_s < s.drain_timeout_s:
        executor.spin_once(timeout_sec=0.02)


def record(node: BagRecorder) -> None:
    """Spin until SIGINT or SIGTERM, then :func:`drain`."""
    spin_until_signal(node, partial(drain, node))


def main(args=None) -> int:
    """Entry point of the ``bag_recorder`` executable."""
    return run_node(BagRecorder, args, run=record, exit_codes={BagError: 1})


if __name__ == "__main__":
    sys.exit(main())
