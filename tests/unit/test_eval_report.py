"""RESULTS.md's acceptance checks, from synthetic raw records of the shipped checkpoints."""

from __future__ import annotations

import json
from pathlib import Path

from adnode_ros.dynamics import KINDS
from adnode_ros.eval.report import build_report, diffdrive_checks, table_cells
from adnode_ros.eval.scenario import load_scenario, scenario_dir
from adnode_ros.eval.table_records import checkpoint_digest, resolve_checkpoint
from adnode_ros.eval.table_specs import TABLES

REPO = Path(__file__).resolve().parents[2]
MODELS = REPO / "models"


def _write_table1(raw: Path, success: dict[str, int], rmse: dict[str, float]) -> None:
    """table1 records: the first ``success[kind]`` of 50 goal seeds succeed; every lap of
    ``kind`` has RMSE ``rmse[kind]``."""
    goal = load_scenario(scenario_dir() / "table1_goal_radial.yaml")
    path = load_scenario(scenario_dir() / "table1_path_radial.yaml")
    (raw / "table1").mkdir(parents=True)
    for kind in KINDS:
        digest = checkpoint_digest(resolve_checkpoint(MODELS, "diffdrive", kind))
        lines = []
        for seed in goal.seeds_for(None):
            lines.append({"scenario": goal.name, "model": kind, "seed": seed,
                          "step_limit": goal.step_limit,
                          "num_samples": goal.settings.num_samples, "checkpoint": digest,
                          "success": seed < success[kind]})
        for seed in path.seeds_for(None):
            lines.append({"scenario": path.name, "model": kind, "seed": seed,
                          "step_limit": path.step_limit,
                          "num_samples": path.settings.num_samples, "checkpoint": digest,
                          "rmse_m": rmse[kind] + 0.001 * (seed % 3), "lap_complete": True})
        # a record of another checkpoint must be ignored
        lines.append({**lines[0], "checkpoint": "0" * 16, "success": False, "seed": 0})
        (raw / "table1" / f"{kind}.jsonl").write_text(
            "".join(json.dumps(r) + "\n" for r in lines))


def test_table1_checks_follow_the_records(tmp_path: Path) -> None:
    success = {k: 40 for k in KINDS} | {"adnode_p2": 47, "fixed_node": 20}
    rmse = {k: 0.05 for k in KINDS} | {"adnode_p2": 0.02, "cadm": 0.01}
    _write_table1(tmp_path / "raw", success, rmse)
    cells = table_cells(TABLES["table1"], MODELS, tmp_path / "raw")
    goal_col = "Goal-reaching success (%)"
    assert cells[(goal_col, "adnode_p2")].mean == 94.0
    assert len(cells[(goal_col, "adnode_p2")].values) == 50  # the foreign record dropped
    checks = {c.criterion: c for c in diffdrive_checks({"table1": cells})}
    first = checks[f"table1 {goal_col}: AD-NODE (Phase 2) goal success ≥ 90 %"]
    assert first.met is True and "94" in first.detail
    versus = [c for k, c in checks.items() if k.startswith("table1 Goal") and "not sig" in k]
    assert len(versus) == 5 and all(c.met is True for c in versus)
    weak_fixed = next(c for k, c in checks.items() if "above the fixed NODE" in k)
    assert weak_fixed.met is True   # fixed at 40 % < 85 %: P2 ahead, the interval excludes 0
    # the path cell: below the fixed NODE, but CaDM is significantly better
    path = "Path-tracking RMSE (m)"
    assert checks[f"table1 {path}: AD-NODE (Phase 2) path RMSE below the fixed NODE, "
                  "interval excluding 0"].met is True
    cadm = next(c for k, c in checks.items() if k.startswith(f"table1 {path}: CaDM"))
    assert cadm.met is False
    meta = next(c for k, c in checks.items() if k.startswith(f"table1 {path}: Meta"))
    assert meta.met is True
    # the seed rows have no records here: not decided
    seeds = [c for k, c in checks.items() if "with h seed" in k]
    assert [c.met for c in seeds] == [True, None, None]


def test_a_shortfall_is_reported_not_met(tmp_path: Path) -> None:
    success = {k: 20 for k in KINDS} | {"adnode_p2": 40, "meta": 48}
    _write_table1(tmp_path / "raw", success, {k: 0.05 for k in KINDS})
    (tmp_path / "table1.md").write_text("# Table 1: ours\n\n| a |\n")
    (tmp_path / "differences.md").write_text("# Where we differ\n\nNotes.\n")
    text = build_report(tmp_path, MODELS)
    assert ("| table1 Goal-reaching success (%): AD-NODE (Phase 2) goal success ≥ 90 % | "
            "**not met** | 80 (n 50) % |") in text
    meta = next(line for line in text.splitlines()
                if "Meta-learning not significantly" in line and line.startswith("| table1"))
    assert "**not met**" in meta and "-16 pp" in meta
    assert "## Table 1: ours" in text and "## Where we differ" in text
    assert "Not run yet (`adnode eval table2`)" in text


def test_a_fixed_node_above_85_percent_needs_no_significant_lead(tmp_path: Path) -> None:
    success = {k: 45 for k in KINDS} | {"adnode_p2": 46}
    _write_table1(tmp_path / "raw", success, {k: 0.05 for k in KINDS})
    cells = table_cells(TABLES["table1"], MODELS, tmp_path / "raw")
    checks = diffdrive_checks({"table1": cells})
    assert not any("above the fixed NODE" in c.criterion for c in checks)
    # equal path RMSE: not below the fixed NODE significantly, no baseline better either
    path = [c for c in checks if "Path-tracking" in c.criterion]
    assert [c.met for c in path] == [False, True, True, True, True]


def _quadrotor_cells(means: dict[str, float], n: int = 16) -> dict:
    """cells[table][(column, row)] with ``n`` runs of ``means[row]`` in every RMSE cell of
    Tables 3 and 6 (rows not named: 1.0 m)."""
    from adnode_ros.eval.report import CellValues
    from adnode_ros.eval.table_specs import QUADROTOR_ROWS

    return {t: {(c.column, m): CellValues({s: means.get(m, 1.0) for s in range(n)}, 16, 0)
                for c in TABLES[t].cells for m in QUADROTOR_ROWS if c.model == m}
            for t in ("table3", "table6")}


def test_quadrotor_checks_decide_on_complete_cells_only() -> None:
    from adnode_ros.eval.report import CellValues, quadrotor_checks

    good = {"oracle": 0.01, "adnode_p2": 0.05, "fixed_node": 0.06}
    checks = {c.criterion: c for c in quadrotor_checks(_quadrotor_cells(good))}
    assert checks["online has been run"].met is None
    fixed = next(c for k, c in checks.items() if "below the fixed NODE" in k)
    assert fixed.met is True and fixed.detail.startswith("6 of 6")
    assert all(c.met is True for k, c in checks.items() if "below M" in k or "CaDM" in k)
    oracle = next(c for k, c in checks.items() if "oracle" in k)
    assert oracle.met is True
    # an oracle worse than one learned row in one cell loses its criterion
    cells = _quadrotor_cells(good)
    column = TABLES["table6"].cells[0].column
    cells["table6"][(column, "oracle")] = CellValues({s: 0.9 for s in range(16)}, 16, 0)
    oracle = next(c for c in quadrotor_checks(cells) if "oracle" in c.criterion)
    assert oracle.met is False and "0.9000" in oracle.detail
    # P2 behind fixed in two cells of six: lost; behind in one, with a cell short: undecided
    cells = _quadrotor_cells(good)
    for t in ("table3", "table6"):
        col = TABLES[t].cells[0].column
        cells[t][(col, "adnode_p2")] = CellValues({s: 0.07 for s in range(16)}, 16, 0)
    fixed = next(c for c in quadrotor_checks(cells) if "fixed NODE" in c.criterion)
    assert fixed.met is False and fixed.detail.startswith("4 of 6")
    col = TABLES["table6"].cells[0].column
    cells["table6"][(col, "adnode_p2")] = CellValues({s: 0.07 for s in range(8)}, 16, 0)
    fixed = next(c for c in quadrotor_checks(cells) if "fixed NODE" in c.criterion)
    assert fixed.met is None and "(runs missing)" in fixed.detail


def _online_cells(base: float, a: float, b: float, n: int = 40, switch: dict | None = None):
    """cells["online"] with every seed of each row at one value per column (``switch``:
    {row: value} of both switching columns, default the constant column's)."""
    from adnode_ros.eval.report import CellValues

    values = {"adnode_p2": base, "adnode_p2_online_a": a, "adnode_p2_online_b": b}
    out = {}
    for cell in TABLES["online"].cells:
        constant = cell.scenario == "online_hover_constant.yaml"
        runs = n if constant else 16
        v = values[cell.model] if constant or switch is None else switch[cell.model]
        out[(cell.column, cell.model)] = CellValues({s: v for s in range(runs)}, 16 if not
                                                    constant else 40, 0)
    return out


def test_online_checks_pair_the_held_out_runs() -> None:
    """Form (b) must cut the hover RMSE by ≥ 30 % (interval excluding 0, no run > 0.05 m worse
    than its twin), form (a) by ≥ 30 %; both must not be worse after the wind steps; and form
    (b) must not be worse than Phase 2 in any cell of Tables 3 and 6."""
    from adnode_ros.eval.report import CellValues, online_checks

    def checks(cells):
        return {c.criterion.split(" cuts")[0].split(":")[0]: c
                for c in online_checks(cells)}

    cells = _quadrotor_cells({"adnode_p2": 0.05, "adnode_p2_online_b": 0.05}) | {
        "online": _online_cells(0.2, 0.13, 0.12)}
    got = checks(cells)
    assert got["online form (b)"].met is True and "cut 40.0 %" in got["online form (b)"].detail
    assert got["online form (a)"].met is True and "cut 35.0 %" in got["online form (a)"].detail
    assert [c.met for k, c in got.items() if k.startswith("switching")] == [True, True]
    assert got["Tables 3 and 6"].met is True
    # form (a) cuts only 25 %; form (b) is worse than Phase 2 in the tables
    cells = _quadrotor_cells({"adnode_p2": 0.05, "adnode_p2_online_b": 0.06}) | {
        "online": _online_cells(0.2, 0.15, 0.12)}
    got = checks(cells)
    assert got["online form (a)"].met is False and got["online form (b)"].met is True
    assert got["Tables 3 and 6"].met is False
    # one form-(b) run 0.06 m worse than its twin fails (b) despite the mean cut
    cells["online"][(TABLES["online"].cells[0].column, "adnode_p2_online_b")] = CellValues(
        {s: 0.26 if s == 0 else 0.1 for s in range(40)}, 40, 0)
    assert checks(cells)["online form (b)"].met is False
    # the adapted models worse than the unadapted one after the wind steps
    cells["online"] = _online_cells(0.2, 0.13, 0.12, switch={
        "adnode_p2": 0.1, "adnode_p2_online_a": 0.3, "adnode_p2_online_b": 0.1})
    got = checks(cells)
    assert [c.met for k, c in got.items() if k.startswith("switching")] == [False, False]
    # runs missing: undecided
    cells["online"] = _online_cells(0.2, 0.13, 0.12, n=5)
    got = checks(cells)
    assert got["online form (b)"].met is None and "(n 5 of 40)" in got["online form (b)"].detail
