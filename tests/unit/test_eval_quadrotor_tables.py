"""Quadrotor tables (3, 6) and the online-learning experiment: definitions follow
docs/architecture.md's
task geometry, ``--quick`` runs end to end with the shipped models (oracle and online rows
included), and ``--resume`` after an interruption runs only the missing episodes and reuses the
adapted checkpoints."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from adnode_ros.cli import main
from adnode_ros.dynamics import KINDS, load_model, read_config
from adnode_ros.eval import online, table_summary, tables
from adnode_ros.eval.episode import EpisodeRunner
from adnode_ros.eval.scenario import load_scenario, scenario_dir
from adnode_ros.eval.table_specs import TABLES
from adnode_ros.eval.table_summary import paper_value
from adnode_ros.eval.tables import RunOptions, run_table

MODELS = Path(__file__).resolve().parents[2] / "models"
PAPER = table_summary.read_paper_results()


@pytest.fixture(autouse=True)
def one_thread():
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def records(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines()]


@pytest.mark.parametrize(("table", "columns"), [("table3", 4), ("table6", 2)])
def test_quadrotor_tables_follow_the_task_geometry(table, columns):
    spec = TABLES[table]
    rows = list(dict.fromkeys(c.model for c in spec.cells))
    assert rows == [*KINDS, "oracle", "adnode_p2_online_a", "adnode_p2_online_b"]
    assert len(spec.cells) == len(rows) * columns
    winds = {"table3": {"sinusoidal", "fan"}, "table6": {"piecewise"}}[table]
    for cell in spec.cells:
        sc = load_scenario(scenario_dir() / cell.scenario)
        assert sc.wind.name in winds and sc.step_limit == 250 and sc.seeds == tuple(range(16))
        assert sc.settings.num_samples == 4096 and sc.settings.horizon == 40
        starts = np.array([sc.start_state(s) for s in sc.seeds])
        corners = {tuple(p) for p in np.round(starts[:, :3], 6)}
        assert corners == {(x, y, z) for x in (-0.2, 0.2) for y in (-0.2, 0.2)
                           for z in (-0.2, 0.2)}  # 8 vertices x 2 seeds
        if sc.task == "circle":
            ref = sc.position_reference()
            np.testing.assert_allclose(ref.position(np.array([0.0, 1.25, 5.0])),
                                       [[0.5, 0, 0], [0, 0.5, 0], [0.5, 0, 0]], atol=1e-12)
        else:
            assert sc.task == "hover" and sc.goal == (0.0, 0.0, 0.0)
        printed = paper_value(PAPER, cell.paper)
        assert (printed == "–") == (cell.model not in KINDS)
    jobs = tables._jobs(spec.cells, {c.scenario: load_scenario(scenario_dir() / c.scenario)
                                     for c in spec.cells}, RunOptions())
    assert {j.num_samples for (_, m), j in jobs.items() if m == "oracle"} == {1024}
    assert {j.num_samples for (_, m), j in jobs.items() if m != "oracle"} == {4096}


def test_online_experiment_definition():
    spec = TABLES["online"]
    constant = [c for c in spec.cells if c.scenario == "online_hover_constant.yaml"]
    assert [c.model for c in constant] == ["adnode_p2", "adnode_p2_online_a",
                                           "adnode_p2_online_b"]
    sc = load_scenario(scenario_dir() / constant[0].scenario)
    assert sc.wind.name == "constant" and sc.wind.options == {"d_x": 3.5}
    assert sc.seeds == tuple(range(40)) and sc.task == "hover"
    assert {online.OnlineProtocol().online_seed(s) for s in sc.seeds} == set(range(5))
    assert [paper_value(PAPER, c.paper) for c in constant] == [
        "0.1649 ± 0.0221", "0.0646 ± 0.0153", "0.0646 ± 0.0153"]
    # the switching columns: the same three rows, adapted in the constant 3.5 N wind, then the
    # wind steps at t = 2 s; not in the paper
    switching = [c for c in spec.cells if c not in constant]
    assert sorted({c.scenario for c in switching}) == ["online_switch_to_0.yaml",
                                                      "online_switch_to_minus2.yaml"]
    assert {c.model for c in switching} == {c.model for c in constant}
    assert all(not c.paper for c in switching)
    for name, after in (("online_switch_to_0.yaml", 0.0), ("online_switch_to_minus2.yaml", -2.0)):
        sw = load_scenario(scenario_dir() / name)
        field = sw.wind_field()
        p = np.zeros(3)
        assert field.force(p, 0.0, 99)[0] == 3.5 and field.force(p, 0.0, 100)[0] == after
        assert sw.adaptation_wind == sc.wind and sw.seeds == tuple(range(16))


def test_table6_quick_with_the_oracle_through_the_cli(tmp_path, capsys):
    out = tmp_path / "results"
    assert main(["eval", "table6", "--quick", "--runs", "1", "--models", str(MODELS),
                 "--out", str(out), "--threads", "1", "--kinds", "adnode_p2", "oracle"]) == 0
    assert capsys.readouterr().out.startswith("# Table 6")
    text = (out / "table6.md").read_text()
    assert "| Oracle (simulator) |" in text and "N 1024 samples, not 4096" in text
    assert "0.0332 ± 0.0218" in text  # the paper's AD-NODE P2 goal RMSE beside ours
    rows = records(out / "raw" / "table6" / "oracle.jsonl")
    assert [(r["scenario"], r["model"], r["seed"]) for r in rows] == [
        ("table6_hover_piecewise", "oracle", 0), ("table6_circle_piecewise", "oracle", 0)]
    assert all(r["num_samples"] == 64 and r["step_limit"] == 20 and np.isfinite(r["rmse_m"])
               and r["window_steps"] > 0 for r in rows)
    assert "table6_circle_piecewise / oracle" in text


def test_table3_quick_online_rows_adapt_per_wind_and_form(tmp_path):
    report = run_table("table3", MODELS, tmp_path, RunOptions(quick=True, runs=1,
                                                              progress=False),
                       kinds=["adnode_p2", "adnode_p2_online_a", "adnode_p2_online_b"])
    assert report.episodes == 12
    raw = tmp_path / "raw" / "table3"
    adapted = sorted(p.relative_to(raw / "adapted").as_posix()
                     for p in (raw / "adapted").glob("*/*"))
    assert adapted == [f"adapt_{w}/adnode_p2_online_{f}_seed0" for w in ("fan", "sinusoidal")
                       for f in "ab"]
    logs = records(raw / "adaptation.jsonl")
    assert len(logs) == 4 and all(log["updates"] > 0 and log["samples"] > 0 for log in logs)
    base = load_model(MODELS / "quadrotor" / "adnode_p2")
    for path in (raw / "adapted").glob("*/*"):
        model = load_model(path)
        assert model.kind == "adnode_p2"
        moved = [n for (n, p), q in zip(model.named_parameters(), base.parameters(),
                                        strict=True) if not torch.equal(p, q)]
        if path.name.startswith("adnode_p2_online_a"):   # form (a): the adaptive module
            assert moved and all(n.startswith("adaptive_module.") for n in moved), moved
        else:   # form (b): no weight, the factor estimate kept with the checkpoint
            info = read_config(path)["training"]["online_learning"]
            assert not moved and len(info["estimator"]["prior_mean"]) == 3
    for form in "ab":
        rows = records(raw / f"adnode_p2_online_{form}.jsonl")
        assert {r["online_seed"] for r in rows} == {0} and len(rows) == 4
        assert rows[0]["checkpoint"].endswith(online.QUICK_PROTOCOL.digest(form))
    assert "| AD-NODE (P2) + online (b) |" in report.markdown
    assert "– (n 1" not in report.markdown  # the quick circle has a window too


def test_online_quick_resumes_after_an_interruption_without_rerunning(tmp_path, monkeypatch):
    out = tmp_path / "results"
    cli = ["eval", "online", "--quick", "--runs", "3", "--models", str(MODELS), "--out",
           str(out), "--threads", "1", "--batch", "1"]   # (counted by EpisodeRunner.run)
    ran: list[tuple[str, int]] = []
    adaptations: list[tuple[str, int]] = []
    original_run, original_adapt = EpisodeRunner.run, online.adapt

    def counting_run(self, seed, record=False, hook=None):
        if hook is None:
            if len(ran) == stop_after[0]:
                raise KeyboardInterrupt  # the interruption, between two episodes
            ran.append((self.model_name, seed))
        return original_run(self, seed, record, hook)

    def counting_adapt(base, scenario, form, online_seed, *args, **kwargs):
        adaptations.append((form, online_seed))
        return original_adapt(base, scenario, form, online_seed, *args, **kwargs)

    monkeypatch.setattr(EpisodeRunner, "run", counting_run)
    monkeypatch.setattr(online, "adapt", counting_adapt)
    # the three rows' episodes in order: per row the constant wind, then the two switching
    # columns, each with seeds 0, 1, 2 (online seed 0)
    stop_after = [10]   # adnode_p2's 9, then form (a)'s first (after its adaptation)
    with pytest.raises(KeyboardInterrupt):
        main(cli)
    raw = out / "raw" / "online"
    assert len(records(raw / "adnode_p2.jsonl")) == 9
    assert len(records(raw / "adnode_p2_online_a.jsonl")) == 1
    assert adaptations == [("a", 0)]
    stop_after = [-1]
    assert main([*cli, "--resume"]) == 0
    assert ran[10:] == [("adnode_p2", s) for s in (1, 2)] + [("adnode_p2", s) for s in
                                                             (0, 1, 2)] * 5
    # form (a)'s checkpoint was reused, by its switching columns too (adapted in 3.5 N)
    assert adaptations == [("a", 0), ("b", 0)]
    for model in ("adnode_p2", "adnode_p2_online_a", "adnode_p2_online_b"):
        assert sorted(r["seed"] for r in records(raw / f"{model}.jsonl")) == [0, 0, 0, 1, 1, 1,
                                                                             2, 2, 2]
    assert main([*cli, "--resume"]) == 0
    assert len(ran) == 27 and len(adaptations) == 2  # nothing left to run
    text = (out / "online.md").read_text()
    assert "0.1649 ± 0.0221" in text and "0.0646 ± 0.0153" in text
    assert "Change of the mean relative to AD-NODE (Phase 2):" in text
    assert "- AD-NODE (P2) + online (a), Hover RMSE (m), d_x = 3.5 N: " in text
    assert "After a step 3.5 → −2 N" in text
    assert main([*cli[:4], "9", *cli[5:], "--resume"]) == 0  # seed 8 needs online seed 1
    assert adaptations[2:] == [("a", 1), ("b", 1)]
    assert len(ran) == 27 + 3 * 3 * 6
