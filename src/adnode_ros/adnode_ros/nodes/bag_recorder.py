"""bag_recorder: records chosen topics to a rosbag2 bag (MCAP, zstd chunks, metadata.yaml v9).

Each topic in ``topics`` is subscribed as soon as it appears on the graph (its type from
``get_topic_names_and_types``) with a raw subscription, so the CDR bytes go to the bag
untouched. The subscription QoS adapts to the publishers, as rosbag2's does: reliable unless a
publisher is best effort, transient local only if every publisher is; the publishers' offered
QoS is stored in the bag.

Log time: like rosbag2, a message is logged at its receive time on the node clock, i.e. sim time
(/clock) when ``use_sim_time`` is true and wall time otherwise; the message's header stamp is
left to the message. With sim time, messages received before the first /clock are logged at 0.

Crash safety: a wall timer closes the open ``.mcap`` and rewrites ``metadata.yaml`` atomically
every ``split_duration_s`` (data/bag_io.py), so a killed recorder loses at most its open split.
Ctrl-C closes the bag cleanly.
"""

from __future__ import annotations

import sys
from collections import Counter
from datetime import datetime
from functools import partial
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)

from adnode_ros.data.bag_io import BagError, BagWriter
from adnode_ros.data.record_replay import BagRecorderSettings, default_bag_name
from adnode_ros.nodes.common import (
    LOCKSTEP_QOS,
    diagnostic_array,
    message_class,
    run_node,
    wall_timer,
)
from adnode_ros.nodes.params import declare_settings, reject_unknown_parameters
from adnode_ros.settings import SettingsError

DIAGNOSTICS_PERIOD_S = 1.0
NS_PER_S = 1_000_000_000


def _qos_time(duration) -> QosTime:
    ns = duration.nanoseconds
    return QosTime(sec=ns // NS_PER_S, nsec=ns % NS_PER_S)


def offered_qos(profile: QoSProfile) -> Qos:
    """A publisher's offered QoS as the bag stores it (rosbags' Qos; same enum values)."""
    return Qos(history=QosHistory(int(profile.history)), depth=profile.depth,
               reliability=QosReliability(int(profile.reliability)),
               durability=QosDurability(int(profile.durability)),
               deadline=_qos_time(profile.deadline), lifespan=_qos_time(profile.lifespan),
               liveliness=QosLiveliness(int(profile.liveliness)),
               liveliness_lease_duration=_qos_time(profile.liveliness_lease_duration),
               avoid_ros_namespace_conventions=profile.avoid_ros_namespace_conventions)


def subscription_qos(offered: list[QoSProfile], depth: int) -> QoSProfile:
    """A keep-last ``depth`` subscription QoS that matches every offered profile."""
    reliable = all(p.reliability == ReliabilityPolicy.RELIABLE for p in offered)
    transient = bool(offered) and all(p.durability == DurabilityPolicy.TRANSIENT_LOCAL
                                      for p in offered)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if transient else DurabilityPolicy.VOLATILE)


class BagRecorder(Node):
    """Records topics to a bag (see module docstring)."""

    def __init__(self, **node_kwargs) -> None:
        super().__init__("bag_recorder", **node_kwargs)
        self.settings = declare_settings(self, BagRecorderSettings)
        reject_unknown_parameters(self)
        s = self.settings
        self.path = Path(s.output or default_bag_name(datetime.now()))
        self.bag = BagWriter(self.path, robot=s.robot or None,
                             split_duration_s=s.split_duration_s, split_clock="wall",
                             compression=s.compression)
        try:
            self.bag.open()
        except (BagError, OSError) as exc:
            raise SettingsError(f"node {self.get_name()}: cannot create the bag: {exc}") from exc
        self.counts: Counter[str] = Counter({t: 0 for t in s.topics})
        self.splits = 0
        self._recording: dict[str, object] = {}
        self._unusable: dict[str, str] = {}
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", LOCKSTEP_QOS)
        wall_timer(self, s.split_duration_s, self._split)
        wall_timer(self, s.discovery_period_s, self._discover)
        wall_timer(self, DIAGNOSTICS_PERIOD_S, self._publish_diagnostics)
        self._discover()
        self.get_logger().info(f"recording {', '.join(s.topics)} to {self.path}")

    def _discover(self) -> None:
        """Subscribe every wanted topic that has appeared on the graph."""
        graph = dict(self.get_topic_names_and_types())
        for topic in self.settings.topics:
            if topic in self._recording or topic in self._unusable or topic not in graph:
                continue
            offered = [info.qos_profile for info in self.get_publishers_info_by_topic(topic)]
            if not offered:  # only subscribers so far (our own /clock one, say): wait
                continue
            msgtype = graph[topic][0]
            try:
                cls = message_class(msgtype)
                self.bag.add_connection(topic, msgtype, [offered_qos(p) for p in offered])
            except (ValueError, BagError) as exc:
                self._unusable[topic] = str(exc)
                self.get_logger().error(f"cannot record {topic}: {exc}")
                continue
            self._recording[topic] = self.create_subscription(
                cls, topic, partial(self._on_message, topic),
                subscription_qos(offered, self.settings.queue_depth), raw=True)
            self.get_logger().info(f"recording {topic} ({msgtype})")

    def _on_message(self, topic: str, data: bytes) -> None:
        self.bag.write_cdr(topic, self.get_clock().now().nanoseconds, data)
        self.counts[topic] += 1

    def _split(self) -> None:
        self.bag.split()
        self.splits += 1

    def _publish_diagnostics(self) -> None:
        missing = [t for t in self.settings.topics if t not in self._recording]
        level = DiagnosticStatus.WARN if missing else DiagnosticStatus.OK
        message = f"waiting for or cannot record: {', '.join(missing)}" if missing else "ok"
        values = dict(self.counts, bag=str(self.path), split_timer_ticks=self.splits,
                      **{f"error {t}": e for t, e in self._unusable.items()})
        self.pub_diag.publish(diagnostic_array(self, level, message, values))

    def destroy_node(self) -> None:
        """Close the bag (last split and final metadata.yaml), then the node."""
        self.bag.close()
        # printed, not logged: after Ctrl-C the context that /rosout needs is already gone
        print(f"bag_recorder: closed {self.path}: "
              + ", ".join(f"{t} {n}" for t, n in self.counts.items()), file=sys.stderr)
        super().destroy_node()


def main(args=None) -> int:
    """Entry point of the ``bag_recorder`` executable."""
    return run_node(BagRecorder, args)


if __name__ == "__main__":
    sys.exit(main())
