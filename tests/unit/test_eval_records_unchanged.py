"""The evaluation after the one-loop renovation (issue 16: EpisodeRunner plans through the
planner node's core) gives the records the code before it wrote: a few seeds of the Table 1
goal cell and of the Table 2 period-5 goal cell, against results/raw/ (threads 1), equal in
every field but wall time."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch
from adnode_ros.dynamics import load_model
from adnode_ros.eval.episode import EpisodeRunner
from adnode_ros.eval.scenario import load_scenario
from adnode_ros.eval.tables import checkpoint_digest

REPO = Path(__file__).resolve().parents[2]
SCENARIOS = REPO / "src/adnode_ros/config/scenarios"
CASES = [("table1", "table1_goal_radial", "adnode_p2", 0), ("table1", "table1_goal_radial",
                                                          "fixed_node", 1),
         ("table2", "table2_goal_tv5", "adnode_p2", 2), ("table2", "table2_goal_tv5", "cadm", 0)]


def recorded(table: str, scenario: str, model: str, seed: int) -> dict | None:
    path = REPO / "results/raw" / table / f"{model}.jsonl"
    if not path.is_file():
        return None
    for line in path.read_text().splitlines():
        r = json.loads(line)
        if (r["scenario"], r["seed"], r.get("threads"), r.get("quick")) == \
                (scenario, seed, 1, False):
            return r
    return None


@pytest.mark.parametrize("table,scenario,model,seed", CASES)
def test_the_renovated_loop_writes_the_recorded_episode(table, scenario, model, seed):
    old = recorded(table, scenario, model, seed)
    folder = REPO / "models/diffdrive" / model
    if old is None or old["checkpoint"] != checkpoint_digest(folder):
        pytest.skip("no record of this episode with the shipped checkpoint at threads 1")
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        new = EpisodeRunner(load_scenario(SCENARIOS / f"{scenario}.yaml"),
                            load_model(folder, robot="diffdrive")).run(seed).record()
    finally:
        torch.set_num_threads(threads)
    assert {k: v for k, v in new.items() if k != "wall_s"} == \
        {k: old[k] for k in new if k != "wall_s"}
