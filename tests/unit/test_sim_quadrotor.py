"""Quadrotor simulator: hover, wind acceleration, rate-loop step response, mixer, seeding."""

import numpy as np
import pytest
from adnode_ros.robots.quadrotor import DT, GRAVITY, QuadrotorParams
from adnode_ros.sim import make_simulator
from adnode_ros.sim.quadrotor import (
    QuadrotorSim,
    body_z_axis,
    motors_from_wrench,
    substep,
    wrench_from_motors,
)
from adnode_ros.sim.wind_fields import ConstantWind

PARAMS = QuadrotorParams()
HOVER = np.zeros(4)


def test_hover_stays_within_1mm_for_1s():
    sim = QuadrotorSim()
    states = np.array([sim.step(HOVER) for _ in range(int(1.0 / DT))])
    assert np.max(np.linalg.norm(states[:, 0:3], axis=1)) < 1e-3
    np.testing.assert_allclose(sim.motor_thrusts, PARAMS.mass * GRAVITY / 4)
    assert sim.time == pytest.approx(1.0)


def test_x_wind_gives_its_acceleration():
    sim = QuadrotorSim(wind_x=0.5)
    np.testing.assert_array_equal(sim.env_factors(), [0.5, 0.0, 0.0])
    window = 5
    v = np.array([sim.step(HOVER)[3:6] for _ in range(window + 1)])
    acc = (v[-1] - v[0]) / (window * DT)
    assert acc[0] == pytest.approx(0.5 / PARAMS.mass, rel=0.02)
    assert abs(acc[1]) < 1e-9 and abs(acc[2]) < 1e-9


def roll_rate_step(target: float = 5.0, steps: int = 15) -> tuple[np.ndarray, np.ndarray]:
    """The 500 Hz roll-rate trace (t [n] s, ω_x [n] rad/s) after a roll-rate step."""
    sim = QuadrotorSim()
    trace = []
    for _ in range(steps):
        sim.step(np.array([0.0, target, 0.0, 0.0]))
        trace.append(sim.substep_body_rates[:, 0])
    rate = np.concatenate(trace)
    np.testing.assert_array_equal(sim.body_rates, sim.substep_body_rates[-1])
    return np.arange(1, rate.size + 1) * DT / PARAMS.substeps, rate


def test_roll_rate_step_response():
    t, rate = roll_rate_step(5.0)
    rise = t[np.argmax(rate >= 0.9 * 5.0)]
    overshoot = (rate.max() - 5.0) / 5.0
    assert rate.max() >= 0.9 * 5.0 and rise <= 0.1
    assert overshoot <= 0.2
    assert abs(rate[-1] - 5.0) < 0.25


def test_positive_roll_tilts_thrust_towards_minus_y():
    sim = QuadrotorSim()
    for _ in range(10):
        sim.step(np.array([2.0, 1.0, 0.0, 0.0]))
    z_axis = body_z_axis(sim.state[6:10])
    assert z_axis[1] < -0.05 and abs(z_axis[0]) < 1e-6
    assert sim.state[4] < 0.0
    assert np.linalg.norm(sim.state[6:10]) == pytest.approx(1.0, abs=1e-12)


def test_minimum_thrust_is_near_free_fall():
    sim = QuadrotorSim()
    vz = [sim.step(np.array([-9.8, 0.0, 0.0, 0.0]))[5] for _ in range(2)]
    assert (vz[1] - vz[0]) / DT == pytest.approx(-9.8 / PARAMS.mass, rel=1e-6)


def test_mixer_round_trip_and_saturation():
    rng = np.random.default_rng(0)
    wrench = np.column_stack([rng.uniform(5.0, 30.0, 100), rng.uniform(-0.1, 0.1, (100, 2)),
                              rng.uniform(-0.02, 0.02, 100)])
    motors = motors_from_wrench(wrench, PARAMS)
    assert np.all((motors > 0.0) & (motors < 12.0))
    np.testing.assert_allclose(wrench_from_motors(motors, PARAMS), wrench, atol=1e-12)
    hover = motors_from_wrench(np.array([PARAMS.mass * GRAVITY, 0.0, 0.0, 0.0]), PARAMS)
    np.testing.assert_allclose(hover, PARAMS.mass * GRAVITY / 4)
    for big in ([60.0, 0.0, 0.0, 0.0], [10.0, 3.0, 0.0, 0.0], [10.0, 0.0, -3.0, 0.5],
                [0.0, 0.0, 0.0, 0.0], [-5.0, 0.0, 0.0, 0.0]):
        m = motors_from_wrench(np.array(big), PARAMS)
        assert np.all((m >= PARAMS.motor_min) & (m <= PARAMS.motor_max))
    np.testing.assert_array_equal(motors_from_wrench(np.array([60.0, 0, 0, 0]), PARAMS), 12.0)
    roll = motors_from_wrench(np.array([10.0, 3.0, 0.0, 0.0]), PARAMS)
    assert sorted(roll.tolist()) == [0.0, 0.0, 12.0, 12.0]


def test_torque_saturates_in_the_sim():
    sim = QuadrotorSim()
    sim.step(np.array([0.0, 20.0, 0.0, 0.0]))
    assert np.min(sim.motor_thrusts) == 0.0  # a full roll-rate step saturates the motors


def test_substep_broadcasts_over_a_batch():
    rng = np.random.default_rng(1)
    n = 6
    q = rng.normal(size=(n, 4))
    batch = (rng.normal(size=(n, 3)), rng.normal(size=(n, 3)), q / np.linalg.norm(q, axis=1,
             keepdims=True), rng.normal(size=(n, 3)), 0.1 * rng.normal(size=(n, 3)),
             np.column_stack([rng.uniform(-5, 5, n), rng.uniform(-3, 3, (n, 3))]),
             rng.normal(size=(n, 3)))
    out = substep(*batch, PARAMS)
    for i in range(n):
        single = substep(*(x[i] for x in batch), PARAMS)
        for a, b in zip(out, single):
            np.testing.assert_allclose(a[i], b, rtol=1e-13, atol=1e-15)


def rollout(sim, seed: int, steps: int = 40) -> np.ndarray:
    sim.reset(seed, initial_state=np.array([0.2, -0.2, 0.2, 0, 0, 0, 1.0, 0, 0, 0]))
    actions = np.random.default_rng(99).normal(0.0, [1.0, 0.5, 0.5, 0.2], size=(steps, 4))
    return np.array([np.concatenate([sim.step(a), sim.env_factors()]) for a in actions])


@pytest.mark.parametrize("wind", ["fan", "sinusoidal"])
def test_same_seed_same_trajectory(wind):
    a, b = make_simulator("quadrotor", wind=wind), make_simulator("quadrotor", wind=wind)
    np.testing.assert_array_equal(rollout(a, 3), rollout(b, 3))
    np.testing.assert_array_equal(rollout(a, 3), rollout(a, 3))  # reset restarts everything
    assert not np.allclose(rollout(a, 3), rollout(b, 4))


def test_reset_zeros_internal_state():
    sim = QuadrotorSim()
    sim.step(np.array([1.0, 5.0, -3.0, 1.0]))
    sim.reset(0)
    np.testing.assert_array_equal(sim.body_rates, 0.0)
    np.testing.assert_array_equal(sim.state, [0, 0, 0, 0, 0, 0, 1, 0, 0, 0])
    assert sim.time == 0.0
    fresh = QuadrotorSim()
    np.testing.assert_array_equal(sim.step(np.array([1.0, 5.0, -3.0, 1.0])),
                                  fresh.step(np.array([1.0, 5.0, -3.0, 1.0])))


def test_bad_inputs():
    sim = QuadrotorSim()
    with pytest.raises(ValueError, match="NaN"):
        sim.step(np.array([0.0, np.nan, 0.0, 0.0]))
    with pytest.raises(ValueError):
        sim.reset(0, initial_state=np.zeros(10))
    with pytest.raises(ValueError, match="wind_x"):
        QuadrotorSim(wind="fan", wind_x=1.0)
    with pytest.raises(ValueError, match="wind_x"):
        QuadrotorSim(wind=ConstantWind(1.0), wind_x=1.0)
    with pytest.raises(ValueError, match="unknown wind"):
        make_simulator("quadrotor", wind="gale")
    clipped = QuadrotorSim().step(np.array([100.0, 0.0, 0.0, 0.0]))
    limit = QuadrotorSim().step(np.array([30.0, 0.0, 0.0, 0.0]))
    np.testing.assert_array_equal(clipped, limit)


def test_training_wind_drawn_per_seed():
    sim = QuadrotorSim(wind_x=None)
    winds = []
    for seed in range(20):
        sim.reset(seed)
        winds.append(sim.env_factors())
    winds = np.array(winds)
    assert np.all(np.abs(winds[:, 0]) <= 1.0) and np.all(winds[:, 1:] == 0.0)
    assert len(np.unique(winds[:, 0])) == 20
