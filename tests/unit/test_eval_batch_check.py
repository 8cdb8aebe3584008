"""``adnode eval batch-check``: batched records against serial ones, cell by cell."""

from __future__ import annotations

import json
from pathlib import Path

from adnode_ros.cli import main
from adnode_ros.eval.batch_check import check_table, report
from adnode_ros.eval.scenario import load_scenario, scenario_dir
from adnode_ros.eval.table_records import row_digests
from adnode_ros.eval.table_specs import TABLES
from adnode_ros.eval.tables import RunOptions, _jobs

REPO = Path(__file__).resolve().parents[2]
MODELS = REPO / "models"


def _write(raw: Path) -> None:
    """Table 7's fixed/standard cell: 4 seeds serial and batched, seed 2 flips."""
    spec = TABLES["table7"]
    cell = next(c for c in spec.cells if c.scenario == "table7_msd_fixed_standard.yaml")
    sc = load_scenario(scenario_dir() / cell.scenario)
    job = _jobs([cell], {cell.scenario: sc}, RunOptions())[(cell.scenario, cell.model)]
    digest = row_digests(MODELS, "msd", cell.model, RunOptions().protocol)[1]
    lines = []
    for batch in (1, job.batch):
        for seed in range(4):
            met = not (batch > 1 and seed == 2)
            lines.append({"scenario": sc.name, "model": cell.model, "seed": seed,
                          "step_limit": job.step_limit, "num_samples": job.num_samples,
                          "checkpoint": digest, "batch": batch, "goal_met": met,
                          "goal_step": 20 + seed, "position_rmse_mm": 5.0 + 0.1 * seed
                          + (0.01 if batch > 1 else 0.0), "velocity_rmse_mm_s": 90.0})
    (raw / "table7").mkdir(parents=True)
    (raw / "table7" / f"{cell.model}.jsonl").write_text(
        "".join(json.dumps(r) + "\n" for r in lines))


def test_batch_check_pairs_by_seed_and_lists_the_flips(tmp_path, capsys):
    _write(tmp_path / "raw")
    checks = [c for c in check_table("table7", tmp_path / "raw", MODELS) if c.serial]
    assert len(checks) == 2   # position and velocity of the one cell with records
    position = next(c for c in checks if c.metric == "position_rmse_mm")
    assert sorted(position.serial) == [0, 1, 2, 3] and sorted(position.batched) == [0, 1, 2, 3]
    assert [f[0] for f in position.flips] == [2]
    assert position.flips[0][1]["goal_met"] and not position.flips[0][2]["goal_met"]
    text = report("table7", checks)
    assert "seed 2: serial {'goal_met': True, 'goal_step': 22" in text
    assert main(["eval", "batch-check", "table7", "--results", str(tmp_path),
                 "--out", str(tmp_path / "check.md")]) == 0
    assert (tmp_path / "check.md").read_text().startswith("# table7: batched vs serial")
