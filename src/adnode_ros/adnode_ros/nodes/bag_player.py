"""bag_player: replays a rosbag2 bag with its original timing (like ``ros2 bag play``).

Message i is published at wall time start + (log_i − log_0) / ``rate``, on publishers of the
types the bag recorded (reliable, keep-last ``queue_depth``; the serialised bytes are published
as they are). With ``clock`` it publishes rosgraph_msgs/Clock on /clock at each message's log
time (before the message), so nodes with ``use_sim_time`` follow the bag; a recorded /clock
topic is then not replayed. With ``loop`` it plays pass after pass, each shifted by the bag's
duration + ``loop_gap_s`` in both log time and header stamps (data/record_replay.py), until
Ctrl-C; otherwise it exits 0 at the end of the bag, once every reliable message is acknowledged.
"""

from __future__ import annotations

import sys
import time

import rclpy
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from adnode_ros.data.bag_io import BagError, BagReader
from adnode_ros.data.record_replay import CLOCK_TOPIC, BagPlayerSettings, Playback
from adnode_ros.node_support import rclpy_messages as conv
from adnode_ros.node_support.model_location import find_shipped_path
from adnode_ros.node_support.parameters import declare_settings, reject_unknown_parameters
from adnode_ros.node_support.runtime import message_class, run_node
from adnode_ros.settings import SettingsError
from adnode_ros.stamps import NS_PER_S

#: Longest single sleep while waiting for a message's time, s (keeps Ctrl-C responsive).
SLEEP_SLICE_S = 0.05
#: How long the player waits at the end for subscribers to acknowledge reliable messages, s.
ACK_TIMEOUT_S = 5.0
#: Poll period while waiting for subscribers, s.
DISCOVERY_POLL_S = 0.05


class BagPlayer(Node):
    """Replays a bag (see module docstring); ``play()`` runs the replay."""

    def __init__(self, **node_kwargs) -> None:
        super().__init__("bag_player", **node_kwargs)
        self.settings = declare_settings(self, BagPlayerSettings)
        reject_unknown_parameters(self)
        s = self.settings
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=s.queue_depth,
                         reliability=ReliabilityPolicy.RELIABLE)
        # a relative bag not under the working directory: the package's share (colcon installs
        # the sample bags there) or the checkout; else as given, for the reader's error
        self.bag = BagReader(find_shipped_path(s.bag, base_folder="bags") or s.bag)
        try:
            self.bag.open()
            topics = [t for t in (s.topics or self.bag.topics)
                      if not (s.clock and t == CLOCK_TOPIC)]
            if absent := [t for t in topics if t not in self.bag.topics]:
                raise SettingsError(f"node {self.get_name()}: {s.bag} has no topic "
                                    f"{', '.join(absent)}")
            self.playback = Playback(self.bag, topics, loop=s.loop, loop_gap_s=s.loop_gap_s)
            self.publishers_by_topic = {
                topic: self.create_publisher(message_class(msgtype), topic, qos)
                for topic, msgtype in self.playback.topic_types.items()}
        except (BagError, ValueError) as exc:
            self.bag.close()
            if isinstance(exc, SettingsError):
                raise
            raise SettingsError(f"node {self.get_name()}: {exc}") from exc
        self.pub_clock = self.create_publisher(Clock, CLOCK_TOPIC, qos) if s.clock else None
        self.published = 0

    def _wait_for_subscribers(self) -> None:
        deadline = time.monotonic() + self.settings.wait_for_subscribers_s
        while rclpy.ok() and time.monotonic() < deadline:
            lonely = [t for t, p in self.publishers_by_topic.items()
                      if p.get_subscription_count() == 0]
            if not lonely:
                return
            time.sleep(DISCOVERY_POLL_S)
        if self.settings.wait_for_subscribers_s:
            self.get_logger().warn("playing although some topics have no subscriber yet")

    @staticmethod
    def _sleep_until(wall_s: float) -> None:
        while rclpy.ok() and (left := wall_s - time.monotonic()) > 0:
            time.sleep(min(left, SLEEP_SLICE_S))

    def play(self) -> None:
        """Publish the bag's messages on their schedule until the end (or Ctrl-C)."""
        s = self.settings
        self._wait_for_subscribers()
        self._sleep_until(time.monotonic() + s.start_delay_s)
        self.get_logger().info(f"playing {self.playback.message_count} messages of {s.bag} "
                               f"at rate {s.rate}" + (" (looping)" if s.loop else ""))
        first_log_ns = self.playback.start_ns
        start_wall = time.monotonic()
        clock_ns = -1
        for msg in self.playback.messages():
            self._sleep_until(start_wall + (msg.log_time_ns - first_log_ns) / NS_PER_S / s.rate)
            if not rclpy.ok():
                return
            if self.pub_clock is not None and msg.log_time_ns > clock_ns:
                clock_ns = msg.log_time_ns
                self.pub_clock.publish(Clock(clock=conv.stamp_msg(clock_ns)))
            self.publishers_by_topic[msg.topic].publish(msg.data)
            self.published += 1
        for pub in [*self.publishers_by_topic.values(), self.pub_clock]:
            if pub is not None:
                pub.wait_for_all_acked(Duration(seconds=ACK_TIMEOUT_S))
        self.get_logger().info(f"done: {self.published} messages")

    def destroy_node(self) -> None:
        """Close the bag, then the node."""
        self.bag.close()
        super().destroy_node()


def main(args=None) -> int:
    """Entry point of the ``bag_player`` executable: 0 at the end of the bag or on Ctrl-C,
    2 with one error line for bad parameters, 1 for a bag that is unreadable or fails while
    playing (truncated or corrupt data)."""
    return run_node(BagPlayer, args, run=BagPlayer.play, exit_codes={BagError: 1})


if __name__ == "__main__":
    sys.exit(main())
