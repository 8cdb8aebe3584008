"""Wind fields: held sinusoid, piecewise boundary, fan jet shape, seeding and the factory."""

import numpy as np
import pytest
from adnode_ros.robots.quadrotor import DT
from adnode_ros.sim.wind_fields import (
    FAN_DRAG,
    FAN_PEAK_AIR_SPEED,
    TRAIN_WIND_X_RANGE,
    ConstantWind,
    FanWind,
    SinusoidalWind,
    fan_air_speed,
    make_wind,
)

ORIGIN = np.zeros(3)


def series(wind, steps: int, p=ORIGIN) -> np.ndarray:
    """The force [steps, 3] along ``steps`` control steps at a fixed position."""
    out = []
    for k in range(steps):
        out.append(wind.force(p, k * DT, k))
        wind.advance(DT)
    return np.array(out)


def test_constant():
    d = make_wind("constant", d_x=3.5).force(np.array([[0.0, 1.0, 2.0], [5.0, 5.0, 5.0]]), 0.0, 0)
    np.testing.assert_array_equal(d, [[3.5, 0.0, 0.0], [3.5, 0.0, 0.0]])
    drawn = ConstantWind(d_x=None)
    values = []
    for seed in range(50):
        drawn.reset(seed)
        values.append(drawn.d_x)
    assert all(TRAIN_WIND_X_RANGE[0] <= v <= TRAIN_WIND_X_RANGE[1] for v in values)
    assert len(set(values)) == 50


def test_sinusoid_held_for_ten_steps_then_updated():
    wind = SinusoidalWind()
    wind.reset(4)
    d = series(wind, 100)
    np.testing.assert_array_equal(d[:, 1:], 0.0)
    blocks = d[:, 0].reshape(10, 10)
    for block in blocks:
        assert np.all(block == block[0])
    assert np.all(np.diff(blocks[:, 0]) != 0.0)
    t_update = np.arange(10) * 10 * DT
    np.testing.assert_allclose(blocks[:, 0], 1.5 + np.sin(np.pi * t_update + wind.phase))
    assert 0.5 <= d[:, 0].min() and d[:, 0].max() <= 2.5


def test_sinusoid_phase_from_seed():
    a, b = SinusoidalWind(), SinusoidalWind()
    a.reset(1)
    b.reset(1)
    assert a.phase == b.phase and 0.0 <= a.phase < 2 * np.pi
    b.reset(2)
    assert a.phase != b.phase


def test_piecewise_boundary():
    wind = make_wind("piecewise")
    p = np.array([[-0.1, 0.3, 1.0], [0.1, -0.3, 1.0], [0.0, 0.0, 0.0]])
    np.testing.assert_array_equal(wind.force(p, 0.0, 0), [[0, 0, 0], [2, 0, 0], [2, 0, 0]])


def test_fan_strongest_on_axis_near_fan_and_decaying():
    on_axis = np.array([[-1.0 + s, 0.0, 0.0] for s in (0.0, 0.5, 1.0, 2.0, 3.0)])
    speed = fan_air_speed(on_axis)
    assert speed[0] == pytest.approx(FAN_PEAK_AIR_SPEED)
    assert np.all(np.diff(speed) < 0.0)
    np.testing.assert_allclose(speed, FAN_PEAK_AIR_SPEED * np.exp(-0.6 * np.array(
        [0.0, 0.5, 1.0, 2.0, 3.0])))
    lateral = np.array([[0.0, r, 0.0] for r in (0.0, 0.3, 0.5, 0.8, 1.2)])  # s = 1 m downstream
    speed_lat = fan_air_speed(lateral)
    assert speed_lat[0] == speed_lat[1]  # inside the widened jet (R(1 m) ≈ 0.47 m)
    assert np.all(np.diff(speed_lat[1:]) < 0.0)
    assert speed_lat[-1] < 0.1 * speed_lat[0]
    assert fan_air_speed(np.array([-1.5, 0.0, 0.0])) == 0.0  # behind the fan
    grid = np.stack(np.meshgrid(np.linspace(-2, 2, 21), np.linspace(-1, 1, 11),
                                np.linspace(-1, 1, 11), indexing="ij"), axis=-1)
    assert fan_air_speed(grid).max() <= FAN_PEAK_AIR_SPEED


def test_fan_force_and_brownian_noise():
    quiet = FanWind(noise=0.0)
    quiet.reset(0)
    d = series(quiet, 5, p=np.array([-0.5, 0.0, 0.0]))
    np.testing.assert_allclose(d, [[FAN_DRAG * FAN_PEAK_AIR_SPEED * np.exp(-0.3), 0, 0]] * 5)
    noisy = FanWind()
    noisy.reset(3)
    p = np.array([0.2, 0.0, 0.0])
    assert np.array_equal(noisy.force(p, 0.0, 0), quiet.force(p, 0.0, 0))  # n = 0 at reset
    assert np.array_equal(noisy.force(p, 0.0, 0), noisy.force(p, 0.0, 0))  # force is pure
    # Increments over many steps: std 0.5·√dt along the fan's direction (x), none across it
    # (the default noise_axes "fan"); 0.5·√dt per axis with noise_axes "xyz".
    noisy.reset(5)
    noise = series(noisy, 5000, p=p) - quiet.force(p, 0.0, 0)
    inc = np.diff(noise, axis=0)
    np.testing.assert_allclose(inc[:, 0].std(), 0.5 * np.sqrt(DT), rtol=0.05)
    assert np.all(inc[:, 1:] == 0.0)
    everywhere = FanWind(noise_axes="xyz")
    everywhere.reset(5)
    inc = np.diff(series(everywhere, 5000, p=p) - quiet.force(p, 0.0, 0), axis=0)
    np.testing.assert_allclose(inc.std(axis=0), 0.5 * np.sqrt(DT), rtol=0.05)


def test_fan_seeded():
    a, b = FanWind(), FanWind()
    a.reset(11)
    b.reset(11)
    np.testing.assert_array_equal(series(a, 50), series(b, 50))
    a.reset(11)
    b.reset(12)
    assert not np.allclose(series(a, 50), series(b, 50))


def test_unknown_wind_name():
    with pytest.raises(ValueError, match="unknown wind field 'tornado'.*constant"):
        make_wind("tornado")
