"""The raw-record store: a run without --resume drops only its own scenarios' records."""

from __future__ import annotations

import json

from adnode_ros.eval.table_records import RawStore


def test_drop_removes_only_the_named_scenarios_and_keeps_a_torn_line(tmp_path):
    store = RawStore(tmp_path / "table4")
    for scenario, seed in (("table4_goal_layout1", 0), ("table4_goal_layout1_standin2", 0),
                           ("table4_goal_layout1", 1), ("table4_path_layout2_standin2", 3)):
        store.append("adnode_p2", {"scenario": scenario, "seed": seed})
    with store.path("adnode_p2").open("a") as f:
        f.write('{"scenario": "torn')   # an interrupted append
    store.drop("adnode_p2", {"table4_goal_layout1_standin2", "table4_path_layout2_standin2"})
    assert [(r["scenario"], r["seed"]) for r in store.load("adnode_p2")] == [
        ("table4_goal_layout1", 0), ("table4_goal_layout1", 1)]
    assert store.path("adnode_p2").read_text().endswith('{"scenario": "torn\n')
    store.drop("fixed_node", {"table4_goal_layout1"})   # no file: nothing to do
    assert not store.path("fixed_node").exists()
    assert json.loads(store.path("adnode_p2").read_text().splitlines()[0])["seed"] == 0
