"""Trajectories and the training windows cut from them (the contract between data/ and
training/).

A :class:`Trajectory` is one episode: ``states[T+1, nx]`` where ``actions[t]`` was applied in
``states[t]`` and led to ``states[t+1]``; ``env[T+1, ne]`` are the privileged factors at each
state; ``stamps_ns[T+1]`` the sim-time stamps.

A :class:`WindowSet` holds, for every usable step k of every trajectory (k ≥ M so the history is
full, k + H ≤ T):
  history [B, M, nx+nu]  the M pairs (x_i, u_i), i = k−M … k−1
  state   [B, nx]        x_k
  actions [B, H, nu]     u_k … u_{k+H−1}
  future  [B, H, nx]     x_{k+1} … x_{k+H}
  env     [B, H, ne]     e_k … e_{k+H−1} (the factors where each action is applied)
  env0    [B, ne]        e at the trajectory's first state (the fixed NODE's z = g(e₀))
  traj_index [B]         which trajectory the window came from (for splits)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Trajectory:
    """One episode of paired states and actions (see module docstring for shapes)."""

    states: np.ndarray
    actions: np.ndarray
    env: np.ndarray
    stamps_ns: np.ndarray

    def __post_init__(self) -> None:
        t = len(self.actions)
        if self.states.shape[0] != t + 1 or self.env.shape[0] != t + 1 \
                or self.stamps_ns.shape[0] != t + 1:
            raise ValueError(
                f"trajectory shapes disagree: states {self.states.shape}, actions "
                f"{self.actions.shape}, env {self.env.shape}, stamps {self.stamps_ns.shape}; "
                "need states/env/stamps to have one row more than actions")

    @property
    def length(self) -> int:
        """Number of actions T."""
        return len(self.actions)


@dataclass(frozen=True)
class WindowSet:
    """Stacked training windows (see module docstring for shapes)."""

    history: np.ndarray
    state: np.ndarray
    actions: np.ndarray
    future: np.ndarray
    env: np.ndarray
    env0: np.ndarray
    traj_index: np.ndarray

    def __len__(self) -> int:
        return len(self.state)

    def subset(self, idx: np.ndarray) -> "WindowSet":
        """The windows at indices ``idx``."""
        return WindowSet(*(getattr(self, f)[idx] for f in self.__dataclass_fields__))

    def truncate_horizon(self, horizon: int) -> "WindowSet":
        """The same windows with only the first ``horizon`` future steps."""
        return WindowSet(self.history, self.state, self.actions[:, :horizon],
                         self.future[:, :horizon], self.env[:, :horizon], self.env0,
                         self.traj_index)


def make_windows(trajectories: list[Trajectory], history_len: int, horizon: int,
                 stride: int = 1) -> WindowSet:
    """Cut every trajectory into windows of ``history_len`` past pairs and ``horizon`` future
    steps, every ``stride`` steps. Raises ValueError if no trajectory is long enough."""
    parts: dict[str, list[np.ndarray]] = {f: [] for f in WindowSet.__dataclass_fields__}
    m, h = history_len, horizon
    for ti, tr in enumerate(trajectories):
        ks = np.arange(m, tr.length - h + 1, stride)
        if len(ks) == 0:
            continue
        pairs = np.concatenate([tr.states[:-1], tr.actions], axis=1)  # [T, nx+nu]
        parts["history"].append(np.stack([pairs[k - m:k] for k in ks]))
        parts["state"].append(tr.states[ks])
        parts["actions"].append(np.stack([tr.actions[k:k + h] for k in ks]))
        parts["future"].append(np.stack([tr.states[k + 1:k + h + 1] for k in ks]))
        parts["env"].append(np.stack([tr.env[k:k + h] for k in ks]))
        parts["env0"].append(np.repeat(tr.env[:1], len(ks), axis=0))
        parts["traj_index"].append(np.full(len(ks), ti))
    if not parts["state"]:
        raise ValueError(f"no trajectory is long enough for history {m} + horizon {h} "
                         f"(longest has {max((t.length for t in trajectories), default=0)} "
                         "actions)")
    return WindowSet(**{f: np.concatenate(v).astype(np.float32 if f != "traj_index" else int)
                        for f, v in parts.items()})
