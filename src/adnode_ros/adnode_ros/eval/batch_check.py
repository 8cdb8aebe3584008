"""Does a batched table run agree with the serial one? ``adnode eval batch-check <table>``.

Per cell of a table, from its raw records (``results/raw/<table>/``): the newest record of
every seed run with ``--batch 1`` and the newest run with batch B (the row's default unless
``--batch``), both of the shipped checkpoint and the scenario's settings, paired by seed. In
float32 the batched matmuls sum in another order than the serial ones, so an episode whose
outcome is marginal can flip; the cell's statistics should not move: per cell the two means,
the paired-bootstrap 95 % interval of batched − serial and whether it includes 0, and every
episode that flips (goal success, lap completion, MSD goal met) with its closest approach
(minimum goal distance, lap progress, time to the goal) in both runs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from adnode_ros.eval.scenario import load_scenario, scenario_dir
from adnode_ros.eval.stats import paired_bootstrap, summarize
from adnode_ros.eval.table_records import RawStore, row_digests, settings_key
from adnode_ros.eval.table_specs import METRICS, TABLES
from adnode_ros.eval.tables import RunOptions, _jobs

#: Per metric: the record field that flips and the closest-approach fields listed with a flip.
FLIPS = {"success_pct": ("success", ("min_distance_m", "steps")),
         "path_rmse_m": ("lap_complete", ("progress_m", "rmse_m")),
         "position_rmse_mm": ("goal_met", ("goal_step", "position_rmse_mm")),
         "velocity_rmse_mm_s": ("goal_met", ("goal_step", "velocity_rmse_mm_s")),
         "rmse_m": (None, ("rmse_m",))}


@dataclass(frozen=True)
class CellCheck:
    """One cell: serial and batched values by seed, the flipped episodes' records."""

    row: str
    column: str
    metric: str
    batch: int
    serial: dict[int, float]
    batched: dict[int, float]
    flips: tuple[tuple[int, dict[str, Any], dict[str, Any]], ...]

    @property
    def agrees(self) -> bool | None:
        """Whether the interval of batched − serial includes 0 (None: no pairs)."""
        diff = paired_bootstrap(self.batched, self.serial)
        return None if diff is None else not diff.excludes_zero


def check_table(name: str, raw_root: str | Path = "results/raw", models_root: str | Path =
                "models", batch: int | None = None) -> list[CellCheck]:
    """Every cell of table ``name`` whose rows run batched (module docstring)."""
    spec = TABLES[name]
    options = RunOptions(batch=batch)
    folder = scenario_dir()
    scenarios = {c.scenario: load_scenario(folder / c.scenario) for c in spec.cells}
    jobs = _jobs(spec.cells, scenarios, options)
    store = RawStore(Path(raw_root) / name)
    out = []
    for cell in spec.cells:
        job = jobs[(cell.scenario, cell.model)]
        if job.batch == 1:
            continue
        try:
            digest = row_digests(models_root, job.scenario.robot, cell.model,
                                 options.protocol)[1]
        except FileNotFoundError:
            continue
        wanted = {(job.scenario.name, s, job.step_limit, job.num_samples, digest)
                  for s in job.seeds}
        runs: dict[int, dict[int, dict[str, Any]]] = {1: {}, job.batch: {}}
        for r in store.load(cell.model):
            b = r.get("batch", 1)
            if settings_key(r) in wanted and b in runs:
                runs[b][r["seed"]] = r   # the newest of each seed
        metric = METRICS[cell.metric]
        field, closest = FLIPS[cell.metric]
        flips = tuple((s, _pick(runs[1][s], closest, field), _pick(runs[job.batch][s], closest,
                                                                   field))
                      for s in sorted(set(runs[1]) & set(runs[job.batch]))
                      if field is not None and runs[1][s][field] != runs[job.batch][s][field])
        out.append(CellCheck(cell.row, cell.column, cell.metric, job.batch,
                             {s: metric.value(r) for s, r in runs[1].items()},
                             {s: metric.value(r) for s, r in runs[job.batch].items()}, flips))
    return out


def _pick(record: dict[str, Any], fields: tuple[str, ...], flag: str | None) -> dict[str, Any]:
    keys = ((flag,) if flag else ()) + fields
    return {k: record.get(k) for k in keys}


def _mean(values: dict[int, float]) -> float:
    return summarize([v for v in values.values() if math.isfinite(v)]).mean


def report(name: str, checks: list[CellCheck]) -> str:
    """The markdown of :func:`check_table`'s cells."""
    lines = [f"# {name}: batched vs serial (--batch 1) records, paired by seed", "",
             "| cell | B | n pairs | serial mean | batched mean | batched − serial [95 %] | "
             "agrees | flips |", "|---|---|---|---|---|---|---|---|"]
    flip_lines = []
    for c in checks:
        diff = paired_bootstrap(c.batched, c.serial)
        d = METRICS[c.metric].digits + 1
        interval = "–" if diff is None else \
            f"{diff.mean:+.{d}f} [{diff.low:+.{d}f}, {diff.high:+.{d}f}]"
        agrees = {None: "–", True: "yes", False: "**no**"}[c.agrees]
        lines.append(f"| {c.row} / {c.column} | {c.batch} | {0 if diff is None else diff.n} | "
                     f"{_mean(c.serial):.{d}f} | {_mean(c.batched):.{d}f} | {interval} | "
                     f"{agrees} | {len(c.flips)} |")
        for seed, a, b in c.flips:
            flip_lines.append(f"- {c.row} / {c.column}, seed {seed}: serial {a}; batched {b}")
    lines += ["", "Episodes that flip:", "", *(flip_lines or ["- none"])]
    return "\n".join(lines) + "\n"
