"""Gaussian control noise for MPPI: ε [N, H, nu] with per-dimension σ from a seeded generator."""

from __future__ import annotations

from collections.abc import Sequence

import torch


class GaussianNoise:
    """Draws ε ~ N(0, diag(σ²)) of shape [N, H, nu] into a preallocated buffer.

    Args:
        sigma: standard deviation per action component [nu] (action units).
        num_samples: N.  horizon: H.
        seed: seed of the generator; the same seed gives the same sequence of draws.
        device / dtype: where the noise lives.
    """

    def __init__(self, sigma: Sequence[float], num_samples: int, horizon: int, seed: int,
                 device: torch.device | str = "cpu", dtype: torch.dtype = torch.float32) -> None:
        self.device = torch.device(device)
        self.sigma = torch.tensor(tuple(sigma), device=self.device, dtype=dtype)
        self.shape = (num_samples, horizon, len(sigma))
        self._buffer = torch.empty(self.shape, device=self.device, dtype=dtype)
        self._generator = torch.Generator(device=self.device)
        self.reset(seed)

    def reset(self, seed: int) -> None:
        """Restart the draws from ``seed``."""
        self._generator.manual_seed(seed)

    def sample(self) -> torch.Tensor:
        """ε [N, H, nu]. The buffer is reused: the next call overwrites it."""
        self._buffer.normal_(generator=self._generator)
        return self._buffer.mul_(self.sigma)
