"""The torch quadrotor oracle against the numpy simulator, step for step, in float64."""

import numpy as np
import pytest
import torch
from adnode_ros.sim import quadrotor_torch
from adnode_ros.sim.quadrotor import QuadrotorSim
from adnode_ros.sim.quadrotor_torch import QuadrotorOracle, fan_air_speed, wind_force
from adnode_ros.sim.wind_fields import FanWind, WindField, make_wind
from adnode_ros.sim.wind_fields import fan_air_speed as np_fan_air_speed

STEPS = 50
#: Starts left of the piecewise boundary x = 0 and inside the fan's jet; the actions push it
#: across the boundary (+x thrust tilt) and saturate the motors.
START = np.array([-0.2, 0.05, -0.2, 0.4, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
WINDS = [("constant", {"d_x": 3.5}), ("sinusoidal", {}), ("fan", {"noise": 0.0}),
         ("piecewise", {})]


@pytest.fixture(autouse=True)
def one_thread():
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def actions(seed: int, steps: int = STEPS) -> np.ndarray:
    """Random actions [steps, 4] large enough to tilt, climb and saturate the motors."""
    rng = np.random.default_rng(seed)
    a = rng.normal(0.0, [4.0, 6.0, 6.0, 1.0], size=(steps, 4))
    a[:10, 2] = 3.0  # pitch forward first: the thrust tilts towards +x
    return a


def started_sim(wind: WindField, seed: int = 5) -> QuadrotorSim:
    """A simulator a few steps into an episode, so ω and the PI integral are not zero."""
    sim = QuadrotorSim(wind=wind)
    sim.reset(seed, START)
    for a in actions(seed + 100, 3):
        sim.step(a)
    return sim


@pytest.mark.parametrize(("name", "options"), WINDS)
def test_open_loop_rollout_matches_the_simulator_for_50_steps(name, options):
    sim = started_sim(make_wind(name, **options))
    acts = actions(1)
    oracle = QuadrotorOracle(sim, torch.float64)
    predicted = oracle.rollout(torch.from_numpy(sim.state), torch.from_numpy(acts)[None])
    predicted = predicted[0].numpy().copy()
    truth, saturated, forces = [sim.state], False, []
    for a in acts:
        forces.append(sim.env_factors()[0])
        truth.append(sim.step(a))
        saturated |= bool(np.any(sim.motor_thrusts == 0.0) or np.any(sim.motor_thrusts == 12.0))
    truth = np.array(truth)
    assert np.max(np.linalg.norm(truth[:, :3] - predicted[:, :3], axis=1)) <= 1e-5
    np.testing.assert_allclose(predicted, truth, atol=1e-9)
    assert saturated  # the motor clipping is exercised
    assert np.ptp(truth[:, 0]) > 0.3  # it flies: the comparison is not of a hover
    if name in ("sinusoidal", "piecewise", "fan"):
        assert np.ptp(forces) > 0.1  # the force changed along the way
    if name == "piecewise":
        assert truth[0, 0] < 0.0 < truth[-1, 0]


def test_fan_with_brownian_noise_one_step_predictions_share_the_noise():
    sim = started_sim(FanWind())
    oracle = QuadrotorOracle(sim, torch.float64)
    noises = []
    for a in actions(2):
        predicted = oracle.rollout(torch.from_numpy(sim.state), torch.from_numpy(a)[None, None])
        predicted = predicted[0, 1].numpy().copy()
        noises.append(sim.wind.noise.copy())
        np.testing.assert_allclose(sim.step(a), predicted, atol=1e-12)
    assert np.ptp(np.array(noises)[:, 0]) > 0.01  # the noise moved


def test_samples_roll_out_independently():
    sim = started_sim(make_wind("piecewise"))
    acts = np.stack([actions(s, 20) for s in (3, 4, 5)])
    predicted = QuadrotorOracle(sim, torch.float64).rollout(torch.from_numpy(sim.state),
                                                            torch.from_numpy(acts)).numpy()
    for i in range(3):
        twin = started_sim(make_wind("piecewise"))
        truth = np.array([twin.state] + [twin.step(a) for a in acts[i]])
        np.testing.assert_allclose(predicted[i], truth, atol=1e-9)


@pytest.mark.parametrize(("name", "options"), [*WINDS, ("fan", {})])
def test_torch_wind_equals_the_numpy_field(name, options):
    field = make_wind(name, **options)
    field.reset(7)
    for _ in range(30):
        field.advance(0.02)
    rng = np.random.default_rng(0)
    p = np.concatenate([rng.uniform(-1.5, 1.5, (200, 3)), [[-1.0, 0.0, 0.0], [0.0, 0.0, 0.0],
                                                          [-1.2, 0.0, 0.0]]])
    for step in (0, 9, 10, 37):
        torch_d = wind_force(field, torch.from_numpy(p), step).numpy()
        np.testing.assert_allclose(torch_d, field.force(p, step * 0.02, step), atol=1e-12)
    np.testing.assert_allclose(fan_air_speed(torch.from_numpy(p)).numpy(), np_fan_air_speed(p),
                               atol=1e-12)


def test_any_other_wind_field_goes_through_its_numpy_force():
    class Swirl(WindField):
        def force(self, p, t, step):
            p = np.asarray(p, dtype=float)
            return np.stack([-p[..., 1], p[..., 0], np.full(p.shape[:-1], 0.1 * step)], axis=-1)

    p = np.random.default_rng(1).normal(size=(5, 3))
    np.testing.assert_allclose(wind_force(Swirl(), torch.from_numpy(p), 3).numpy(),
                               Swirl().force(p, 0.06, 3))


def test_float32_rollout_stays_close_and_a_failed_compile_falls_back(monkeypatch):
    sim = started_sim(make_wind("fan", noise=0.0))
    acts = torch.from_numpy(actions(6, 40))[None]
    exact = QuadrotorOracle(sim, torch.float64).rollout(torch.from_numpy(sim.state), acts)

    def broken(tp):
        def fail(*args):
            raise RuntimeError("no compiler here")
        return fail

    monkeypatch.setattr(quadrotor_torch, "compiled_control_step", broken)
    oracle = QuadrotorOracle(sim, torch.float32, compile=True)
    with pytest.warns(RuntimeWarning, match="torch.compile failed.*eager"):
        single = oracle.rollout(torch.from_numpy(sim.state).float(), acts.float())
    assert not oracle.compile
    assert single.dtype == torch.float32
    assert float((single.double() - exact)[..., :3].abs().max()) < 1e-3
