"""Bags -> trajectories -> training windows.

Pairing (docs/architecture.md, "Frames, messages and rates" and "Episodes"): an action on
``/cmd_applied``
stamped t was applied in the state stamped t, and led to the next state of the same episode;
env factors attach to the state with their stamp. A stamp gap > 3·dt between consecutive states
starts a new episode. Within an episode a trajectory is also cut where a step is missing (gap
> ``MAX_STEP_FACTOR``·dt: a lost pose), where a state has no applied action, and (privileged
reading) where a state has no env factors, so every (x_t, u_t, x_{t+1}) spans one control step.

Per topic, a message whose header stamp equals the previous one is dropped (lock-step
re-publishes) and a decreasing stamp is a :class:`BagError`; so is a message that does not
decode (NaN/Inf, wrong sizes or labels, odometry whose orientation is not a unit quaternion:
norm outside 1 ± 1e-3). Stamps are header stamps (ns),
not bag receive times, so arrival order across topics does not matter.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from adnode_ros.data.bag_io import BagError, BagReader
from adnode_ros.data.messages import (
    CMD_APPLIED_TOPIC,
    ENV_TOPIC,
    GROUND_TRUTH_TOPIC,
    JOINT_STATE,
    NS_PER_S,
    ODOMETRY,
    TWIST_STAMPED,
    header_stamp_ns,
    joint_state_to_env,
    odometry_to_state,
    twist_to_action,
)
from adnode_ros.data.windows import Trajectory, WindowSet, make_windows
from adnode_ros.robots import RobotSpec, get_robot

#: Consecutive states further apart than this many control periods are not one step: either an
#: episode start (gap > 3·dt, docs/architecture.md "Episodes") or a lost step; both cut the
#: trajectory.
MAX_STEP_FACTOR = 1.5

BagPaths = str | Path | Sequence[str | Path]


@dataclass
class _Series:
    """Header stamps (ns) and decoded values of one topic, in bag order."""

    topic: str
    stamps: list[int] = field(default_factory=list)
    values: list[np.ndarray] = field(default_factory=list)
    dropped_repeats: int = 0

    def add(self, bag: Path, stamp_ns: int, value: np.ndarray) -> None:
        """Append; drop an equal stamp, BagError on a decreasing one."""
        if self.stamps and stamp_ns <= self.stamps[-1]:
            if stamp_ns == self.stamps[-1]:
                self.dropped_repeats += 1
                return
            raise BagError(f"{bag}: header stamps on {self.topic} decrease: {stamp_ns} ns "
                           f"after {self.stamps[-1]} ns (message {len(self.stamps)})")
        self.stamps.append(stamp_ns)
        self.values.append(value)

    def by_stamp(self) -> dict[int, np.ndarray]:
        return dict(zip(self.stamps, self.values, strict=True))


def _as_paths(bag_paths: BagPaths) -> list[Path]:
    if isinstance(bag_paths, (str, Path)):
        return [Path(bag_paths)]
    paths = [Path(p) for p in bag_paths]
    if not paths:
        raise BagError("no bag paths given")
    return paths


def _as_spec(robot: RobotSpec | str) -> RobotSpec:
    return get_robot(robot) if isinstance(robot, str) else robot


def read_bag_trajectories(path: str | Path, robot: RobotSpec | str,
                          state_topic: str = GROUND_TRUTH_TOPIC, env_topic: str = ENV_TOPIC,
                          action_topic: str = CMD_APPLIED_TOPIC, privileged: bool = True,
                          progress: bool = True) -> list[Trajectory]:
    """Trajectories of one bag (see :func:`read_trajectories`)."""
    spec = _as_spec(robot)
    path = Path(path)
    with BagReader(path) as bag:
        if bag.robot is not None and bag.robot != spec.name:
            raise BagError(f"{path}: recorded for robot {bag.robot!r}, read as {spec.name!r}")
        bag.require(state_topic, ODOMETRY)
        bag.require(action_topic, TWIST_STAMPED)
        has_env = env_topic in bag.topics
        if privileged or has_env:
            bag.require(env_topic, JOINT_STATE)
        decoders: dict[str, Callable[[Any], np.ndarray]] = {
            state_topic: lambda m: odometry_to_state(spec, m),
            action_topic: lambda m: twist_to_action(spec, m),
        }
        if has_env:
            decoders[env_topic] = lambda m: joint_state_to_env(spec, m)
        series = {t: _Series(t) for t in decoders}
        total = sum(bag.topics[t].count for t in decoders)
        with tqdm(total=total, desc=f"reading {path.name}", unit="msg",
                  disable=not progress) as bar:
            for topic, _, msg in bag.messages(list(decoders)):
                stamp = header_stamp_ns(msg)
                try:
                    value = decoders[topic](msg)
                except ValueError as err:   # NaN/Inf, sizes, labels, a non-unit quaternion
                    raise BagError(f"{path}: bad message on {topic}: {err} (message "
                                   f"{len(series[topic].stamps) + series[topic].dropped_repeats}"
                                   f" on the topic, header stamp {stamp} ns)") from None
                series[topic].add(path, stamp, value)
                bar.update()
    env = series[env_topic].by_stamp() if has_env else {}
    return _pair(spec, np.array(series[state_topic].stamps, dtype=np.int64),
                 series[state_topic].values, series[action_topic].by_stamp(), env, privileged)


def _pair(spec: RobotSpec, stamps: np.ndarray, states: list[np.ndarray],
          actions: dict[int, np.ndarray], env: dict[int, np.ndarray],
          privileged: bool) -> list[Trajectory]:
    """Chain states [N] (increasing stamps) with the actions and env factors at their stamps."""
    dt_ns = spec.dt * NS_PER_S
    nan_env = np.full(spec.ne, np.nan)
    if privileged:  # a state without env factors cannot be used; dropping it cuts the chain
        keep = [i for i, s in enumerate(stamps) if int(s) in env]
        stamps, states = stamps[keep], [states[i] for i in keep]
    trajectories: list[Trajectory] = []
    run: list[int] = []

    def flush() -> None:
        if len(run) >= 2:
            st = [int(stamps[i]) for i in run]
            trajectories.append(Trajectory(
                states=np.stack([states[i] for i in run]),
                actions=np.stack([actions[s] for s in st[:-1]]),
                env=np.stack([env.get(s, nan_env) for s in st]),
                stamps_ns=np.array(st, dtype=np.int64)))

    for i in range(len(stamps)):
        if run:
            prev = int(stamps[run[-1]])
            linked = (stamps[i] - prev <= MAX_STEP_FACTOR * dt_ns) and prev in actions
            if not linked:
                flush()
                run = []
        run.append(i)
    flush()
    return trajectories


def read_trajectories(bag_paths: BagPaths, robot: RobotSpec | str,
                      state_topic: str = GROUND_TRUTH_TOPIC, env_topic: str = ENV_TOPIC,
                      action_topic: str = CMD_APPLIED_TOPIC, privileged: bool = True,
                      progress: bool = True) -> list[Trajectory]:
    """Read bags into trajectories (states [T+1, nx], actions [T, nu], env [T+1, ne], stamps
    [T+1] ns), in bag and stamp order.

    ``state_topic`` is ``/sim/ground_truth`` or ``/robot/odom`` (Odometry), ``action_topic`` the
    applied action (TwistStamped), ``env_topic`` the privileged factors (JointState). With
    ``privileged=False`` the env topic may be absent: env rows are then NaN (where the topic is
    present its values are attached, NaN where a state has none). Raises BagError for unreadable
    bags, missing topics, type mismatches, a bag recorded for another robot, bad messages and
    decreasing stamps.
    """
    return [tr for p in _as_paths(bag_paths)
            for tr in read_bag_trajectories(p, robot, state_topic, env_topic, action_topic,
                                            privileged, progress)]


def load_windows(bag_paths: BagPaths, robot: RobotSpec | str, history_len: int, horizon: int,
                 stride: int = 1, **read_options: Any) -> WindowSet:
    """Read bags (``read_options`` go to :func:`read_trajectories`) and cut every trajectory
    into windows of ``history_len`` past pairs and ``horizon`` future steps (see
    :mod:`adnode_ros.data.windows` for shapes). ``traj_index`` counts trajectories over all
    bags in order."""
    return make_windows(read_trajectories(bag_paths, robot, **read_options), history_len,
                        horizon, stride)


def validation_ids(n_trajectories: int, val_fraction: float, seed: int) -> np.ndarray:
    """Sorted indices of the trajectories held out for validation: round(val_fraction · n)
    of them (at least one and at most n − 1 when 0 < val_fraction and n ≥ 2), drawn with
    ``numpy.random.default_rng(seed)``."""
    if not 0.0 <= val_fraction < 1.0:
        raise ValueError(f"val_fraction must be in [0, 1), got {val_fraction}")
    n_val = round(val_fraction * n_trajectories)
    if val_fraction > 0.0 and n_trajectories >= 2:
        n_val = min(max(n_val, 1), n_trajectories - 1)
    rng = np.random.default_rng(seed)
    return np.sort(rng.permutation(n_trajectories)[:n_val])


def split_trajectories(trajectories: list[Trajectory], val_fraction: float, seed: int
                       ) -> tuple[list[Trajectory], list[Trajectory]]:
    """(train, validation) lists, split by trajectory (see :func:`validation_ids`)."""
    val = set(validation_ids(len(trajectories), val_fraction, seed).tolist())
    return ([t for i, t in enumerate(trajectories) if i not in val],
            [t for i, t in enumerate(trajectories) if i in val])


def _usable(trajectories: list[Trajectory], need: int) -> bool:
    """Whether at least one trajectory holds ``need`` actions (one window)."""
    return any(t.length >= need for t in trajectories)


def _segment(tr: Trajectory, start: int, stop: int) -> Trajectory:
    """The part of ``tr`` from state ``start`` to state ``stop`` (inclusive): actions
    start … stop−1."""
    return Trajectory(states=tr.states[start:stop + 1], actions=tr.actions[start:stop],
                      env=tr.env[start:stop + 1], stamps_ns=tr.stamps_ns[start:stop + 1])


def time_segments(tr: Trajectory, val_fraction: float, need: int
                  ) -> tuple[Trajectory, Trajectory] | None:
    """(training head, validation tail) of one trajectory of T actions, or None if it is
    shorter than ``3·need + 1``: the tail holds the last max(round(val_fraction·T), need)
    actions, the head at least ``need`` from the start, and the ``need`` states between them
    belong to neither, so no window of ``need`` actions cut from ``tr`` touches both."""
    t = tr.length
    n_val = min(max(round(val_fraction * t), need), t - 2 * need - 1)
    head_end = t - n_val - need - 1           # last state of the head
    if n_val < need or head_end < need:
        return None
    return _segment(tr, 0, head_end), _segment(tr, t - n_val, t)


def min_training_steps(history_len: int, horizon: int) -> tuple[int, int]:
    """(steps one trajectory needs to be split in time, steps each of two trajectories needs
    to be split by trajectory) for windows of ``history_len`` pairs + ``horizon`` steps."""
    need = history_len + horizon
    return 3 * need + 1, need


def split_for_training(trajectories: list[Trajectory], val_fraction: float, seed: int,
                       history_len: int, horizon: int
                       ) -> tuple[list[Trajectory], list[Trajectory], str]:
    """(train, validation, how) trajectories for windows of ``history_len`` pairs and
    ``horizon`` future steps, each side holding at least one window.

    By trajectory first (:func:`split_trajectories`, ``how = "trajectories"``). Where that leaves
    either side without a window (one trajectory, as a bag recorded from the live graph is, or
    held-out trajectories that are all too short), every trajectory long enough is split in
    time instead (:func:`time_segments`: the last ``val_fraction`` of it validates, with a gap of
    history + horizon states) and the shorter ones that hold a window train (``how =
    "time segments"``). Raises ValueError naming the trajectories, their steps and the steps
    needed when neither works."""
    if not 0.0 < val_fraction < 1.0:
        raise ValueError(f"val_fraction must be in (0, 1) to validate, got {val_fraction}")
    need = history_len + horizon
    train, val = split_trajectories(trajectories, val_fraction, seed)
    if _usable(train, need) and _usable(val, need):
        return train, val, "trajectories"
    train, val = [], []
    for tr in trajectories:
        parts = time_segments(tr, val_fraction, need)
        if parts is not None:
            train.append(parts[0])
            val.append(parts[1])
        elif tr.length >= need:
            train.append(tr)
    if _usable(train, need) and _usable(val, need):
        return train, val, "time segments"
    lengths = sorted((t.length for t in trajectories), reverse=True)
    one, each = min_training_steps(history_len, horizon)
    have = (f"{len(lengths)} trajector{'y' if len(lengths) == 1 else 'ies'} with "
            f"{sum(lengths)} steps" + (f" (longest {lengths[0]})" if len(lengths) > 1 else ""))
    raise ValueError(
        f"too little data to train and validate: {have}; history {history_len} + horizon "
        f"{horizon} needs one trajectory of at least {one} steps (held out in time) or two of "
        f"at least {each} steps")


def split_windows(windows: WindowSet, val_fraction: float, seed: int
                  ) -> tuple[WindowSet, WindowSet]:
    """(train, validation) windows, split by ``traj_index`` so no trajectory is in both."""
    ids = np.unique(windows.traj_index)
    val_mask = np.isin(windows.traj_index, ids[validation_ids(len(ids), val_fraction, seed)])
    return windows.subset(np.flatnonzero(~val_mask)), windows.subset(np.flatnonzero(val_mask))
