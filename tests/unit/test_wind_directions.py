"""Quadrotor winds beyond the x axis (issue 15): a constant vector, the existing fields with a
direction, a gust (a step in time); the env factors carry all three axes; the batched oracle's
wind agrees with the simulator's; without the new keys every field is what it was."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from adnode_ros.robots.quadrotor import DT
from adnode_ros.sim.quadrotor import QuadrotorSim
from adnode_ros.sim.quadrotor_torch import wind_force
from adnode_ros.sim.wind_fields import (
    FAN_DRAG,
    FAN_PEAK_AIR_SPEED,
    ConstantWind,
    DirectedFanWind,
    DirectedPiecewiseWind,
    FanWind,
    GustWind,
    PiecewiseWind,
    SinusoidalWind,
    make_wind,
)

POINTS = np.array([[-0.3, 0.2, 0.1], [0.4, -0.5, 0.0], [0.0, 0.0, 0.0], [1.2, 0.9, -0.4]])
#: A rotation by +90° about z: x → y, y → −x.
RZ90 = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])


def test_constant_vector_is_the_same_everywhere_and_always():
    wind = make_wind("constant", force=[0.0, 1.5, -0.25])
    assert isinstance(wind, ConstantWind)
    wind.reset(3)
    for step in (0, 7, 400):
        np.testing.assert_array_equal(wind.force(POINTS, step * DT, step),
                                      np.tile([0.0, 1.5, -0.25], (len(POINTS), 1)))
    assert wind.force(np.zeros(3), 0.0, 0).shape == (3,)
    # d_x alone is the field of before, number for number
    np.testing.assert_array_equal(make_wind("constant", d_x=3.5).force(POINTS, 0.0, 0),
                                  [[3.5, 0.0, 0.0]] * len(POINTS))


def test_sinusoid_with_a_direction_is_the_x_sinusoid_along_it():
    plain, along = SinusoidalWind(), make_wind("sinusoidal", direction=[0.0, 2.0, 0.0])
    plain.reset(5)
    along.reset(5)
    for step in range(0, 60, 7):
        d_x = plain.force(np.zeros(3), step * DT, step)[0]
        np.testing.assert_allclose(along.force(POINTS, step * DT, step),
                                   np.tile([0.0, d_x, 0.0], (len(POINTS), 1)), atol=1e-15)
    diagonal = make_wind("sinusoidal", direction=[1.0, 1.0, 0.0])
    diagonal.reset(5)
    d = diagonal.force(np.zeros(3), 0.0, 0)
    assert d[0] == pytest.approx(d[1]) and d[2] == 0.0
    assert np.linalg.norm(d) == pytest.approx(plain.force(np.zeros(3), 0.0, 0)[0])


def test_a_fan_blowing_along_y_is_the_paper_fan_turned_by_90_degrees():
    paper = FanWind(noise=0.0)
    turned = make_wind("fan", noise=0.0, direction=[0.0, 3.0, 0.0], position=[0.0, -1.0, 0.0])
    assert type(turned) is DirectedFanWind
    paper.reset(0)
    turned.reset(0)
    grid = np.stack(np.meshgrid(np.linspace(-1.5, 1.5, 7), np.linspace(-1, 1, 5),
                                np.linspace(-0.5, 0.5, 3), indexing="ij"), -1).reshape(-1, 3)
    np.testing.assert_allclose(turned.force(grid @ RZ90.T, 0.0, 0),
                               paper.force(grid, 0.0, 0) @ RZ90.T, atol=1e-12)
    on_axis = turned.force(np.array([0.0, -1.0, 0.0]), 0.0, 0)
    np.testing.assert_allclose(on_axis, [0.0, FAN_DRAG * FAN_PEAK_AIR_SPEED, 0.0], atol=1e-12)
    # the same Brownian noise as the paper's fan for the same seed
    a, b = FanWind(), make_wind("fan", direction=[1.0, 0.0, 0.0])
    a.reset(9)
    b.reset(9)
    for _ in range(5):
        a.advance(DT)
        b.advance(DT)
    np.testing.assert_array_equal(a.force(POINTS, 0.0, 5), b.force(POINTS, 0.0, 5))


def test_piecewise_with_a_direction_keeps_its_boundary_at_x_0():
    wind = make_wind("piecewise", direction=[0.0, 0.0, -1.0])
    assert type(wind) is DirectedPiecewiseWind
    p = np.array([[-0.1, 0.3, 1.0], [0.1, -0.3, 1.0], [0.0, 0.0, 0.0]])
    np.testing.assert_array_equal(wind.force(p, 0.0, 0), [[0, 0, 0], [0, 0, -2], [0, 0, -2]])
    np.testing.assert_array_equal(PiecewiseWind().force(p, 0.0, 0),
                                  [[0, 0, 0], [2, 0, 0], [2, 0, 0]])


def test_a_gust_is_a_step_of_its_force_from_start_for_its_duration():
    gust = make_wind("gust", force=[0.0, 2.0, 0.0], start_s=0.1, duration_s=0.2)
    assert isinstance(gust, GustWind)
    gust.reset(0)
    on = [k for k in range(40) if np.any(gust.force(np.zeros(3), k * DT, k) != 0.0)]
    assert on == list(range(5, 15))   # 0.1 s / 0.02 s = step 5, for 10 steps
    np.testing.assert_array_equal(gust.force(POINTS, 0.2, 10), [[0.0, 2.0, 0.0]] * len(POINTS))
    np.testing.assert_array_equal(gust.force(POINTS, 0.3, 15), np.zeros((len(POINTS), 3)))
    odd = make_wind("gust", force=[1.0, 0.0, 0.0], start_s=0.03, duration_s=0.01)
    assert [k for k in range(10) if odd.active(k)] == []   # no control step starts in it
    assert [k for k in range(10) if make_wind("gust", force=[1, 0, 0], start_s=0.03,
                                              duration_s=0.02).active(k)] == [2]


@pytest.mark.parametrize("name, options, match", [
    ("constant", {"force": [0.0, 1.0]}, r"constant wind force must be 3 finite numbers"),
    ("constant", {"force": [0.0, np.nan, 0.0]}, "3 finite numbers"),
    ("constant", {"d_x": 1.0, "force": [0.0, 1.0, 0.0]}, "give d_x or force"),
    ("sinusoidal", {"direction": [0.0, 0.0, 0.0]}, "sinusoidal wind direction must not be "
                                                    "the zero vector"),
    ("fan", {"direction": [0.0, 0.0, 0.0]}, "fan direction must not be the zero vector"),
    ("fan", {"position": [0.0, "a", 0.0]}, "fan position must be 3 finite numbers"),
    ("piecewise", {"direction": [1.0]}, "piecewise wind direction must be 3 finite numbers"),
    ("gust", {"force": [0.0, 2.0, 0.0], "start_s": -1.0, "duration_s": 0.2},
     r"gust start_s must be a finite number of seconds >= 0"),
    ("gust", {"force": [0.0, 2.0, 0.0], "start_s": 1.0, "duration_s": 0.0},
     r"gust duration_s must be a finite number of seconds > 0"),
])
def test_bad_wind_options_are_clear_errors(name, options, match):
    with pytest.raises(ValueError, match=match):
        make_wind(name, **options)


def test_the_env_factors_carry_all_three_axes():
    sim = QuadrotorSim(wind=make_wind("gust", force=[0.5, 2.0, -1.0], start_s=0.04,
                                      duration_s=0.04))
    sim.reset(0)
    seen = []
    for _ in range(5):
        seen.append(sim.env_factors())
        sim.step(np.zeros(4))
    np.testing.assert_array_equal(seen, [[0, 0, 0], [0, 0, 0], [0.5, 2.0, -1.0],
                                         [0.5, 2.0, -1.0], [0, 0, 0]])


def test_a_y_wind_pushes_the_quadrotor_along_y_only():
    """Same actions with and without a constant 1.5 N y-wind: the attitude is the same (the
    wind acts on the translation) and the velocity differs by F·t/m along y."""
    calm, windy = QuadrotorSim(wind=make_wind("constant")), \
        QuadrotorSim(wind=make_wind("constant", force=[0.0, 1.5, 0.0]))
    rng = np.random.default_rng(0)
    for sim in (calm, windy):
        sim.reset(0)
    steps = 25
    for _ in range(steps):
        action = rng.uniform(-0.5, 0.5, 4)
        a, b = calm.step(action), windy.step(action)
    np.testing.assert_array_equal(a[6:10], b[6:10])
    np.testing.assert_allclose(b[3:6] - a[3:6],
                               [0.0, 1.5 * steps * DT / calm.params.mass, 0.0], atol=1e-9)


@pytest.mark.parametrize("wind", [
    make_wind("constant", force=[0.2, -1.0, 0.3]),
    make_wind("sinusoidal", direction=[0.0, 1.0, 1.0]),
    make_wind("fan", direction=[0.0, 1.0, 0.0], position=[0.0, -1.0, 0.0]),
    make_wind("piecewise", direction=[0.0, 1.0, 0.0]),
    make_wind("gust", force=[0.0, 2.0, 0.0], start_s=0.1, duration_s=0.2),
], ids=["constant_vector", "sinusoid_yz", "fan_y", "piecewise_y", "gust_y"])
def test_the_oracle_sees_the_same_wind_as_the_simulator(wind):
    wind.reset(4)
    wind.advance(DT)
    p = torch.as_tensor(POINTS, dtype=torch.float64)
    for step in (0, 6, 20):
        np.testing.assert_allclose(wind_force(wind, p, step).numpy(),
                                   wind.force(POINTS, step * DT, step), rtol=0, atol=1e-12)
