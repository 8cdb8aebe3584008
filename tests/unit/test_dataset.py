"""Dataset reader: pairing by /cmd_applied stamps, episode cuts, repeated and decreasing stamps,
missing topics, and the seeded train/validation split."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from adnode_ros.data import messages as m
from adnode_ros.data.bag_io import BagError, BagWriter
from adnode_ros.data.dataset import (
    load_windows,
    read_trajectories,
    split_trajectories,
    split_windows,
    validation_ids,
)
from adnode_ros.robots import get_robot

MSD = get_robot("msd")
DT_NS = round(MSD.dt * 1e9)  # 50 ms
GAP_NS = 1_000_000_000


def state_at(stamp_ns: int) -> np.ndarray:
    """A distinct state [x, v] for every stamp, so a wrong pairing shows."""
    return np.array([stamp_ns * 1e-9, -stamp_ns * 1e-10])


def action_at(stamp_ns: int) -> np.ndarray:
    return np.array([stamp_ns * 1e-8 - 3.0])


def env_at(stamp_ns: int) -> np.ndarray:
    return np.array([2.0 + stamp_ns * 1e-10])


def episode_stamps(start_ns: int, n_states: int) -> list[int]:
    return [start_ns + k * DT_NS for k in range(n_states)]


def write(path: Path, records: list[tuple[str, int, object]], robot: str | None = "msd",
          topics: dict[str, str] | None = None) -> Path:
    """Write (topic, log time, message) records in the given order."""
    topics = topics or {m.GROUND_TRUTH_TOPIC: m.ODOMETRY, m.CMD_APPLIED_TOPIC: m.TWIST_STAMPED,
                        m.ENV_TOPIC: m.JOINT_STATE}
    with BagWriter(path, robot=robot) as bag:
        for topic, msgtype in topics.items():
            bag.add_connection(topic, msgtype)
        for topic, log_ns, msg in records:
            bag.write(topic, log_ns, msg)
    return path


def step_records(stamp: int, with_action: bool = True, with_env: bool = True,
                 action_delay_ns: int = 0) -> list[tuple[str, int, object]]:
    """The messages the graph publishes for the state stamped ``stamp``; the applied action may
    arrive ``action_delay_ns`` later (its header stamp stays ``stamp``)."""
    out = [(m.GROUND_TRUTH_TOPIC, stamp, m.state_to_odometry(MSD, state_at(stamp), stamp))]
    if with_env:
        out.append((m.ENV_TOPIC, stamp, m.env_to_joint_state(MSD, env_at(stamp), stamp)))
    if with_action:
        out.append((m.CMD_APPLIED_TOPIC, stamp + action_delay_ns,
                    m.action_to_twist_stamped(MSD, action_at(stamp), stamp)))
    return out


def episodes_records(lengths: list[int], **kw) -> tuple[list, list[list[int]]]:
    """Records of episodes with ``lengths`` actions each, 1 s apart, and their state stamps."""
    records, stamps, start = [], [], 0
    for n in lengths:
        st = episode_stamps(start, n + 1)
        for i, s in enumerate(st):
            records += step_records(s, with_action=i < n, **kw)
        stamps.append(st)
        start = st[-1] + GAP_NS
    return records, stamps


def assert_trajectory(tr, stamps: list[int]) -> None:
    np.testing.assert_array_equal(tr.stamps_ns, stamps)
    np.testing.assert_array_equal(tr.states, [state_at(s) for s in stamps])
    np.testing.assert_array_equal(tr.actions, [action_at(s) for s in stamps[:-1]])
    np.testing.assert_array_equal(tr.env, [env_at(s) for s in stamps])


def read(path: Path, **kw):
    return read_trajectories(path, "msd", progress=False, **kw)


def test_pairs_by_cmd_applied_stamp_whatever_the_arrival_order(tmp_path: Path) -> None:
    """/cmd_applied arrives after the next state (log time stamp + 1.2·dt), and within a stamp
    the topics come shuffled; pairing uses header stamps only."""
    records, stamps = episodes_records([6, 4], action_delay_ns=DT_NS + DT_NS // 5)
    order = np.random.default_rng(0).permutation(len(records))
    records = sorted((records[i] for i in order), key=lambda r: r[1])  # stable by log time
    trajectories = read(write(tmp_path / "b", records))
    assert [t.length for t in trajectories] == [6, 4]
    for tr, st in zip(trajectories, stamps, strict=True):
        assert_trajectory(tr, st)


def test_repeated_stamps_are_dropped(tmp_path: Path) -> None:
    """Lock-step re-publishes (same stamp again, later log time) change nothing."""
    records, stamps = episodes_records([5])
    repeated = []
    for topic, log, msg in records:
        repeated.append((topic, log, msg))
        if m.header_stamp_ns(msg) % (2 * DT_NS) == 0:  # every other step, every topic
            repeated.append((topic, log + 1, msg))
    assert len(repeated) > len(records)
    (tr,) = read(write(tmp_path / "b", repeated))
    assert_trajectory(tr, stamps[0])


def test_decreasing_stamps_are_rejected(tmp_path: Path) -> None:
    records, _ = episodes_records([5])
    late = 2 * DT_NS
    records.append((m.GROUND_TRUTH_TOPIC, 10 * DT_NS,
                    m.state_to_odometry(MSD, state_at(late), late)))
    with pytest.raises(BagError, match=r"header stamps on /sim/ground_truth decrease: "
                                       r"100000000 ns after 250000000 ns"):
        read(write(tmp_path / "b", records))


def test_episode_gaps_and_lost_steps_cut_trajectories(tmp_path: Path) -> None:
    """A gap > 3·dt starts an episode; a lost state (2·dt) also cuts; jitter (1.2·dt) does
    not; a state without an applied action ends its trajectory; actions with no state are
    ignored."""
    jitter = DT_NS + DT_NS // 5
    st = [0, DT_NS, 2 * DT_NS, 2 * DT_NS + jitter,             # run A: 0 … 3
          4 * DT_NS + jitter,                                  # lost step before: run B starts
          5 * DT_NS + jitter, 6 * DT_NS + jitter,              # run B (no action at its end)
          7 * DT_NS + jitter, 8 * DT_NS + jitter,              # run C
          8 * DT_NS + jitter + 4 * DT_NS,                      # gap 4·dt > 3·dt: run D
          9 * DT_NS + jitter + 4 * DT_NS]
    no_action = {st[6], st[8], st[10]}
    records = []
    for s in st:
        records += step_records(s, with_action=s not in no_action)
    records.append((m.CMD_APPLIED_TOPIC, st[-1] + 7,
                    m.action_to_twist_stamped(MSD, [0.0], st[-1] + 7)))  # no state at this stamp
    trajectories = read(write(tmp_path / "b", records))
    for tr, run in zip(trajectories, [st[0:4], st[4:7], st[7:9], st[9:11]], strict=True):
        assert_trajectory(tr, run)


def test_missing_env_factors(tmp_path: Path) -> None:
    records, stamps = episodes_records([4])
    no_env = [r for r in records if r[0] != m.ENV_TOPIC]
    topics = {m.GROUND_TRUTH_TOPIC: m.ODOMETRY, m.CMD_APPLIED_TOPIC: m.TWIST_STAMPED}
    path = write(tmp_path / "noenv", no_env, topics=topics)
    with pytest.raises(BagError, match="required topic /sim/env_factors"):
        read(path)
    (tr,) = read(path, privileged=False)
    np.testing.assert_array_equal(tr.states, [state_at(s) for s in stamps[0]])
    assert tr.env.shape == (5, 1) and np.all(np.isnan(tr.env))
    # privileged: a state without env factors cannot be used and cuts the chain
    holes = [r for r in records if not (r[0] == m.ENV_TOPIC and r[1] == 2 * DT_NS)]
    first, second = read(write(tmp_path / "holes", holes))
    assert_trajectory(first, stamps[0][:2])
    assert_trajectory(second, stamps[0][3:])


def test_odom_state_topic_and_other_topic_names(tmp_path: Path) -> None:
    records, stamps = episodes_records([3])
    renamed = [(m.ODOM_TOPIC if t == m.GROUND_TRUTH_TOPIC else t, s, msg)
               for t, s, msg in records]
    path = write(tmp_path / "odom", renamed, topics={
        m.ODOM_TOPIC: m.ODOMETRY, m.CMD_APPLIED_TOPIC: m.TWIST_STAMPED, m.ENV_TOPIC: m.JOINT_STATE})
    with pytest.raises(BagError, match="/sim/ground_truth"):
        read(path)
    (tr,) = read(path, state_topic=m.ODOM_TOPIC)
    assert_trajectory(tr, stamps[0])


def test_bag_errors(tmp_path: Path) -> None:
    records, _ = episodes_records([3])
    no_cmd = [r for r in records if r[0] != m.CMD_APPLIED_TOPIC]
    path = write(tmp_path / "nocmd", no_cmd,
                 topics={m.GROUND_TRUTH_TOPIC: m.ODOMETRY, m.ENV_TOPIC: m.JOINT_STATE})
    with pytest.raises(BagError, match=f"{path}: required topic /cmd_applied"):
        read(path)
    as_twist = [(t, s, msg.twist if t == m.CMD_APPLIED_TOPIC else msg) for t, s, msg in records]
    path = write(tmp_path / "twist", as_twist, topics={
        m.GROUND_TRUTH_TOPIC: m.ODOMETRY, m.CMD_APPLIED_TOPIC: m.TWIST, m.ENV_TOPIC: m.JOINT_STATE})
    with pytest.raises(BagError, match="/cmd_applied is recorded as geometry_msgs/msg/Twist"):
        read(path)
    path = write(tmp_path / "robot", records, robot="diffdrive")
    with pytest.raises(BagError, match="recorded for robot 'diffdrive', read as 'msd'"):
        read(path)
    bad = records + [(m.GROUND_TRUTH_TOPIC, 10**10, m.state_to_odometry(MSD, [0.0, 0.0], 10**10))]
    bad[-1][2].pose.pose.position.x = float("nan")
    with pytest.raises(BagError, match="bad message on /sim/ground_truth: .*NaN"):
        read(write(tmp_path / "nan", bad))
    with pytest.raises(BagError, match="no bag paths"):
        read_trajectories([], "msd")


def test_several_bags_and_windows(tmp_path: Path) -> None:
    r1, _ = episodes_records([12, 12])
    r2, _ = episodes_records([12])
    paths = [write(tmp_path / "a", r1), write(tmp_path / "b", r2)]
    assert [t.length for t in read(paths)] == [12, 12, 12]
    windows = load_windows(paths, "msd", history_len=5, horizon=4, progress=False)
    assert len(windows) == 3 * (12 - 5 - 4 + 1)
    assert windows.history.shape == (len(windows), 5, MSD.nx + MSD.nu)
    np.testing.assert_array_equal(np.unique(windows.traj_index), [0, 1, 2])


def test_validation_split_is_seeded_and_by_trajectory(tmp_path: Path) -> None:
    records, _ = episodes_records([10] * 10)
    path = write(tmp_path / "b", records)
    windows = load_windows(path, "msd", history_len=2, horizon=3, progress=False)
    train, val = split_windows(windows, val_fraction=0.2, seed=7)
    again = split_windows(windows, val_fraction=0.2, seed=7)
    np.testing.assert_array_equal(val.traj_index, again[1].traj_index)
    assert len(np.unique(val.traj_index)) == 2
    assert not set(train.traj_index) & set(val.traj_index)
    assert len(train) + len(val) == len(windows)
    other = {tuple(validation_ids(10, 0.2, s)) for s in range(20)}
    assert len(other) > 1
    trajectories = read(path)
    tr_train, tr_val = split_trajectories(trajectories, 0.2, seed=7)
    np.testing.assert_array_equal([t.stamps_ns[0] for t in tr_val],
                                  [trajectories[i].stamps_ns[0]
                                   for i in validation_ids(10, 0.2, 7)])
    assert len(tr_train) == 8
    assert len(validation_ids(1, 0.5, 0)) == 0 and len(validation_ids(3, 0.01, 0)) == 1
    with pytest.raises(ValueError, match="val_fraction"):
        validation_ids(10, 1.0, 0)


@pytest.mark.parametrize("quaternion, match", [
    ((0.0, 0.0, float("inf"), 1.0), "NaN or Inf"),
    ((0.0, float("nan"), 0.0, 1.0), "NaN or Inf"),
    ((0.0, 0.0, 0.0, 0.0), "zero quaternion"),
    ((0.0, 0.0, 0.0, 0.99), r"not a unit quaternion: norm 0\.99"),
])
def test_odometry_with_a_non_unit_quaternion_is_a_clear_bag_error(tmp_path: Path, quaternion,
                                                                  match: str) -> None:
    records, stamps = episodes_records([6])
    topic, log_ns, bad = next(r for r in records if r[0] == m.GROUND_TRUTH_TOPIC
                              and r[1] == stamps[0][3])
    o = bad.pose.pose.orientation
    o.x, o.y, o.z, o.w = quaternion
    path = write(tmp_path / "quaternion", records)
    with pytest.raises(BagError, match=f"{path}: bad message on /sim/ground_truth: "
                                       f"odometry orientation .*{match}") as err:
        read(path)
    assert f"message 3 on the topic, header stamp {stamps[0][3]} ns" in str(err.value)
