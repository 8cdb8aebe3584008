"""Table runs: raw results per model, ``--resume`` skips the episodes already recorded, and
``adnode eval table1 --quick`` / table7 run end to end on untrained checkpoints."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch
import yaml
from adnode_ros.cli import main
from adnode_ros.dynamics import KINDS, create_model, save_model, save_with_decoding
from adnode_ros.eval import table_records, table_specs
from adnode_ros.eval.episode import EpisodeRunner
from adnode_ros.eval.tables import RunOptions, run_scenario_file, run_table

CONFIG = Path(__file__).resolve().parents[2] / "src" / "adnode_ros" / "config"


@pytest.fixture(autouse=True)
def one_thread():
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@pytest.fixture(scope="module")
def models_dir(tmp_path_factory) -> Path:
    """Untrained checkpoints of every kind: models/<robot>/<kind>/."""
    root = tmp_path_factory.mktemp("models")
    torch.manual_seed(0)
    for kind in KINDS:
        save_model(create_model("diffdrive", kind), root / "diffdrive" / kind)
    save_with_decoding(root / "diffdrive" / "adnode_p2", "raw", root / "diffdrive" / "adnode_p2_raw")
    save_model(create_model("msd", "adnode_p2"), root / "msd" / "adnode_p2")
    return root


def small_scenario(tmp_path: Path) -> Path:
    doc = {"name": "tiny", "robot": "diffdrive", "task": "goal",
           "planner": str(CONFIG / "mppi_diffdrive_goal.yaml"),
           "starts": {"generator": "explicit", "states": [[0.5, 0.0, 3.1]]},
           "field": {"name": "non_slippery"}, "step_limit": 8, "seeds": [0, 1, 2, 3]}
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def count_runs(monkeypatch) -> list[int]:
    seeds: list[int] = []
    original = EpisodeRunner.start   # every episode starts here, serial or batched

    def counting(self, seed, record=False, hook=None):
        seeds.append(seed)
        return original(self, seed, record, hook)
    monkeypatch.setattr(EpisodeRunner, "start", counting)
    return seeds


def test_resume_skips_recorded_episodes_and_a_fresh_run_starts_over(tmp_path, models_dir,
                                                                     monkeypatch):
    scenario, out = small_scenario(tmp_path), tmp_path / "out"
    seeds = count_runs(monkeypatch)
    quick = RunOptions(runs=2, quick=True, progress=False)
    run_scenario_file(scenario, ["adnode_p2"], models_dir, out, quick)
    raw = out / "raw" / "tiny" / "adnode_p2.jsonl"
    assert seeds == [0, 1] and len(raw.read_text().splitlines()) == 2
    report = run_scenario_file(scenario, ["adnode_p2"], models_dir, out,
                               RunOptions(runs=4, resume=True, quick=True, progress=False))
    assert seeds == [0, 1, 2, 3] and report.episodes == 4
    records = [json.loads(line) for line in raw.read_text().splitlines()]
    assert [r["seed"] for r in records] == [0, 1, 2, 3]
    assert {r["step_limit"] for r in records} == {8} and records[0]["num_samples"] == 64
    run_scenario_file(scenario, ["adnode_p2"], models_dir, out,
                      RunOptions(runs=4, resume=True, quick=True, progress=False))
    assert seeds == [0, 1, 2, 3]  # nothing left to run
    run_scenario_file(scenario, ["adnode_p2"], models_dir, out, quick)
    assert seeds == [0, 1, 2, 3, 0, 1] and len(raw.read_text().splitlines()) == 2
    assert (out / "tiny.md").exists() and (out / "plots" / "tiny" / "tiny.png").exists()


def test_a_batched_run_records_its_batch_and_resumes_after_an_interruption(
        tmp_path, models_dir, monkeypatch):
    scenario, out = small_scenario(tmp_path), tmp_path / "out"
    raw = out / "raw" / "tiny" / "adnode_p2.jsonl"
    written: list[int] = []
    append = table_records.RawStore.append

    def interrupted(self, model, record):
        if len(written) == 2:
            raise KeyboardInterrupt   # while the batch's other episodes still run
        written.append(record["seed"])
        append(self, model, record)
    monkeypatch.setattr(table_records.RawStore, "append", interrupted)
    with pytest.raises(KeyboardInterrupt):
        run_scenario_file(scenario, ["adnode_p2"], models_dir, out,
                          RunOptions(runs=4, quick=True, progress=False, batch=3))
    monkeypatch.setattr(table_records.RawStore, "append", append)
    seeds = count_runs(monkeypatch)
    options = RunOptions(runs=4, resume=True, quick=True, progress=False, batch=3)
    run_scenario_file(scenario, ["adnode_p2"], models_dir, out, options)
    records = [json.loads(line) for line in raw.read_text().splitlines()]
    assert sorted(r["seed"] for r in records) == [0, 1, 2, 3]
    assert {(r["batch"], r["threads"]) for r in records} == {(3, 1)}
    assert sorted(seeds) == sorted({0, 1, 2, 3} - set(written))   # only the missing ones
    run_scenario_file(scenario, ["adnode_p2"], models_dir, out,
                      RunOptions(runs=4, resume=True, quick=True, progress=False, batch=1))
    assert len(seeds) == 2 + 4   # another batch size: the episodes run again


def test_resume_reruns_episodes_of_a_changed_checkpoint(tmp_path, monkeypatch):
    scenario, out, models = small_scenario(tmp_path), tmp_path / "out", tmp_path / "m"
    save_model(create_model("diffdrive", "fixed_node"), models / "fixed_node")
    options = RunOptions(runs=2, resume=True, quick=True, progress=False)
    seeds = count_runs(monkeypatch)
    run_scenario_file(scenario, ["fixed_node"], models, out, options)
    torch.manual_seed(123)
    save_model(create_model("diffdrive", "fixed_node"), models / "fixed_node")
    run_scenario_file(scenario, ["fixed_node"], models, out, options)
    assert seeds == [0, 1, 0, 1]


def test_missing_checkpoint_names_the_places_looked(tmp_path):
    with pytest.raises(FileNotFoundError, match="no diffdrive checkpoint 'cadm' under"):
        run_scenario_file(small_scenario(tmp_path), ["cadm"], tmp_path / "none",
                          tmp_path / "out", RunOptions(quick=True, progress=False))


def test_table1_quick_end_to_end_through_the_cli(tmp_path, models_dir, capsys):
    out = tmp_path / "results"
    assert main(["eval", "table1", "--quick", "--models", str(models_dir), "--out", str(out),
                 "--threads", "1"]) == 0
    text = (out / "table1.md").read_text()
    assert capsys.readouterr().out.startswith("# Table 1")
    for label in table_specs.MODEL_LABELS.values():
        assert f"| {label} |" in text
    assert "| AD-NODE (Phase 2), raw z̃ | 0 ± 0 (n 2, 2 fail) | 98 |" in text
    # the seed rows have no checkpoint here: skipped and named
    assert "Rows not run" in text and "adnode_p2_seed1, adnode_p2_seed2" in text
    assert "| AD-NODE (Phase 2) | 0 ± 0 (n 2, 2 fail) | 98 |" in text  # untrained: no success
    assert "0.0206 ± 0.0116" in text and "Paired differences" in text
    for kind in KINDS:
        lines = (out / "raw" / "table1" / f"{kind}.jsonl").read_text().splitlines()
        assert len(lines) == 4  # 2 goal + 2 path episodes
    assert sorted(p.name for p in (out / "plots" / "table1").glob("*.png")) == [
        "table1_goal_radial.png", "table1_path_radial.png"]


def test_table7_quick_runs_every_regime(tmp_path, models_dir):
    report = run_table("table7", models_dir, tmp_path, RunOptions(quick=True, progress=False))
    assert report.episodes == 12
    assert "Fixed standard" in report.markdown and "Changing extreme" in report.markdown
    assert "5.600 ± 0.524" in report.markdown  # the paper's fixed / standard position RMSE
    assert "Paired differences" not in report.markdown  # one model only


def test_cli_eval_run_reports_a_bad_scenario_as_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("robot: boat\n")
    assert main(["eval", "run", "--scenario", str(bad), "--model", "adnode_p2"]) == 1
    err = capsys.readouterr().err
    assert "bad.yaml: key 'robot': expected one of diffdrive" in err


def test_kinds_runs_only_those_rows_and_the_summary_keeps_every_row(tmp_path, models_dir,
                                                                   capsys):
    out = tmp_path / "results"
    common = ["--quick", "--models", str(models_dir), "--out", str(out), "--threads", "1"]
    assert main(["eval", "table1", *common, "--kinds", "adnode_p2", "fixed_node"]) == 0
    assert sorted(p.name for p in (out / "raw" / "table1").glob("*.jsonl")) == [
        "adnode_p2.jsonl", "fixed_node.jsonl"]
    text = (out / "table1.md").read_text()
    assert "| CaDM | not run |" in text and "the summary is of them all" in text
    fixed_row = next(line for line in text.splitlines() if line.startswith("| Fixed NODE |"))
    # a later process's rows keep the earlier one's in the summary
    assert main(["eval", "table1", *common, "--kinds", "cadm", "--resume"]) == 0
    assert len((out / "raw" / "table1" / "adnode_p2.jsonl").read_text().splitlines()) == 4
    text = (out / "table1.md").read_text()
    assert fixed_row in text.splitlines() and "| CaDM | not run |" not in text
    assert main(["eval", "table1", *common, "--kinds", "boat"]) == 1
    assert "table1 has no row for boat" in capsys.readouterr().err


def test_scenarios_runs_only_those_columns(tmp_path, models_dir, capsys):
    out = tmp_path / "results"
    common = ["--quick", "--models", str(models_dir), "--out", str(out), "--threads", "1",
              "--kinds", "adnode_p2"]
    assert main(["eval", "table1", *common, "--scenarios", "table1_goal_radial.yaml"]) == 0
    records = [json.loads(line) for line in
               (out / "raw" / "table1" / "adnode_p2.jsonl").read_text().splitlines()]
    assert {r["scenario"] for r in records} == {"table1_goal_radial"} and len(records) == 2
    assert main(["eval", "table1", *common, "--scenarios", "table3_hover_fan.yaml"]) == 1
    assert "table1 has no column for table3_hover_fan.yaml" in capsys.readouterr().err


def test_summary_only_summarises_the_records_and_runs_nothing(tmp_path, models_dir,
                                                             monkeypatch):
    out = tmp_path / "results"
    seeds = count_runs(monkeypatch)
    common = ["--quick", "--models", str(models_dir), "--out", str(out), "--threads", "1"]
    assert main(["eval", "table1", *common, "--kinds", "adnode_p2", "--runs", "1"]) == 0
    assert seeds == [0, 0]   # one goal and one path episode
    assert main(["eval", "table1", *common, "--summary-only"]) == 0
    assert seeds == [0, 0]
    assert sorted(p.name for p in (out / "raw" / "table1").glob("*.jsonl")) == [
        "adnode_p2.jsonl"]
    text = (out / "table1.md").read_text()
    assert "| CaDM | not run |" in text and "(n 1 of 2" in text
