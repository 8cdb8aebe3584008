"""Online learning in closed loop (adapt-then-freeze): the episode hook leaves episodes
unchanged when it does nothing and sees the transitions the simulator produced, exploration,
the protocol's seeds, form (a)'s adaptation moving only the adaptive module and lowering its
loss, form (b)'s moving only the factor estimate (kept with the checkpoint, running on in
held-out episodes), and the switching scenarios adapting in the constant wind."""

from __future__ import annotations

import copy
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch
from adnode_ros.dynamics import load_model
from adnode_ros.eval.episode import EpisodeRunner, quick_settings
from adnode_ros.eval.online import (
    QUICK_PROTOCOL,
    AdaptedModels,
    OnlineLearningHook,
    OnlineProtocol,
    adapt,
    adaptation_scenario,
    make_updater,
    online_kind,
)
from adnode_ros.eval.scenario import load_scenario, scenario_dir
from adnode_ros.training.online.latent_regression import OnlineSettings

MODELS = Path(__file__).resolve().parents[2] / "models" / "quadrotor"
FEW_SAMPLES = 32


@pytest.fixture(autouse=True)
def one_thread():
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@pytest.fixture(scope="module")
def base():
    return load_model(MODELS / "adnode_p2", robot="quadrotor")


def online_scenario():
    return load_scenario(scenario_dir() / "online_hover_constant.yaml")


class Recorder:
    """A hook that never explores and keeps what it observes."""

    def __init__(self) -> None:
        self.seen: list[tuple] = []

    def explore(self, step):
        return None

    def observe(self, step, history, state, action, next_state, env):
        self.seen.append((step, None if history is None else history.copy(), state.copy(),
                          action.copy(), next_state.copy(), env.copy()))


def test_a_passive_hook_leaves_the_episode_unchanged_and_sees_its_transitions(base):
    sc = online_scenario()
    settings = quick_settings(sc.settings, FEW_SAMPLES)
    runner = EpisodeRunner(sc, base, settings=settings, step_limit=15)
    plain = runner.run(3, record=True)
    hook = Recorder()
    hooked = runner.run(3, record=True, hook=hook)
    np.testing.assert_array_equal(plain.states, hooked.states)
    assert plain.metrics == hooked.metrics
    assert [s[0] for s in hook.seen] == list(range(15))
    m = base.history_len
    for step, history, state, action, next_state, env in hook.seen:
        np.testing.assert_array_equal(state, plain.states[step])
        np.testing.assert_array_equal(next_state, plain.states[step + 1])
        np.testing.assert_array_equal(action, plain.actions[step])
        np.testing.assert_array_equal(env, [3.5, 0.0, 0.0])
        if step < m:
            assert history is None
        else:  # the M pairs before step k, oldest first
            expected = np.concatenate([plain.states[step - m:step],
                                       plain.actions[step - m:step]], axis=1)
            np.testing.assert_array_equal(history, expected)


def test_exploration_draws_are_seeded_bounded_and_follow_the_probability(base):
    settings = online_scenario().settings
    always = OnlineLearningHook(None, "b", settings, explore_prob=1.0)
    always.reset(4)
    first = [always.explore(k) for k in range(200)]
    always.reset(4)
    again = [always.explore(k) for k in range(200)]
    np.testing.assert_array_equal(np.array(first), np.array(again))
    low, high = (np.array(b) for b in settings.bounds)
    assert all(np.all((a >= low) & (a <= high)) for a in first)
    assert np.std(np.array(first)[:, 1]) == pytest.approx(settings.noise_sigma[1], rel=0.2)
    never = OnlineLearningHook(None, "b", settings, explore_prob=0.0)
    assert all(never.explore(k) is None for k in range(50))
    some = OnlineLearningHook(None, "b", settings, explore_prob=0.1)
    some.reset(0)
    share = np.mean([some.explore(k) is not None for k in range(2000)])
    assert share == pytest.approx(0.1, abs=0.03)


def test_protocol_seeds_and_the_adaptation_scenario():
    protocol = OnlineProtocol()
    assert [protocol.online_seed(s) for s in (0, 7, 8, 15, 39)] == [0, 0, 1, 1, 4]
    seeds = {s for g in range(5) for s in protocol.episode_seeds(g)}
    assert len(seeds) == 50 and min(seeds) >= 1000  # disjoint from every table's seeds
    for form in "ab":   # a setting both forms read moves both digests
        assert protocol.digest(form) != replace(protocol, explore_prob=0.2).digest(form)
    assert protocol.digest("a") != protocol.digest("b")
    # a setting of one form leaves the other form's digest (and records) as they are
    tuned_b = replace(protocol, estimator=replace(protocol.estimator, change_threshold=5.0))
    assert tuned_b.digest("a") == protocol.digest("a")
    assert tuned_b.digest("b") != protocol.digest("b")
    tuned_a = replace(protocol, prior_trajectories=8,
                      updater=replace(protocol.updater, lr=5e-4))
    assert tuned_a.digest("b") == protocol.digest("b")
    assert tuned_a.digest("a") != protocol.digest("a")
    assert "estimator" not in protocol.as_dict("a") and "updater" in protocol.as_dict("a")
    assert "updater" not in protocol.as_dict("b") and "estimator" in protocol.as_dict("b")
    with pytest.raises(ValueError, match="online form"):
        protocol.digest("c")
    sc = online_scenario()
    adapt_sc = adaptation_scenario(sc, protocol)
    assert adapt_sc.task == "hover" and adapt_sc.wind == sc.wind and adapt_sc.step_limit == 250
    starts = np.array([adapt_sc.start_state(s) for s in protocol.episode_seeds(0)])
    assert np.all(np.abs(starts[:, :3]) <= 0.2) and np.ptp(starts[:, 0]) > 0.1
    np.testing.assert_array_equal(starts[:, 3:], np.tile([0, 0, 0, 1, 0, 0, 0], (10, 1)))
    circle = load_scenario(scenario_dir() / "table3_circle_fan.yaml")
    hover = load_scenario(scenario_dir() / "table3_hover_fan.yaml")
    assert adaptation_scenario(circle, protocol).name == adaptation_scenario(hover,
                                                                             protocol).name
    for name in ("online_switch_to_0", "online_switch_to_minus2"):   # adapt in 3.5 N
        switch = load_scenario(scenario_dir() / f"{name}.yaml")
        assert replace(adaptation_scenario(switch, protocol), source=sc.source,
                       description=adapt_sc.description) == adapt_sc
    assert online_kind("a") == "adnode_p2_online_a"
    with pytest.raises(ValueError, match="online form"):
        online_kind("c")


def test_form_a_adaptation_is_reproducible_moves_only_the_adaptive_module_and_lowers_its_loss(
        base):
    sc = online_scenario()
    settings = quick_settings(sc.settings, FEW_SAMPLES)
    protocol = replace(QUICK_PROTOCOL, episodes=2, step_limit=60, updater=OnlineSettings(
        batch_size=16, period_steps=10, steps_per_update=25, lr=3e-3))
    result = adapt(base, sc, "a", 0, protocol, settings)
    log, model = result.log, result.model
    assert log["updates"] >= 8 and log["samples"] == 2 * (60 - base.history_len)
    assert len(log["episodes"]) == 2 and log["form"] == "a"
    adaptive = {id(p) for p in model.adaptive_parameters()}
    changed = {n for (n, p), q in zip(model.named_parameters(), base.parameters(), strict=True)
               if not torch.equal(p, q)}
    assert changed and changed <= {n for n, p in model.named_parameters() if id(p) in adaptive}
    assert not any(p.requires_grad for p in model.parameters())
    # the loss of the form on every sample of the adaptation: adapted vs the base model
    samples = {k: v[:len(result.updater.buffer)] for k, v in result.updater.buffer._data.items()}
    before = make_updater(copy.deepcopy(base), protocol.updater, 0).evaluate(**samples)
    after = result.updater.evaluate(**samples)
    assert after < 0.8 * before
    again = adapt(base, sc, "a", 0, protocol, settings)
    assert again.log["losses"] == log["losses"]
    for p, q in zip(model.parameters(), again.model.parameters(), strict=True):
        assert torch.equal(p, q)


def test_form_b_adapts_the_estimate_only_keeps_it_and_estimates_on_in_held_out_episodes(
        base, tmp_path):
    sc = online_scenario()
    settings = quick_settings(sc.settings, FEW_SAMPLES)
    protocol = replace(QUICK_PROTOCOL, episodes=2, step_limit=60)
    result = adapt(base, sc, "b", 0, protocol, settings)
    for p, q in zip(result.model.parameters(), base.parameters(), strict=True):
        assert torch.equal(p, q)   # no weight moves: only ê
    estimates = [e["estimate"][0] for e in result.log["episodes"]]
    assert estimates[-1] > 1.0, estimates   # towards the 3.5 N wind from the prior 0 N
    assert result.log["estimator"]["prior_mean"][0] == pytest.approx(estimates[-1], abs=1e-4)
    # the table's adapted models: saved once, reloaded with the same prior, and the estimator
    # runs in every held-out episode from that prior
    made = AdaptedModels(tmp_path, base, "digest", protocol, resume=True)
    model, estimator = made.get(sc, online_kind("b"), 0, settings)
    reloaded = AdaptedModels(tmp_path, base, "digest", protocol, resume=True)
    _, again = reloaded.get(sc, online_kind("b"), 0, settings)
    np.testing.assert_allclose(again.prior[0], estimator.prior[0], rtol=0, atol=1e-12)
    runner = EpisodeRunner(sc, model, settings=settings, step_limit=30, estimator=estimator)
    runner.run(0)
    moved = estimator.estimate
    runner.run(0)
    np.testing.assert_array_equal(estimator.estimate, moved)   # each episode from the prior
    assert estimator.updates > 0
    _, form_a = made.get(sc, online_kind("a"), 0, settings)
    assert form_a is None
