"""The paper's closed-loop tables (1, 2, 3, 5, 6, 7), the online-learning experiment and
single-scenario runs, as lists of cells.

A cell is (row, column, scenario file, model kind, metric). Running a table runs every
(scenario, model, seed) episode it needs, appending each result to
``<out>/raw/<table>/<model>.jsonl`` as it finishes; with ``resume`` the episodes already there
(same scenario, seed, step limit, sample count, checkpoint digest, batch and thread count) are
skipped, so a long table survives an interruption. A job's missing seeds run in blocks, B
episodes at a time within a block (:mod:`adnode_ros.eval.batch`), here or as Ray tasks
(``RunOptions.ray``: this process stays the only writer of the raw files). The summary — mean ±
std and n per cell, fail counts, the
paired-bootstrap 95 % interval of AD-NODE (Phase 2) minus every other model (paired by seed)
and the paper's numbers from ``eval/paper_reported.yaml`` — goes to ``<out>/<table>.md``
with PNG trajectory plots of the first few seeds under ``<out>/plots/<table>/``.

``quick`` runs few seeds with short step limits and fewer MPPI samples, so the whole path is
exercised in seconds (results under ``results/quick`` by default; not comparable to the paper).

Besides the checkpoint kinds, a quadrotor row may be ``oracle`` (MPPI on the simulator's own
equations and wind, :class:`~adnode_ros.sim.quadrotor_torch.QuadrotorOracle`, at most
:data:`ORACLE_NUM_SAMPLES` samples) or ``adnode_p2_online_a`` / ``_b`` (the AD-NODE P2
checkpoint adapted online, then frozen: :mod:`adnode_ros.eval.online`; the adapted checkpoints
live under ``<out>/raw/<table>/adapted/`` and are reused by ``resume``).
"""

from __future__ import annotations

import os
import platform
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from adnode_ros.dynamics import DynamicsModel, load_model
from adnode_ros.eval.batch import BatchRunner, default_batch
from adnode_ros.eval.episode import EpisodeResult, EpisodeRunner
from adnode_ros.eval.online import (
    ONLINE_KINDS,
    QUICK_PROTOCOL,
    AdaptedModels,
    OnlineProtocol,
)
from adnode_ros.eval.scenario import Scenario, load_scenario, scenario_dir
from adnode_ros.eval.table_records import (
    CHECKPOINT_FILES,
    SETTINGS_KEY,
    Job,
    RawStore,
    episode_key,
    resolve_checkpoint,
    row_digests,
    trajectory_file,
)
from adnode_ros.eval.table_specs import (
    ORACLE_NUM_SAMPLES,
    PLOT_SEEDS,
    QUICK_CIRCLE_WINDOW_FRACTION,
    QUICK_NUM_SAMPLES,
    QUICK_RUNS,
    QUICK_STEP_LIMITS,
    TABLES,
    VARIANT_LABELS,
    Cell,
    TableSpec,
    scenario_table,
)
from adnode_ros.eval.table_summary import (
    PAPER_RESULTS_NAME,
    TableReport,
    read_paper_results,
    summarize_table,
    table_plots,
)
from adnode_ros.robots.registry import get_robot
from adnode_ros.sim.quadrotor_torch import ORACLE_KIND, QuadrotorOracle

DEFAULT_OUT = Path("results")


QUICK_OUT = Path("results/quick")


#: Seeds per block: a job's missing seeds run in blocks (each batched on its own, here or as
#: one Ray task), so a table's records do not depend on where it runs.
DEFAULT_BLOCK = 64


# -- options, checkpoints, raw results ----------------------------------------------------
@dataclass(frozen=True)
class RunOptions:
    """runs: seeds per scenario (None = the scenario's list); resume: skip recorded
    episodes; quick: :data:`QUICK_RUNS` seeds, short step limits, fewer samples;
    summary_only: run nothing, summarise the recorded episodes (implies resume); batch:
    episodes of a cell run together (eval/batch.py; 1 = one after the other; None = the
    robot's measured default, ``eval.batch.DEFAULT_BATCH``); ray: None = run
    here, "" = a local Ray, else the address of a Ray cluster (the rows other than the online
    ones go out as tasks of ``block`` seeds; the records are written here as tasks return);
    block: seeds per block (a job's missing seeds run block by block, batched within a block,
    here or on Ray alike)."""

    runs: int | None = None
    resume: bool = False
    quick: bool = False
    summary_only: bool = False
    progress: bool = True
    plot_seeds: int = PLOT_SEEDS
    online: OnlineProtocol | None = None  # None: OnlineProtocol(), QUICK_PROTOCOL if quick
    batch: int | None = None
    ray: str | None = None
    block: int = DEFAULT_BLOCK

    def __post_init__(self) -> None:
        if (self.batch is not None and self.batch < 1) or self.block < 1:
            raise ValueError(f"batch and block must be >= 1, got {self.batch} and {self.block}")

    @property
    def protocol(self) -> OnlineProtocol:
        """The adapt-then-freeze protocol of the online rows."""
        return self.online or (QUICK_PROTOCOL if self.quick else OnlineProtocol())


def row_batch(model: str, robot: str, batch: int | None) -> int:
    """The batch a row runs with: ``batch`` (None: the robot's default) for a learned model,
    1 for the oracle (it plans on its own simulator's wind) and the online rows (adapted
    episode by episode)."""
    if model == ORACLE_KIND or model in ONLINE_KINDS:
        return 1
    return default_batch(robot) if batch is None else batch


def _jobs(cells: Iterable[Cell], scenarios: dict[str, Scenario], options: RunOptions
          ) -> dict[tuple[str, str], Job]:
    """{(cell scenario file, model): job} for the cells' distinct pairs."""
    jobs: dict[tuple[str, str], Job] = {}
    runs = QUICK_RUNS if options.quick and options.runs is None else options.runs
    for cell in cells:
        if (cell.scenario, cell.model) in jobs:
            continue
        sc = scenarios[cell.scenario]
        limit = min(sc.step_limit, QUICK_STEP_LIMITS[sc.task]) if options.quick \
            else sc.step_limit
        samples = min(sc.settings.num_samples, QUICK_NUM_SAMPLES) if options.quick \
            else sc.settings.num_samples
        if cell.model == ORACLE_KIND:
            samples = min(samples, ORACLE_NUM_SAMPLES)
        if options.quick and sc.task == "circle":  # a quick circle ends before its window
            sc = replace(sc, window_s=min(sc.window_s, limit * QUICK_CIRCLE_WINDOW_FRACTION
                                          * get_robot(sc.robot).dt))
        jobs[(cell.scenario, cell.model)] = Job(sc, cell.model, sc.seeds_for(runs), limit,
                                                samples, row_batch(cell.model, sc.robot,
                                                                          options.batch))
    return jobs


def run_block(job: Job, seeds: Sequence[int], model: DynamicsModel | None,
              record: Sequence[int] = (), compile_oracle: bool = True,
              runner: EpisodeRunner | None = None) -> Iterator[EpisodeResult]:
    """The episodes ``seeds`` of a learned or oracle ``job`` (not an online row), yielded as
    they finish: batched (:class:`~adnode_ros.eval.batch.BatchRunner`) when ``job.batch`` > 1,
    else one after the other on ``runner`` (default one built here); trajectories kept for the
    seeds in ``record``. ``model`` is None for the oracle."""
    if job.batch > 1:
        yield from BatchRunner(job.scenario, model, job.batch, job.settings,
                               job.step_limit).run(seeds, record)
        return
    if runner is None:
        runner = _serial_runner(job, model, compile_oracle)
    for seed in seeds:
        yield runner.run(seed, record=seed in record)


def _serial_runner(job: Job, model: DynamicsModel | None, compile_oracle: bool,
                   estimator=None) -> EpisodeRunner:
    sim = None
    if job.model == ORACLE_KIND:
        sim = job.scenario.simulator()   # the oracle reads this simulator's wind
        model = QuadrotorOracle(sim, job.settings.torch_dtype, job.settings.torch_device,
                                compile=compile_oracle)
    return EpisodeRunner(job.scenario, model, settings=job.settings, step_limit=job.step_limit,
                         sim=sim, estimator=estimator)


@dataclass(frozen=True)
class BlockTask:
    """One Ray task (``--ray``): a job's seed block with the checkpoint's files
    (name → bytes; empty for the oracle), so a worker needs no copy of ``models/``."""

    job: Job
    seeds: tuple[int, ...]
    checkpoint: dict[str, bytes]
    record: tuple[int, ...]
    threads: int
    compile_oracle: bool


def run_block_task(task: BlockTask) -> list[tuple[int, EpisodeResult]]:
    """A Ray worker's side of :class:`BlockTask`: [(seed, result)] of the block (run with the
    driver's thread count)."""
    import tempfile  # noqa: PLC0415

    torch.set_num_threads(task.threads)
    model = None
    if task.checkpoint:
        with tempfile.TemporaryDirectory(prefix="adnode_ckpt_") as folder:
            for name, data in task.checkpoint.items():
                (Path(folder) / name).write_bytes(data)
            model = load_model(folder, robot=task.job.scenario.robot)
    return [(r.seed, r) for r in run_block(task.job, task.seeds, model, task.record,
                                           task.compile_oracle)]


def run_jobs(jobs: Sequence[Job], models_root: str | Path, raw_dir: Path,
             options: RunOptions, table: str) -> list[dict[str, Any]]:
    """Run every job's missing episodes (module docstring); returns the current records."""
    return JobRunner(jobs, models_root, raw_dir, options, table).run()


class JobRunner:
    """The table runner: the jobs' models and digests, the episodes already in the raw store,
    the missing ones run (here, in blocks, or as Ray tasks) and appended as they finish.

    Args:
        jobs: the (scenario, model) rows to run.  models_root: the checkpoint root.
        raw_dir: ``<out>/raw/<table>``.  options: how to run.  table: the table's name.
    """

    def __init__(self, jobs: Sequence[Job], models_root: str | Path, raw_dir: Path,
                 options: RunOptions, table: str) -> None:
        self.jobs, self.raw_dir, self.options, self.table = jobs, raw_dir, options, table
        self.store = RawStore(raw_dir)
        self.protocol = options.protocol
        self.threads = torch.get_num_threads()
        self.models: dict[tuple[str, str], tuple[DynamicsModel | None, str, Path | None]] = {}
        self.adapted: dict[str, AdaptedModels] = {}
        self.runners: dict[tuple[str, str, int | None], EpisodeRunner] = {}
        self._load_models(models_root)
        if not (options.resume or options.summary_only):
            for model in {job.model for job in jobs}:
                self.store.reset(model)
        self.done = {model: {episode_key(r) for r in self.store.load(model)} for model in
                     {job.model for job in jobs}}

    def _load_models(self, models_root: str | Path) -> None:
        """Each row's model (none with ``summary_only``: the keys only), digest and path; the
        online rows' adapted models."""
        for job in self.jobs:
            key = (job.scenario.robot, job.model)
            if key in self.models:
                continue
            path, digest, base_digest = row_digests(models_root, *key, self.protocol)
            if self.options.summary_only:
                self.models[key] = (None, digest, path)
                continue
            model = None if path is None else load_model(path, robot=job.scenario.robot)
            self.models[key] = (model, digest, path)
            if job.model in ONLINE_KINDS and job.scenario.robot not in self.adapted:
                self.adapted[job.scenario.robot] = AdaptedModels(
                    self.raw_dir, model, base_digest, self.protocol, self.options.resume)

    def _digest(self, job: Job) -> str:
        return self.models[(job.scenario.robot, job.model)][1]

    def missing(self) -> list[tuple[Job, tuple[int, ...]]]:
        """The jobs with seeds not yet recorded (none with ``summary_only``)."""
        todo = []
        for job in self.jobs:
            seeds = tuple(s for s in job.seeds if job.key(s, self._digest(job), self.threads)
                          not in self.done[job.model])
            if seeds and not self.options.summary_only:
                todo.append((job, seeds))
        return todo

    def _online_runner(self, job: Job, online_seed: int) -> EpisodeRunner:
        rkey = (job.scenario.name, job.model, online_seed)
        if rkey not in self.runners:
            model, estimator = self.adapted[job.scenario.robot].get(
                job.scenario, job.model, online_seed, job.settings, job.step_limit)
            self.runners[rkey] = _serial_runner(job, model, True, estimator)
        return self.runners[rkey]

    def _local(self, job: Job, seeds: tuple[int, ...]) -> Iterator[EpisodeResult]:
        """The episodes of ``seeds`` in this process."""
        plot = job.seeds[:self.options.plot_seeds]
        if job.model in ONLINE_KINDS:
            for seed in seeds:
                runner = self._online_runner(job, self.protocol.online_seed(seed))
                yield runner.run(seed, record=seed in plot)
            return
        model = self.models[(job.scenario.robot, job.model)][0]
        rkey = (job.scenario.name, job.model, None)
        if job.batch == 1 and rkey not in self.runners:
            self.runners[rkey] = _serial_runner(job, model, not self.options.quick)
        yield from run_block(job, seeds, model, plot, not self.options.quick,
                             self.runners.get(rkey))

    def _write(self, job: Job, result: EpisodeResult, bar) -> None:
        """Append the episode's record (once: a retried Ray task's episode is skipped) and
        its trajectory file."""
        seed = result.seed
        online_seed = self.protocol.online_seed(seed) if job.model in ONLINE_KINDS else None
        record = {"table": self.table, **result.record(), "model": job.model,
                  "step_limit": job.step_limit, "num_samples": job.num_samples,
                  "checkpoint": self._digest(job), "quick": self.options.quick,
                  "threads": self.threads, "batch": job.batch}
        if online_seed is not None:
            record["online_seed"] = online_seed
        key = episode_key(record)
        if key in self.done[job.model]:
            return
        self.done[job.model].add(key)
        self.store.append(job.model, record)
        if result.states is not None:
            out = trajectory_file(self.raw_dir, job.scenario.name, job.model, seed)
            out.parent.mkdir(parents=True, exist_ok=True)
            np.savez_compressed(out, states=result.states.astype(np.float32),
                                actions=result.actions.astype(np.float32))
        bar.set_postfix_str(f"{job.model} {job.scenario.name} s{seed}", refresh=False)
        bar.update()

    def run(self) -> list[dict[str, Any]]:
        """Run the missing episodes; the current records of every job's seeds."""
        from tqdm import tqdm

        todo = self.missing()
        total = sum(len(seeds) for _, seeds in todo)
        with tqdm(total=total, desc=self.table, unit="episode",
                  disable=not self.options.progress) as bar:
            def write(job: Job, result: EpisodeResult) -> None:
                self._write(job, result, bar)

            remote = [(j, s) for j, s in todo if j.model not in ONLINE_KINDS] \
                if self.options.ray is not None else []
            if remote:
                _run_remote(remote, self.models, self.options, self.threads, write)
            for job, seeds in todo:
                if (job, seeds) not in remote:
                    for block in _blocks(seeds, self.options.block):
                        for result in self._local(job, block):
                            write(job, result)
        return self.records()

    def records(self) -> list[dict[str, Any]]:
        """The newest record of every (model, episode key) the jobs want. With
        ``summary_only`` the batch and thread count an episode ran under do not matter (the
        summary is of what is recorded, e.g. episodes from before the thread count was
        recorded): the newest record of each (model, :func:`settings_key`)."""
        n = len(SETTINGS_KEY) if self.options.summary_only else None
        wanted = {job.key(seed, self._digest(job), self.threads)[:n]
                  for job in self.jobs for seed in job.seeds}
        latest: dict[tuple, dict[str, Any]] = {}
        for model in self.done:
            for record in self.store.load(model):
                if episode_key(record)[:n] in wanted:
                    latest[(record["model"], *episode_key(record)[:n])] = record
        return list(latest.values())


def _blocks(seeds: tuple[int, ...], size: int) -> list[tuple[int, ...]]:
    """``seeds`` in blocks of ``size``, in order."""
    return [seeds[i:i + size] for i in range(0, len(seeds), size)]


def _run_remote(todo: Sequence[tuple[Job, tuple[int, ...]]],
                models: dict[tuple[str, str], tuple[DynamicsModel | None, str, Path | None]],
                options: RunOptions, threads: int, write: Callable[[Job, EpisodeResult], None]
                ) -> None:
    """The learned and oracle rows' seeds as Ray tasks of ``options.block`` seeds each
    (adnode_ros.cluster.map_unordered on ``options.ray``: "" = a local Ray); each task's
    records are written as it returns."""
    from adnode_ros.cluster import map_unordered  # noqa: PLC0415

    tasks = []
    for job, seeds in todo:
        path = models[(job.scenario.robot, job.model)][2]
        files = {} if path is None else {name: (path / name).read_bytes()
                                          for name in CHECKPOINT_FILES}
        plot = tuple(job.seeds[:options.plot_seeds])
        tasks += [BlockTask(job, block, files, plot, threads, not options.quick)
                  for block in _blocks(seeds, options.block)]
    for index, results in map_unordered(run_block_task, tasks, options.ray or None,
                                        desc="episode blocks"):
        for _, result in sorted(results, key=lambda r: r[0]):
            write(tasks[index].job, result)


def run_spec(spec: TableSpec, scenarios: dict[str, Scenario], models_root: str | Path,
             out_dir: str | Path | None, options: RunOptions, command: str = "",
             whole: TableSpec | None = None) -> TableReport:
    """Run a table spec's episodes and write its summary and plots (module docstring).
    ``whole``: the table that ``spec`` is some rows or columns of; the summary is then of the
    whole table, every cell's episodes read from the raw records as ``summary_only`` reads
    them (so a run of a few rows, e.g. parallel processes' ``--kinds``, keeps the other rows
    in ``<table>.md``)."""
    out = Path(out_dir) if out_dir is not None else (QUICK_OUT if options.quick else DEFAULT_OUT)
    raw_dir = out / "raw" / spec.name
    started = time.perf_counter()
    jobs = _jobs(spec.cells, scenarios, options)
    records = run_jobs(list(jobs.values()), models_root, raw_dir, options, spec.name)
    episodes = len(records)
    wall = time.perf_counter() - started
    shown, shown_jobs = spec, jobs
    if whole is not None and not options.summary_only:
        read_only = replace(options, summary_only=True)
        shown, shown_jobs = whole, _jobs(whole.cells, scenarios, read_only)
        records = run_jobs(list(shown_jobs.values()), models_root, raw_dir, read_only,
                           spec.name)
    paper = read_paper_results()
    header = [
        f"Command: `{command or spec.name}`" + (" (quick: not comparable to the paper)"
                                                 if options.quick else ""),
        (f"Machine: {platform.machine()} {platform.system()}, {os.cpu_count()} CPUs, "
        f"torch {torch.__version__} with {torch.get_num_threads()} thread(s); "
        f"{_batches(jobs.values())}; this run {wall:.0f} s wall (episodes resumed from the raw "
        f"files are not re-timed)."),
        (f"Raw results: `{raw_dir}/<model>.jsonl`; paper values: "
        f"{PAPER_RESULTS_NAME}."),
    ]
    if shown is not spec:
        header.append("This run had only some of the table's cells; the summary is of them all, "
                      "each read from the raw records as `--summary-only` reads them.")
    text = summarize_table(shown, records, shown_jobs, paper, header)
    out.mkdir(parents=True, exist_ok=True)
    md = out / f"{spec.name}.md"
    md.write_text(text)
    pngs = table_plots(list(shown_jobs.values()), raw_dir, out / "plots" / spec.name,
                       options.plot_seeds)
    return TableReport(text, md, tuple(pngs), episodes)


def _batches(jobs: Iterable[Job]) -> str:
    """"batch 16 (…rows), 1 (…)": the batch each row runs with."""
    rows: dict[int, list[str]] = {}
    for job in jobs:
        names = rows.setdefault(job.batch, [])
        if job.model not in names:
            names.append(job.model)
    if len(rows) == 1:
        return f"batch {next(iter(rows))}"
    return "batch " + ", ".join(f"{b} ({', '.join(m)})" for b, m in rows.items())


def _without_missing_variants(spec: TableSpec, models_root: str | Path) -> TableSpec:
    """``spec`` less the variant rows (:data:`VARIANT_LABELS`) whose checkpoint folder is not
    under ``models_root`` (e.g. a user's own retrained kinds), each named in the notes."""
    missing = []
    for model in dict.fromkeys(c.model for c in spec.cells if c.model in VARIANT_LABELS):
        try:   # the variants are diff-drive rows
            resolve_checkpoint(models_root, "diffdrive", model)
        except FileNotFoundError:
            missing.append(model)
    if not missing:
        return spec
    note = (f"Rows not run (no checkpoint under {models_root}/diffdrive/): "
            f"{', '.join(missing)}; `adnode model decoding` / `adnode train --seed` make them "
            "(models/README.md).")
    return replace(spec, cells=tuple(c for c in spec.cells if c.model not in missing),
                   notes=(*spec.notes, note))


def _only_cells(spec: TableSpec, field: str, wanted: Sequence[str], what: str,
                plural: str) -> TableSpec:
    """``spec`` with only the cells whose ``field`` (``model``: rows, ``scenario``: columns)
    is in ``wanted``; ValueError naming any ``wanted`` value the table does not have."""
    present = {getattr(c, field) for c in spec.cells}
    unknown = sorted(set(wanted) - present)
    if unknown:
        raise ValueError(f"{spec.name} has no {what} for {', '.join(unknown)}; its {plural} "
                         f"are {', '.join(sorted(present))}")
    return replace(spec, cells=tuple(c for c in spec.cells if getattr(c, field) in wanted))


def run_table(name: str, models_root: str | Path = "models", out_dir: str | Path | None = None,
              options: RunOptions = RunOptions(), command: str = "",
              kinds: Sequence[str] | None = None,
              scenarios: Sequence[str] | None = None) -> TableReport:
    """Run the paper table ``name`` (``table1``, ``table2``, ``table3``, ``table5``,
    ``table6``, ``table7``) or the online-learning experiment (``online``); with ``kinds``,
    only those model rows; with ``scenarios`` (file names, e.g. ``table3_hover_fan.yaml``),
    only those columns (cells whose scenario changed). Either way the summary is of the whole
    table, the other cells from their raw records (a cell still missing runs says so)."""
    if name not in TABLES:
        raise ValueError(f"unknown table {name!r}; choose one of {', '.join(TABLES)}")
    spec = TABLES[name]
    if scenarios:
        spec = _only_cells(spec, "scenario", scenarios, "column", "scenarios")
    if kinds:
        spec = _only_cells(spec, "model", kinds, "row", "models")
    whole = _without_missing_variants(TABLES[name], models_root)
    spec = whole if spec is TABLES[name] else _without_missing_variants(spec, models_root)
    folder = scenario_dir()
    scenarios = {c.scenario: load_scenario(folder / c.scenario) for c in whole.cells}
    return run_spec(spec, scenarios, models_root, out_dir, options, command,
                    whole if spec is not whole else None)


def run_scenario_file(path: str | Path, models: Sequence[str], models_root: str | Path = "models",
                      out_dir: str | Path | None = None, options: RunOptions = RunOptions(),
                      command: str = "") -> TableReport:
    """Run one scenario file with ``models`` (``adnode eval run``)."""
    scenario = load_scenario(path)
    spec = scenario_table(scenario, models)
    out = Path(out_dir) if out_dir is not None else \
        (QUICK_OUT if options.quick else DEFAULT_OUT) / "runs"
    return run_spec(spec, {scenario.source: scenario}, models_root, out, options, command)
