"""collect -> bag -> read_trajectories reproduces what the simulator produced; the policies."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from adnode_ros.collect import simulated as collection
from adnode_ros.collect.simulated import (
    STEPS_PER_TRAJECTORY,
    DiffDrivePolicy,
    collect,
)
from adnode_ros.data import messages as m
from adnode_ros.data.bag_io import BagReader
from adnode_ros.data.dataset import read_trajectories
from adnode_ros.robots import get_robot
from adnode_ros.robots.diffdrive import NON_SLIPPERY, SLIPPERY
from adnode_ros.robots.frames import wrap_angle


class RecordingSim:
    """Wraps a simulator and records every state, env factor vector and action it saw."""

    def __init__(self, sim) -> None:
        self.sim, self.spec, self.dt = sim, sim.spec, sim.dt
        self.episodes: list[dict[str, list[np.ndarray]]] = []

    @property
    def state(self) -> np.ndarray:
        return self.sim.state

    @property
    def time(self) -> float:
        return self.sim.time

    def reset(self, seed: int, initial_state=None) -> np.ndarray:
        s = self.sim.reset(seed, initial_state)
        self.episodes.append({"states": [s], "env": [], "actions": []})
        return s

    def step(self, action) -> np.ndarray:
        self.episodes[-1]["actions"].append(np.array(action))
        s = self.sim.step(action)
        self.episodes[-1]["states"].append(s)
        return s

    def env_factors(self) -> np.ndarray:
        e = self.sim.env_factors()
        self.episodes[-1]["env"].append(e)
        return e


@pytest.fixture
def recorded(monkeypatch: pytest.MonkeyPatch) -> list[RecordingSim]:
    """Every simulator the collection builds, wrapped in a RecordingSim."""
    sims: list[RecordingSim] = []
    real = collection.make_simulator

    def make(robot: str, **options) -> RecordingSim:
        sims.append(RecordingSim(real(robot, **options)))
        return sims[-1]
    monkeypatch.setattr(collection, "make_simulator", make)
    return sims


def sim_episodes(sims: list[RecordingSim]) -> list[dict[str, list[np.ndarray]]]:
    """The recorded episodes in the order they ran (each sim may run several)."""
    return [e for s in sims for e in s.episodes]


@pytest.mark.parametrize("robot, n, atol", [
    ("msd", 6, 0.0),          # x and v go into the message as they are: bit-exact
    ("quadrotor", 3, 1e-12),  # velocity rotated into base_link and back
    ("diffdrive", 4, 1e-12),  # yaw -> quaternion -> yaw, velocity rotated
])
def test_collect_then_read_reproduces_the_simulation(tmp_path: Path, recorded, robot: str,
                                                     n: int, atol: float) -> None:
    spec = get_robot(robot)
    path = collect(robot, tmp_path / robot, n_trajectories=n, seed=11, progress=False)
    trajectories = read_trajectories(path, robot, progress=False)
    episodes = sim_episodes(recorded)
    if robot == "diffdrive":  # one sim per texture: episodes alternate between them
        episodes = [recorded[i % 2].episodes[i // 2] for i in range(n)]
    assert len(trajectories) == len(episodes) == n
    step_ns, gap_ns = round(spec.dt * 1e9), 1_000_000_000
    start = 0
    for tr, ep in zip(trajectories, episodes, strict=True):
        assert tr.length == STEPS_PER_TRAJECTORY
        states = np.array(ep["states"])
        got = tr.states.copy()
        for i in spec.angle_indices:
            got[:, i] = states[:, i] + wrap_angle(got[:, i] - states[:, i])
        np.testing.assert_allclose(got, states, rtol=0, atol=atol)
        np.testing.assert_array_equal(tr.actions, ep["actions"])
        np.testing.assert_array_equal(tr.env, ep["env"])
        np.testing.assert_array_equal(tr.stamps_ns, start + step_ns * np.arange(tr.length + 1))
        start = int(tr.stamps_ns[-1]) + gap_ns


@pytest.mark.parametrize("robot, command_topic, command_type", [
    ("msd", "/cmd", m.TWIST_STAMPED), ("diffdrive", "/cmd_vel", m.TWIST)])
def test_bag_carries_the_live_graph_topics(tmp_path: Path, robot: str, command_topic: str,
                                           command_type: str) -> None:
    path = collect(robot, tmp_path / robot, n_trajectories=2, seed=0, progress=False,
                   split_duration_s=1.0)
    with BagReader(path) as bag:
        info = bag.info()
        commands = [msg for _, _, msg in bag.messages([command_topic])]
        applied = [msg for _, _, msg in bag.messages([m.CMD_APPLIED_TOPIC])]
    n_pairs = 2 * STEPS_PER_TRAJECTORY
    assert info["robot"] == robot and len(info["files"]) > 1
    assert info["topics"] == {
        m.GROUND_TRUTH_TOPIC: {"type": m.ODOMETRY, "count": n_pairs + 2},
        m.ENV_TOPIC: {"type": m.JOINT_STATE, "count": n_pairs + 2},
        command_topic: {"type": command_type, "count": n_pairs},
        m.CMD_APPLIED_TOPIC: {"type": m.TWIST_STAMPED, "count": n_pairs}}
    spec = get_robot(robot)
    np.testing.assert_array_equal([m.twist_to_action(spec, c) for c in commands],
                                  [m.twist_to_action(spec, a) for a in applied])


def test_collection_is_deterministic_and_the_test_set_differs(tmp_path: Path) -> None:
    def actions(name: str, test_set: bool) -> np.ndarray:
        p = collect("msd", tmp_path / name, 3, seed=5, test_set=test_set, progress=False)
        return np.stack([t.actions for t in read_trajectories(p, "msd", progress=False)])
    train = actions("a", False)
    np.testing.assert_array_equal(train, actions("b", False))
    test = actions("c", True)
    assert test.shape == train.shape and not np.allclose(test, train)
    assert np.abs(test).max() <= collection.POLICIES["msd"][True].force_range


def test_diffdrive_policy_grid_textures_and_held_actions(tmp_path: Path, recorded) -> None:
    policy = DiffDrivePolicy()
    grid = policy.grid()
    assert grid.shape == (policy.grid_points ** 2 * policy.headings, 3)
    assert np.all(np.abs(grid[:, :2]) <= policy.grid_half_width)
    test_grid = DiffDrivePolicy(grid_offset=0.5).grid()
    assert not np.any(np.all(np.isclose(grid[:, None], test_grid[None]), axis=-1))
    path = collect("diffdrive", tmp_path / "dd", 4, seed=1, progress=False)
    trajectories = read_trajectories(path, "diffdrive", progress=False)
    spec = get_robot("diffdrive")
    for i, tr in enumerate(trajectories):
        texture = NON_SLIPPERY if i % 2 == 0 else SLIPPERY
        both_wheels = texture + texture  # left_… then right_… friction triplets
        np.testing.assert_array_equal(tr.env, np.tile(both_wheels, (tr.length + 1, 1)))
        assert np.all(tr.actions == tr.actions[0])  # one action held
        assert np.all(np.abs(tr.actions) <= spec.action_high)
        np.testing.assert_allclose(tr.states[0, :3], grid[i // 2], atol=1e-12)


def test_quadrotor_policy_stays_near_hover_under_constant_wind(tmp_path: Path) -> None:
    path = collect("quadrotor", tmp_path / "q", 3, seed=2, progress=False)
    for tr in read_trajectories(path, "quadrotor", progress=False):
        assert np.all(tr.env == tr.env[0]) and -1.0 <= tr.env[0, 0] <= 1.0
        np.testing.assert_array_equal(tr.env[0, 1:], [0.0, 0.0])
        qw, qx, qy = tr.states[:, 6], tr.states[:, 7], tr.states[:, 8]
        tilt = np.arccos(np.clip(1.0 - 2.0 * (qx ** 2 + qy ** 2), -1.0, 1.0))
        assert tilt.max() < 0.8, "the random actions tumble the quadrotor"
        assert np.abs(tr.states[:, :3]).max() < 2.0 and np.all(qw ** 2 > 0.0)
        assert len(np.unique(tr.actions[:, 0])) == STEPS_PER_TRAJECTORY // 5  # held 5 steps


def test_msd_policy_masses_in_training_range(tmp_path: Path) -> None:
    path = collect("msd", tmp_path / "msd", 8, seed=3, progress=False)
    masses = [tr.env[0, 0] for tr in read_trajectories(path, "msd", progress=False)]
    assert all(2.0 <= x <= 8.0 for x in masses) and len(set(masses)) == 8


def test_diffdrive_action_hold_redraws_every_n_steps():
    """action_hold 0 keeps one action per trajectory (the paper); N re-draws it every N."""
    from dataclasses import replace

    from adnode_ros.collect.simulated import POLICIES
    from adnode_ros.robots import get_robot

    spec = get_robot("diffdrive")
    held = POLICIES["diffdrive"][False].make(spec)(0, np.random.default_rng(0)).actions
    assert np.all(held == held[0])
    varying = replace(POLICIES["diffdrive"][False], action_hold=5).make(spec)(
        0, np.random.default_rng(0)).actions
    blocks = varying.reshape(10, 5, 2)
    assert np.all(blocks == blocks[:, :1]) and len(np.unique(blocks[:, 0, 0])) == 10


def test_camera_collection_records_the_pipelines_estimates_beside_the_truth(tmp_path):
    spec = get_robot("diffdrive")
    policy = DiffDrivePolicy(action_hold=3, steps=12, camera=True).make(spec)
    bag = collect("diffdrive", tmp_path / "cam", 2, seed=3, policy=policy, camera=True,
                  progress=False)
    truth = read_trajectories(bag, "diffdrive", progress=False)
    seen = read_trajectories(bag, "diffdrive", state_topic=m.ODOM_TOPIC, progress=False)
    assert [t.stamps_ns.tolist() for t in seen] == [t.stamps_ns.tolist() for t in truth]
    for est, gt in zip(seen, truth, strict=True):
        np.testing.assert_array_equal(est.actions, gt.actions)
        assert np.abs(est.states[:, :2] - gt.states[:, :2]).max() < 0.003  # m
        assert np.abs(wrap_angle(est.states[:, 2] - gt.states[:, 2])).max() < 0.05  # rad
        assert np.all(est.states[0, 3:] == 0.0)  # an episode's first frame: at rest
        # velocity: the position two frames (one control step, 0.04 s) earlier
        v = (est.states[2:, :2] - est.states[1:-1, :2]) / spec.dt
        np.testing.assert_allclose(est.states[2:, 3:5], v, atol=1e-9)


def test_camera_collection_needs_a_rendering_policy(tmp_path):
    with pytest.raises(ValueError, match="rendering simulator"):
        collect("diffdrive", tmp_path / "cam", 1, seed=0, camera=True, progress=False,
                policy=DiffDrivePolicy(steps=3).make(get_robot("diffdrive")))
    with pytest.raises(ValueError, match="diff-drive camera"):
        collect("msd", tmp_path / "msd", 1, seed=0, camera=True, progress=False)


def test_quadrotor_collection_takes_a_wind_range_per_axis(tmp_path):
    """``--wind-range`` per axis: every trajectory's constant wind lies in its axis' range;
    the default policy keeps y and z at 0 (the paper's x-only training winds)."""
    from adnode_ros.cli import main
    from adnode_ros.data.dataset import read_trajectories

    out = tmp_path / "xyz"
    assert main(["collect", "quadrotor", "--out", str(out), "--trajectories", "6",
                 "--wind-range", "x", "-1", "1", "--wind-range", "y", "-2", "2",
                 "--wind-range", "z", "0.5", "1.5"]) == 0
    winds = np.array([t.env[0] for t in read_trajectories([out], "quadrotor", progress=False)])
    assert winds.shape == (6, 3) and np.all(np.abs(winds[:, 0]) <= 1.0)
    assert np.all(np.abs(winds[:, 1]) <= 2.0) and np.any(np.abs(winds[:, 1]) > 1e-6)
    assert np.all((winds[:, 2] >= 0.5) & (winds[:, 2] <= 1.5))
    plain = tmp_path / "x"
    assert main(["collect", "quadrotor", "--out", str(plain), "--trajectories", "3"]) == 0
    env = np.array([t.env[0] for t in read_trajectories([plain], "quadrotor", progress=False)])
    assert np.all(env[:, 1:] == 0.0)
    assert main(["collect", "quadrotor", "--out", str(tmp_path / "bad"), "--trajectories", "1",
                 "--wind-range", "w", "0", "1"]) == 1
