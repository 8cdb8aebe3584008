"""RESULTS.md: every closed-loop table side by side with the paper, and the acceptance criteria
of the evaluation checked from the raw episode records.

``adnode eval report`` reads what the table commands left under ``results/`` — the summaries
``results/<table>.md`` (ours beside the paper's numbers, paired-bootstrap intervals, command,
machine, wall time) and the raw records ``results/raw/<table>/<model>.jsonl`` — and writes one
``RESULTS.md``. Nothing is re-run: a table that has not been run is listed as missing, a cell
with fewer episodes than its scenario asks for says so. The hand-written account of where the
project differs from the paper lives in ``results/differences.md`` and is copied in verbatim.

The criteria (the MPPI + evaluation issue), for AD-NODE (Phase 2):

* goal success ≥ 90 % on Table 1;
* on every goal column (Tables 1, 2 per period, 5) above the fixed NODE, MLP P1, MLP P2, CaDM
  and meta-learning, the paired-bootstrap 95 % interval of the difference excluding 0;
* path RMSE (five columns): mean below the fixed NODE's in ≥ 4 of 5 and below the four other
  baselines in all 5;
* Table 7: the goal criterion met in ≥ 95 % of the runs of every regime;
* Table 4 (the Sphero issue, on the sim stand-in): on both layouts, for goal reaching and for
  path tracking, the mean error below the fixed NODE's.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from adnode_ros.eval.scenario import load_scenario, scenario_dir
from adnode_ros.eval.stats import paired_bootstrap, summarize
from adnode_ros.eval.tables import (
    DEFAULT_OUT,
    METRICS,
    MODEL_LABELS,
    REFERENCE_MODEL,
    TABLES,
    RawStore,
    RunOptions,
    TableSpec,
    _jobs,
    checkpoint_digest,
    episode_key,
    resolve_checkpoint,
)

#: Tables in RESULTS.md, in this order (those of :data:`TABLES`, and Table 4: eval/table4.py).
REPORT_TABLES = ("table1", "table2", "table5", "table7", "table3", "table6", "online",
                 "table4")
#: The baselines AD-NODE (Phase 2) must beat (AD-NODE Phase 1 is not one).
BASELINES = ("fixed_node", "mlp_p1", "mlp_p2", "cadm", "meta")
DIFFDRIVE_TABLES = ("table1", "table2", "table5")
TABLE1_SUCCESS_PCT = 90.0
PATH_BEATS_FIXED = 4
MSD_GOAL_PCT = 95.0
DIFFERENCES_FILE = "differences.md"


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
    jobs = _jobs(spec.cells, scenarios, RunOptions())
    store = RawStore(raw_root / spec.name)
    digests: dict[tuple[str, str], str] = {}
    out: dict[tuple[str, str], CellValues] = {}
    for cell in spec.cells:
        job = jobs[(cell.scenario, cell.model)]
        key = (job.scenario.robot, cell.model)
        if key not in digests:
            digests[key] = checkpoint_digest(resolve_checkpoint(models_root, *key))
        wanted = {(job.scenario.name, s, job.step_limit, job.num_samples, digests[key])
                  for s in job.seeds}
        chosen = {r["seed"]: r for r in store.load(cell.model) if episode_key(r) in wanted}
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


def diffdrive_checks(cells: dict[str, dict[tuple[str, str], CellValues]]) -> list[Check]:
    """The goal and path criteria over Tables 1, 2 and 5 (``cells[table]``)."""
    checks = []
    t1 = cells.get("table1")
    if t1 is not None:
        col = _columns(TABLES["table1"], "success_pct")[0]
        cv = t1[(col, REFERENCE_MODEL)]
        met = cv.mean >= TABLE1_SUCCESS_PCT if cv.complete else None
        checks.append(Check(f"Table 1 goal success of AD-NODE (Phase 2) ≥ {TABLE1_SUCCESS_PCT:g} %",
                            met, _short(cv, 0) + " %"))
    path_rows: list[tuple[str, str, CellValues, dict[str, CellValues]]] = []
    for table in DIFFDRIVE_TABLES:
        if table not in cells:
            checks.append(Check(f"{table} has been run", None, "no raw results"))
            continue
        spec = TABLES[table]
        for col in _columns(spec, "success_pct"):
            ref = cells[table][(col, REFERENCE_MODEL)]
            for base in BASELINES:
                other = cells[table][(col, base)]
                diff = paired_bootstrap(ref.values, other.values)
                decided = ref.complete and other.complete and diff is not None
                label = (f"{table} {col}: AD-NODE (Phase 2) − {MODEL_LABELS[base]} > 0 "
                         "(95 % paired-bootstrap interval excludes 0)")
                detail = "no paired runs" if diff is None else (
                    f"{diff.mean:+.0f} pp [{diff.low:+.0f}, {diff.high:+.0f}] (n {diff.n})")
                checks.append(Check(label, (diff.low > 0) if decided else None, detail))
        for col in _columns(spec, "path_rmse_m"):
            path_rows.append((table, col, cells[table][(col, REFERENCE_MODEL)],
                              {b: cells[table][(col, b)] for b in BASELINES}))
    if path_rows:
        complete = all(ref.complete and all(o.complete for o in others.values())
                       for _, _, ref, others in path_rows) and len(path_rows) == 5
        below_fixed = 0
        lines = []
        for table, col, ref, others in path_rows:
            fixed = others["fixed_node"]
            below_fixed += ref.mean < fixed.mean
            diff = paired_bootstrap(ref.values, fixed.values)
            ci = "–" if diff is None else f"{diff.mean:+.4f} [{diff.low:+.4f}, {diff.high:+.4f}]"
            lines.append(f"{table} {col}: P2 {ref.mean:.4f} vs fixed {fixed.mean:.4f}, "
                         f"P2 − fixed {ci}")
        above_fixed = len(path_rows) - below_fixed  # already lost: decided before all 5 ran
        checks.append(Check(f"path RMSE: AD-NODE (Phase 2) below the fixed NODE in ≥ "
                            f"{PATH_BEATS_FIXED} of 5 columns", below_fixed >= PATH_BEATS_FIXED
                            if complete else (False if above_fixed > 5 - PATH_BEATS_FIXED
                                              else None),
                            f"{below_fixed} of {len(path_rows)}; " + "; ".join(lines)))
        for base in BASELINES[1:]:
            wins = [(t, c) for t, c, ref, others in path_rows if ref.mean < others[base].mean]
            losses = [f"{t} {c} ({ref.mean:.4f} vs {others[base].mean:.4f})"
                      for t, c, ref, others in path_rows if ref.mean >= others[base].mean]
            checks.append(Check(f"path RMSE: AD-NODE (Phase 2) below {MODEL_LABELS[base]} in "
                                "all 5 columns", len(wins) == 5 if complete else
                                (False if losses else None),
                                f"{len(wins)} of {len(path_rows)}"
                                + (f"; not in {', '.join(losses)}" if losses else "")))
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
    from adnode_ros.eval import table4

    cells = table4.cell_values(raw_root, models_root)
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
            wins = table4.mean_mm(ref) < table4.mean_mm(fixed)
            below += wins
            lost |= done and not wins
            parts.append(f"{table4.LAYOUT_LABEL[layout]}: P2 {table4.mean_mm(ref):.1f} mm vs "
                         f"fixed {table4.mean_mm(fixed):.1f} mm (n {len(ref)} / {len(fixed)})")
        met = (below == len(table4.LAYOUTS)) if complete else (False if lost else None)
        checks.append(Check(f"Table 4 {table4.COLUMN_LABEL[task].lower()} (Sphero stand-in): "
                            "AD-NODE (Phase 2) mean error below the fixed NODE's on both "
                            "layouts", met, "; ".join(parts)))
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
    for name in (*DIFFDRIVE_TABLES, "table7"):
        if (raw / name).is_dir():
            cells[name] = table_cells(TABLES[name], models_root, raw)
    checks = diffdrive_checks(cells)
    if "table7" in cells:
        checks += msd_checks(cells["table7"])
    if (raw / "table4").is_dir():
        checks += sphero_checks(raw, models_root)
    else:
        checks.append(Check("table4 has been run", None, "no raw results"))
    lines = [
        "# Results",
        "",
        (f"Generated by `{command}` from the table summaries `results/<table>.md` and the raw "
         "episode records `results/raw/<table>/<model>.jsonl` (one JSON line per episode; the "
         "table commands append to them with `--resume`). Every number is ours, measured on "
         "the machine each table names; the paper's values (`shared/paper/results.yaml`) "
         "stand in the `(paper)` columns. Cells are mean ± std over the runs (n, fails)."),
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


def write_report(out: str | Path = "RESULTS.md", results_dir: str | Path = DEFAULT_OUT,
                 models_root: str | Path = "models", command: str = "adnode eval report"
                 ) -> Path:
    """Write :func:`build_report` to ``out``; returns the path."""
    path = Path(out)
    path.write_text(build_report(results_dir, models_root, command))
    return path

