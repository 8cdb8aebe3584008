"""Running Table 4 (eval/table4.py defines it): the missing episodes through the ROS graph, the
records and trajectories they leave, the summary and the plots, and the recorded cells the report
reads."""

from __future__ import annotations

import math
import os
import platform
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from adnode_ros.control.paths import (
    sphero_circle_path,
)
from adnode_ros.eval.stats import summarize
from adnode_ros.eval.table4 import (
    GOAL,
    LAYOUTS,
    METRIC,
    MODELS,
    PRESETS,
    ROBOT,
    START_TEXTURES,
    TABLE,
    TASKS,
    Episode,
    Table4Options,
    column,
    goal_metrics,
    left_table,
    metric_value,
    path_failed,
    path_metrics,
    run_graph_episode,
    scenario_cell,
    start_pose,
    table_spec,
)
from adnode_ros.eval.table_records import (
    Job,
    RawStore,
    checkpoint_digest,
    resolve_checkpoint,
    settings_key,
)
from adnode_ros.eval.table_specs import MODEL_LABELS, TableSpec
from adnode_ros.eval.table_summary import (
    PAPER_RESULTS_NAME,
    TableReport,
    read_paper_results,
    summarize_table,
)
from adnode_ros.robots.sphero import TextureLayout, read_layout


# -- the table --------------------------------------------------------------------------------
@dataclass(frozen=True)
class _Scenario:
    """The part of a scenario :class:`~adnode_ros.eval.table_records.Job` readers use here: its
    name."""

    name: str


def _jobs(spec: TableSpec, options: Table4Options) -> dict[tuple[str, str], Job]:
    jobs = {}
    for cell in spec.cells:
        task, _ = scenario_cell(cell.scenario)
        jobs[(cell.scenario, cell.model)] = Job(
            _Scenario(cell.scenario), cell.model, options.seeds, options.step_limit(task),
            options.settings(task).num_samples)
    return jobs


def wanted_records(store: RawStore, jobs: dict[tuple[str, str], Job],
                   digests: dict[str, str]) -> list[dict[str, Any]]:
    """The newest record of every (job, seed) whose key matches the options and checkpoint."""
    latest: dict[tuple, dict[str, Any]] = {}
    for model in {j.model for j in jobs.values()}:
        wanted = {(j.scenario.name, s, j.step_limit, j.num_samples, digests[model])
                  for j in jobs.values() if j.model == model for s in j.seeds}
        for record in store.load(model):
            if settings_key(record) in wanted:
                latest[(model, *settings_key(record))] = record
    return list(latest.values())


def _cell_records(records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Records with the cell value under the metric's key (what summarize_table reads)."""
    out = []
    for r in records:
        r = dict(r)
        r[METRIC[r["task"]]] = metric_value(r["task"], r)
        if r["task"] == "path":
            r["path_failed"] = path_failed(r)
        out.append(r)
    return out


def run_table4(models_root: str | Path = "models", out_dir: str | Path | None = None,
               options: Table4Options | None = None, command: str = "",
               log: Callable[[str], None] = print) -> TableReport:
    """Run Table 4's missing episodes through the graph and write its summary and plots."""
    options = options or Table4Options()
    out = Path(out_dir) if out_dir is not None else options.out_default
    raw_dir = out / "raw" / TABLE
    store = RawStore(raw_dir)
    layouts = [read_layout(name) for name in options.layouts]
    spec = table_spec(options.tasks, LAYOUTS, options.models, options.hardware)
    jobs = _jobs(spec, options)
    dirs = {m: resolve_checkpoint(models_root, ROBOT, m) for m in options.models}
    digests = {m: checkpoint_digest(d) for m, d in dirs.items()}
    if not options.resume:   # this run's cells start afresh; other scenarios' rows stay
        for model in options.models:
            store.drop(model, {c.scenario for c in spec.cells if c.model == model})
    todo = missing_episodes(options, layouts, digests, store)
    started = time.perf_counter()
    for i, ep in enumerate(todo):
        if options.hardware:
            _wait_for_placement(ep, f"[{i + 1}/{len(todo)}]")
        record = _run_episode(ep, dirs[ep.model], digests[ep.model], options, raw_dir)
        store.append(ep.model, record)
        if options.progress:
            log(f"table4 [{i + 1}/{len(todo)}] {ep.scenario} {ep.model} seed {ep.seed}: "
                f"{metric_value(ep.task, record):.1f} mm ({record['steps']} steps, "
                f"{record['wall_s']:.0f} s wall)"
                + (f"; exit codes {record['unclean_exits']}" if record["unclean_exits"]
                   else ""))
    header = _summary_header(options, command, time.perf_counter() - started, len(todo),
                             raw_dir)
    records = wanted_records(store, jobs, digests)
    if options.hardware:
        spec = TableSpec(spec.name, spec.title.replace("stand-in (sim)", "(hardware)"),
                         spec.cells, spec.notes[1:])
    text = summarize_table(spec, _cell_records(records), jobs, read_paper_results(), header)
    out.mkdir(parents=True, exist_ok=True)
    md = out / f"{TABLE}.md"
    md.write_text(text)
    pngs = plot_table4(raw_dir, out / "plots" / TABLE, jobs, layouts)
    return TableReport(text, md, tuple(pngs), len(records))


def missing_episodes(options: Table4Options, layouts: Sequence[TextureLayout],
                     digests: dict[str, str], store: RawStore) -> list[Episode]:
    """The episodes of the options' cells not yet in ``store`` (same scenario, seed, step
    limit, samples and checkpoint)."""
    done = {settings_key(r) for m in options.models for r in store.load(m)}
    todo = []
    for task in options.tasks:
        for li, layout in enumerate(layouts):
            for seed in options.seeds:
                start = start_pose(task, seed, None if options.hardware else layout,
                                   START_TEXTURES[li])
                for model in options.models:
                    ep = Episode(task, li, options.layouts[li], model, seed, start,
                                 options.hardware)
                    key = (ep.scenario, seed, options.step_limit(task),
                           options.settings(task).num_samples, digests[model])
                    if key not in done:
                        todo.append(ep)
    return todo


def _wait_for_placement(ep: Episode, progress: str) -> None:
    """Hardware: wait until the user has placed the robot at the episode's start."""
    try:
        input(f"{progress} {ep.scenario} {ep.model} seed {ep.seed}: place "
              f"the robot at x {ep.start[0]:.2f} m, y {ep.start[1]:.2f} m facing "
              f"{math.degrees(ep.start[2]):.0f}° (odom) and press Enter ")
    except EOFError:
        raise ValueError("--hardware waits for Enter before each run (you place the "
                         "robot): run it from a terminal") from None


def _run_episode(ep: Episode, checkpoint: Path, digest: str, options: Table4Options,
                 raw_dir: Path) -> dict[str, Any]:
    """One episode through the graph: its record, and its trajectory file written."""
    steps = options.step_limit(ep.task)
    settings = options.settings(ep.task)
    run = run_graph_episode(ep, checkpoint, settings, steps, options,
                            Path(options.log_dir) / ep.scenario / f"{ep.model}_seed{ep.seed}")
    metrics = goal_metrics(run.states) if ep.task == "goal" else {
        **path_metrics(run.states), "lap_required": not options.quick}
    metrics.update(left_table(run.states, read_layout(ep.layout)))
    record = {"table": TABLE, "scenario": ep.scenario, "task": ep.task,
              "layout": LAYOUTS[ep.layout_index], "layout_file": ep.layout,
              "model": ep.model, "seed": ep.seed, "steps": len(run.states) - 1,
              "wall_s": round(run.wall_s, 2), **metrics, "step_limit": steps,
              "num_samples": settings.num_samples, "checkpoint": digest,
              "quick": options.quick, "backend": "hardware" if options.hardware else "sim",
              "start": np.round(ep.start, 4).tolist(),
              "unclean_exits": {n: c for n, c in run.exit_codes.items() if c != 0},
              "planner_compute_ms_median": float(np.median(run.planner_compute_ms))
              if len(run.planner_compute_ms) else None,
              "effective_samples_median": float(np.median(run.effective_samples))
              if len(run.effective_samples) else None}
    traj = raw_dir / "trajectories" / ep.scenario / f"{ep.model}_seed{ep.seed}.npz"
    traj.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(traj, states=run.states.astype(np.float32), stamps_ns=run.stamps_ns)
    return record


def _summary_header(options: Table4Options, command: str, wall_s: float, episodes: int,
                    raw_dir: Path) -> list[str]:
    where = ("the real Sphero BOLT (sphero graph, realtime; states from /robot/odom)"
             if options.hardware else "the sim stand-in (sim_sphero graph, lock-step; states "
             "from /sim/ground_truth)")
    return [
        f"Command: `{command or 'adnode eval sphero'}`" + (" (quick: not comparable to the "
                                                           "paper)" if options.quick else ""),
        (f"Machine: {platform.machine()} {platform.system()}, {os.cpu_count()} CPUs, torch "
         f"{torch.__version__}; every node one torch thread; this run {wall_s:.0f} s wall for "
         f"{episodes} episode(s) (episodes resumed from the raw files are not re-timed)."),
        (f"Through the ROS graph on {where}: every node its own process, as "
         f"`adnode graph {'sphero' if options.hardware else 'sim_sphero'} --driver mppi` "
         f"starts them; layouts {', '.join(options.layouts)}; MPPI presets "
         f"{', '.join(PRESETS[t] for t in options.tasks)} (N "
         + ", ".join(str(options.settings(t).num_samples) for t in options.tasks) + ")."),
        (f"Raw results: `{raw_dir}/<model>.jsonl`; paper values: "
         f"{PAPER_RESULTS_NAME}."),
    ]


# -- results for the report -------------------------------------------------------------------
def cell_records(raw_root: Path, models_root: str | Path, options: Table4Options | None = None
                 ) -> dict[tuple[str, str, str], dict[int, dict[str, Any]]]:
    """{(task, layout, model): {seed: record}} from ``raw_root/table4/`` for the shipped
    checkpoints and the full protocol's step limits and sample counts."""
    options = options or Table4Options()
    store = RawStore(raw_root / TABLE)
    spec = table_spec(hardware=options.hardware)
    jobs = _jobs(spec, options)
    digests = {m: checkpoint_digest(resolve_checkpoint(models_root, ROBOT, m)) for m in MODELS}
    out: dict[tuple[str, str, str], dict[int, dict[str, Any]]] = {
        (t, lay, m): {} for t in TASKS for lay in LAYOUTS for m in MODELS}
    for r in wanted_records(store, jobs, digests):
        out[(r["task"], r["layout"], r["model"])][r["seed"]] = r
    return out


def cell_values(raw_root: Path, models_root: str | Path, options: Table4Options | None = None
                ) -> dict[tuple[str, str, str], dict[int, float]]:
    """{(task, layout, model): {seed: value (mm)}} of :func:`cell_records`."""
    return {cell: {seed: metric_value(r["task"], r) for seed, r in records.items()}
            for cell, records in cell_records(raw_root, models_root, options).items()}


def mean_mm(values: dict[int, float]) -> float:
    return summarize(list(values.values())).mean


# -- plots ------------------------------------------------------------------------------------
def plot_table4(raw_dir: Path, plot_dir: Path, jobs: dict[tuple[str, str], Job],
                layouts: Sequence[TextureLayout]) -> list[Path]:
    """One PNG per cell (task, layout): the table, its paper patches, the goal or the circle
    and every recorded run of each model."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle as Box

    colours = {"fixed_node": "tab:orange", "adnode_p2": "tab:blue"}
    pngs = []
    plot_dir.mkdir(parents=True, exist_ok=True)
    for name in dict.fromkeys(j.scenario.name for j in jobs.values()):
        task, layout_name = scenario_cell(name)
        layout = layouts[LAYOUTS.index(layout_name)]
        fig, ax = plt.subplots(figsize=(7.5, 4.2))
        t = layout.table
        ax.add_patch(Box((t.x_min, t.y_min), t.x_max - t.x_min, t.y_max - t.y_min,
                         facecolor="#1b6b38", alpha=0.25, edgecolor="k"))
        for p in layout.patches:
            r = p.rect
            ax.add_patch(Box((r.x_min, r.y_min), r.x_max - r.x_min, r.y_max - r.y_min,
                             facecolor="0.95", edgecolor="0.6", hatch="//" if
                             p.texture == "paper" else None))
        if task == "goal":
            ax.plot(*GOAL, marker="*", color="k", markersize=12, linestyle="none")
        else:
            pts = sphero_circle_path().points
            ax.plot(np.r_[pts[:, 0], pts[:1, 0]], np.r_[pts[:, 1], pts[:1, 1]], "k--", lw=1)
        for job in (j for j in jobs.values() if j.scenario.name == name):
            for seed in job.seeds:
                f = raw_dir / "trajectories" / name / f"{job.model}_seed{seed}.npz"
                if not f.exists():
                    continue
                with np.load(f) as data:
                    xy = data["states"][:, :2].astype(float)
                ax.plot(xy[:, 0], xy[:, 1], color=colours.get(job.model, "0.3"), lw=1.2,
                        label=MODEL_LABELS[job.model] if seed == job.seeds[0] else None)
                ax.plot(*xy[0], marker="o", color=colours.get(job.model, "0.3"), ms=4)
        ax.set_xlim(t.x_min - 0.05, t.x_max + 0.05)
        ax.set_ylim(t.y_min - 0.05, t.y_max + 0.05)
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_title(f"{column(task, layout_name)} ({layout.name})")
        if ax.get_legend_handles_labels()[1]:
            ax.legend(loc="upper right", fontsize=8)
        png = plot_dir / f"{name}.png"
        fig.tight_layout()
        fig.savefig(png, dpi=110)
        plt.close(fig)
        pngs.append(png)
    return pngs
