"""Online form (b)'s estimator on the shipped quadrotor AD-NODE (Phase 2): z̃ stays on g's image
(z̃ = g(ê), ê inside the stated range, the untrained factors held), it follows a wind that
changes, beyond the training range it predicts better than the unadapted adaptive module, a
single update moves ê at most ``max_step``, the guard refuses an update that predicts the
held-back transitions worse, and the adapted state round-trips."""

from __future__ import annotations

from collections import deque
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch
from adnode_ros.dynamics import load_model
from adnode_ros.sim import make_simulator
from adnode_ros.training.online.env_estimator import (
    CHANGE_TEST_FIELDS,
    EnvEstimator,
    EnvEstimatorSettings,
)

MODEL = Path(__file__).resolve().parents[2] / "models" / "quadrotor" / "adnode_p2"
SCENARIOS = Path(__file__).resolve().parents[2] / "src" / "adnode_ros" / "config" / "scenarios"
SETTINGS = EnvEstimatorSettings(low=(-5.0, 0.0, 0.0), high=(5.0, 0.0, 0.0))
LEVEL = np.array([0, 0, 0, 0, 0, 0, 1.0, 0, 0, 0])


@pytest.fixture(scope="module")
def model():
    torch.set_num_threads(1)
    m = load_model(MODEL, robot="quadrotor")
    return m.eval()


def transitions(wind_x: float, steps: int, seed: int):
    """(x_k, u_k, x_k+1) of random actions about hover in a constant wind."""
    sim = make_simulator("quadrotor", wind="constant", wind_x=wind_x)
    rng = np.random.default_rng(seed)
    x = sim.reset(seed, LEVEL)
    out = []
    for _ in range(steps):
        u = rng.normal(0.0, [1.0, 0.5, 0.5, 0.2])
        x1 = sim.step(u)
        out.append((x, u, x1))
        x = x1
    return out


def on_image(model, est: EnvEstimator) -> None:
    e = est.estimate
    assert np.all(e >= SETTINGS.low) and np.all(e <= SETTINGS.high)
    assert e[1] == 0.0 and e[2] == 0.0   # never varied in training: held
    with torch.no_grad():
        g = model.encode_env(torch.as_tensor(e[None], dtype=torch.float32))
    torch.testing.assert_close(est.latent(), g, rtol=0, atol=0)


def test_the_estimate_follows_a_changing_wind_and_stays_on_gs_image(model):
    est = EnvEstimator(model, SETTINGS)
    for wind, seed in ((0.8, 0), (-0.8, 1)):   # the wind changes: ê follows
        seen = []
        for x, u, x1 in transitions(wind, 120, seed):
            est.observe(x, u, x1)
            on_image(model, est)
            seen.append(est.estimate[0])
        settled = np.mean(seen[-40:])   # the last 0.8 s
        assert abs(settled - wind) < 0.5, (wind, np.round(seen[::10], 2))
    assert est.updates > 0


def test_beyond_the_training_range_it_predicts_better_than_the_adaptive_module(model):
    """3.5 N (training: |d_x| ≤ 1 N): after adapting on one run, the one-step velocity error
    on another run is lower with g(ê) than with the unadapted h(history)."""
    est = EnvEstimator(model, SETTINGS)
    for x, u, x1 in transitions(3.5, 150, 2):
        est.observe(x, u, x1)
    assert est.estimate[0] > 1.5, est.estimate
    held_out = transitions(3.5, 80, 3)
    history: deque = deque(maxlen=model.history_len)   # the last M (x, u) pairs
    err_h, err_e = [], []
    for x, u, x1 in held_out:
        if len(history) == model.history_len:
            pairs = torch.as_tensor(np.stack(history), dtype=torch.float32,
                                    device=model.device)[None]   # [1, M, nx+nu]
            with torch.no_grad():
                zs = {"h": model.latent(history=pairs), "e": est.latent()}
                for name, z in zs.items():
                    pred = model.step(torch.as_tensor(x[None], dtype=torch.float32),
                                      torch.as_tensor(u[None], dtype=torch.float32), z)
                    diff = model.layout.difference(pred, torch.as_tensor(x1[None],
                                                                         dtype=torch.float32))
                    # the velocity: what the wind changes within one step
                    err = float((diff / model.norm.delta_std)[:, 3:6].square().mean())
                    (err_h if name == "h" else err_e).append(err)
        history.append(np.concatenate([x, u]))
    assert np.mean(err_e) < 0.8 * np.mean(err_h), (np.mean(err_e), np.mean(err_h))


def test_one_update_moves_at_most_max_step_and_the_guard_refuses_a_worse_one(model):
    # the Kalman correction's bound (the change test, off here, jumps: the test below)
    settings = replace(SETTINGS, max_step=0.05, prior_std=10.0)
    est = EnvEstimator(model, settings)
    for x, u, x1 in transitions(3.5, 30, 4):
        before = est.estimate[0]
        est.observe(x, u, x1)
        assert abs(est.estimate[0] - before) <= 0.05 + 1e-12
    # a settled estimate, then one transition that says the opposite (a velocity jump against
    # the wind): the held-back transitions predict worse with the move, so it is refused
    est = EnvEstimator(model, SETTINGS)
    data = transitions(0.8, 80, 5)
    for x, u, x1 in data:
        est.observe(x, u, x1)
    settled = est.estimate.copy()
    x, u, x1 = data[-1]
    bad = x1.copy()
    bad[3] -= 0.5
    rejected = est.rejected
    assert not est.observe(x1, u, bad)
    assert est.rejected == rejected + 1
    np.testing.assert_array_equal(est.estimate, settled)
    # a transition that does not continue the last one (another run): nothing held back to
    # judge it by, so the (bounded) update is kept and the guard starts afresh from it
    x, u, x1 = transitions(0.8, 1, 9)[0]
    assert est.observe(x, u, x1) and len(est._recent) == 1


def switch_episode(model, change_threshold: float):
    """One closed-loop episode of the online switching experiment (3.5 N → 0 N at step 100;
    N 256), ê primed at 3.5 N: (record, ê after every step)."""
    from adnode_ros.eval.episode import EpisodeRunner  # noqa: PLC0415
    from adnode_ros.eval.scenario import load_scenario  # noqa: PLC0415

    sc = load_scenario(SCENARIOS / "online_switch_to_0.yaml")
    est = EnvEstimator(model, replace(SETTINGS, change_threshold=change_threshold),
                       (np.array([3.5, 0.0, 0.0]), np.eye(1) * 0.05 ** 2))
    runner = EpisodeRunner(sc, model, settings=replace(sc.settings, num_samples=256),
                           estimator=est)
    result = runner.run(0)
    return result.record(), np.array(result.record()["estimate_per_step"])[:, 0]


def test_the_change_test_jumps_to_a_stepped_wind_and_the_records_show_each_step(model):
    """On: within 10 steps of the wind step ê jumps (a move beyond max_step) toward the new
    wind; off (the default): every move is a bounded correction. The record carries ê per
    step, the true factor's step and the steps until ê was within 0.3 N of it."""
    on, est_on = switch_episode(model, 5.0)
    off, est_off = switch_episode(model, 0.0)
    for record, estimates in ((on, est_on), (off, est_off)):
        assert len(estimates) == record["steps"] == 250
        assert record["factor_steps"] == [100]   # the step at t = 2 s, 50 Hz
        assert len(record["estimate_reconverged_steps"]) == 1
        steps = record["estimate_reconverged_steps"][0]
        assert steps is None or np.abs(estimates[100 + steps]) <= 0.3 + 1e-3
    moves = np.abs(np.diff(est_on))
    jumps = np.flatnonzero(moves > SETTINGS.max_step + 1e-3) + 1
    assert on["estimator_changes"] >= 1 and any(100 <= k <= 110 for k in jumps), jumps
    k = next(k for k in jumps if 100 <= k <= 110)
    assert est_on[k] < est_on[k - 1] - SETTINGS.max_step   # toward 0 N
    assert off["estimator_changes"] == 0
    assert np.all(np.abs(np.diff(est_off)) <= SETTINGS.max_step + 1e-3)


def test_the_change_test_off_leaves_the_settings_digest_as_before():
    """Records made before the change test existed keep their key while it is off."""
    assert not set(CHANGE_TEST_FIELDS) & set(SETTINGS.as_dict())
    on = replace(SETTINGS, change_threshold=5.0)
    assert set(CHANGE_TEST_FIELDS) <= set(on.as_dict())
    assert EnvEstimatorSettings.from_dict(on.as_dict()) == on
    with pytest.raises(ValueError, match="change_window"):
        replace(SETTINGS, change_window=0)


def test_adapted_state_round_trips_and_a_new_episode_starts_from_the_prior(model):
    est = EnvEstimator(model, SETTINGS)
    for x, u, x1 in transitions(0.8, 60, 6):
        est.observe(x, u, x1)
    est.adopt()
    again = EnvEstimator.from_state(model, est.state())
    np.testing.assert_array_equal(again.estimate, est.estimate)
    for x, u, x1 in transitions(-0.8, 30, 7):
        again.observe(x, u, x1)
    again.start_episode()
    np.testing.assert_array_equal(again.estimate, est.estimate)


def test_bad_settings_and_inputs_say_what_is_wrong(model):
    with pytest.raises(ValueError, match="one value per factor"):
        EnvEstimatorSettings(low=(0.0,), high=(1.0, 2.0))
    with pytest.raises(ValueError, match="low <= high"):
        EnvEstimatorSettings(low=(1.0,), high=(0.0,))
    with pytest.raises(ValueError, match="nothing to estimate"):
        EnvEstimatorSettings(low=(0.0, 0.0, 0.0), high=(0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="prior"):
        EnvEstimatorSettings(low=(-1.0,), high=(1.0,), prior=(2.0,))
    with pytest.raises(ValueError, match="max_step"):
        replace(SETTINGS, max_step=0.0)
    with pytest.raises(ValueError, match="2 factors"):
        EnvEstimator(model, EnvEstimatorSettings(low=(0.0, 0.0), high=(1.0, 1.0)))
    est = EnvEstimator(model, SETTINGS)
    x = LEVEL.copy()
    x[0] = np.nan
    with pytest.raises(ValueError, match="finite"):
        est.observe(x, np.zeros(4), LEVEL)
    assert est.updates == 0 and est.rejected == 0
