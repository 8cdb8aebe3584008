"""`adnode bag reindex`: a bag whose writer died (its open split has no footer), a truncated or
corrupt split and a lost metadata.yaml become readable bags again — by BagReader, rosbags'
AnyReader and the mcap library — holding every message the files still have; folders with
nothing recoverable are one clear BagError."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
import yaml
from adnode_ros.cli import main
from adnode_ros.data import messages as m
from adnode_ros.data.bag_io import BagError, BagReader, BagWriter
from adnode_ros.data.bag_reindex import DAMAGED_SUFFIX, reindex_bag
from adnode_ros.robots import get_robot
from rosbags.highlevel import AnyReader

SPEC = get_robot("diffdrive")
STEP_NS = 40_000_000
#: Small chunks, so an open split holds finished chunks (the recorder's are 1 MiB of images).
CHUNK = 2048
STEPS = 200
SPLIT_S = 2.0


def messages(steps: int = STEPS):
    """(topic, stamp, message) of a diff-drive run: odometry and applied command each step."""
    for k in range(steps):
        t = k * STEP_NS
        state = [0.001 * k, 0.002 * k, 0.01 * k, 0.1, 0.0, 0.05]
        yield m.GROUND_TRUTH_TOPIC, t, m.state_to_odometry(SPEC, state, t)
        yield m.CMD_APPLIED_TOPIC, t, m.action_to_twist_stamped(SPEC, [0.3, -0.1], t)


def open_writer(path: Path, split_s: float | None = SPLIT_S) -> BagWriter:
    writer = BagWriter(path, robot="diffdrive", split_duration_s=split_s, chunk_size=CHUNK,
                       compression="none")
    writer.open()
    writer.add_connection(m.GROUND_TRUTH_TOPIC, m.ODOMETRY)
    writer.add_connection(m.CMD_APPLIED_TOPIC, m.TWIST_STAMPED)
    return writer


def killed_bag(tmp_path: Path) -> tuple[Path, list[int]]:
    """A copy of a bag folder as the disk holds it while its writer still runs (what a
    ``kill -9`` leaves), and the stamps of every ground-truth message written."""
    live = tmp_path / "live" / "killed"
    writer = open_writer(live)
    stamps = []
    for topic, stamp, msg in messages():
        writer.write(topic, stamp, msg)
        if topic == m.GROUND_TRUTH_TOPIC:
            stamps.append(stamp)
    copy = tmp_path / "killed"   # same folder name: the files are named after it
    shutil.copytree(live, copy)   # the OS's view: unflushed buffers are not in it
    writer.close()
    return copy, stamps


def read(path: Path) -> tuple[int, list[int]]:
    """Message count and ground-truth header stamps, checked against rosbags' own reader."""
    with BagReader(path) as bag:
        count = bag.info()["message_count"]
        stamps = [m.header_stamp_ns(msg) for _, _, msg in bag.messages([m.GROUND_TRUTH_TOPIC])]
        assert sum(1 for _ in bag.messages()) == count
        assert bag.robot == "diffdrive"
    with AnyReader([path], default_typestore=m.jazzy_typestore()) as reader:
        assert sum(1 for _ in reader.messages()) == count
    return count, stamps


def test_a_killed_writers_open_split_is_recovered(tmp_path):
    bag, written = killed_bag(tmp_path)
    before, listed = read(bag)   # the closed splits, listed in metadata.yaml
    unlisted = {p.name for p in bag.glob("*.mcap")} - {f"killed_{i}.mcap" for i in range(3)}
    assert unlisted == {"killed_3.mcap"}
    report = reindex_bag(bag)
    assert [(f.name, f.action) for f in report.files] == [
        ("killed_0.mcap", "kept"), ("killed_1.mcap", "kept"), ("killed_2.mcap", "kept"),
        ("killed_3.mcap", "recovered")]
    assert "no footer" in report.files[3].problem or "ends early" in report.files[3].problem
    after, stamps = read(bag)
    assert after == report.message_count > before
    # what is recovered is everything up to the last finished chunk: a prefix of the run, and
    # only the writer's last unfinished chunk (< CHUNK bytes, a few steps) is lost
    assert stamps == written[:len(stamps)] and listed == stamps[:len(listed)]
    lost_steps = len(written) - len(stamps)
    assert 0 <= lost_steps <= 20, lost_steps
    assert (bag / ("killed_3.mcap" + DAMAGED_SUFFIX)).is_file()
    # reindexing again changes nothing
    again = reindex_bag(bag)
    assert [f.action for f in again.files] == ["kept"] * 4
    assert again.message_count == after


@pytest.mark.parametrize("fraction", [0.05, 0.3, 0.5, 0.77, 0.99])
def test_a_truncated_split_keeps_what_it_holds(tmp_path, fraction):
    path = tmp_path / "cut"
    writer = open_writer(path, split_s=None)
    for topic, stamp, msg in messages(60):
        writer.write(topic, stamp, msg)
    writer.close()
    data = (path / "cut_0.mcap").read_bytes()
    (path / "cut_0.mcap").write_bytes(data[:int(len(data) * fraction)])
    with pytest.raises(BagError, match="cut_0.mcap is truncated or corrupt"):
        read(path)
    if fraction < 0.1:   # not even the first chunk: nothing to recover
        with pytest.raises(BagError, match="no .mcap file holds a readable message"):
            reindex_bag(path)
        return
    report = reindex_bag(path)
    count, stamps = read(path)
    assert 0 < count == report.message_count <= 120
    assert stamps == [k * STEP_NS for k in range(len(stamps))]


def test_a_corrupt_chunk_is_skipped_and_the_rest_kept(tmp_path):
    path = tmp_path / "corrupt"
    writer = open_writer(path, split_s=None)
    for topic, stamp, msg in messages(60):
        writer.write(topic, stamp, msg)
    writer.close()
    data = bytearray((path / "corrupt_0.mcap").read_bytes())
    _, stamp, msg = list(messages(60))[60]   # step 30's odometry, inside a chunk
    at = data.find(m.jazzy_typestore().serialize_cdr(msg, m.ODOMETRY))
    assert at > 0
    data[at + 40:at + 72] = bytes(32)   # its pose: the chunk's CRC no longer matches
    (path / "corrupt_0.mcap").write_bytes(bytes(data))
    report = reindex_bag(path)
    assert report.files[0].action == "recovered"
    assert "1 damaged chunk(s) skipped" in report.files[0].problem
    # the chunk is lost, and only it: the messages before and after it are there
    count, stamps = read(path)
    lost = [k * STEP_NS for k in range(60) if k * STEP_NS not in stamps]
    assert 30 * STEP_NS in lost and 0 < len(lost) < 20 and count < 120
    assert stamps == sorted(stamps) and stamps[-1] == 59 * STEP_NS
    assert lost == list(range(lost[0], lost[-1] + STEP_NS, STEP_NS))


def test_a_lost_metadata_yaml_is_rebuilt_with_the_robot(tmp_path):
    path = tmp_path / "nometa"
    writer = open_writer(path)
    for topic, stamp, msg in messages():
        writer.write(topic, stamp, msg)
    writer.close()
    want = yaml.safe_load((path / "metadata.yaml").read_text())
    (path / "metadata.yaml").unlink()
    reindex_bag(path)
    got = yaml.safe_load((path / "metadata.yaml").read_text())
    assert got == want   # the same document the writer wrote
    assert read(path)[0] == 2 * STEPS


def test_nothing_to_recover_is_one_clear_error(tmp_path):
    with pytest.raises(BagError, match="does not exist"):
        reindex_bag(tmp_path / "absent")
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(BagError, match="no .mcap files"):
        reindex_bag(empty)
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "x.mcap").write_bytes(b"#ROSBAG V2.0\n" + bytes(500))
    with pytest.raises(BagError, match=r"x.mcap .*(magic|MCAP)"):
        reindex_bag(foreign)


def test_the_cli_reindexes_then_bag_info_opens_it(tmp_path, capsys):
    bag, _ = killed_bag(tmp_path)
    assert main(["bag", "reindex", str(bag)]) == 0
    out = capsys.readouterr().out
    assert "killed_3.mcap: recovered" in out and "metadata.yaml" in out
    assert main(["bag", "info", str(bag)]) == 0
    assert "files:    4" in capsys.readouterr().out
    assert main(["bag", "reindex", str(tmp_path / "absent")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "absent" in err[0] and "does not exist" in err[0]
