"""Scenario files: the shipped ones parse, generators draw what docs/architecture.md fixes, and
every
malformed file gets an error naming the file, the key and what was expected."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from adnode_ros.eval.scenario import ScenarioError, load_scenario, scenario_dir
from adnode_ros.eval.table_specs import TABLES
from adnode_ros.sim.region_fields import RegionField

CONFIG = Path(__file__).resolve().parents[2] / "src" / "adnode_ros" / "config"
GOAL = {
    "name": "t", "robot": "diffdrive", "task": "goal",
    "planner": str(CONFIG / "mppi_diffdrive_goal.yaml"), "goal": [0.0, 0.0],
    "starts": {"generator": "boundary"}, "field": {"name": "radial"}, "step_limit": 150,
    "seeds": {"first": 0, "count": 50},
}


def write(tmp_path: Path, doc: dict, name: str = "scn.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(doc))
    return path


def with_(**changes) -> dict:
    doc = {**GOAL, **changes}
    return {k: v for k, v in doc.items() if v is not None}


def test_every_shipped_scenario_and_table_cell_parses():
    files = sorted(scenario_dir().glob("*.yaml"))
    assert scenario_dir() == CONFIG / "scenarios" and len(files) >= 17
    for f in files:
        load_scenario(f)
    for spec in TABLES.values():
        for cell in spec.cells:
            assert (scenario_dir() / cell.scenario).exists(), cell.scenario


def test_table_scenarios_follow_design_md():
    goal = load_scenario(CONFIG / "scenarios" / "table1_goal_radial.yaml")
    assert goal.seeds == tuple(range(50)) and goal.step_limit == 150
    assert goal.tolerance_m == 0.01 and goal.settings.horizon == 20
    path = load_scenario(CONFIG / "scenarios" / "table1_path_radial.yaml")
    assert path.seeds == tuple(range(20))
    # 2·L / (v_ref·dt) with L = 2 + 0.8π m, v_ref = 0.3 m/s, dt = 0.04 s
    assert path.step_limit == math.ceil(2 * (2 + 0.8 * math.pi) / (0.3 * 0.04)) == 753
    assert path.settings.num_samples == 800
    tv = load_scenario(CONFIG / "scenarios" / "table2_goal_tv5.yaml")
    assert tv.fields[0].options == {"period_steps": 5}
    msd = load_scenario(CONFIG / "scenarios" / "table7_msd_changing_extreme.yaml")
    assert msd.mass == {"regime": "extreme", "changing": True} and msd.step_limit == 400


def test_boundary_starts_alternate_sides_and_stay_in_range():
    sc = load_scenario(CONFIG / "scenarios" / "table1_goal_radial.yaml")
    starts = np.array([sc.start_state(s) for s in range(50)])
    assert np.all(starts[0::2, 0] == -1.0) and np.all(starts[1::2, 0] == 1.0)
    assert np.all(np.abs(starts[:, 1]) <= 0.8)
    assert np.all((starts[:, 2] >= -math.pi) & (starts[:, 2] < math.pi))
    assert np.all(starts[:, 3:] == 0.0)
    np.testing.assert_array_equal(sc.start_state(7), sc.start_state(7))
    assert len({round(float(y), 6) for y in starts[:, 1]}) == 50


def test_stadium_starts_are_perturbed_within_the_jitter():
    sc = load_scenario(CONFIG / "scenarios" / "table1_path_radial.yaml")
    starts = np.array([sc.start_state(s) for s in range(20)])
    assert np.all(np.abs(starts[:, 0]) <= 0.05) and np.all(np.abs(starts[:, 1] + 0.4) <= 0.05)
    assert np.all(np.abs(starts[:, 2]) <= 0.3) and np.std(starts[:, 2]) > 0.05


def test_piecewise_layout_cycles_with_the_seed():
    sc = load_scenario(CONFIG / "scenarios" / "table5_goal_piecewise.yaml")
    assert [sc.friction_field(s).name for s in range(6)] == ["quadrants", "stripes",
                                                            "checkerboard"] * 2


def test_cube_vertices_and_seed_continuation(tmp_path):
    doc = {"robot": "quadrotor", "task": "hover", "planner": str(CONFIG / "mppi_quadrotor.yaml"),
           "goal": [0, 0, 0], "starts": {"generator": "cube_vertices"}, "seeds": [3, 5]}
    sc = load_scenario(write(tmp_path, doc))
    vertices = {tuple(sc.start_state(s)[:3]) for s in range(8)}
    assert vertices == {(x, y, z) for x in (-0.2, 0.2) for y in (-0.2, 0.2) for z in (-0.2, 0.2)}
    np.testing.assert_allclose(sc.start_state(0)[3:], [0, 0, 0, 1, 0, 0, 0])
    assert sc.step_limit == 250 and sc.seeds_for(4) == (3, 5, 6, 7) and sc.seeds_for(1) == (3,)


def test_user_drawn_regions_last_one_wins(tmp_path):
    doc = with_(field={"name": "regions", "default": 0.0, "regions": [
        {"rect": [-0.5, -0.5, 0.5, 0.5], "t": 1.0}, {"circle": [0.0, 0.0, 0.1], "t": 0.25}]})
    field = load_scenario(write(tmp_path, doc)).friction_field(0)
    assert isinstance(field, RegionField)
    np.testing.assert_allclose(field.t_at(np.array([[0.9, 0.0], [0.4, 0.4], [0.05, 0.0]]), 0),
                               [0.0, 1.0, 0.25])


@pytest.mark.parametrize("changes, key, expected", [
    ({"robot": None}, "robot", "one of diffdrive"),
    ({"robot": "boat"}, "robot", "one of diffdrive, quadrotor, msd"),
    ({"task": "hover"}, "task", "one of goal, path"),
    ({"planner": "nowhere.yaml"}, "planner", "an MPPI params file"),
    ({"planner": str(CONFIG / "mppi_msd.yaml")}, "planner", "for robot 'diffdrive'"),
    ({"goal": [0.0]}, "goal", "a list of 2 numbers"),
    ({"starts": {"generator": "cube_vertices"}}, "starts.generator", "one of explicit"),
    ({"starts": {"generator": "explicit", "states": [[0, 0]]}}, "starts.states[0]",
     "3 or 6 numbers"),
    ({"starts": {"generator": "boundary", "y_range": [0.1]}}, "starts.y_range",
     "a list of 2 numbers"),
    ({"field": {"name": "ice"}}, "field.name", "one of uniform"),
    ({"field": {"name": "time_varying", "period_steps": 7}}, "field",
     "options of friction field 'time_varying'"),
    ({"field": {"per_seed": []}}, "field.per_seed", "a non-empty list"),
    ({"field": {"per_seed": [{"name": "stripes"}, {"name": "zebra"}]}},
     "field.per_seed[1].name", "one of uniform"),
    ({"field": {"name": "regions", "regions": [{"square": [0, 0, 1]}]}},
     "field.regions[0]", "a 'rect' or a 'circle'"),
    ({"field": {"name": "regions", "regions": [{"rect": [1, 0, 0, 1], "t": 1}]}},
     "field.regions[0].rect", "a valid rect"),
    ({"step_limit": 0}, "step_limit", "an integer >= 1"),
    ({"step_limit": 4}, "step_limit", "more than the 5 warm-up steps"),
    ({"warmup_steps": 3}, "warmup_steps", "unknown key"),
    ({"seeds": [1, 1]}, "seeds", "distinct seeds"),
    ({"seeds": {"count": 0}}, "seeds.count", "an integer >= 1"),
    ({"success": {"tolerance_m": -1}}, "success.tolerance_m", "a positive number"),
    ({"succes": {}}, "succes", "unknown key"),
])
def test_malformed_files_name_the_file_key_and_expectation(tmp_path, changes, key, expected):
    path = write(tmp_path, with_(**changes))
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    message = str(err.value)
    assert str(path) in message and repr(key) in message and expected in message, message


def test_path_reference_errors(tmp_path):
    doc = with_(task="path", planner=str(CONFIG / "mppi_diffdrive_path.yaml"), goal=None,
                step_limit=None,
                starts={"generator": "stadium"}, reference={"type": "waypoints",
                                                            "points": [[0, 0], [0, 0]]})
    with pytest.raises(ScenarioError, match=r"'reference.points'.*at least 2 distinct"):
        load_scenario(write(tmp_path, doc))
    doc["reference"] = {"type": "spiral"}
    with pytest.raises(ScenarioError, match=r"'reference.type'.*one of stadium, waypoints"):
        load_scenario(write(tmp_path, doc))
    doc["reference"] = {"type": "stadium"}
    doc["starts"] = {"generator": "stadium"}
    assert load_scenario(write(tmp_path, doc)).step_limit == 753
    doc["task"] = "goal"
    del doc["reference"]
    with pytest.raises(ScenarioError, match="'stadium' only with task: path"):
        load_scenario(write(tmp_path, doc))


def test_bad_yaml_and_missing_file(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("robot: [diffdrive\n")
    with pytest.raises(ScenarioError, match="bad.yaml: not valid YAML"):
        load_scenario(bad)
    with pytest.raises(ScenarioError, match="cannot read scenario file"):
        load_scenario(tmp_path / "missing.yaml")
    top = tmp_path / "list.yaml"
    top.write_text("- 1\n")
    with pytest.raises(ScenarioError, match=r"'\(top level\)': expected a mapping"):
        load_scenario(top)
