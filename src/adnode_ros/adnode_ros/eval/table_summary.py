"""A table's summary: mean ± std and n per cell, fail counts, the paired-bootstrap intervals
against AD-NODE (Phase 2), the paper's reported numbers beside ours (``paper_reported.yaml``),
the markdown and the trajectory plots."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from adnode_ros.eval.plots import plot_episodes
from adnode_ros.eval.stats import paired_bootstrap, summarize
from adnode_ros.eval.table_records import Job, trajectory_file
from adnode_ros.eval.table_specs import (
    METRICS,
    MODEL_LABELS,
    REFERENCE_MODEL,
    ROW_LABELS,
    Cell,
    TableSpec,
)
from adnode_ros.settings import read_yaml

# -- summarising ----------------------------------------------------------------------------
#: The paper's reported numbers (transcribed, with their source in the file's header), shipped
#: inside the package so a clone or an installed package prints them with nothing beside it.
PAPER_RESULTS = Path(__file__).resolve().with_name("paper_reported.yaml")


#: How a table header names it.
PAPER_RESULTS_NAME = "adnode_ros/eval/paper_reported.yaml"


def read_paper_results() -> dict[str, Any]:
    """The paper's reported results (``PAPER_RESULTS``) as a dict keyed by the paper's tables."""
    return read_yaml(PAPER_RESULTS, "paper results file")


def paper_value(doc: dict[str, Any] | None, key: Sequence[str | int], digits: int = 4) -> str:
    """The paper's value at ``key`` as printed: "98", "0.0206 ± 0.0116" (``digits``
    decimals), "> 0.1"; "–" if absent."""
    value: Any = doc
    for k in key:
        try:
            value = value[k]
        except (KeyError, IndexError, TypeError):
            return "–"
    if not key:
        return "–"
    if isinstance(value, str):
        return value.replace(">", "> ")
    if isinstance(value, list) and len(value) == 2:
        return f"{value[0]:.{digits}f} ± {value[1]:.{digits}f}"
    return f"{value:g}" if isinstance(value, (int, float)) else "–"


def _cell_values(records: Sequence[dict[str, Any]], cell: Cell, scenario: str,
                 seeds: Sequence[int]) -> tuple[dict[int, float], int]:
    """{seed: value} (NaN kept) and the fail count of a cell."""
    metric = METRICS[cell.metric]
    chosen = {r["seed"]: r for r in records if r["model"] == cell.model and
              r["scenario"] == scenario and r["seed"] in seeds}
    values = {s: metric.value(r) for s, r in chosen.items()}
    return values, sum(metric.failed(r) for r in chosen.values())


def format_cell(metric: str, values: Sequence[float], fails: int,
                expected: int | None = None) -> str:
    """mean ± std (n, fails); a path cell with a fail prints the bound first; with fewer
    values than ``expected``, n says "of <expected>"."""
    if not values:
        return "not run"
    m = METRICS[metric]
    finite = [v for v in values if math.isfinite(v)]
    s = summarize(finite)
    if s.n == 0:
        return f"– (n {len(values)}, {fails} fail)"
    body = f"{s.mean:.{m.digits}f} ± {s.std:.{m.digits}f}"
    tail = (f"n {len(values)}" + (f" of {expected}" if expected and len(values) < expected
                                  else "") + (f", {fails} fail" if fails else ""))
    if m.fail_bound and fails:
        return f"{m.fail_bound} ({body}, {tail})"
    return f"{body} ({tail})"


def format_difference(metric: str, a: dict[int, float], b: dict[int, float]) -> str:
    diff = paired_bootstrap(a, b)
    if diff is None:
        return "–"
    d = METRICS[metric].digits
    mark = " *" if diff.excludes_zero else ""
    return f"{diff.mean:+.{d}f} [{diff.low:+.{d}f}, {diff.high:+.{d}f}]{mark} (n {diff.n})"


def _markdown(rows: list[str], columns: list[str], grid: dict[tuple[str, str], str],
              corner: str = "") -> list[str]:
    lines = ["| " + " | ".join([corner, *columns]) + " |", "|" + "---|" * (len(columns) + 1)]
    lines += ["| " + " | ".join([row, *(grid.get((row, c), "") for c in columns)]) + " |"
              for row in rows]
    return lines


def summarize_table(spec: TableSpec, records: Sequence[dict[str, Any]],
                    jobs: dict[tuple[str, str], Job], paper: dict[str, Any] | None,
                    header: Sequence[str]) -> str:
    """The table in the paper's layout (ours and the paper's value per column), the
    paired-bootstrap differences to :data:`REFERENCE_MODEL` and per-scenario wall times."""
    rows = list(dict.fromkeys(c.row for c in spec.cells))
    columns = list(dict.fromkeys(c.column for c in spec.cells))
    grid: dict[tuple[str, str], str] = {}
    values: dict[tuple[str, str], tuple[dict[int, float], Cell]] = {}
    show_paper = any(c.paper for c in spec.cells)
    out_columns = []
    for col in columns:
        out_columns.append(col)
        if show_paper:
            out_columns.append(f"{col} (paper)")
    for cell in spec.cells:
        job = jobs[(cell.scenario, cell.model)]
        vals, fails = _cell_values(records, cell, job.scenario.name, job.seeds)
        ordered = [vals[s] for s in job.seeds if s in vals]
        grid[(cell.row, cell.column)] = format_cell(cell.metric, ordered, fails,
                                                    len(job.seeds))
        if show_paper:
            grid[(cell.row, f"{cell.column} (paper)")] = paper_value(paper, cell.paper,
                                                                     METRICS[cell.metric].digits)
        values[(cell.model, cell.column)] = (vals, cell)
    lines = [f"# {spec.title}", "", *header, "", *spec.notes, *([""] if spec.notes else []),
             *_markdown(rows, out_columns, grid)]
    if spec.relative_to is not None:
        lines += ["", f"Change of the mean relative to {ROW_LABELS[spec.relative_to]}:", ""]
        for cell in spec.cells:
            base = values.get((spec.relative_to, cell.column))
            mine = values.get((cell.model, cell.column))
            if cell.model == spec.relative_to or base is None or mine is None:
                continue
            ref_mean = summarize([v for v in base[0].values() if math.isfinite(v)]).mean
            own_mean = summarize([v for v in mine[0].values() if math.isfinite(v)]).mean
            if math.isfinite(ref_mean) and math.isfinite(own_mean) and ref_mean != 0.0:
                lines.append(f"- {cell.row}, {cell.column}: "
                             f"{100.0 * (own_mean / ref_mean - 1.0):+.1f} %")
    others = [m for m in dict.fromkeys(c.model for c in spec.cells) if m != REFERENCE_MODEL]
    if others and any(m == REFERENCE_MODEL for m, _ in values):
        diff_grid = {}
        for model in others:
            for col in columns:
                if (model, col) in values and (REFERENCE_MODEL, col) in values:
                    ref_vals, cell = values[(REFERENCE_MODEL, col)]
                    diff_grid[(ROW_LABELS.get(model, model), col)] = format_difference(
                        cell.metric, ref_vals, values[(model, col)][0])
        lines += ["", (f"Paired differences {MODEL_LABELS[REFERENCE_MODEL]} − model, by seed: "
                  "mean [95 % paired-bootstrap interval] (n pairs); * = the interval excludes 0. "
                  "A failed lap enters as its fail RMSE."), "",
                  *_markdown([ROW_LABELS.get(m, m) for m in others], columns, diff_grid,
                             "vs")]
    lines += ["", "Wall time per episode (s, mean over the episodes recorded; a batched "
              "episode's is its share of the batch's time):", ""]
    for job in jobs.values():
        walls = [r["wall_s"] for r in records if r["scenario"] == job.scenario.name and
                 r["model"] == job.model]
        if walls:
            lines.append(f"- {job.scenario.name} / {job.model}: {np.mean(walls):.2f} "
                         f"(n {len(walls)}, step limit {job.step_limit}, "
                         f"N {job.num_samples})")
    return "\n".join(lines) + "\n"


def table_plots(jobs: Sequence[Job], raw_dir: Path, plot_dir: Path, plot_seeds: int) -> list[Path]:
    pngs = []
    scenarios = {job.scenario.name: job.scenario for job in jobs}
    for name, scenario in scenarios.items():
        trajectories = {}
        for job in (j for j in jobs if j.scenario.name == name):
            episodes = []
            for seed in job.seeds[:plot_seeds]:
                f = trajectory_file(raw_dir, name, job.model, seed)
                if f.exists():
                    with np.load(f) as data:
                        episodes.append((seed, data["states"].astype(float)))
            trajectories[ROW_LABELS.get(job.model, job.model)] = episodes
        pngs.append(plot_episodes(scenario, trajectories, plot_dir / f"{name}.png"))
    return pngs


@dataclass(frozen=True)
class TableReport:
    """What a table run produced: the markdown text, its file and the plots."""

    markdown: str
    path: Path
    plots: tuple[Path, ...]
    episodes: int
