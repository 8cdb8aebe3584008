"""Replay schedule and loop re-stamping (data/record_replay.py), the perception and bag nodes'
settings, and their shipped params files."""

from __future__ import annotations

from datetime import datetime
from pathlib import Path

import numpy as np
import pytest
from adnode_ros.data import messages as m
from adnode_ros.data.bag_io import BagReader, BagWriter
from adnode_ros.data.record_replay import (
    BagPlayerSettings,
    BagRecorderSettings,
    Playback,
    default_bag_name,
    restamp,
)
from adnode_ros.perception.blob_tracker import BlobTrackerSettings
from adnode_ros.perception.state_estimator import StateEstimatorSettings
from adnode_ros.perception.video_source import CameraDriverSettings
from adnode_ros.settings import SettingsError, from_mapping, from_ros_params_file

CONFIG = Path(__file__).resolve().parents[2] / "src" / "adnode_ros" / "config"
TS = m.jazzy_typestore()
STEP_NS = 40_000_000
GAP_S = 0.25


def odom_cdr(stamp_ns: int) -> bytes:
    header = TS.types["std_msgs/msg/Header"](
        stamp=TS.types["builtin_interfaces/msg/Time"](sec=stamp_ns // 10**9,
                                                      nanosec=stamp_ns % 10**9),
        frame_id="odom")
    msg = TS.types[m.ODOMETRY](
        header=header, child_frame_id="base_link",
        pose=TS.types["geometry_msgs/msg/PoseWithCovariance"](
            pose=TS.types["geometry_msgs/msg/Pose"](
                position=TS.types["geometry_msgs/msg/Point"](x=1.0, y=2.0, z=0.0),
                orientation=TS.types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0,
                                                                     w=1.0)),
            covariance=np.zeros(36)),
        twist=TS.types["geometry_msgs/msg/TwistWithCovariance"](
            twist=TS.types["geometry_msgs/msg/Twist"](
                linear=TS.types["geometry_msgs/msg/Vector3"](x=0.1, y=0.0, z=0.0),
                angular=TS.types["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.2)),
            covariance=np.zeros(36)))
    return bytes(TS.serialize_cdr(msg, m.ODOMETRY))


def stamp_of(cdr: bytes, msgtype: str = m.ODOMETRY) -> int:
    msg = TS.deserialize_cdr(cdr, msgtype)
    t = msg.clock if msgtype == "rosgraph_msgs/msg/Clock" else msg.header.stamp
    return t.sec * 10**9 + t.nanosec


def test_restamp_shifts_the_header_and_keeps_everything_else():
    data = odom_cdr(1_960_000_000)
    assert restamp(data, m.ODOMETRY, 0, TS) == data
    shifted = restamp(data, m.ODOMETRY, 2_250_000_000, TS)
    assert stamp_of(shifted) == 4_210_000_000
    assert restamp(shifted, m.ODOMETRY, -2_250_000_000, TS) == data
    clock = bytes(TS.serialize_cdr(TS.types["rosgraph_msgs/msg/Clock"](
        clock=TS.types["builtin_interfaces/msg/Time"](sec=1, nanosec=5)),
        "rosgraph_msgs/msg/Clock"))
    assert stamp_of(restamp(clock, "rosgraph_msgs/msg/Clock", 10, TS),
                    "rosgraph_msgs/msg/Clock") == 1_000_000_015
    twist = bytes(TS.serialize_cdr(TS.types[m.TWIST](
        linear=TS.types["geometry_msgs/msg/Vector3"](x=1.0, y=0.0, z=0.0),
        angular=TS.types["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)), m.TWIST))
    assert restamp(twist, m.TWIST, 10**9, TS) == twist   # no header: unchanged


@pytest.fixture()
def bag(tmp_path):
    path = tmp_path / "b"
    with BagWriter(path) as w:
        w.add_connection("/sim/ground_truth", m.ODOMETRY)
        w.add_connection("/cmd_vel", m.TWIST)
        for k in range(5):
            w.write_cdr("/sim/ground_truth", k * STEP_NS, odom_cdr(k * STEP_NS))
    return path


def test_playback_passes_are_shifted_by_duration_plus_gap(bag):
    with BagReader(bag) as reader:
        playback = Playback(reader, ["/sim/ground_truth"], loop=True, loop_gap_s=GAP_S)
        assert playback.message_count == 5
        assert playback.pass_offset_ns == 4 * STEP_NS + round(GAP_S * 1e9)
        stream = playback.messages()
        got = [next(stream) for _ in range(12)]
    logs = [g.log_time_ns for g in got]
    assert logs == sorted(logs) and [g.pass_index for g in got] == [0] * 5 + [1] * 5 + [2] * 2
    assert all(stamp_of(g.data) == g.log_time_ns for g in got)   # header follows the log time
    assert logs[5] - logs[4] == round(GAP_S * 1e9)


def test_playback_without_loop_ends(bag):
    with BagReader(bag) as reader:
        assert len(list(Playback(reader).messages())) == 5


def test_default_bag_name_is_rosbag2s():
    assert default_bag_name(datetime(2025, 3, 4, 5, 6, 7)) == "rosbag2_2025_03_04-05_06_07"


@pytest.mark.parametrize("cls, mapping", [
    (BagRecorderSettings, {}), (BagRecorderSettings, {"topics": ["odom"]}),
    (BagRecorderSettings, {"topics": ["/a"], "compression": "gzip"}),
    (BagPlayerSettings, {}), (BagPlayerSettings, {"bag": "x", "rate": 0.0}),
    (CameraDriverSettings, {}), (CameraDriverSettings, {"device": 0, "video_file": "a.mp4"}),
    (StateEstimatorSettings, {"mode": "fast"}), (BlobTrackerSettings, {"min_area_px": 0}),
])
def test_bad_settings_are_one_clear_error(cls, mapping):
    with pytest.raises(SettingsError):
        from_mapping(cls, mapping, source="test.yaml")


@pytest.mark.parametrize("node, cls", [
    ("camera_blob_tracker", BlobTrackerSettings), ("state_estimator", StateEstimatorSettings),
    ("bag_recorder", BagRecorderSettings), ("bag_player", BagPlayerSettings),
    ("camera_driver", CameraDriverSettings)])
def test_shipped_params_files_parse(node, cls):
    settings = from_ros_params_file(cls, CONFIG / f"{node}.yaml", node)
    if cls in (BlobTrackerSettings, StateEstimatorSettings):
        assert settings == cls()   # the file states the defaults
