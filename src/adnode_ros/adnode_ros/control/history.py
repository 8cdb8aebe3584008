"""The warm-up actions that fill the state-action history the adaptive module reads.

The history itself is the latent core's (control/latent_core.py: the last M pairs (x_i, u_i),
u_i the action applied in state x_i, of the episode). While it is incomplete the planner emits
warm-up actions (docs/architecture.md, "Task geometry"): the nominal action plus N(0, σ_MPPI)
noise, clipped to the bounds, drawn by :class:`WarmupActions` from a generator seeded by the
episode seed, so every model in a paired comparison takes the same M warm-up actions.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

#: Second word of the warm-up generator's seed, so its draws differ from any other stream
#: seeded with the bare episode seed (start states, fields).
WARMUP_STREAM = 0x57A2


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
