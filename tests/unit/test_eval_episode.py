"""The ROS-free episode runner: reproducible per seed, the same warm-up for every model, the
latent computed once per step from the model's source, and an analytic model that reaches
the goal in the real (MuJoCo) simulator."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from adnode_ros.control.history import WarmupActions
from adnode_ros.control.mppi import FunctionMotionModel
from adnode_ros.dynamics import create_model
from adnode_ros.eval.episode import EpisodeRunner, quick_settings
from adnode_ros.eval.scenario import Scenario, load_scenario, parse_scenario

CONFIG = Path(__file__).resolve().parents[2] / "src" / "adnode_ros" / "config"
SCENARIOS = CONFIG / "scenarios"
DT = 0.04  # s
TURN_RATE = 3.0  # rad/s at u_turn = 1
RESPONSE = 0.2  # per-step first-order approach to the command
FEW_SAMPLES = 64


@pytest.fixture(autouse=True)
def one_thread():
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def unicycle(x: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
    """Analytic unicycle on [x, y, θ, ẋ, ẏ, ω] with a first-order speed / turn-rate lag."""
    v_prev = x[:, 3] * torch.cos(x[:, 2]) + x[:, 4] * torch.sin(x[:, 2])
    v = v_prev + RESPONSE * (u[:, 0] - v_prev)
    w = x[:, 5] + RESPONSE * (TURN_RATE * u[:, 1] - x[:, 5])
    th = x[:, 2] + w * DT
    return torch.stack([x[:, 0] + v * torch.cos(th) * DT, x[:, 1] + v * torch.sin(th) * DT, th,
                        v * torch.cos(th), v * torch.sin(th), w], 1)


def goal_scenario(step_limit: int) -> Scenario:
    doc = {"robot": "diffdrive", "task": "goal",
           "planner": str(CONFIG / "mppi_diffdrive_goal.yaml"),
           "starts": {"generator": "boundary"}, "field": {"name": "radial"},
           "step_limit": step_limit, "seeds": [0, 1, 2, 3, 4]}
    return parse_scenario(doc, "goal.yaml")


def runner(scenario, model, sim=None):
    return EpisodeRunner(scenario, model, settings=quick_settings(scenario.settings,
                                                                   FEW_SAMPLES), sim=sim)


def test_same_seed_same_episode_other_seed_other_episode():
    sc = goal_scenario(15)
    first = runner(sc, FunctionMotionModel(unicycle))
    a, b = first.run(3, record=True), first.run(3, record=True)
    c = runner(sc, FunctionMotionModel(unicycle), sim=first.sim).run(3, record=True)
    np.testing.assert_array_equal(a.states, b.states)
    np.testing.assert_array_equal(a.states, c.states)
    assert a.metrics == b.metrics and a.steps == 15 and a.states.shape == (16, 6)
    other = first.run(4, record=True)
    assert not np.allclose(other.states[0], a.states[0])
    assert a.record()["seed"] == 3 and a.record()["model"] == "analytic"


def test_warmup_actions_are_identical_across_models_for_one_seed():
    sc = goal_scenario(8)
    models = [FunctionMotionModel(unicycle)] + [create_model("diffdrive", k)
                                                 for k in ("adnode_p2", "fixed_node", "mlp_p1")]
    sim = runner(sc, models[0]).sim
    actions = [runner(sc, m, sim=sim).run(2, record=True).actions for m in models]
    low, high = sc.settings.bounds
    draws = WarmupActions((0.0, 0.0), sc.settings.noise_sigma, low, high, seed=2)
    expected = np.array([draws.next() for _ in range(sc.warmup_steps)])
    assert sc.warmup_steps == 5
    for a in actions:
        np.testing.assert_array_equal(a[:5], expected)
    assert not np.allclose(actions[0][5:], actions[1][5:])


def spy_on(model, calls: dict[str, list[torch.Tensor]]) -> None:
    """Record every encode_env / encode_history input of ``model`` into ``calls``."""
    for name in ("env", "history"):
        method = getattr(model, f"encode_{name}")

        def spy(x, method=method, name=name):
            calls[name].append(x.clone())
            return method(x)
        setattr(model, f"encode_{name}", spy)


@pytest.mark.parametrize("kind, n_env, n_history", [("fixed_node", 1, 0), ("adnode_p1", 9, 0),
                                                    ("adnode_p2", 0, 4)])
def test_latent_is_computed_once_per_step_from_the_models_source(kind, n_env, n_history):
    """As the latent node computes it: g(e₀) once per episode, g(e_k) at every step (warm-up
    included), h(history) at every step with M pairs before it (zeros before)."""
    sc = goal_scenario(9)  # 5 warm-up steps + 4 planning steps
    calls: dict[str, list[torch.Tensor]] = {"env": [], "history": []}
    model = create_model("diffdrive", kind)
    spy_on(model, calls)
    r = runner(sc, model)
    result = r.run(1, record=True)
    assert (len(calls["env"]), len(calls["history"])) == (n_env, n_history)
    if kind == "fixed_node":  # e0 = the friction at the start, held
        r.sim.reset(1, sc.start_state(1))
        np.testing.assert_allclose(calls["env"][0][0].numpy(), r.sim.env_factors(), rtol=1e-6)
    if kind == "adnode_p2":  # the last M pairs, ending with the previous step's pair
        last = calls["history"][-1]
        assert last.shape == (1, 5, 8)
        np.testing.assert_allclose(last[0, -1, :6].numpy(), result.states[-3], rtol=1e-5)
        np.testing.assert_allclose(last[0, -1, 6:].numpy(), result.actions[-2], rtol=1e-5)


def test_analytic_model_reaches_the_goal_in_the_simulator():
    sc = load_scenario(SCENARIOS / "table1_goal_radial.yaml")
    result = EpisodeRunner(sc, FunctionMotionModel(unicycle)).run(0)
    assert result.metrics["success"] and result.steps == result.metrics["steps_to_goal"] < 150
    assert result.metrics["final_distance_m"] <= 0.01


def test_a_short_path_episode_is_an_unfinished_lap():
    sc = load_scenario(SCENARIOS / "table1_path_radial.yaml")
    r = EpisodeRunner(sc, FunctionMotionModel(unicycle),
                      settings=quick_settings(sc.settings, FEW_SAMPLES), step_limit=30)
    result = r.run(0)
    assert result.steps == 30 and not result.metrics["lap_complete"]
    assert result.metrics["rmse_m"] == 1.0 and result.metrics["driven_rmse_m"] < 0.1


def test_msd_episode_with_an_untrained_model_runs_to_the_step_limit():
    sc = load_scenario(SCENARIOS / "table7_msd_changing_standard.yaml")
    r = runner(sc, create_model("msd", "adnode_p2"))
    result = EpisodeRunner(sc, create_model("msd", "adnode_p2"), step_limit=20,
                           settings=r.settings).run(5, record=True)
    assert result.steps == 20 and result.states.shape == (21, 2)
    assert set(result.metrics) == {"goal_met", "goal_step", "position_rmse_mm",
                                   "velocity_rmse_mm_s"}


def test_a_model_for_another_robot_is_refused():
    with pytest.raises(ValueError, match="a msd model cannot run a diffdrive scenario"):
        EpisodeRunner(goal_scenario(10), create_model("msd", "adnode_p2"))


class GlitchingSim:
    """The diff-drive simulator whose reading of step ``at`` is NaN (a sensor glitch: the
    simulated robot itself is fine)."""

    def __init__(self, sim, at: int) -> None:
        self.sim, self.at, self.k = sim, at, 0

    def __getattr__(self, name):
        return getattr(self.sim, name)

    def reset(self, *args, **kwargs):
        self.k = 0
        return self.sim.reset(*args, **kwargs)

    def step(self, action):
        state = self.sim.step(action)
        self.k += 1
        return np.full_like(state, np.nan) if self.k == self.at else state


def test_a_nan_state_gets_the_safe_command_as_in_the_graph():
    """The evaluation runs the planner node's core: a NaN state is answered with the safe
    action (zero velocity), and the episode goes on planning from the next state."""
    sc = goal_scenario(14)
    plain = runner(sc, FunctionMotionModel(unicycle))
    glitch = runner(sc, FunctionMotionModel(unicycle), sim=GlitchingSim(plain.sim, at=8))
    result = glitch.run(2, record=True)
    assert result.steps == 14
    assert np.isnan(result.states[8]).all()
    assert result.actions[8].tolist() == [0.0, 0.0]               # answered safely
    assert np.all(np.isfinite(result.actions)) and np.abs(result.actions[9:]).max() > 0.0
    reference = runner(sc, FunctionMotionModel(unicycle)).run(2, record=True)
    np.testing.assert_array_equal(result.actions[:8], reference.actions[:8])
