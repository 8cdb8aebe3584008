"""The state-action history the adaptive module reads, and the warm-up actions that fill it.

:class:`HistoryBuffer` holds the last M pairs (x_i, u_i), u_i being the action applied in state
x_i, oldest first, as the [1, M, nx+nu] tensor ``encode_history`` takes; it is cleared at every
episode start. While it is incomplete (fewer than M pairs) the planner emits warm-up actions
(docs/architecture.md, "Task geometry"): the nominal action plus N(0, σ_MPPI) noise, clipped to
the bounds,
drawn by :class:`WarmupActions` from a generator seeded by the episode seed, so every model in a
paired comparison takes the same M warm-up actions.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence

import numpy as np
import torch

#: Second word of the warm-up generator's seed, so its draws differ from any other stream
#: seeded with the bare episode seed (start states, fields).
WARMUP_STREAM = 0x57A2


class HistoryBuffer:
    """The last ``length`` (state [nx], action [nu]) pairs of the current episode.

    Args:
        nx, nu: state and action sizes.  length: M.
    """

    def __init__(self, nx: int, nu: int, length: int) -> None:
        if length < 1:
            raise ValueError(f"history length must be >= 1, got {length}")
        self.nx, self.nu, self.length = nx, nu, length
        self._pairs: deque[np.ndarray] = deque(maxlen=length)

    def __len__(self) -> int:
        return len(self._pairs)

    @property
    def complete(self) -> bool:
        """Whether M pairs have been pushed since the last :meth:`clear`."""
        return len(self._pairs) == self.length

    def clear(self) -> None:
        """Episode start: forget every pair."""
        self._pairs.clear()

    def push(self, state: np.ndarray, action: np.ndarray) -> None:
        """Append the pair (state [nx], the action [nu] applied in it); the oldest one drops out
        once M are held. Raises ValueError on a wrong size or a non-finite value."""
        pair = np.concatenate([np.asarray(state, dtype=float).ravel(),
                               np.asarray(action, dtype=float).ravel()])
        if pair.shape != (self.nx + self.nu,) or not np.all(np.isfinite(pair)):
            raise ValueError(f"history pair must be {self.nx} state + {self.nu} action finite "
                             f"values, got {pair.tolist()}")
        self._pairs.append(pair)

    def array(self) -> np.ndarray:
        """The pairs, oldest first, [M, nx+nu]. Raises ValueError while incomplete."""
        if not self.complete:
            raise ValueError(f"history holds {len(self)} of {self.length} pairs; emit warm-up "
                             "actions until it is complete")
        return np.stack(self._pairs)

    def tensor(self, device: torch.device | str = "cpu",
               dtype: torch.dtype = torch.float32) -> torch.Tensor:
        """The pairs as the [1, M, nx+nu] tensor ``encode_history`` takes."""
        return torch.as_tensor(self.array(), dtype=dtype, device=device)[None]


class WarmupActions:
    """nominal + N(0, diag σ²), clipped to [low, high], from an episode-seeded generator.

    Args:
        nominal: the safe action [nu] (zero; u_f = 0 for the quadrotor).
        sigma: σ_MPPI per action component [nu].  low, high: action bounds [nu].
        seed: the episode seed (call :meth:`reset` at each episode start).
    """

    def __init__(self, nominal: Sequence[float], sigma: Sequence[float], low: Sequence[float],
                 high: Sequence[float], seed: int) -> None:
        self.nominal = np.asarray(nominal, dtype=float)
        self.sigma = np.asarray(sigma, dtype=float)
        self.low = np.asarray(low, dtype=float)
        self.high = np.asarray(high, dtype=float)
        if not (self.nominal.shape == self.sigma.shape == self.low.shape == self.high.shape):
            raise ValueError("nominal, sigma, low and high need the same number of components")
        self.reset(seed)

    def reset(self, seed: int) -> None:
        """Episode start: restart the draws from the episode ``seed``."""
        self._rng = np.random.default_rng([seed, WARMUP_STREAM])

    def next(self) -> np.ndarray:
        """The next warm-up action [nu], within the bounds."""
        draw = self.nominal + self.sigma * self._rng.standard_normal(self.nominal.shape)
        return np.clip(draw, self.low, self.high)
