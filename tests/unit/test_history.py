"""Warm-up actions clipped and seeded."""

import numpy as np
from adnode_ros.control.history import WarmupActions
from adnode_ros.control.mppi import MPPISettings
from adnode_ros.robots import get_robot


def warmup(name, seed, **overrides):
    s = MPPISettings.preset(name, **overrides)
    low, high = s.bounds
    return WarmupActions(get_robot(s.robot).safe_action, s.noise_sigma, low, high, seed)


def test_warmup_actions_are_seeded():
    a = warmup("quadrotor", 7).next()
    w1, w2, w3 = warmup("quadrotor", 7), warmup("quadrotor", 7), warmup("quadrotor", 8)
    seq1 = np.stack([w1.next() for _ in range(10)])
    np.testing.assert_array_equal(seq1, np.stack([w2.next() for _ in range(10)]))
    np.testing.assert_array_equal(seq1[0], a)
    assert not np.allclose(seq1, np.stack([w3.next() for _ in range(10)]))
    w1.reset(7)
    np.testing.assert_array_equal(seq1, np.stack([w1.next() for _ in range(10)]))


def test_warmup_actions_are_nominal_plus_sigma_noise():
    w = warmup("quadrotor", 0)
    draws = np.stack([w.next() for _ in range(4000)])
    # u_f = 0 (hover) and zero rates, σ = [0.25, 0.7, 0.7, 0.1] well inside the preset's
    # bounds (±2 N, ±2 / ±2 / ±0.5 rad/s: a 2.9σ clip moves the roll / pitch std by < 3 %)
    np.testing.assert_allclose(draws.mean(axis=0), 0.0, atol=0.05)
    np.testing.assert_allclose(draws.std(axis=0), [0.25, 0.7, 0.7, 0.1], rtol=0.05)


def test_warmup_actions_are_clipped():
    w = warmup("diffdrive_goal", 3, noise_sigma=(50.0, 50.0))
    draws = np.stack([w.next() for _ in range(200)])
    assert draws.min() >= -1.0 and draws.max() <= 1.0
    assert np.sum(np.abs(draws) == 1.0) > 300  # most hit a bound
