"""Table 4 (``adnode eval sphero``) without running the graph: start poses on the right texture,
the two metrics by hand, the graph's parameter overrides, the summary from raw records and
RESULTS.md's Table 4 criterion."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
from adnode_ros.control.mppi import MPPISettings
from adnode_ros.control.paths import SPHERO_CIRCLE_RADIUS
from adnode_ros.control.planner_core import PlannerNodeSettings
from adnode_ros.eval import table4, table4_run
from adnode_ros.eval.report import build_report, sphero_checks, sphero_protocol_checks
from adnode_ros.eval.table_records import checkpoint_digest, resolve_checkpoint
from adnode_ros.graph import GRAPHS, graph_nodes
from adnode_ros.robots.sphero import read_layout
from adnode_ros.settings import from_mapping

MODELS = Path(__file__).resolve().parents[2] / "models"


def node_params(files, node: str) -> dict:
    """The flat parameters ``node`` gets from its params files in config/ (later files win)."""
    import yaml
    from adnode_ros.graph import config_dir

    params: dict = {}
    for name in files:
        params.update(yaml.safe_load((config_dir() / name).read_text())[node]["ros__parameters"])
    return params


def circle_states(fraction: float, offset_m: float = 0.0, n: int = 400) -> np.ndarray:
    """Sphero states [n, 7] along ``fraction`` of the Table 4 circle (counter-clockwise from
    its top) at radius 0.4 m + ``offset_m``."""
    a = math.pi / 2 + np.linspace(0.0, 2 * math.pi * fraction, n)
    r = SPHERO_CIRCLE_RADIUS + offset_m
    th = a + math.pi / 2
    return np.stack([r * np.cos(a), r * np.sin(a), np.cos(th), np.sin(th),
                     np.zeros(n), np.zeros(n), np.zeros(n)], axis=1)


def test_starts_lie_on_table_in_layout_1_and_on_paper_in_layout_2():
    l1, l2 = (read_layout(name) for name in table4.LAYOUTS)
    for task in table4.TASKS:
        starts = [table4.start_pose(task, s) for s in range(50)]
        assert all(l1.texture_at(p[:2]) == "table" for p in starts)
        assert all(l2.texture_at(p[:2]) == "paper" for p in starts)
        # the checked call returns the same pose as the unchecked one
        np.testing.assert_array_equal(table4.start_pose(task, 3, l2, "paper"), starts[3])
    goal = np.array([table4.start_pose("goal", s) for s in range(50)])
    assert np.all((np.abs(goal[:, 0]) >= 0.75) & (np.abs(goal[:, 0]) <= 0.95))
    assert {1.0, -1.0} == set(np.sign(goal[:, 0]))   # both short ends
    path = np.array([table4.start_pose("path", s) for s in range(50)])
    assert np.max(np.abs(path[:, :2] - [0.0, SPHERO_CIRCLE_RADIUS])) <= 0.02
    assert np.max(np.abs(path[:, 2] - math.pi)) <= 0.1
    with pytest.raises(ValueError, match="lies on table, not paper"):
        table4.start_pose("goal", 0, l1, "paper")


def test_goal_metric_is_the_minimum_distance():
    x = np.linspace(0.9, -0.2, 12)   # passes 0.1 m from the goal's side... and through it
    states = np.stack([x, np.full_like(x, 0.003), np.ones_like(x), np.zeros_like(x),
                       np.zeros_like(x), np.zeros_like(x), np.zeros_like(x)], axis=1)
    m = table4.goal_metrics(states)
    assert m["min_distance_mm"] == pytest.approx(3.0, abs=1e-9)   # at x = 0: 3 mm off
    assert m["final_distance_mm"] == pytest.approx(1e3 * math.hypot(0.2, 0.003))
    assert table4.metric_value("goal", m) == m["min_distance_mm"]


def test_path_metric_is_the_mean_distance_over_one_lap_and_an_unfinished_lap_fails():
    lap = table4.path_metrics(circle_states(1.1, offset_m=0.01))
    assert lap["lap_complete"] and lap["lap_steps"] < 399
    assert lap["mean_distance_mm"] == pytest.approx(10.0, abs=0.1)
    half = table4.path_metrics(circle_states(0.5))
    assert not half["lap_complete"] and half["progress_m"] == pytest.approx(
        math.pi * SPHERO_CIRCLE_RADIUS, rel=1e-3)
    assert half["mean_distance_mm"] < 0.1
    assert table4.metric_value("path", half) == table4.FAIL_MM
    # a quick run asks for no lap: its mean is the value, not a fail
    quick = {**half, "lap_required": False}
    assert not table4.path_failed(quick) and table4.metric_value("path", quick) < 0.1


def test_a_run_that_leaves_the_table_is_a_fail_in_either_task():
    layout = read_layout("layout1")
    x = np.linspace(0.0, layout.table.x_max + 0.1, 20)   # drives off the +x edge
    states = np.stack([x, np.zeros_like(x), np.ones_like(x)] + [np.zeros_like(x)] * 4, axis=1)
    left = table4.left_table(states, layout)
    assert left["left_table"] and states[left["left_table_step"], 0] > layout.table.x_max
    assert states[left["left_table_step"] - 1, 0] <= layout.table.x_max
    goal = {**table4.goal_metrics(states), **left}
    assert goal["min_distance_mm"] == 0.0 and table4.metric_value("goal", goal) == table4.FAIL_MM
    assert not table4.left_table(states[:5], layout)["left_table"]
    lap = {**table4.path_metrics(circle_states(1.1, offset_m=0.01)), "left_table": True}
    assert table4.metric_value("path", lap) == table4.FAIL_MM


def test_the_episode_runs_the_sim_graph_with_the_task_preset_for_both_models(tmp_path):
    options = table4.Table4Options()
    start = table4.start_pose("path", 1)
    ep = table4.Episode("path", 1, "layout2", "fixed_node", 1, start)
    settings = options.settings("path")
    over = table4.graph_overrides(ep, Path("models/sphero/fixed_node"), settings, 252, options)
    nodes = {n.executable for n in graph_nodes("sim_sphero", driver="mppi")}
    assert set(over) <= nodes
    bridge = over["sim_bridge"]
    np.testing.assert_allclose(bridge["initial_state"], [start[0], start[1], math.cos(start[2]),
                                                         math.sin(start[2]), 0.0, 0.0, 0.0])
    assert (bridge["layout"], bridge["episodes"], bridge["episode_steps"]) == ("layout2", 1, 252)
    assert bridge["end_off_table"]   # a run that leaves the table ends there
    assert over["texture_labeler"]["layout"] == "layout2"
    planner = over["mppi_planner"]
    assert planner["task"] == "sphero_circle" and planner["warmup_seed"] == planner["seed"] == 1
    assert planner["model_path"] == over["latent_inference"]["model_path"]
    fields = {k: v for k, v in planner.items() if k in settings.as_params()}
    assert from_mapping(MPPISettings, fields) == MPPISettings.preset("sphero_path", seed=1)
    # the node's params files and these overrides make valid planner settings for each task
    files = next(n for n in GRAPHS["sim_sphero"] if n.executable == "mppi_planner").params_files
    for task in table4.TASKS:
        ep_task = table4.Episode(task, 0, "layout1", "adnode_p2", 0, start)
        params = node_params(files, "mppi_planner")
        params.update(table4.graph_overrides(ep_task, Path("m"), options.settings(task), 10,
                                             options)["mppi_planner"])
        node_fields = {f.name for f in dataclasses.fields(PlannerNodeSettings)}
        node = from_mapping(PlannerNodeSettings, {k: v for k, v in params.items()
                                                  if k in node_fields})
        assert node.task == table4.PLANNER_TASKS[task] and node.goal == ()
    hw = table4.graph_overrides(ep, Path("m"), settings, 252,
                                table4.Table4Options(hardware=True, toy_name="SB-1234"))
    assert "sim_bridge" not in hw and hw["mppi_planner"]["mode"] == "realtime"
    assert hw["sphero_driver"] == {"toy_name": "SB-1234"}
    assert set(hw) <= {n.executable for n in graph_nodes("sphero", driver="mppi")}
    quick = table4.Table4Options(quick=True)
    assert quick.seeds == (0,) and quick.step_limit("goal") == table4.QUICK_STEPS["goal"]
    assert quick.settings("goal").num_samples == table4.QUICK_NUM_SAMPLES
    assert table4.RUNS == 10 and table4.Table4Options().seeds == tuple(range(10))
    assert table4.PATH_STEPS == 252   # two lap times of the 0.4 m circle at 0.3 m/s


def write_records(raw: Path, values: dict[tuple[str, str, str], list[float]]) -> None:
    """Raw table4 records of the shipped checkpoints: ``values[(task, layout, model)]`` per
    seed (mm; a path value of None is an unfinished lap)."""
    options = table4.Table4Options()
    (raw / table4.TABLE).mkdir(parents=True, exist_ok=True)
    for model in table4.MODELS:
        digest = checkpoint_digest(resolve_checkpoint(MODELS, "sphero", model))
        lines = []
        for (task, layout, m), per_seed in values.items():
            if m != model:
                continue
            for seed, v in enumerate(per_seed):
                metric = ({"min_distance_mm": v} if task == "goal" else
                          {"mean_distance_mm": v if v is not None else 12.0,
                           "lap_complete": v is not None})
                lines.append({"table": table4.TABLE, "scenario": table4.scenario_name(task, layout),
                              "task": task, "layout": layout, "model": model, "seed": seed,
                              "step_limit": options.step_limit(task),
                              "num_samples": options.settings(task).num_samples,
                              "checkpoint": digest, "wall_s": 30.0, **metric})
        (raw / table4.TABLE / f"{model}.jsonl").write_text(
            "".join(json.dumps(r) + "\n" for r in lines))


def all_cells(p2_goal, fixed_goal, p2_path, fixed_path):
    out = {}
    for i, layout in enumerate(table4.LAYOUTS):
        out[("goal", layout, "adnode_p2")] = p2_goal[i]
        out[("goal", layout, "fixed_node")] = fixed_goal[i]
        out[("path", layout, "adnode_p2")] = p2_path[i]
        out[("path", layout, "fixed_node")] = fixed_path[i]
    return out


@pytest.fixture()
def three_runs(monkeypatch):
    """The record-handling tests below use the first stand-in's 3 runs per cell (the paper's)."""
    monkeypatch.setattr(table4, "RUNS", 3)


def test_the_criterion_is_checked_from_the_raw_records(tmp_path, three_runs):
    raw = tmp_path / "raw"
    write_records(raw, all_cells(p2_goal=[[5, 6, 7], [3, 4, 5]],
                                 fixed_goal=[[20, 21, 22], [25, 26, 27]],
                                 p2_path=[[20, 21, 22], [20, 20, None]],   # a failed lap
                                 fixed_path=[[40, 45, 50], [30, 30, 30]]))
    checks = {c.criterion.split(" (")[0]: c for c in sphero_checks(raw, MODELS)}
    goal, path = checks["Table 4 goal-reaching"], checks["Table 4 path-tracking"]
    assert goal.met is True and "P2 6.0 mm vs fixed 21.0 mm" in goal.detail
    assert path.met is False and "P2 346.7 mm vs fixed 30.0 mm" in path.detail
    # a missing run leaves a winning task undecided, a lost layout decides it
    write_records(raw, all_cells([[5, 6], [3, 4, 5]], [[20, 21, 22], [25, 26, 27]],
                                 [[20, 21, 22], [40, 40, 40]], [[40, 45], [30, 30, 30]]))
    checks = {c.criterion.split(" (")[0]: c for c in sphero_checks(raw, MODELS)}
    assert checks["Table 4 goal-reaching"].met is None
    assert checks["Table 4 path-tracking"].met is False
    assert "n 2 / 3" in checks["Table 4 goal-reaching"].detail


def test_the_protocol_criteria_are_checked_from_the_raw_records(tmp_path, three_runs):
    def checks(raw):
        out = sphero_protocol_checks(raw, MODELS)
        return {word: next(c for c in out if word in c.criterion)
                for word in ("stays on the table", "interval", "paper", "effective")}

    raw = tmp_path / "raw"
    cells = all_cells(p2_goal=[[5, 6, 7], [3, 4, 5]], fixed_goal=[[20, 21, 22], [25, 26, 27]],
                      p2_path=[[20, 21, 22], [30, 30, 30]], fixed_path=[[40, 45, 50], [30, 30, 30]])
    write_records(raw, cells)
    got = checks(raw)
    assert got["stays on the table"].met is True          # no fail, no run off the table
    assert got["interval"].met is True and "Layout 1: -15.0 mm" in got["interval"].detail
    # P2 within 2x of the paper: 6 <= 15.3, 4 <= 7.4, 21 <= 41.5, 30 <= 48.3
    assert got["paper"].met is True and "Goal-reaching Layout 2: 4.0 mm (≤ 7.4" in \
        got["paper"].detail
    assert got["effective"].met is False                  # records without the sample size
    # a run off the table fails the first criterion; a P2 cell at 2.6x the paper the third
    write_records(raw, {**cells, ("goal", "layout2", "adnode_p2"): [3, 4, 20]})
    path = raw / table4.TABLE / "adnode_p2.jsonl"
    records = [json.loads(line) for line in path.read_text().splitlines()]
    records[0]["left_table"] = True
    for r in records:
        r["effective_samples_median"] = 50.0
    path.write_text("".join(json.dumps(r) + "\n" for r in records))
    got = checks(raw)
    assert got["stays on the table"].met is False
    assert f"{records[0]['scenario']} adnode_p2 seed 0" in got["stays on the table"].detail
    assert got["paper"].met is False
    assert got["effective"].met is False and "lowest 50.0" in got["effective"].detail


def test_the_summary_is_written_from_the_records_beside_the_papers_numbers(tmp_path,
                                                                          three_runs):
    write_records(tmp_path / "raw", all_cells([[5, 6, 7], [3, 4, 5]], [[20, 21, 22], [25, 26, 27]],
                                              [[20, 21, 22], [20, 20, None]],
                                              [[40, 45, 50], [30, 30, 30]]))
    report = table4_run.run_table4(MODELS, tmp_path, table4.Table4Options(resume=True,
                                                                      progress=False),
                               command="adnode eval sphero --resume")
    assert report.episodes == 24 and report.path == tmp_path / "table4.md"
    text = report.path.read_text()
    assert "| AD-NODE (Phase 2) | 6.0 ± 0.8 (n 3) | 7.7 ± 3.0 |" in text
    assert "> 100 (346.7 ± 462.0, n 3, 1 fail)" in text   # the failed lap enters as 1000 mm
    assert "| Fixed NODE | 21.0 ± 0.8 (n 3) | 21.3 ± 12.3 |" in text
    assert "Command: `adnode eval sphero --resume`" in text and "0 episode(s)" in text
    assert len(report.plots) == 4 and all(p.is_file() for p in report.plots)
    results = build_report(tmp_path, MODELS)
    assert "## Table 4: Sphero BOLT stand-in (sim)" in results
    assert "| Table 4 goal-reaching (Sphero stand-in): AD-NODE (Phase 2) mean error below the " \
           "fixed NODE's on both layouts | met |" in results
