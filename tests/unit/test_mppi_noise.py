"""Gaussian MPPI noise: shape [N, H, nu], per-dimension σ, seeded draws."""

import torch
from adnode_ros.control.mppi import GaussianNoise


def test_shape_and_per_dimension_sigma():
    noise = GaussianNoise((0.25, 0.7, 0.0), num_samples=4096, horizon=10, seed=0)
    eps = noise.sample()
    assert eps.shape == (4096, 10, 3) and eps.dtype == torch.float32
    std = eps.reshape(-1, 3).std(dim=0)
    torch.testing.assert_close(std, torch.tensor([0.25, 0.7, 0.0]), atol=0.01, rtol=0.0)


def test_seeded_draws():
    a, b, c = (GaussianNoise((1.0,), 8, 4, seed=s, dtype=torch.float64) for s in (3, 3, 4))
    first = a.sample().clone()
    assert torch.equal(first, b.sample())
    assert not torch.equal(first, c.sample())
    assert not torch.equal(first, a.sample())  # the stream moves on
    a.reset(3)
    assert torch.equal(first, a.sample())
