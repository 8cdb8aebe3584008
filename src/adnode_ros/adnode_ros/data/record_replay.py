"""Bag recording and replay without ROS: the settings of ``bag_recorder`` / ``bag_player``, the
rosbag2 default bag name, and the replay schedule with loop re-stamping.

Replay (``Playback``) yields a bag's messages in log-time order, pass after pass when looping.
Pass p is shifted by p·(duration + loop_gap_s), duration = last − first log time, so stamps stay
monotonic and, with a gap > 3·dt, every pass starts a new episode (docs/architecture.md,
"Episodes"). The
shift applies to the log time and to the message's own stamp: the top-level ``header.stamp``
(or the ``clock`` of a rosgraph_msgs/Clock), deserialised, shifted and re-serialised with the
bag's own schemas. Stamps nested deeper (e.g. tf2_msgs/TFMessage transforms) are not shifted.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from datetime import datetime
from typing import Any

from rosbags.typesys.store import Typestore

from adnode_ros.data.bag_io import COMPRESSIONS, BagReader
from adnode_ros.data.messages import NS_PER_S
from adnode_ros.settings import setting

CLOCK_TOPIC = "/clock"
CLOCK_TYPE = "rosgraph_msgs/msg/Clock"
TIME_TYPE = "builtin_interfaces/msg/Time"
#: Where bag_recorder announces (std_msgs/String, transient local) that every recorded topic
#: has a matched publisher; the data: the recorded topics, space-separated.
RECORDER_READY_TOPIC = "/bag_recorder/ready"
#: rosbag2's default bag folder name: rosbag2_YYYY_MM_DD-HH_MM_SS.
DEFAULT_BAG_FORMAT = "rosbag2_%Y_%m_%d-%H_%M_%S"


#: The message type of every topic the project's nodes publish: what ``bag_recorder`` records a
#: topic as when its ``types`` parameter is left empty.
PROJECT_TOPIC_TYPES = {
    "/clock": CLOCK_TYPE,
    "/robot/odom": "nav_msgs/msg/Odometry",
    "/robot/pose": "geometry_msgs/msg/PoseStamped",
    "/robot/latent": "sensor_msgs/msg/JointState",
    "/robot/planned_path": "nav_msgs/msg/Path",
    "/cmd_vel": "geometry_msgs/msg/Twist",
    "/cmd": "geometry_msgs/msg/TwistStamped",
    "/cmd_applied": "geometry_msgs/msg/TwistStamped",
    "/sim/ground_truth": "nav_msgs/msg/Odometry",
    "/sim/env_factors": "sensor_msgs/msg/JointState",
    "/camera/image_raw": "sensor_msgs/msg/Image",
    "/camera/camera_info": "sensor_msgs/msg/CameraInfo",
    "/sphero/battery": "sensor_msgs/msg/BatteryState",
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
}


@dataclass(frozen=True)
class BagRecorderSettings:
    """Settings of ``bag_recorder`` (its ROS parameters)."""

    topics: tuple[str, ...] = setting((), "topics to record (at least one); all subscribed "
                                      "at start-up")
    types: tuple[str, ...] = setting((), "message type of each topic, in the order of topics "
                                     "(pkg/msg/Name); empty = the project's own types of its "
                                     "topics (/robot/odom nav_msgs/msg/Odometry, ...)")
    output: str = setting("", "bag folder to create (must not exist); empty = "
                          "rosbag2_YYYY_MM_DD-HH_MM_SS in the working directory")
    robot: str = setting("", "robot stored in the bag's custom_data as adnode.robot "
                         "(diffdrive | quadrotor | msd); empty = none")
    split_duration_s: float = setting(1.0, "close the open .mcap and rewrite metadata.yaml "
                                      "at least this often, wall s")
    compression: str = setting("zstd", "MCAP chunk compression: zstd | lz4 | none")
    queue_depth: int = setting(100, "subscription queue depth (reliable, keep-last), messages")
    drain_idle_s: float = setting(0.2, "on a stop (Ctrl-C, SIGTERM), keep taking messages "
                                  "until none has come for this long, wall s")
    drain_timeout_s: float = setting(2.0, "... but for at most this long, wall s")

    def __post_init__(self) -> None:
        if not self.topics:
            raise ValueError("topics: name at least one topic to record")
        if bad := [t for t in self.topics if not t.startswith("/")]:
            raise ValueError(f"topics must be absolute names, got {', '.join(bad)}")
        if dup := sorted({t for t in self.topics if self.topics.count(t) > 1}):
            raise ValueError(f"topics names {', '.join(dup)} more than once")
        if self.types and len(self.types) != len(self.topics):
            raise ValueError(f"types needs one message type per topic ({len(self.topics)}), "
                             f"got {len(self.types)}; or leave it empty for the project's "
                             "topics")
        if not self.types and (unknown := [t for t in self.topics
                                           if t not in PROJECT_TOPIC_TYPES]):
            raise ValueError(f"types: {', '.join(unknown)} is not a topic of this project; "
                             "give every topic's message type in types (same order as topics)")
        if bad := [t for t in self.types if len(t.split("/")) != 3 or t.split("/")[1] != "msg"
                   or not all(t.split("/"))]:
            raise ValueError(f"types must be of the form pkg/msg/Name, got {', '.join(bad)}")
        if self.compression not in COMPRESSIONS:
            raise ValueError(f"compression must be one of {', '.join(COMPRESSIONS)}, "
                             f"got {self.compression!r}")
        if self.split_duration_s <= 0 or self.queue_depth < 1:
            raise ValueError("split_duration_s must be > 0 and queue_depth >= 1")
        if self.drain_idle_s <= 0 or self.drain_timeout_s < self.drain_idle_s:
            raise ValueError("drain_idle_s must be > 0 and drain_timeout_s >= drain_idle_s")

    def topic_types(self) -> dict[str, str]:
        """Topic -> message type (``pkg/msg/Name``), in the order of ``topics``."""
        if self.types:
            return dict(zip(self.topics, self.types, strict=True))
        return {t: PROJECT_TOPIC_TYPES[t] for t in self.topics}


@dataclass(frozen=True)
class BagPlayerSettings:
    """Settings of ``bag_player`` (its ROS parameters)."""

    bag: str = setting("", "bag folder to play (required)")
    rate: float = setting(1.0, "playback speed factor (2 = twice as fast)")
    topics: tuple[str, ...] = setting((), "topics to play; empty = every topic in the bag")
    loop: bool = setting(False, "play the bag again and again, each pass re-stamped")
    loop_gap_s: float = setting(0.25, "sim time between one pass's last message and the next "
                                "pass's first, s (> 3·dt, so each pass starts an episode)")
    clock: bool = setting(True, "publish /clock from the bag's log times (a recorded /clock "
                          "topic is then not replayed)")
    wait_for_subscribers_s: float = setting(0.0, "before playing, wait up to this long for "
                                            "every topic to have a subscriber, wall s")
    start_delay_s: float = setting(0.0, "then wait this long before the first message, wall s "
                                   "(like ros2 bag play --delay: lets late-matching "
                                   "subscribers catch up)")
    queue_depth: int = setting(10, "publisher queue depth (reliable, keep-last), messages")

    def __post_init__(self) -> None:
        if not self.bag:
            raise ValueError("bag: name the bag folder to play")
        if not self.rate > 0:
            raise ValueError(f"rate must be > 0, got {self.rate}")
        if min(self.loop_gap_s, self.wait_for_subscribers_s, self.start_delay_s) < 0 or \
                self.queue_depth < 1:
            raise ValueError("loop_gap_s, wait_for_subscribers_s and start_delay_s must be "
                             ">= 0 and queue_depth >= 1")


def default_bag_name(now: datetime) -> str:
    """rosbag2's default folder name for a recording started at ``now``."""
    return now.strftime(DEFAULT_BAG_FORMAT)


@dataclass(frozen=True)
class PlaybackMessage:
    """One message to publish: topic, type, (re-stamped) log time (ns), CDR bytes, pass."""

    topic: str
    msgtype: str
    log_time_ns: int
    data: bytes
    pass_index: int


def _shift_time(stamp: Any, offset_ns: int) -> Any:
    """A builtin_interfaces/Time (typestore object) shifted by ``offset_ns``."""
    total = int(stamp.sec) * NS_PER_S + int(stamp.nanosec) + offset_ns
    return dataclasses.replace(stamp, sec=total // NS_PER_S, nanosec=total % NS_PER_S)


def restamp(data: bytes, msgtype: str, offset_ns: int, typestore: Typestore) -> bytes:
    """CDR bytes of a message with its ``header.stamp`` (or Clock ``clock``) shifted by
    ``offset_ns``; the bytes unchanged for a message type without either."""
    msg = typestore.deserialize_cdr(data, msgtype)
    if msgtype == CLOCK_TYPE:
        msg.clock = _shift_time(msg.clock, offset_ns)
    elif dataclasses.is_dataclass(header := getattr(msg, "header", None)) and \
            getattr(getattr(header, "stamp", None), "__msgtype__", "") == TIME_TYPE:
        header.stamp = _shift_time(header.stamp, offset_ns)
    else:
        return bytes(data)
    return bytes(typestore.serialize_cdr(msg, msgtype))


class Playback:
    """The replay schedule of an open bag (module docstring).

    Args:
        bag: an open BagReader.
        topics: topics to play (None: all).
        loop: repeat forever, each pass shifted by the bag's duration + ``loop_gap_s``.
        loop_gap_s: sim time between passes (s).
    """

    def __init__(self, bag: BagReader, topics: Sequence[str] | None = None,
                 loop: bool = False, loop_gap_s: float = 0.25) -> None:
        self.bag = bag
        self.loop = loop
        available = bag.topics
        chosen = [t for t in available if topics is None or t in topics]
        self.topic_types = {t: available[t].msgtype for t in chosen}
        self.message_count = sum(available[t].count for t in chosen)
        info = bag.info()
        #: The whole bag's first and last log time (ns) and the shift between passes (ns).
        self.start_ns, self.end_ns = info["start_ns"], info["end_ns"]
        self.pass_offset_ns = self.end_ns - self.start_ns + round(loop_gap_s * NS_PER_S)

    def messages(self) -> Iterator[PlaybackMessage]:
        """The messages of every pass in log-time order (endless when looping a non-empty
        bag)."""
        typestore = self.bag.reader.typestore
        pass_index = 0
        while self.message_count:
            offset = pass_index * self.pass_offset_ns
            for topic, msgtype, stamp_ns, data in self.bag.raw_messages(list(self.topic_types)):
                payload = restamp(data, msgtype, offset, typestore) if offset else bytes(data)
                yield PlaybackMessage(topic, msgtype, stamp_ns + offset, payload, pass_index)
            if not self.loop:
                return
            pass_index += 1
