"""rosbag2 MCAP bags: written by BagWriter, decoded message for message by rosbags' AnyReader and
by mcap + mcap_ros2 (readers that are not the writer); splits; every BagError case."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import yaml
from adnode_ros.data import bag_io
from adnode_ros.data import messages as m
from adnode_ros.data.bag_io import BagError, BagReader, BagWriter
from adnode_ros.robots import get_robot
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import StoragePlugin, Writer

DIFFDRIVE = get_robot("diffdrive")
QUAD = get_robot("quadrotor")
STEP_NS = 40_000_000
N_STEPS = 30
TOPICS = {
    m.GROUND_TRUTH_TOPIC: m.ODOMETRY,
    m.ENV_TOPIC: m.JOINT_STATE,
    "/cmd_vel": m.TWIST,
    m.CMD_APPLIED_TOPIC: m.TWIST_STAMPED,
    m.LATENT_TOPIC: m.JOINT_STATE,
}


def sample_messages() -> list[tuple[str, int, object]]:
    """(topic, stamp_ns, message) of a short diff-drive run, every kind of message."""
    out = []
    for k in range(N_STEPS):
        t = k * STEP_NS
        state = [0.01 * k, -0.02 * k, 0.1 * k - 1.0, 0.3, -0.1, 0.05 * k]
        action = [np.sin(k) * 0.9, np.cos(k) * 0.5]
        out += [(m.GROUND_TRUTH_TOPIC, t, m.state_to_odometry(DIFFDRIVE, state, t)),
                (m.ENV_TOPIC, t, m.env_to_joint_state(DIFFDRIVE, [2, 0.005, 0, 0.7, 0.04, 0.01],
                                                      t)),
                ("/cmd_vel", t, m.action_to_twist(DIFFDRIVE, action)),
                (m.CMD_APPLIED_TOPIC, t, m.action_to_twist_stamped(DIFFDRIVE, action, t)),
                (m.LATENT_TOPIC, t, m.latent_to_joint_state(np.arange(8) * 0.1 * k, k > 4, t))]
    return out


def write_bag(path: Path, msgs=None, **options) -> Path:
    with BagWriter(path, robot="diffdrive", **options) as bag:
        for topic, msgtype in TOPICS.items():
            bag.add_connection(topic, msgtype)
        for topic, stamp, msg in (msgs if msgs is not None else sample_messages()):
            bag.write(topic, stamp, msg)
    return path


def plain(x):
    """A rosbags or mcap_ros2 message as nested dicts / lists of Python scalars."""
    if hasattr(x, "__dataclass_fields__"):
        return {k: plain(getattr(x, k)) for k in x.__dataclass_fields__ if k != "__msgtype__"}
    if isinstance(x, SimpleNamespace):  # mcap_ros2's dynamic message classes
        return {k: plain(getattr(x, k)) for k in x.__slots__}
    if isinstance(x, (list, tuple, np.ndarray)):
        return [plain(v) for v in x]
    return x.item() if isinstance(x, np.generic) else x


def mcap_decoded(bag: Path) -> list[tuple[str, int, str, dict]]:
    """(topic, log_time, schema name, message) of every .mcap listed in metadata.yaml, decoded
    by the mcap library with the mcap_ros2 decoder from each file's ros2msg schemas."""
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    out = []
    for name in meta["relative_file_paths"]:
        with (bag / name).open("rb") as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            assert reader.get_header().profile == "ros2"
            for schema, channel, message, ros_msg in reader.iter_decoded_messages(
                    log_time_order=True):
                assert schema.encoding == "ros2msg" and channel.message_encoding == "cdr"
                out.append((channel.topic, message.log_time, schema.name, plain(ros_msg)))
    return out


def expected(msgs) -> list[tuple[str, int, str, dict]]:
    return [(t, s, msg.__msgtype__, plain(msg)) for t, s, msg in msgs]


def test_bag_is_decoded_message_for_message_by_rosbags_and_mcap(tmp_path: Path) -> None:
    msgs = sample_messages()
    bag = write_bag(tmp_path / "run", msgs)
    want = expected(msgs)
    with AnyReader([bag], default_typestore=None) as reader:  # the bag's own schemas only
        got_rosbags = [(c.topic, s, c.msgtype, plain(reader.deserialize(raw, c.msgtype)))
                       for c, s, raw in reader.messages()]
    assert got_rosbags == want
    assert mcap_decoded(bag) == want
    with BagReader(bag) as reader:
        assert [(t, s, msg.__msgtype__, plain(msg)) for t, s, msg in reader.messages()] == want


def test_metadata_yaml_is_rosbag2_version_9(tmp_path: Path) -> None:
    bag = write_bag(tmp_path / "run")
    assert sorted(p.name for p in bag.iterdir()) == ["metadata.yaml", "run_0.mcap"]
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["version"] == 9 and info["storage_identifier"] == "mcap"
    assert info["relative_file_paths"] == ["run_0.mcap"]
    assert info["message_count"] == len(TOPICS) * N_STEPS
    assert info["starting_time"]["nanoseconds_since_epoch"] == 0
    assert info["duration"]["nanoseconds"] == (N_STEPS - 1) * STEP_NS
    assert {t["topic_metadata"]["name"]: (t["topic_metadata"]["type"], t["message_count"])
            for t in info["topics_with_message_count"]} == {
        topic: (msgtype, N_STEPS) for topic, msgtype in TOPICS.items()}
    for t in info["topics_with_message_count"]:
        meta = t["topic_metadata"]
        assert meta["serialization_format"] == "cdr"
        assert meta["type_description_hash"] == m.jazzy_typestore().hash_rihs01(meta["type"])
    assert info["custom_data"] == {"adnode.robot": "diffdrive"}
    with BagReader(bag) as reader:
        summary = reader.info()
        assert reader.robot == "diffdrive"
    assert summary["message_count"] == len(TOPICS) * N_STEPS
    assert summary["duration_s"] == pytest.approx((N_STEPS - 1) * STEP_NS / 1e9)
    assert summary["topics"][m.CMD_APPLIED_TOPIC] == {"type": m.TWIST_STAMPED, "count": N_STEPS}
    assert summary["files"][0]["path"] == "run_0.mcap" and summary["files"][0]["bytes"] > 0


def test_split_bag_opens_with_both_readers(tmp_path: Path) -> None:
    msgs = sample_messages()  # 30 steps of 40 ms: stamps 0 … 1.16 s
    bag = write_bag(tmp_path / "split", msgs, split_duration_s=0.5, compression="none")
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["relative_file_paths"] == ["split_0.mcap", "split_1.mcap", "split_2.mcap"]
    assert [f["message_count"] for f in info["files"]] == [13 * 5, 13 * 5, 4 * 5]
    assert [f["starting_time"]["nanoseconds_since_epoch"] for f in info["files"]] == [
        0, 13 * STEP_NS, 26 * STEP_NS]
    assert mcap_decoded(bag) == expected(msgs)
    with BagReader(bag) as reader:
        assert [(t, s) for t, s, _ in reader.messages()] == [(t, s) for t, s, _ in msgs]


def test_wall_clock_split(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    clock = iter(np.arange(0.0, 100.0, 0.3))  # each call to monotonic() advances 0.3 s
    monkeypatch.setattr(bag_io.time, "monotonic", lambda: next(clock))
    msgs = [(m.CMD_APPLIED_TOPIC, 0, m.action_to_twist_stamped(DIFFDRIVE, [0.1, 0.2], 0))] * 6
    with BagWriter(tmp_path / "wall", split_duration_s=1.0, split_clock="wall") as bag:
        bag.add_connection(m.CMD_APPLIED_TOPIC, m.TWIST_STAMPED)
        for topic, stamp, msg in msgs:
            bag.write(topic, stamp, msg)
    assert len(list((tmp_path / "wall").glob("*.mcap"))) >= 2
    assert len(mcap_decoded(tmp_path / "wall")) == 6


def test_killed_writer_leaves_a_readable_bag_of_its_closed_splits(tmp_path: Path) -> None:
    """metadata.yaml is rewritten at every split, listing only closed files: a recorder killed
    now loses its open split and nothing else."""
    path = tmp_path / "killed"
    writer = BagWriter(path, split_duration_s=0.5)
    writer.open()
    for topic, msgtype in TOPICS.items():
        writer.add_connection(topic, msgtype)
    for topic, stamp, msg in sample_messages():
        writer.write(topic, stamp, msg)
    # not closed: split_0 and split_1 are closed, split_2 is open
    assert sorted(p.name for p in path.glob("*.mcap")) == [f"killed_{i}.mcap" for i in range(3)]
    assert not list(path.glob("*.tmp"))
    with BagReader(path) as reader:
        assert reader.info()["message_count"] == 26 * len(TOPICS)
        assert len(list(reader.messages())) == 26 * len(TOPICS)
    writer.close()
    with BagReader(path) as reader:
        assert reader.info()["message_count"] == N_STEPS * len(TOPICS)


def test_metadata_mirrors_the_rosbags_writer(tmp_path: Path) -> None:
    """Same metadata.yaml as rosbags.rosbag2.Writer(version=9, MCAP) but for the file names
    (rosbag2's split naming <bag>_<i>.mcap) and ros_distro."""
    ts = m.jazzy_typestore()
    msg = m.action_to_twist_stamped(DIFFDRIVE, [0.5, 0.1], 5)
    with Writer(tmp_path / "ref", version=9, storage_plugin=StoragePlugin.MCAP) as ref:
        conn = ref.add_connection(m.CMD_APPLIED_TOPIC, m.TWIST_STAMPED, typestore=ts)
        ref.write(conn, 5, ts.serialize_cdr(msg, m.TWIST_STAMPED))
    with BagWriter(tmp_path / "mine") as mine:
        mine.add_connection(m.CMD_APPLIED_TOPIC, m.TWIST_STAMPED)
        mine.write(m.CMD_APPLIED_TOPIC, 5, msg)
    a, b = (yaml.safe_load((tmp_path / name / "metadata.yaml").read_text())[
        "rosbag2_bagfile_information"] for name in ("ref", "mine"))
    assert {k for k in a if a[k] != b.get(k)} == {"relative_file_paths", "files", "ros_distro"}
    assert b["relative_file_paths"] == ["mine_0.mcap"] and b["ros_distro"] == "jazzy"
    assert [{**f, "path": ""} for f in a["files"]] == [{**f, "path": ""} for f in b["files"]]


def test_write_cdr_takes_serialised_bytes_and_keeps_qos(tmp_path: Path) -> None:
    """The recorder node writes rclpy's serialize_message bytes (CDR) directly."""
    msg = m.state_to_odometry(QUAD, [0, 0, 1, 0, 0, 0, 1, 0, 0, 0], 7)
    raw = m.jazzy_typestore().serialize_cdr(msg, m.ODOMETRY)
    zero = QosTime(0, 0)
    qos = Qos(QosHistory.KEEP_LAST, 10, QosReliability.RELIABLE, QosDurability.VOLATILE, zero,
              zero, QosLiveliness.AUTOMATIC, zero, False)
    with BagWriter(tmp_path / "cdr", robot="quadrotor") as bag:
        bag.add_connection("/robot/odom", m.ODOMETRY, qos=[qos])
        bag.write_cdr("/robot/odom", 7, memoryview(raw))
    with BagReader(tmp_path / "cdr") as reader:
        ((topic, stamp, back),) = list(reader.messages())
        ((_, msgtype, _, raw_back),) = list(reader.raw_messages())
        assert reader.reader.connections[0].ext.offered_qos_profiles == [qos]
    assert (topic, stamp, msgtype, bytes(raw_back)) == ("/robot/odom", 7, m.ODOMETRY, raw)
    np.testing.assert_array_equal(m.odometry_to_state(QUAD, back),
                                  [0, 0, 1, 0, 0, 0, 1, 0, 0, 0])


def test_writer_errors(tmp_path: Path) -> None:
    with BagWriter(tmp_path / "w") as bag:
        bag.add_connection(m.CMD_APPLIED_TOPIC, m.TWIST_STAMPED)
        bag.add_connection(m.CMD_APPLIED_TOPIC, m.TWIST_STAMPED)  # same pair: no-op
        with pytest.raises(BagError, match="already geometry_msgs/msg/TwistStamped"):
            bag.add_connection(m.CMD_APPLIED_TOPIC, m.TWIST)
        with pytest.raises(BagError, match="unknown message type"):
            bag.add_connection("/x", "foo_msgs/msg/Bar")
        with pytest.raises(BagError, match="carries geometry_msgs/msg/TwistStamped, got a "
                                           "geometry_msgs/msg/Twist"):
            bag.write(m.CMD_APPLIED_TOPIC, 0, m.action_to_twist(DIFFDRIVE, [0, 0]))
        with pytest.raises(BagError, match="/nope was not added"):
            bag.write_cdr("/nope", 0, b"")
    with pytest.raises(BagError, match="exists already"):
        BagWriter(tmp_path / "w").open()
    with pytest.raises(BagError, match="split_duration_s"):
        BagWriter(tmp_path / "z", split_duration_s=0.0)


# -- reader errors ------------------------------------------------------------------------------


@pytest.fixture
def bag(tmp_path: Path) -> Path:
    return write_bag(tmp_path / "good")


def read_all(path: Path) -> None:
    with BagReader(path) as reader:
        reader.info()
        list(reader.messages())


def test_not_a_folder(tmp_path: Path, bag: Path) -> None:
    with pytest.raises(BagError, match="does not exist"):
        read_all(tmp_path / "absent")
    with pytest.raises(BagError, match="is a file, not a bag folder"):
        read_all(bag / "good_0.mcap")


def test_no_metadata(bag: Path) -> None:
    (bag / "metadata.yaml").unlink()
    with pytest.raises(BagError, match=f"{bag}: no metadata.yaml"):
        read_all(bag)


@pytest.mark.parametrize("text, match", [
    ("rosbag2_bagfile_information: [unclosed", "malformed rosbag2 metadata"),
    ("just a string", "malformed rosbag2 metadata"),
    ("rosbag2_bagfile_information:\n  relative_file_paths: [good_0.mcap]\n",
     "missing version, storage_identifier"),
])
def test_malformed_metadata(bag: Path, text: str, match: str) -> None:
    (bag / "metadata.yaml").write_text(text)
    with pytest.raises(BagError, match=match) as err:
        read_all(bag)
    assert "metadata.yaml" in str(err.value)


def test_missing_mcap(bag: Path) -> None:
    (bag / "good_0.mcap").unlink()
    with pytest.raises(BagError, match="missing: good_0.mcap"):
        read_all(bag)


def test_truncated_mcap(bag: Path) -> None:
    data = (bag / "good_0.mcap").read_bytes()
    (bag / "good_0.mcap").write_bytes(data[:-100])
    with pytest.raises(BagError, match=f"{bag}: .*good_0.mcap is truncated or corrupt"):
        read_all(bag)


def test_corrupt_chunk(tmp_path: Path) -> None:
    path = write_bag(tmp_path / "corrupt", compression="none")
    data = bytearray((path / "corrupt_0.mcap").read_bytes())
    middle = len(data) // 3
    data[middle:middle + 64] = bytes(64)  # zero 64 bytes inside the chunk
    (path / "corrupt_0.mcap").write_bytes(bytes(data))
    with pytest.raises(BagError, match=str(path)):
        read_all(path)


def test_required_topic_missing_or_of_the_wrong_type(bag: Path) -> None:
    with BagReader(bag) as reader:
        reader.require(m.CMD_APPLIED_TOPIC, m.TWIST_STAMPED)
        with pytest.raises(BagError, match="required topic /cmd .* is missing"):
            reader.require("/cmd", m.TWIST_STAMPED)
        with pytest.raises(BagError, match="/cmd_vel is recorded as geometry_msgs/msg/Twist, "
                                           "expected geometry_msgs/msg/TwistStamped"):
            reader.require("/cmd_vel", m.TWIST_STAMPED)
