"""``adnode demo`` exits non-zero when the run misses the README's bound (within 10 mm of the
goal by step ``BOUND_STEPS``) or a node exits uncleanly; the graph itself is replaced by a
recorded outcome here (tests/system/test_graph_diffdrive.py runs the real one)."""

from __future__ import annotations

import numpy as np
import pytest
from adnode_ros.cli import main

from adnode_ros import demo


def outcome(reached_step: int, codes: dict[str, int] | None = None) -> demo.GoalRun:
    states = np.zeros((max(reached_step, 150) + 1, 6))
    return demo.GoalRun(states=states, stamps_ns=np.arange(len(states)),
                        reached_step=reached_step, closest_m=0.005 if reached_step >= 0 else 0.2,
                        planner_compute_ms=np.ones(3), planner_odom_to_cmd_ms=np.ones(3),
                        exit_codes=codes or {"sim_bridge": 0, "mppi_planner": 0}, wall_s=1.0)


@pytest.fixture
def fake_graph(monkeypatch):
    runs = []

    def fake_episode(start, out_dir, **kwargs):
        return runs.pop(0)

    monkeypatch.setattr(demo, "run_goal_episode", fake_episode)
    return runs


@pytest.mark.parametrize("reached,codes,rc", [
    (96, None, 0), (demo.BOUND_STEPS, None, 0), (demo.BOUND_STEPS + 1, None, 1), (-1, None, 1),
    (96, {"sim_bridge": 0, "mppi_planner": -9}, 1)])
def test_demo_exit_code_follows_the_bound(tmp_path, fake_graph, capsys, reached, codes, rc):
    fake_graph.append(outcome(reached, codes))
    assert main(["demo", "--out", str(tmp_path / "demo")]) == rc
    printed = capsys.readouterr().out
    assert f"by step {demo.BOUND_STEPS}" in printed
    assert ("MISSED" in printed) == (not 0 <= reached <= demo.BOUND_STEPS)


def test_bound_zero_accepts_any_step_within_the_limit(tmp_path, fake_graph):
    fake_graph.append(outcome(140))
    assert main(["demo", "--out", str(tmp_path / "demo"), "--bound-steps", "0"]) == 0
    assert main(["demo", "--out", str(tmp_path / "x"), "--bound-steps", "-1"]) == 1


def test_the_cli_default_is_the_module_bound():
    from adnode_ros.cli import build_parser
    assert build_parser().parse_args(["demo"]).bound_steps == demo.BOUND_STEPS
