"""RESULTS.md: every closed-loop table side by side with the paper, and the acceptance criteria
of the evaluation checked from the raw episode records.

``adnode eval report`` reads what the table commands left under ``results/`` — the summaries
``results/<table>.md`` (ours beside the paper's numbers, paired-bootstrap intervals, command,
machine, wall time) and the raw records ``results/raw/<table>/<model>.jsonl`` — and writes one
``RESULTS.md``. Nothing is re-run: a table that has not been run is listed as missing, a cell
with fewer episodes than its scenario asks for says so. The hand-written account of where the
project differs from the paper lives in ``results/differences.md`` and is copied in verbatim.

The criteria, for AD-NODE (Phase 2) (the diff-drive ones from the adaptation issue; paired
differences P2 − other by seed, 95 % bootstrap interval):

* every goal cell of Tables 1, 2 (each period) and 5: success ≥ 90 %, no baseline (fixed NODE,
  MLP P1, MLP P2, CaDM, meta-learning) significantly better (upper end ≥ 0), and above the
  fixed NODE with the interval excluding 0 where the fixed NODE is below 85 %;
* every path cell (five): RMSE below the fixed NODE with the interval excluding 0, no other
  baseline significantly better (interval not entirely above 0);
* Table 1's goal cell with Phase 2 trained with h seeds 0, 1 and 2: each ≥ 90 %;
* Table 7: the goal criterion met in ≥ 95 % of the runs of every regime;
* Table 4 (the Sphero issue, on the sim stand-in): on both layouts, for goal reaching and for
  path tracking, the mean error below the fixed NODE's;
* quadrotor (the quadrotor evaluation issue), over the six RMSE cells of Tables 3 and 6: the
  mean below the fixed NODE's in ≥ 5 of 6 and below MLP P1, MLP P2, CaDM and meta-learning in
  all 6; the oracle at least as good as every learned row in each cell;
* online learning (the online form (b) issue): in the 3.5 N wind form (b) cuts the hover RMSE
  by ≥ 30 % (interval excluding 0, no run > 0.05 m worse than its unadapted twin) and form (a)
  by ≥ 30 %; after the wind steps to 0 N and to −2 N both forms' adapted − unadapted intervals
  are not entirely above 0; in every RMSE cell of Tables 3 and 6, (b) − AD-NODE (Phase 2) is
  not entirely above 0 (:func:`online_checks`).

A criterion is decided once every cell it reads has its runs, or earlier when a complete cell
has already lost it; otherwise it is listed as undecided.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from adnode_ros.eval.online import BASE_KIND, FORMS, online_kind
from adnode_ros.eval.scenario import load_scenario, scenario_dir
from adnode_ros.eval.stats import paired_bootstrap, summarize
from adnode_ros.eval.table_records import RawStore, row_digests, settings_key
from adnode_ros.eval.table_specs import (
    METRICS,
    MODEL_LABELS,
    QUADROTOR_ROWS,
    REFERENCE_MODEL,
    ROW_LABELS,
    SEED_ROWS,
    TABLES,
    TableSpec,
)
from adnode_ros.eval.tables import DEFAULT_OUT, RunOptions, _jobs
from adnode_ros.sim.quadrotor_torch import ORACLE_KIND

#: Tables in RESULTS.md, in this order (those of :data:`TABLES`, and Table 4: eval/table4.py).
REPORT_TABLES = ("table1", "table2", "table5", "table7", "table3", "table6", "online",
                 "table4")
#: The baselines AD-NODE (Phase 2) must beat (AD-NODE Phase 1 is not one).
BASELINES = ("fixed_node", "mlp_p1", "mlp_p2", "cadm", "meta")
DIFFDRIVE_TABLES = ("table1", "table2", "table5")
GOAL_SUCCESS_PCT = 90.0
#: Below this goal success the fixed NODE must be beaten with the interval excluding 0.
FIXED_WEAK_PCT = 85.0
MSD_GOAL_PCT = 95.0
#: The rows the oracle must match or beat: every row but the oracle itself.
LEARNED_ROWS = tuple(m for m in QUADROTOR_ROWS if m != ORACLE_KIND)
DIFFERENCES_FILE = "differences.md"
QUADROTOR_TABLES = ("table3", "table6")
QUAD_BEATS_FIXED = 5
ONLINE_CUT = 0.30
#: No form-(b) run may end more than this much worse than its unadapted twin (m).
ONLINE_WORST_M = 0.05


@dataclass(frozen=True)
class CellValues:
    """One (table, column, model) cell read from the raw records: {seed: value}, the number of
    seeds the scenario asks for, and the fail count."""

    values: dict[int, float]
    expected: int
    fails: int

    @property
    def complete(self) -> bool:
        return len(self.values) >= self.expected

    @property
    def mean(self) -> float:
        return summarize(list(self.values.values())).mean


@dataclass(frozen=True)
class Check:
    """One acceptance criterion: what it asks, whether the records meet it, and the numbers."""

    criterion: str
    met: bool | None  # None: not enough records to decide
    detail: str


def table_cells(spec: TableSpec, models_root: str | Path, raw_root: Path
                ) -> dict[tuple[str, str], CellValues]:
    """{(column, model): values} for every cell of ``spec`` from ``raw_root/<table>/``,
    keeping only records of the shipped checkpoints and the scenarios' seeds and settings."""
    folder = scenario_dir()
    scenarios = {c.scenario: load_scenario(folder / c.scenario) for c in spec.cells}
    options = RunOptions()
    jobs = _jobs(spec.cells, scenarios, options)
    store = RawStore(raw_root / spec.name)
    digests: dict[tuple[str, str], str] = {}
    out: dict[tuple[str, str], CellValues] = {}
    for cell in spec.cells:
        job = jobs[(cell.scenario, cell.model)]
        key = (job.scenario.robot, cell.model)
        if key not in digests:
            try:
                digests[key] = row_digests(models_root, *key, options.protocol)[1]
            except FileNotFoundError:   # a variant row whose checkpoint is not there
                digests[key] = ""
        wanted = {(job.scenario.name, s, job.step_limit, job.num_samples, digests[key])
                  for s in job.seeds}
        chosen = {r["seed"]: r for r in store.load(cell.model) if settings_key(r) in wanted}
        metric = METRICS[cell.metric]
        out[(cell.column, cell.model)] = CellValues(
            {s: metric.value(r) for s, r in chosen.items()}, len(job.seeds),
            sum(metric.failed(r) for r in chosen.values()))
    return out


def _columns(spec: TableSpec, metric: str) -> list[str]:
    return list(dict.fromkeys(c.column for c in spec.cells if c.metric == metric))


def _short(cv: CellValues, digits: int) -> str:
    n = f"n {len(cv.values)}" + ("" if cv.complete else f" of {cv.expected}")
    return f"{cv.mean:.{digits}f} ({n})"


def _versus(ref: CellValues, other: CellValues, digits: int, unit: str
            ) -> tuple[object, bool, str]:
    """(paired difference ref − other or None, decided, detail)."""
    diff = paired_bootstrap(ref.values, other.values)
    decided = ref.complete and other.complete and diff is not None
    detail = "no paired runs" if diff is None else (
        f"{diff.mean:+.{digits}f}{unit} [{diff.low:+.{digits}f}, {diff.high:+.{digits}f}] "
        f"(n {diff.n}; P2 {ref.mean:.{digits}f}, other {other.mean:.{digits}f})")
    return diff, decided, detail


def diffdrive_checks(cells: dict[str, dict[tuple[str, str], CellValues]]) -> list[Check]:
    """The diff-drive criteria of the adaptation issue over Tables 1, 2 and 5
    (``cells[table]``), per cell, with P2 − other paired by seed (95 % bootstrap interval):

    * every goal cell: P2 success ≥ 90 %; no baseline significantly better (upper end ≥ 0);
      where the fixed NODE is below 85 %, P2 above it with the interval excluding 0;
    * every path cell: P2 below the fixed NODE with the interval excluding 0; no other
      baseline significantly better (the interval not entirely above 0);
    * Table 1's goal cell: every h seed (the shipped one, :data:`SEED_ROWS`) ≥ 90 %.
    """
    checks = []
    p2 = MODEL_LABELS[REFERENCE_MODEL]
    for table in DIFFDRIVE_TABLES:
        if table not in cells:
            checks.append(Check(f"{table} has been run", None, "no raw results"))
            continue
        got = cells[table]
        for col in _columns(TABLES[table], "success_pct"):
            ref = got[(col, REFERENCE_MODEL)]
            checks.append(Check(f"{table} {col}: {p2} goal success ≥ {GOAL_SUCCESS_PCT:g} %",
                                ref.mean >= GOAL_SUCCESS_PCT if ref.complete else None,
                                _short(ref, 0) + " %"))
            for base in BASELINES:
                diff, decided, detail = _versus(ref, got[(col, base)], 0, " pp")
                checks.append(Check(f"{table} {col}: {MODEL_LABELS[base]} not significantly "
                                    f"better than {p2} (upper end of P2 − it ≥ 0)",
                                    diff.high >= 0 if decided else None, detail))
            fixed = got[(col, "fixed_node")]
            if not fixed.complete or fixed.mean < FIXED_WEAK_PCT:
                diff, decided, detail = _versus(ref, fixed, 0, " pp")
                checks.append(Check(f"{table} {col}: {p2} above the fixed NODE (below "
                                    f"{FIXED_WEAK_PCT:g} %), interval excluding 0",
                                    diff.low > 0 if decided else None, detail))
        for col in _columns(TABLES[table], "path_rmse_m"):
            ref = got[(col, REFERENCE_MODEL)]
            diff, decided, detail = _versus(ref, got[(col, "fixed_node")], 4, " m")
            checks.append(Check(f"{table} {col}: {p2} path RMSE below the fixed NODE, "
                                "interval excluding 0", diff.high < 0 if decided else None,
                                detail))
            for base in BASELINES[1:]:
                diff, decided, detail = _versus(ref, got[(col, base)], 4, " m")
                checks.append(Check(f"{table} {col}: {MODEL_LABELS[base]} not significantly "
                                    f"better than {p2} (P2 − it not entirely above 0)",
                                    diff.low <= 0 if decided else None, detail))
    t1 = cells.get("table1")
    if t1 is not None:
        col = _columns(TABLES["table1"], "success_pct")[0]
        for row in (REFERENCE_MODEL, *SEED_ROWS):
            cv = t1.get((col, row))
            if cv is None:
                continue
            seed = "seed 0 (shipped)" if row == REFERENCE_MODEL else f"seed {row[-1]}"
            checks.append(Check(f"Table 1 goal success of {p2} with h {seed} ≥ "
                                f"{GOAL_SUCCESS_PCT:g} %",
                                cv.mean >= GOAL_SUCCESS_PCT if cv.complete else None,
                                _short(cv, 0) + " %" if cv.values else "no runs"))
    return checks


def msd_checks(cells: dict[tuple[str, str], CellValues]) -> list[Check]:
    """Table 7: the goal criterion met in ≥ 95 % of every regime's runs."""
    checks = []
    for col in _columns(TABLES["table7"], "position_rmse_mm"):
        cv = cells[(col, REFERENCE_MODEL)]
        n = len(cv.values)
        pct = 100.0 * (n - cv.fails) / n if n else float("nan")
        checks.append(Check(f"Table 7 {col}: goal criterion met in ≥ {MSD_GOAL_PCT:g} % of runs",
                            pct >= MSD_GOAL_PCT if cv.complete else None,
                            f"{n - cv.fails} of {n} ({pct:.0f} %)"
                            + ("" if cv.complete else f", {cv.expected} asked")))
    return checks


def sphero_checks(raw_root: Path, models_root: str | Path) -> list[Check]:
    """Table 4: per task, AD-NODE (Phase 2)'s mean error below the fixed NODE's on both
    layouts (decided once every cell has its runs; already lost once one layout has)."""
    from adnode_ros.eval import table4, table4_run

    cells = table4_run.cell_values(raw_root, models_root)
    runs = table4.RUNS
    checks = []
    for task in table4.TASKS:
        parts, below, complete, lost = [], 0, True, False
        for layout in table4.LAYOUTS:
            ref = cells[(task, layout, REFERENCE_MODEL)]
            fixed = cells[(task, layout, "fixed_node")]
            done = len(ref) >= runs and len(fixed) >= runs
            complete &= done
            if not ref or not fixed:
                parts.append(f"{table4.LAYOUT_LABEL[layout]}: no runs")
                continue
            wins = table4_run.mean_mm(ref) < table4_run.mean_mm(fixed)
            below += wins
            lost |= done and not wins
            parts.append(f"{table4.LAYOUT_LABEL[layout]}: P2 {table4_run.mean_mm(ref):.1f} mm vs "
                         f"fixed {table4_run.mean_mm(fixed):.1f} mm (n {len(ref)} / {len(fixed)})")
        met = (below == len(table4.LAYOUTS)) if complete else (False if lost else None)
        checks.append(Check(f"Table 4 {table4.COLUMN_LABEL[task].lower()} (Sphero stand-in): "
                            "AD-NODE (Phase 2) mean error below the fixed NODE's on both "
                            "layouts", met, "; ".join(parts)))
    return checks


#: Table 4 (issue 26): P2 within this factor of the paper's real-robot mean in each cell, and
#: MPPI's median effective sample size of every run at least this.
SPHERO_PAPER_FACTOR = 2.0
SPHERO_MIN_ESS = 10.0


def sphero_protocol_checks(raw_root: Path, models_root: str | Path) -> list[Check]:
    """Table 4's further criteria: every run of both models stays on the table and finishes
    its lap; the goal cells' paired 95 % interval of P2 − fixed NODE below 0; P2 within 2× of
    the paper's real-robot numbers per cell; the median effective sample size ≥ 10 per run
    (decided once every cell has its runs)."""
    from adnode_ros.eval import table4, table4_run
    from adnode_ros.eval.table_summary import paper_value, read_paper_results

    cells = table4_run.cell_records(raw_root, models_root)
    complete = all(len(v) >= table4.RUNS for v in cells.values())
    runs = [r for v in cells.values() for r in v.values()]
    failed = [f"{r['scenario']} {r['model']} seed {r['seed']}" for r in runs
              if r.get("left_table") or (r["task"] == "path" and table4.path_failed(r))]
    checks = [Check("Table 4 (Sphero stand-in): every run of both models stays on the table and "
                    "every lap is finished", _verdict(complete, bool(failed), not failed),
                    f"{len(runs)} runs; failed: {', '.join(failed) or 'none'}")]
    parts, lost, met = [], False, True
    for layout in table4.LAYOUTS:
        ref = {s: table4.metric_value("goal", r)
               for s, r in cells[("goal", layout, REFERENCE_MODEL)].items()}
        fixed = {s: table4.metric_value("goal", r)
                 for s, r in cells[("goal", layout, "fixed_node")].items()}
        diff = paired_bootstrap(ref, fixed)
        if diff is None:
            parts.append(f"{table4.LAYOUT_LABEL[layout]}: no runs")
            met = False
            continue
        ok = diff.high < 0.0
        met &= ok
        lost |= not ok and diff.n >= table4.RUNS
        parts.append(f"{table4.LAYOUT_LABEL[layout]}: {diff.mean:+.1f} mm [{diff.low:+.1f}, "
                     f"{diff.high:+.1f}] (n {diff.n})")
    checks.append(Check("Table 4 goal: AD-NODE (Phase 2) − fixed NODE paired 95 % interval "
                        "below 0 on both layouts", _verdict(complete, lost, met),
                        "; ".join(parts)))
    paper = read_paper_results()
    parts, lost, met = [], False, True
    for task in table4.TASKS:
        for i, layout in enumerate(table4.LAYOUTS):
            values = [table4.metric_value(task, r)
                      for r in cells[(task, layout, REFERENCE_MODEL)].values()]
            ref = paper[table4.PAPER_KEY][table4.PAPER_METRIC[task]][REFERENCE_MODEL][i][0]
            bound = SPHERO_PAPER_FACTOR * ref
            mean = summarize(values).mean if values else float("nan")
            ok = bool(values) and mean <= bound
            met &= ok
            lost |= not ok and len(values) >= table4.RUNS
            key = (table4.PAPER_KEY, table4.PAPER_METRIC[task], REFERENCE_MODEL, i)
            parts.append(f"{table4.column(task, layout)}: {mean:.1f} mm (≤ {bound:.1f}; paper "
                         f"{paper_value(paper, key, 1)})")
    checks.append(Check(f"Table 4: AD-NODE (Phase 2) within {SPHERO_PAPER_FACTOR:g}× of the "
                        "paper's real-robot mean in every cell", _verdict(complete, lost, met),
                        "; ".join(parts)))
    ess = [r.get("effective_samples_median") for r in runs]
    low = [e for e in ess if e is None or e < SPHERO_MIN_ESS]
    known = [e for e in ess if e is not None]
    checks.append(Check(f"Table 4: MPPI's median effective sample size ≥ {SPHERO_MIN_ESS:g} in "
                        "every run", _verdict(complete, bool(low), not low),
                        f"{len(runs)} runs; lowest {min(known):.1f}, mean "
                        f"{summarize(known).mean:.1f}" if known else "no runs"))
    return checks


def _verdict(complete: bool, lost: bool, met: bool) -> bool | None:
    """Decided when complete, or lost early; else undecided (module docstring)."""
    return met if complete else (False if lost else None)


def quadrotor_checks(cells: dict[str, dict[tuple[str, str], CellValues]]) -> list[Check]:
    """The quadrotor criteria over the six RMSE cells of Tables 3 and 6 and the online-learning
    experiment (``cells[table]``; a table not run is reported as such)."""
    checks = []
    missing = [t for t in (*QUADROTOR_TABLES, "online") if t not in cells]
    checks += [Check(f"{t} has been run", None, "no raw results") for t in missing]
    columns = [(t, c) for t in QUADROTOR_TABLES if t in cells
               for c in _columns(TABLES[t], "rmse_m")]
    if columns:
        n_cells = sum(len(_columns(TABLES[t], "rmse_m")) for t in QUADROTOR_TABLES)
        everything = len(columns) == n_cells

        def cell(t: str, c: str, model: str) -> CellValues:
            return cells[t][(c, model)]

        def compare(other: str) -> tuple[list[str], list[str], bool, int]:
            """(cells won, one text per cell, every cell complete, complete cells lost)."""
            wins, parts, complete, lost = [], [], everything, 0
            for t, c in columns:
                ref, o = cell(t, c, REFERENCE_MODEL), cell(t, c, other)
                done = ref.complete and o.complete
                complete &= done
                if not ref.values or not o.values:
                    parts.append(f"{t} {c}: no runs")
                    continue
                won = ref.mean < o.mean
                if won:
                    wins.append(f"{t} {c}")
                lost += done and not won
                parts.append(f"{t} {c}: {ref.mean:.4f} vs {o.mean:.4f}"
                             + ("" if done else " (runs missing)"))
            return wins, parts, complete, lost

        wins, parts, complete, lost = compare("fixed_node")
        checks.append(Check(
            f"quadrotor RMSE: AD-NODE (Phase 2) below the fixed NODE in ≥ {QUAD_BEATS_FIXED} "
            f"of {n_cells} cells", _verdict(complete, lost > n_cells - QUAD_BEATS_FIXED,
                                            len(wins) >= QUAD_BEATS_FIXED),
            f"{len(wins)} of {len(columns)}; " + "; ".join(parts)))
        for base in BASELINES[1:]:
            wins, parts, complete, lost = compare(base)
            checks.append(Check(
                f"quadrotor RMSE: AD-NODE (Phase 2) below {MODEL_LABELS[base]} in all "
                f"{n_cells} cells", _verdict(complete, lost > 0, len(wins) == n_cells),
                f"{len(wins)} of {len(columns)}; " + "; ".join(parts)))
        parts, complete, lost, good = [], everything, False, True
        for t, c in columns:
            oracle = cell(t, c, ORACLE_KIND)
            learned = {m: cell(t, c, m) for m in LEARNED_ROWS}
            done = oracle.complete and all(v.complete for v in learned.values())
            complete &= done
            ran = {m: v.mean for m, v in learned.items() if v.values}
            if not oracle.values or not ran:
                parts.append(f"{t} {c}: runs missing")
                continue
            best = min(ran, key=ran.get)
            ok = oracle.mean <= ran[best]
            good &= ok
            lost |= done and not ok
            parts.append(f"{t} {c}: oracle {oracle.mean:.4f} vs best learned "
                         f"{ROW_LABELS[best]} {ran[best]:.4f}" + ("" if done else
                                                                 " (runs missing)"))
        checks.append(Check("quadrotor RMSE: the oracle at least as good as every learned row "
                            "in each cell", _verdict(complete, lost, good), "; ".join(parts)))
    checks += online_checks(cells)
    return checks


def _diff_text(d, digits: int = 4) -> str:
    return "no paired runs" if d is None else \
        f"{d.mean:+.{digits}f} [{d.low:+.{digits}f}, {d.high:+.{digits}f}] (n {d.n})"


def online_checks(cells: dict[str, dict[tuple[str, str], CellValues]]) -> list[Check]:
    """The online-learning criteria (issue 17), adapted − unadapted paired by seed:

    * the constant 3.5 N wind: form (b) cuts the hover RMSE by ≥ 30 % with the interval of
      unadapted − (b) excluding 0 and no run more than 0.05 m worse than its unadapted twin;
      form (a) cuts it by ≥ 30 %;
    * each switching column (3.5 N → 0 N, → −2 N after adapting in 3.5 N), each form: the
      interval of adapted − unadapted not entirely above 0;
    * every RMSE cell of Tables 3 and 6: the interval of (b) − AD-NODE (Phase 2) not entirely
      above 0."""
    checks: list[Check] = []
    online = cells.get("online")
    if online is not None:
        constant, *switching = _columns(TABLES["online"], "rmse_m")
        base = online[(constant, BASE_KIND)]
        for form in FORMS:
            adapted = online[(constant, online_kind(form))]
            complete = base.complete and adapted.complete
            paired = sorted(set(base.values) & set(adapted.values))
            if not paired:
                checks.append(Check(f"online form ({form}) cuts the hover RMSE by ≥ "
                                    f"{100 * ONLINE_CUT:.0f} %", None, "no paired runs"))
                continue
            before = summarize([base.values[s] for s in paired]).mean
            after = summarize([adapted.values[s] for s in paired]).mean
            cut = 1.0 - after / before
            diff = paired_bootstrap(base.values, adapted.values)
            worst = max(adapted.values[s] - base.values[s] for s in paired)
            detail = (f"{before:.4f} → {after:.4f} m, cut {100 * cut:.1f} %, unadapted − "
                      f"adapted {_diff_text(diff)}, worst run {worst:+.4f} m vs its twin"
                      + ("" if complete else f" (n {len(paired)} of {adapted.expected})"))
            if form == "b":
                met = cut >= ONLINE_CUT and diff.low > 0 and worst <= ONLINE_WORST_M
                criterion = (f"online form (b) cuts the hover RMSE in 3.5 N by ≥ "
                             f"{100 * ONLINE_CUT:.0f} % (interval excluding 0), no run > "
                             f"{ONLINE_WORST_M} m worse than its unadapted twin")
            else:
                met = cut >= ONLINE_CUT
                criterion = f"online form (a) cuts the hover RMSE in 3.5 N by ≥ " \
                            f"{100 * ONLINE_CUT:.0f} %"
            checks.append(Check(criterion, _verdict(complete, False, met), detail))
        for column in switching:
            base = online[(column, BASE_KIND)]
            parts, complete, met = [], base.complete, True
            for form in FORMS:
                adapted = online[(column, online_kind(form))]
                complete &= adapted.complete
                diff = paired_bootstrap(adapted.values, base.values)
                met &= diff is not None and diff.low <= 0
                parts.append(f"form ({form}) − unadapted {_diff_text(diff)}")
            checks.append(Check(f"switching ({column}): adapted − unadapted not entirely above 0 "
                                "for both forms", _verdict(complete, False, met),
                                "; ".join(parts)))
    tables = [t for t in QUADROTOR_TABLES if t in cells]
    if tables:
        parts, complete, met = [], len(tables) == len(QUADROTOR_TABLES), True
        for t in tables:
            for c in _columns(TABLES[t], "rmse_m"):
                b, ref = cells[t][(c, online_kind("b"))], cells[t][(c, REFERENCE_MODEL)]
                complete &= b.complete and ref.complete
                diff = paired_bootstrap(b.values, ref.values)
                met &= diff is not None and diff.low <= 0
                parts.append(f"{t} {c}: {_diff_text(diff)}")
        checks.append(Check("Tables 3 and 6: online (b) − AD-NODE (Phase 2) not entirely above 0 "
                            "in any cell", _verdict(complete, False, met), "; ".join(parts)))
    return checks


def _demote(markdown: str) -> str:
    """Headings one level down, so each table sits under RESULTS.md's title."""
    return re.sub(r"^(#+) ", r"#\1 ", markdown, flags=re.MULTILINE)


def _check_lines(checks: Sequence[Check]) -> list[str]:
    mark = {True: "met", False: "**not met**", None: "undecided (runs missing)"}
    lines = ["| criterion | result | measured |", "|---|---|---|"]
    lines += [f"| {c.criterion} | {mark[c.met]} | {c.detail} |" for c in checks]
    return lines


def build_report(results_dir: str | Path = DEFAULT_OUT, models_root: str | Path = "models",
                 command: str = "adnode eval report") -> str:
    """The text of RESULTS.md (module docstring)."""
    results = Path(results_dir)
    raw = results / "raw"
    cells: dict[str, dict[tuple[str, str], CellValues]] = {}
    for name in (*DIFFDRIVE_TABLES, "table7", *QUADROTOR_TABLES, "online"):
        if (raw / name).is_dir():
            cells[name] = table_cells(TABLES[name], models_root, raw)
    checks = diffdrive_checks(cells)
    if "table7" in cells:
        checks += msd_checks(cells["table7"])
    if (raw / "table4").is_dir():
        checks += sphero_checks(raw, models_root) + sphero_protocol_checks(raw, models_root)
    else:
        checks.append(Check("table4 has been run", None, "no raw results"))
    checks += quadrotor_checks(cells)
    lines = [
        "# Results",
        "",
        (f"Generated by `{command}` from the table summaries `results/<table>.md` and the raw "
         "episode records `results/raw/<table>/<model>.jsonl` (one JSON line per episode; the "
         "table commands append to them with `--resume`). Every number is ours, measured on "
         "the machine each table names; the paper's values "
         "(`src/adnode_ros/adnode_ros/eval/paper_reported.yaml`) stand in the `(paper)` "
         "columns. Cells are mean ± std over the runs (n, fails)."),
        "",
        REPRODUCIBILITY,
        "",
        "## Acceptance criteria (AD-NODE Phase 2 against the baselines)",
        "",
        *_check_lines(checks),
        "",
    ]
    differences = results / DIFFERENCES_FILE
    if differences.exists():
        lines += [_demote(differences.read_text()).rstrip(), ""]
    for name in REPORT_TABLES:
        md = results / f"{name}.md"
        if md.exists():
            lines += [_demote(md.read_text()).rstrip(), ""]
        elif name in TABLES:
            lines += [f"## {TABLES[name].title}", "", f"Not run yet (`adnode eval {name}`).", ""]
        elif name == "table4":
            from adnode_ros.eval.table4 import TITLE
            lines += [f"## {TITLE}", "", "Not run yet (`adnode eval sphero`).", ""]
    return "\n".join(lines)


#: What repeats bit for bit and what only statistically (the README says the same).
REPRODUCIBILITY = (
    "**What repeats, and how.** Bit for bit: a table's episodes (and the lock-step graph's "
    "`/cmd_applied`) re-run on the same machine with the same `--threads` and `--batch`. "
    "Statistically: the same tables on another CPU. Float32 kernels differ in the last bits "
    "between CPUs (AVX-512 or AVX2 code paths, MKL's dispatch; `ATEN_CPU_CAPABILITY=default` "
    "changes them too) and a closed loop amplifies that: re-run on an AMD EPYC, none of the "
    "300 goal episodes of AD-NODE (Phase 2) and the fixed NODE in Tables 1, 2 (period 10) and 5 "
    "ends with the steps and distance recorded on the Intel Xeon, and 2–12 per cell of 50 flip "
    "success, while the success rates stay within a few points (P2 94 / 98 / 94 % against "
    "98 / 92 / 90 % recorded; fixed NODE 56 / 64 / 62 % against 64 / 62 / 66 %; "
    "`results/cross_cpu_goal_cells.md`, made by `scripts/cross_cpu_goal_cells.py`). The "
    "criteria below are statements about means and paired-bootstrap intervals over 16–50 runs "
    "for that reason. The tests compare with committed numbers only in float64 over the first "
    "50 steps of an episode, to 1e-6 (`tests/unit/test_eval_records_unchanged.py`).")


def write_report(out: str | Path = "RESULTS.md", results_dir: str | Path = DEFAULT_OUT,
                 models_root: str | Path = "models", command: str = "adnode eval report"
                 ) -> Path:
    """Write :func:`build_report` to ``out``; returns the path."""
    path = Path(out)
    path.write_text(build_report(results_dir, models_root, command))
    return path

