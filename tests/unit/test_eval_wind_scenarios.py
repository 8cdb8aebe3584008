"""User scenarios with quadrotor winds beyond the x axis (issue 15): a file with a y-wind and one
with a 2 N gust run with ``adnode eval run --quick`` on untrained checkpoints, and the recorded
episodes are what the simulator gives in that wind; bad wind keys are one clear error."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
import yaml
from adnode_ros.cli import main
from adnode_ros.dynamics import create_model, save_model
from adnode_ros.eval.scenario import ScenarioError, load_scenario, parse_scenario
from adnode_ros.robots.quadrotor import DT
from adnode_ros.sim.quadrotor import QuadrotorSim
from adnode_ros.sim.wind_fields import make_wind

CONFIG = Path(__file__).resolve().parents[2] / "src" / "adnode_ros" / "config"
WINDS = {
    "y_wind": {"name": "constant", "force": [0.0, 1.5, 0.0]},
    "gust": {"name": "gust", "force": [0.0, 2.0, 0.0], "start_s": 0.1, "duration_s": 0.2},
}


@pytest.fixture(autouse=True)
def one_thread():
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@pytest.fixture(scope="module")
def models_dir(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("models")
    torch.manual_seed(0)
    for kind in ("adnode_p1", "adnode_p2"):
        save_model(create_model("quadrotor", kind), root / "quadrotor" / kind)
    return root


def scenario_doc(name: str, wind: dict) -> dict:
    return {"name": name, "robot": "quadrotor", "task": "hover",
            "planner": str(CONFIG / "mppi_quadrotor.yaml"), "goal": [0.0, 0.0, 0.0],
            "starts": {"generator": "cube_vertices", "edge_m": 0.4}, "wind": wind,
            "step_limit": 250, "seeds": {"first": 0, "count": 16}}


def write_scenario(tmp_path: Path, name: str) -> Path:
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(scenario_doc(name, WINDS[name])))
    return path


@pytest.mark.parametrize("name", sorted(WINDS))
def test_a_wind_scenario_runs_with_eval_run_quick(tmp_path, models_dir, capsys, name):
    path = write_scenario(tmp_path, name)
    scenario = load_scenario(path)
    assert scenario.wind.options == {k: v for k, v in WINDS[name].items() if k != "name"}
    out = tmp_path / "results"
    assert main(["eval", "run", "--scenario", str(path), "--model", "adnode_p1", "adnode_p2",
                 "--quick", "--models", str(models_dir), "--out", str(out),
                 "--threads", "1"]) == 0
    assert "| AD-NODE (Phase 2) |" in capsys.readouterr().out
    for kind in ("adnode_p1", "adnode_p2"):
        records = (out / "raw" / name / f"{kind}.jsonl").read_text().splitlines()
        assert len(records) == 2   # --quick: 2 seeds
        for seed in (0, 1):
            recorded = np.load(out / "raw" / name / "trajectories" / name /
                               f"{kind}_seed{seed}.npz")
            states, actions = recorded["states"], recorded["actions"]
            assert len(actions) == 20   # the quick hover limit, past the gust (steps 5-14)
            # the episode ran in this wind: the same actions replayed in it give its states,
            # and without it the velocity differs by the wind's impulse / m, along y only
            windy, calm = (QuadrotorSim(wind=make_wind(WINDS[name]["name"], **{
                k: v for k, v in WINDS[name].items() if k != "name"})),
                QuadrotorSim(wind=make_wind("constant")))
            for sim in (windy, calm):
                sim.reset(seed, scenario.start_state(seed))
            for a in actions.astype(float):
                w, c = windy.step(a), calm.step(a)
            np.testing.assert_allclose(w, states[-1], atol=2e-5)
            impulse = {"y_wind": 1.5 * 20 * DT, "gust": 2.0 * 10 * DT}[name]
            np.testing.assert_allclose(w[3:6] - c[3:6], [0.0, impulse / windy.params.mass, 0.0],
                                       atol=1e-9)


BASE = scenario_doc("bad", {"name": "constant"})


@pytest.mark.parametrize("wind, match", [
    ({"name": "gust", "force": [0.0, 2.0, 0.0], "start_s": 0.1},
     r"missing key 'wind.duration_s'"),
    ({"name": "gust", "force": [0.0, 2.0], "start_s": 0.1, "duration_s": 0.2},
     r"key 'wind.force': expected a list of 3 numbers"),
    ({"name": "gust", "force": [0.0, 2.0, 0.0], "start_s": 0.1, "duration_s": -1},
     r"key 'wind.duration_s': expected a positive number"),
    ({"name": "fan", "dir": [0.0, 1.0, 0.0]},
     r"unknown key\(s\) 'wind.dir' for wind 'fan'; it takes noise, direction, position"),
    ({"name": "fan", "direction": [0.0, 0.0, 0.0]},
     r"key 'wind': expected options of wind 'fan': fan direction must not be the zero vector"),
    ({"name": "constant", "d_x": 1.0, "force": [0.0, 1.0, 0.0]}, "give d_x or force"),
    ({"name": "sinusoidal", "hold_steps": 0}, r"key 'wind.hold_steps': expected an integer"),
    ({"name": "piecewise", "direction": "up"}, r"key 'wind.direction': expected a list of 3"),
    ({"name": "storm"}, r"key 'wind.name': expected one of constant, sinusoidal, fan, "
                        r"piecewise, gust"),
])
def test_bad_wind_keys_name_the_key(wind, match):
    with pytest.raises(ScenarioError, match=match):
        parse_scenario(dict(BASE, wind=wind), "bad.yaml")


def test_the_shipped_quadrotor_scenarios_keep_their_winds():
    """The Table 3 / 6 and online files read as before (their options as written)."""
    expected = {"table3_hover_fan": ("fan", {}), "table3_circle_sinusoidal": ("sinusoidal", {}),
                "table6_circle_piecewise": ("piecewise", {}),
                "online_hover_constant": ("constant", {"d_x": 3.5})}
    for name, (wind, options) in expected.items():
        sc = load_scenario(CONFIG / "scenarios" / f"{name}.yaml")
        assert (sc.wind.name, sc.wind.options) == (wind, options)
        assert type(sc.wind_field()).__name__ == {"fan": "FanWind",
                                                  "sinusoidal": "SinusoidalWind",
                                                  "piecewise": "PiecewiseWind",
                                                  "constant": "ConstantWind"}[wind]
