"""Training on one trajectory (a bag recorded from the live graph, ``episode_steps: 0``):
validation windows come from a held-out time segment with a gap, and too little data is a
one-line error with the counts (issue 15)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from adnode_ros.cli import main as cli_main
from adnode_ros.data import messages as m
from adnode_ros.data.bag_io import BagWriter
from adnode_ros.data.dataset import (
    min_training_steps,
    split_for_training,
    split_trajectories,
    time_segments,
)
from adnode_ros.data.windows import Trajectory, make_windows
from adnode_ros.robots import get_robot
from scipy.linalg import expm

MSD = get_robot("msd")
DT_NS = round(MSD.dt * 1e9)
K_SPRING, B_DAMP, MASS = 5.0, 1.0, 3.0


def trajectory(steps: int, start_ns: int = 0) -> Trajectory:
    """A mass-spring-damper trajectory (exact zero-order hold, force redrawn every 10 steps)."""
    rng = np.random.default_rng(steps)
    aug = np.zeros((3, 3))
    aug[:2, :2] = [[0.0, 1.0], [-K_SPRING / MASS, -B_DAMP / MASS]]
    aug[1, 2] = 1.0 / MASS
    phi = expm(aug * MSD.dt)
    forces = np.repeat(rng.uniform(-10, 10, (steps // 10 + 1, 1)), 10, axis=0)[:steps]
    x = np.zeros((steps + 1, 2))
    for t in range(steps):
        x[t + 1] = phi[:2, :2] @ x[t] + phi[:2, 2] * forces[t, 0]
    return Trajectory(x, forces, np.full((steps + 1, 1), MASS),
                      start_ns + np.arange(steps + 1, dtype=np.int64) * DT_NS)


def write_bag(path: Path, tr: Trajectory) -> Path:
    """One trajectory as the graph records it: odometry, env factors and applied actions."""
    with BagWriter(path, robot="msd") as bag:
        for topic, msgtype in ((m.GROUND_TRUTH_TOPIC, m.ODOMETRY), (m.ENV_TOPIC, m.JOINT_STATE),
                               (m.CMD_APPLIED_TOPIC, m.TWIST_STAMPED)):
            bag.add_connection(topic, msgtype)
        for i, stamp in enumerate(tr.stamps_ns.tolist()):
            bag.write(m.GROUND_TRUTH_TOPIC, stamp, m.state_to_odometry(MSD, tr.states[i], stamp))
            bag.write(m.ENV_TOPIC, stamp, m.env_to_joint_state(MSD, tr.env[i], stamp))
            if i < tr.length:
                bag.write(m.CMD_APPLIED_TOPIC, stamp,
                          m.action_to_twist_stamped(MSD, tr.actions[i], stamp))
    return path


def test_one_trajectory_is_split_in_time_with_a_gap():
    tr = trajectory(200)
    m_hist, horizon = 5, 20
    need = m_hist + horizon
    train, val, how = split_for_training([tr], 0.2, 0, m_hist, horizon)
    assert how == "time segments" and len(train) == len(val) == 1
    head, tail = train[0], val[0]
    assert tail.length == 40                                     # the last 20 % of 200 steps
    np.testing.assert_array_equal(tail.stamps_ns, tr.stamps_ns[-41:])
    np.testing.assert_array_equal(tail.states, tr.states[-41:])
    np.testing.assert_array_equal(tail.actions, tr.actions[-40:])
    # the head starts at the start and stops `need` states before the tail
    assert head.length == 200 - 40 - need - 1
    np.testing.assert_array_equal(head.states, tr.states[:head.length + 1])
    np.testing.assert_array_equal(head.actions, tr.actions[:head.length])
    first_val = int(np.flatnonzero(tr.stamps_ns == tail.stamps_ns[0])[0])
    last_train = int(np.flatnonzero(tr.stamps_ns == head.stamps_ns[-1])[0])
    assert first_val - last_train == need + 1
    # no window of the whole trajectory (states k−M … k+H) touches both sets
    for k in range(m_hist, tr.length - horizon + 1):
        assert not (k - m_hist <= last_train and k + horizon >= first_val), k
    assert len(make_windows(train, m_hist, horizon)) == head.length - need + 1
    assert len(make_windows(val, m_hist, horizon)) == tail.length - need + 1


def test_time_segments_at_the_minimum_length():
    need = 25
    one, each = min_training_steps(5, 20)
    assert (one, each) == (3 * need + 1, need)
    head, tail = time_segments(trajectory(one), 0.2, need)
    assert head.length == tail.length == need
    assert time_segments(trajectory(one - 1), 0.2, need) is None


def test_several_trajectories_keep_the_split_by_trajectory():
    trajectories = [trajectory(30, start_ns=i * 10**10) for i in range(10)]
    train, val, how = split_for_training(trajectories, 0.2, 7, 5, 20)
    expected = split_trajectories(trajectories, 0.2, 7)
    assert how == "trajectories"
    assert [t.stamps_ns[0] for t in train] == [t.stamps_ns[0] for t in expected[0]]
    assert [t.stamps_ns[0] for t in val] == [t.stamps_ns[0] for t in expected[1]]


def test_short_held_out_trajectories_fall_back_to_time_segments():
    """Two trajectories, one too short: whichever the seed holds out, the long one is split."""
    trajectories = [trajectory(3), trajectory(200, start_ns=10**10)]
    for seed in range(4):
        train, val, how = split_for_training(trajectories, 0.5, seed, 5, 20)
        assert how == "time segments"
        assert len(val) == 1 and val[0].stamps_ns[-1] == trajectories[1].stamps_ns[-1]
        assert [t.length for t in train] == [200 - 100 - 25 - 1]


@pytest.mark.parametrize("lengths, have", [
    ([3], "1 trajectory with 3 steps"),
    ([75], "1 trajectory with 75 steps"),
    ([30, 10], "2 trajectories with 40 steps (longest 30)"),
])
def test_too_little_data_says_how_much_there_is_and_is_needed(lengths, have):
    trajectories = [trajectory(n, start_ns=i * 10**10) for i, n in enumerate(lengths)]
    with pytest.raises(ValueError) as err:
        split_for_training(trajectories, 0.2, 0, 5, 20)
    text = str(err.value)
    assert have in text and "history 5 + horizon 20" in text
    assert "at least 76 steps" in text and "two of at least 25 steps" in text
    with pytest.raises(ValueError, match="val_fraction"):
        split_for_training(trajectories, 0.0, 0, 5, 20)


def test_train_on_a_3_step_bag_prints_one_line_with_the_counts(tmp_path, capsys):
    bag = write_bag(tmp_path / "three", trajectory(3))
    assert cli_main(["train", "msd", "--model", "adnode_p1", "--data", str(bag),
                     "--out", str(tmp_path / "models"), "--profile", "quick"]) == 1
    err = capsys.readouterr().err
    assert "Traceback" not in err
    errors = [ln for ln in err.splitlines() if "error" in ln]  # the rest is tqdm's progress
    assert len(errors) == 1 and err.strip().splitlines()[-1] == errors[0], err
    line = errors[0]
    assert line.startswith("adnode train: error: ") and str(bag) in line
    assert "1 trajectory with 3 steps" in line
    assert "history 5 + horizon 20 needs one trajectory of at least 76 steps" in line
    assert "longest has 0 actions" not in line
    assert not (tmp_path / "models" / "adnode_p1").exists()


def test_a_single_long_trajectory_trains_with_the_quick_profile(tmp_path, capsys):
    bag = write_bag(tmp_path / "live", trajectory(240))
    out = tmp_path / "models"
    assert cli_main(["train", "msd", "--model", "adnode_p1", "adnode_p2", "--data", str(bag),
                     "--out", str(out), "--profile", "quick", "--threads", "1"]) == 0
    table = capsys.readouterr().out
    for kind in ("adnode_p1", "adnode_p2"):
        config = json.loads((out / kind / "config.json").read_text())
        training = config["training"]
        assert training["profile"] == "quick"
        assert training["validation_split"] == "time segments"
        assert f"| {kind} |" in table
    p1 = json.loads((out / "adnode_p1" / "config.json").read_text())["training"]
    # 240 steps: validation = the last 48, a gap of 25 states, training = the first 166
    assert p1["val_windows"] == 48 - 25 + 1 and p1["train_windows"] == 166 - 25 + 1
    assert np.isfinite(p1["val_rmse_position_last_step"])
