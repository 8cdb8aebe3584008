"""Run a simulator headless for N steps with a command sequence (``adnode sim``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from tqdm import tqdm

from adnode_ros.sim.session import SimBridgeSettings, build_simulator


def read_commands(path: str | Path, nu: int) -> np.ndarray:
    """Commands [K, nu] from a CSV file (one action per row, ``#`` comments allowed)."""
    try:
        cmds = np.atleast_2d(np.loadtxt(path, delimiter=",", dtype=float, comments="#"))
    except (OSError, ValueError) as exc:
        raise ValueError(f"{path}: cannot read commands: {exc}") from exc
    if cmds.shape[1] != nu:
        raise ValueError(f"{path}: each row needs {nu} values, found {cmds.shape[1]}")
    return cmds


def run_headless(settings: SimBridgeSettings, commands: np.ndarray, steps: int,
                 progress: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Run ``steps`` control steps; command k is ``commands[min(k, K-1)]`` (the last one is
    held). Returns states [steps+1, nx], applied actions [steps, nu], env factors
    [steps+1, ne]."""
    sim = build_simulator(settings)
    init = np.asarray(settings.initial_state, dtype=float) if settings.initial_state else None
    states, actions, env = [sim.reset(settings.seed, init)], [], [sim.env_factors()]
    commands = np.atleast_2d(np.asarray(commands, dtype=float))
    for k in tqdm(range(steps), desc=f"sim {settings.robot}", disable=not progress):
        action = sim.spec.clip_action(commands[min(k, len(commands) - 1)])
        states.append(sim.step(action))
        actions.append(action)
        env.append(sim.env_factors())
    return np.array(states), np.array(actions), np.array(env)
