"""Held-out diff-drive windows for the adaptation tests and the choice of a latent decoding.

Trajectories of 50 pairs under one random action held per trajectory, on uniform ground that
switches texture N ↔ S once at step 15 (``switching_windows``) or never
(``constant_windows``). Windows start at step ≥ 20 (switching; the history has left the
switch behind or spans it) or ≥ M (constant) and hold z for all 20 steps, as
training.prediction does: Phase 1 uses g(e at the window start), Phase 2 its decoded latent of the
M pairs before the window, the fixed NODE g(e at trajectory step 0).
"""

from __future__ import annotations

import numpy as np

from adnode_ros.data.windows import Trajectory, WindowSet
from adnode_ros.robots.diffdrive import DT
from adnode_ros.sim.diffdrive import DiffDriveSim
from adnode_ros.sim.friction_fields import make_field
from adnode_ros.stamps import NS_PER_S

SWITCH_STEP, FIRST_WINDOW, HORIZON, HISTORY, LENGTH = 15, 20, 20, 5, 50  # 50 pairs, as collected
N_TRAJ = 24
STEP_NS = int(round(DT * NS_PER_S))


def held_out_trajectory(seed: int, t_before: float, t_after: float) -> Trajectory:
    """One trajectory from a random start under one random action, texture t_before (0 = N,
    1 = S) before step 15 and t_after from it."""
    rng = np.random.default_rng([seed, 7919])
    sim = DiffDriveSim(field=make_field("switch", t_before=t_before, t_after=t_after,
                                        switch_step=SWITCH_STEP))
    start = np.array([rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5), rng.uniform(-np.pi, np.pi),
                      0.0, 0.0, 0.0])
    action = np.array([rng.uniform(0.2, 0.8) * rng.choice([-1, 1]), rng.uniform(-0.8, 0.8)])
    states, env = [sim.reset(seed, start)], [sim.env_factors()]
    for _ in range(LENGTH):
        states.append(sim.step(action))
        env.append(sim.env_factors())
    return Trajectory(np.array(states), np.tile(action, (LENGTH, 1)), np.array(env),
                      np.arange(LENGTH + 1) * STEP_NS)


def windows_from(trajs: list[Trajectory], first: int) -> WindowSet:
    """Every window of M pairs + 20 future steps starting at step ≥ ``first``."""
    parts: dict[str, list] = {f: [] for f in WindowSet.__dataclass_fields__}
    m = HISTORY
    for i, tr in enumerate(trajs):
        pairs = np.concatenate([tr.states[:-1], tr.actions], axis=1)
        for k in range(first, tr.length - HORIZON + 1):
            parts["history"].append(pairs[k - m:k])
            parts["state"].append(tr.states[k])
            parts["actions"].append(tr.actions[k:k + HORIZON])
            parts["future"].append(tr.states[k + 1:k + HORIZON + 1])
            parts["env"].append(tr.env[k:k + HORIZON])
            parts["env0"].append(tr.env[0])
            parts["traj_index"].append(i)
    return WindowSet(**{f: np.array(v, dtype=np.float32 if f != "traj_index" else int)
                        for f, v in parts.items()})


def switching_windows(n_traj: int = N_TRAJ) -> WindowSet:
    """Windows from step 20 of trajectories that switch N → S or S → N at step 15."""
    trajs = [held_out_trajectory(1000 + i, *((0.0, 1.0) if i % 2 else (1.0, 0.0)))
             for i in range(n_traj)]
    return windows_from(trajs, FIRST_WINDOW)


def constant_windows(n_traj: int = N_TRAJ) -> WindowSet:
    """Windows from step M of trajectories on one texture (alternating N, S)."""
    trajs = [held_out_trajectory(2000 + i, float(i % 2), float(i % 2)) for i in range(n_traj)]
    return windows_from(trajs, HISTORY)
