"""The sample bags shipped in bags/ are real rosbag2 bags: rosbags and mcap + mcap-ros2-support
(a reader that is not the writer) decode them message for message, and training reads them."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import yaml
from adnode_ros.data.dataset import read_trajectories
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader

BAGS = Path(__file__).resolve().parents[2] / "bags"
SAMPLES = {"diffdrive": "diffdrive_sample", "quadrotor": "quadrotor_sample", "msd": "msd_sample"}


def flatten(msg, prefix=""):
    """Every leaf field of a decoded message as {dotted name: value}."""
    out = {}
    if dataclasses.is_dataclass(msg):
        fields = [f.name for f in dataclasses.fields(msg) if not f.name.startswith("__")]
    else:
        fields = list(getattr(msg, "__slots__", ()))
    if not fields:
        return {prefix: msg}
    for f in fields:
        name = f.lstrip("_")
        value = getattr(msg, f)
        if hasattr(value, "__slots__") or hasattr(value, "__dataclass_fields__"):
            out.update(flatten(value, f"{prefix}{name}."))
        else:
            out[f"{prefix}{name}"] = np.asarray(value).tolist() if not isinstance(
                value, (str, bytes)) else value
    return out


@pytest.mark.parametrize("robot", sorted(SAMPLES))
def test_both_readers_decode_every_message_alike(robot):
    bag = BAGS / SAMPLES[robot]
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["storage_identifier"] == "mcap"
    assert sum(f.stat().st_size for f in bag.iterdir()) <= 5 * 1024 * 1024
    with AnyReader([bag]) as reader:
        ours = [(c.topic, t, flatten(reader.deserialize(raw, c.msgtype)))
                for c, t, raw in reader.messages()]
    theirs = []
    for name in meta["relative_file_paths"]:
        with open(bag / name, "rb") as f:
            for schema, channel, message, decoded in make_reader(
                    f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
                assert schema.encoding == "ros2msg"
                theirs.append((channel.topic, message.log_time, flatten(decoded)))
    assert len(ours) == len(theirs) == meta["message_count"] > 100
    key = lambda m: (m[1], m[0])  # noqa: E731
    for (topic_a, t_a, a), (topic_b, t_b, b) in zip(sorted(ours, key=key),
                                                    sorted(theirs, key=key)):
        assert (topic_a, t_a) == (topic_b, t_b)
        assert a.keys() == b.keys() and all(a[k] == b[k] for k in a), topic_a


@pytest.mark.parametrize("robot", sorted(SAMPLES))
def test_sample_bag_reads_into_trajectories(robot):
    trajs = read_trajectories([BAGS / SAMPLES[robot]], robot, progress=False)
    assert len(trajs) >= 4 and all(t.length == 50 for t in trajs)
    assert all(np.all(np.isfinite(t.states)) and np.all(np.isfinite(t.env)) for t in trajs)
