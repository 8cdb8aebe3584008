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

import hashlib
import json
import math
import os
import platform
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from adnode_ros.control.mppi import MPPISettings
from adnode_ros.dynamics import KINDS, DynamicsModel, decoding_digest, load_model, read_config
from adnode_ros.dynamics.checkpoint import CONFIG_FILE, WEIGHTS_FILE
from adnode_ros.eval.batch import BatchRunner, default_batch
from adnode_ros.eval.episode import EpisodeResult, EpisodeRunner, quick_settings
from adnode_ros.eval.online import (
    BASE_KIND,
    ONLINE_KINDS,
    ONLINE_LABELS,
    QUICK_PROTOCOL,
    AdaptedModels,
    OnlineProtocol,
)
from adnode_ros.eval.plots import plot_episodes
from adnode_ros.eval.scenario import Scenario, load_scenario, scenario_dir
from adnode_ros.eval.stats import paired_bootstrap, summarize
from adnode_ros.robots.quadrotor import QuadrotorParams
from adnode_ros.robots.registry import get_robot
from adnode_ros.settings import read_yaml
from adnode_ros.sim.quadrotor_torch import ORACLE_KIND, QuadrotorOracle

MODEL_LABELS = {"mlp_p1": "MLP (Phase 1)", "mlp_p2": "MLP (Phase 2)", "cadm": "CaDM",
                "meta": "Meta-learning", "fixed_node": "Fixed NODE",
                "adnode_p1": "AD-NODE (Phase 1)", "adnode_p2": "AD-NODE (Phase 2)"}
#: Diff-drive rows beside the seven kinds, each a checkpoint folder of its own
#: (``models/diffdrive/<row>``): AD-NODE Phase 2 with the paper's raw z̃ (the shipped weights,
#: ``latent_decoding: raw``) in every cell, and Phase 2 trained with other seeds of h in
#: Table 1's goal cell.
RAW_ROW = "adnode_p2_raw"
SEED_ROWS = ("adnode_p2_seed1", "adnode_p2_seed2")
VARIANT_LABELS = {RAW_ROW: "AD-NODE (Phase 2), raw z̃",
                  **{r: f"AD-NODE (Phase 2), h seed {r[-1]}" for r in SEED_ROWS}}
#: Labels of every row: the seven kinds, the diff-drive variants, the quadrotor oracle and the
#: online rows.
ROW_LABELS = {**MODEL_LABELS, **VARIANT_LABELS, ORACLE_KIND: "Oracle (simulator)",
              **ONLINE_LABELS}
#: The model every other one is compared with (AD-NODE Phase 1 is not a baseline, but it is
#: listed like the others).
REFERENCE_MODEL = "adnode_p2"
#: ``--quick``: seeds, step limits per task (warm-up included), MPPI samples at most.
QUICK_RUNS = 2
QUICK_STEP_LIMITS = {"goal": 20, "path": 25, "msd_goal": 30, "hover": 20, "circle": 20}
QUICK_NUM_SAMPLES = 64
#: ``--quick`` circle: the RMSE is taken after this fraction of the short episode (the full
#: task skips the first second, longer than a quick episode).
QUICK_CIRCLE_WINDOW_FRACTION = 0.5
#: The oracle plans with at most this many MPPI samples (its rollouts cost more than a
#: network's; the learned quadrotor models use the preset's N 4096).
ORACLE_NUM_SAMPLES = 1024
#: Part of the oracle's episode key: bump it when sim/quadrotor_torch.py changes its numbers.
ORACLE_VERSION = 1
#: Seeds (the first of a run) whose trajectories are kept and plotted.
PLOT_SEEDS = 3
#: A path-RMSE cell whose mean includes a fail prints this bound (docs/architecture.md, the paper).
PATH_FAIL_BOUND = "> 0.1"
DEFAULT_OUT = Path("results")
QUICK_OUT = Path("results/quick")
#: A checkpoint's files, sent with a Ray task.
CHECKPOINT_FILES = (WEIGHTS_FILE, CONFIG_FILE)
#: Seeds per block: a job's missing seeds run in blocks (each batched on its own, here or as
#: one Ray task), so a table's records do not depend on where it runs.
DEFAULT_BLOCK = 64


# -- metrics ------------------------------------------------------------------------------
@dataclass(frozen=True)
class Metric:
    """How a cell reads an episode record: ``value`` (NaN = excluded) and ``failed``."""

    name: str
    label: str
    value: Callable[[dict[str, Any]], float]
    failed: Callable[[dict[str, Any]], bool]
    digits: int
    #: Printed before a cell whose mean includes a fail (the paper's "> 0.1"), "" = nothing.
    fail_bound: str = ""


def _msd(key: str) -> Callable[[dict[str, Any]], float]:
    return lambda r: float(r[key]) if r["goal_met"] else float("nan")


METRICS = {
    "success_pct": Metric("success_pct", "goal success (%)", lambda r: 100.0 * r["success"],
                          lambda r: not r["success"], 0),
    "path_rmse_m": Metric("path_rmse_m", "path RMSE (m)", lambda r: float(r["rmse_m"]),
                          lambda r: not r["lap_complete"], 4, PATH_FAIL_BOUND),
    "position_rmse_mm": Metric("position_rmse_mm", "position RMSE (mm)",
                               _msd("position_rmse_mm"), lambda r: not r["goal_met"], 3),
    "velocity_rmse_mm_s": Metric("velocity_rmse_mm_s", "velocity RMSE (mm/s)",
                                 _msd("velocity_rmse_mm_s"), lambda r: not r["goal_met"], 3),
    "rmse_m": Metric("rmse_m", "RMSE (m)", lambda r: float(r["rmse_m"]), lambda r: False, 4),
    # Table 4 (eval/table4.py puts each record's cell value under the metric's name)
    "goal_min_distance_mm": Metric("goal_min_distance_mm", "min distance to the goal (mm)",
                                   lambda r: float(r["goal_min_distance_mm"]),
                                   lambda r: False, 1),
    "path_mean_distance_mm": Metric("path_mean_distance_mm", "mean distance to the path (mm)",
                                    lambda r: float(r["path_mean_distance_mm"]),
                                    lambda r: bool(r["path_failed"]), 1, "> 100"),
}
#: The metrics a single-scenario run reports, per task.
TASK_METRICS = {"goal": ("success_pct",), "path": ("path_rmse_m",),
                "msd_goal": ("position_rmse_mm", "velocity_rmse_mm_s"), "hover": ("rmse_m",),
                "circle": ("rmse_m",)}


# -- table specs ----------------------------------------------------------------------------
@dataclass(frozen=True)
class Cell:
    """One table cell; ``paper`` is the key path of the paper's value in results.yaml."""

    row: str
    column: str
    scenario: str
    model: str
    metric: str
    paper: tuple[str | int, ...] = ()


@dataclass(frozen=True)
class TableSpec:
    """A table: its cells; ``notes`` are printed under the title; with ``relative_to`` (a
    model) each other row's change of the mean relative to that row is listed per column."""

    name: str
    title: str
    cells: tuple[Cell, ...]
    notes: tuple[str, ...] = ()
    relative_to: str | None = None


def _diffdrive_table(name: str, title: str, paper_key: str,
                     columns: Sequence[tuple[str, str, str, int | None]],
                     seed_rows_in: Sequence[str] = ()) -> TableSpec:
    """Rows = the seven models and :data:`RAW_ROW` (beside it the paper's AD-NODE (Phase 2)
    value: the paper's inference is raw), then :data:`SEED_ROWS` in the columns
    ``seed_rows_in``; columns (label, scenario file, task, paper index)."""
    cells = []
    for model in (*KINDS, RAW_ROW, *SEED_ROWS):
        for label, scenario, task, index in columns:
            if model in SEED_ROWS and label not in seed_rows_in:
                continue
            metric = "success_pct" if task == "goal" else "path_rmse_m"
            key = "goal_success_pct" if task == "goal" else "path_rmse_m"
            paper = () if model in SEED_ROWS else \
                (paper_key, key, REFERENCE_MODEL if model == RAW_ROW else model) \
                + (() if index is None else (index,))
            cells.append(Cell(ROW_LABELS[model], label, scenario, model, metric, paper))
    return TableSpec(name, title, tuple(cells))


def _quadrotor_table(name: str, title: str, paper_key: str,
                     columns: Sequence[tuple[str, str, str]],
                     notes: Sequence[str] = ()) -> TableSpec:
    """Rows = the seven models, the oracle and the two online forms; columns (label, scenario
    file, key of the paper's value under ``paper_key``). The paper has no oracle or online
    row."""
    cells = []
    for model in QUADROTOR_ROWS:
        for label, scenario, key in columns:
            paper = (paper_key, key, model) if model in KINDS else ()
            cells.append(Cell(ROW_LABELS[model], label, scenario, model, "rmse_m", paper))
    return TableSpec(name, title, tuple(cells), tuple(notes))


QUADROTOR_ROWS = (*KINDS, ORACLE_KIND, *ONLINE_KINDS)
ORACLE_NOTE = (f"Oracle: MPPI on the simulator's own equations (sim/quadrotor_torch.py: the "
               f"500 Hz PI loop, mixer, motor clipping and the true wind field; the fan's "
               f"Brownian noise held at its current value over the horizon) with N "
               f"{ORACLE_NUM_SAMPLES} samples, not 4096, to bound its cost.")
_PROTOCOL = OnlineProtocol()
ONLINE_NOTE = (f"AD-NODE (P2) + online (a) / (b): adapt-then-freeze in each wind field: per "
               f"online seed g, {_PROTOCOL.episodes} adaptation episodes (hover from random "
               f"starts in the {_PROTOCOL.start_edge_m} m cube, exploration probability "
               f"{_PROTOCOL.explore_prob}, an update of {_PROTOCOL.updater.steps_per_update} "
               f"Adam steps every {_PROTOCOL.updater.period_steps} samples) with online "
               f"learning on — form (a) Algorithm 1, h(history) regressed onto g(e_k) "
               f"(privileged e_k), each mini-batch joined by as many replayed windows of "
               f"{_PROTOCOL.prior_trajectories} training-distribution runs; form (b) no "
               f"privileged data: a Kalman-filter estimate ê of the factors through the frozen g "
               f"and state net, z = g(ê), d_x in [{_PROTOCOL.estimator.low[0]:g}, "
               f"{_PROTOCOL.estimator.high[0]:g}] N, step ≤ {_PROTOCOL.estimator.max_step:g} N, "
               f"kept only if it does not raise the {_PROTOCOL.estimator.guard_horizon}-step "
               f"error on the {_PROTOCOL.estimator.guard_window} transitions before; it keeps "
               f"running in the "
               f"held-out episodes from the adapted estimate — "
               f"then frozen and evaluated on the held-out seeds s with s // "
               f"{_PROTOCOL.group_size} = g (eval/online.py; --quick: "
               f"{QUICK_PROTOCOL.episodes} short adaptation episodes).")
PERIODS = (5, 10, 20)
MSD_REGIMES = [(mode, regime) for mode in ("fixed", "changing")
               for regime in ("standard", "moderate", "extreme")]
TABLES: dict[str, TableSpec] = {
    "table1": _diffdrive_table(
        "table1", "Table 1: diff-drive, spatially continuous (radial) friction",
        "diffdrive_env1",
        [("Goal-reaching success (%)", "table1_goal_radial.yaml", "goal", None),
         ("Path-tracking RMSE (m)", "table1_path_radial.yaml", "path", None)],
        seed_rows_in=("Goal-reaching success (%)",)),
    "table2": _diffdrive_table(
        "table2", "Table 2: diff-drive, time-varying friction (redrawn every 5 / 10 / 20 steps)",
        "diffdrive_env2",
        [(f"Goal success (%), {k} steps", f"table2_goal_tv{k}.yaml", "goal", i)
         for i, k in enumerate(PERIODS)]
        + [(f"Path RMSE (m), {k} steps", f"table2_path_tv{k}.yaml", "path", i)
           for i, k in enumerate(PERIODS)]),
    "table5": _diffdrive_table(
        "table5", "Table 5: diff-drive, piecewise-constant friction layouts (pooled)",
        "fix_env_diffdrive",
        [("Goal-reaching success (%)", "table5_goal_piecewise.yaml", "goal", None),
         ("Path-tracking RMSE (m)", "table5_path_piecewise.yaml", "path", None)]),
    "table7": TableSpec(
        "table7", "Table 7: mass-spring-damper, AD-NODE (Phase 2), errors after reaching the goal",
        tuple(Cell(row, f"{mode.capitalize()} {regime}", f"table7_msd_{mode}_{regime}.yaml",
                   REFERENCE_MODEL, metric, ("mck_performance", key, i))
              for row, metric, key in (
                  ("Position RMSE (mm)", "position_rmse_mm", "position_rmse_mm"),
                  ("Velocity RMSE (mm/s)", "velocity_rmse_mm_s", "velocity_rmse_mm_s"))
              for i, (mode, regime) in enumerate(MSD_REGIMES))),
    "table3": _quadrotor_table(
        "table3", "Table 3: quadrotor, (i) sinusoidal wind updated every 10 steps, (ii) fan jet "
        "+ Brownian noise; RMSE (m)", "drone_env_all",
        [("(i) Goal-reaching", "table3_hover_sinusoidal.yaml", "env_i_goal_rmse_m"),
         ("(i) Path-tracking", "table3_circle_sinusoidal.yaml", "env_i_path_rmse_m"),
         ("(ii) Goal-reaching", "table3_hover_fan.yaml", "env_ii_goal_rmse_m"),
         ("(ii) Path-tracking", "table3_circle_fan.yaml", "env_ii_path_rmse_m")],
        (ORACLE_NOTE, ONLINE_NOTE)),
    "table6": _quadrotor_table(
        "table6", "Table 6: quadrotor, piecewise-constant wind (d_x = 0 N for x < 0, 2 N for "
        "x ≥ 0); RMSE (m)", "drone_env0",
        [("Goal-reaching", "table6_hover_piecewise.yaml", "goal_rmse_m"),
         ("Path-tracking", "table6_circle_piecewise.yaml", "path_rmse_m")],
        (ORACLE_NOTE, ONLINE_NOTE)),
    "online": TableSpec(
        "online", "Online dynamics learning: quadrotor hover in a constant wind d_x = 3.5 N, "
        "AD-NODE (Phase 2) adapted vs not adapted; RMSE (m)",
        tuple(Cell(row, column, scenario, model, "rmse_m",
                   ("online_learning", "position_rmse_m", paper) if constant else ())
              for row, model, paper in (
                  ("AD-NODE (Phase 2), not adapted", BASE_KIND, "offline"),
                  (ONLINE_LABELS["adnode_p2_online_a"], "adnode_p2_online_a", "online"),
                  (ONLINE_LABELS["adnode_p2_online_b"], "adnode_p2_online_b", "online"))
              for column, scenario, constant in (
                  ("Hover RMSE (m), d_x = 3.5 N", "online_hover_constant.yaml", True),
                  ("After a step 3.5 → 0 N", "online_switch_to_0.yaml", False),
                  ("After a step 3.5 → −2 N", "online_switch_to_minus2.yaml", False))),
        (ONLINE_NOTE.replace("in each wind field", "in the 3.5 N wind").replace(
            f"{_PROTOCOL.group_size} = g", f"{_PROTOCOL.group_size} = g, g = 0 … 4 (5 seeds)"),
         ("The paper reports one online row (its form unstated; 'online') and 'offline' for "
          "the model before adaptation; its online number is printed beside both forms."),
         ("Switching columns (not in the paper): the models adapted in the constant 3.5 N wind "
          "(the same adapted checkpoints as the first column) fly held-out hover episodes whose "
          "wind steps from 3.5 N to 0 N or to −2 N at t = 2 s, with no further weight update "
          "(form (b)'s per-step estimator keeps running, as in every experiment); the RMSE is "
          "over the last second, after the step; 16 runs (online seeds 0, 1).")),
        relative_to=BASE_KIND),
}


def scenario_table(scenario: Scenario, models: Sequence[str]) -> TableSpec:
    """A one-scenario table: rows = ``models``, columns = the task's metrics."""
    cells = tuple(Cell(ROW_LABELS.get(m, m), METRICS[metric].label, scenario.source, m,
                       metric) for m in models for metric in TASK_METRICS[scenario.task])
    return TableSpec(scenario.name, f"Scenario {scenario.name}: {scenario.description or ''}"
                     .rstrip(": "), cells)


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


def resolve_checkpoint(models_root: str | Path, robot: str, kind: str) -> Path:
    """``<root>/<robot>/<kind>`` or ``<root>/<kind>``, whichever holds a checkpoint."""
    root = Path(models_root)
    for candidate in (root / robot / kind, root / kind):
        if (candidate / "config.json").exists():
            return candidate
    raise FileNotFoundError(f"no {robot} checkpoint {kind!r} under {root} (looked in "
                            f"{root / robot / kind} and {root / kind})")


def checkpoint_digest(path: Path) -> str:
    """First 16 hex digits of the SHA-256 of the checkpoint's weights file and, unless the
    latent decoding is ``raw`` (keys recorded before the decoding existed stay valid), of its
    decoding and latent support (:func:`~adnode_ros.dynamics.decoding_digest`)."""
    h = hashlib.sha256((path / "model.pt").read_bytes())
    h.update(decoding_digest(read_config(path)).encode())
    return h.hexdigest()[:16]


def oracle_digest() -> str:
    """The oracle's stand-in for a checkpoint digest: its version and the sim's parameters."""
    text = f"{ORACLE_KIND}:{ORACLE_VERSION}:{QuadrotorParams()!r}"
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def row_digests(models_root: str | Path, robot: str, kind: str, protocol: OnlineProtocol
                ) -> tuple[Path | None, str, str]:
    """(checkpoint folder, episode-key digest, checkpoint digest) of a row: a checkpoint kind,
    the oracle (no checkpoint) or an online row (the base checkpoint; its key adds the
    protocol's digest)."""
    if kind == ORACLE_KIND:
        if robot != "quadrotor":
            raise ValueError(f"the oracle row exists for the quadrotor only, not {robot}")
        return None, oracle_digest(), ""
    path = resolve_checkpoint(models_root, robot, BASE_KIND if kind in ONLINE_KINDS else kind)
    digest = checkpoint_digest(path)
    key = f"{digest}+{protocol.digest()}" if kind in ONLINE_KINDS else digest
    return path, key, digest


class RawStore:
    """``<dir>/<model>.jsonl``: one JSON record per episode, appended as episodes finish."""

    def __init__(self, directory: Path) -> None:
        self.directory = directory

    def path(self, model: str) -> Path:
        return self.directory / f"{model}.jsonl"

    def load(self, model: str) -> list[dict[str, Any]]:
        """Every record of ``model``, oldest first (a torn last line is skipped)."""
        path = self.path(model)
        if not path.exists():
            return []
        records = []
        for line in path.read_text().splitlines():
            try:
                records.append(json.loads(line))
            except json.JSONDecodeError:
                continue
        return records

    def reset(self, model: str) -> None:
        """Start ``model``'s file afresh (a run without ``resume``)."""
        self.path(model).unlink(missing_ok=True)

    def drop(self, model: str, scenarios: set[str]) -> None:
        """Remove ``model``'s records of ``scenarios`` (a run without ``resume`` of some of a
        file's scenarios), keeping the others (a torn line too) as they are; the file is
        replaced at once (written beside it, then renamed)."""
        path = self.path(model)
        if not path.exists():
            return
        kept = []
        for line in path.read_text().splitlines():
            try:
                if json.loads(line).get("scenario") in scenarios:
                    continue
            except json.JSONDecodeError:
                pass
            kept.append(line + "\n")
        tmp = path.with_suffix(".jsonl.tmp")
        tmp.write_text("".join(kept))
        os.replace(tmp, path)

    def append(self, model: str, record: dict[str, Any]) -> None:
        self.directory.mkdir(parents=True, exist_ok=True)
        with self.path(model).open("a") as f:
            f.write(json.dumps(record, allow_nan=True) + "\n")
            f.flush()
            os.fsync(f.fileno())


def settings_key(record: dict[str, Any]) -> tuple:
    """What makes two records the same episode of the same settings: (scenario, seed, step
    limit, sample count, checkpoint digest)."""
    return (record["scenario"], record["seed"], record["step_limit"], record["num_samples"],
            record["checkpoint"])


def episode_key(record: dict[str, Any]) -> tuple:
    """What makes two records the same run of an episode: :func:`settings_key` plus the batch
    size and torch thread count it ran under (records before batching: batch 1; before the
    thread count was recorded: None), so ``resume`` re-runs episodes of another batch or
    thread count."""
    return (*settings_key(record), record.get("batch", 1), record.get("threads"))


# -- running ------------------------------------------------------------------------------
@dataclass(frozen=True)
class Job:
    """One (scenario, model) pair with the seeds, step limit and settings it runs under;
    ``batch``: episodes run together (1 for the rows that run serially: the oracle, the online
    rows)."""

    scenario: Scenario
    model: str
    seeds: tuple[int, ...]
    step_limit: int
    num_samples: int
    batch: int = 1

    def key(self, seed: int, digest: str, threads: int) -> tuple:
        """The :func:`episode_key` of this job's episode ``seed``."""
        return (self.scenario.name, seed, self.step_limit, self.num_samples, digest,
                self.batch, threads)

    @property
    def settings(self) -> MPPISettings:
        """The planner settings (the scenario's with at most ``num_samples`` samples)."""
        return quick_settings(self.scenario.settings, self.num_samples)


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


def _trajectory_file(raw_dir: Path, scenario: str, model: str, seed: int) -> Path:
    return raw_dir / "trajectories" / scenario / f"{model}_seed{seed}.npz"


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
    from tqdm import tqdm

    store = RawStore(raw_dir)
    protocol = options.protocol
    threads = torch.get_num_threads()
    models: dict[tuple[str, str], tuple[DynamicsModel | None, str, Path | None]] = {}
    adapted: dict[str, AdaptedModels] = {}
    for job in jobs:
        key = (job.scenario.robot, job.model)
        if key not in models and options.summary_only:   # the keys only: nothing runs
            path, digest, _ = row_digests(models_root, *key, protocol)
            models[key] = (None, digest, path)
        elif key not in models:
            path, digest, base_digest = row_digests(models_root, *key, protocol)
            model = None if path is None else load_model(path, robot=job.scenario.robot)
            models[key] = (model, digest, path)
            if job.model in ONLINE_KINDS and job.scenario.robot not in adapted:
                adapted[job.scenario.robot] = AdaptedModels(raw_dir, model, base_digest,
                                                            protocol, options.resume)
    if not (options.resume or options.summary_only):
        for model in {job.model for job in jobs}:
            store.reset(model)
    done = {model: {episode_key(r) for r in store.load(model)} for model in
            {job.model for job in jobs}}
    todo: list[tuple[Job, tuple[int, ...]]] = []
    for job in jobs:
        digest = models[(job.scenario.robot, job.model)][1]
        missing = tuple(s for s in job.seeds if job.key(s, digest, threads)
                        not in done[job.model])
        if missing and not options.summary_only:
            todo.append((job, missing))
    runners: dict[tuple[str, str, int | None], EpisodeRunner] = {}

    def online_runner(job: Job, online_seed: int) -> EpisodeRunner:
        rkey = (job.scenario.name, job.model, online_seed)
        if rkey not in runners:
            model, estimator = adapted[job.scenario.robot].get(
                job.scenario, job.model, online_seed, job.settings, job.step_limit)
            runners[rkey] = _serial_runner(job, model, True, estimator)
        return runners[rkey]

    def local(job: Job, seeds: tuple[int, ...]) -> Iterator[EpisodeResult]:
        plot = job.seeds[:options.plot_seeds]
        if job.model in ONLINE_KINDS:
            for seed in seeds:
                yield online_runner(job, protocol.online_seed(seed)).run(seed,
                                                                         record=seed in plot)
            return
        rkey = (job.scenario.name, job.model, None)
        if job.batch == 1 and rkey not in runners:
            runners[rkey] = _serial_runner(job, models[(job.scenario.robot, job.model)][0],
                                           not options.quick)
        yield from run_block(job, seeds, models[(job.scenario.robot, job.model)][0], plot,
                             not options.quick, runners.get(rkey))

    def write(job: Job, result: EpisodeResult) -> None:
        seed = result.seed
        online_seed = protocol.online_seed(seed) if job.model in ONLINE_KINDS else None
        record = {"table": table, **result.record(), "model": job.model,
                  "step_limit": job.step_limit, "num_samples": job.num_samples,
                  "checkpoint": models[(job.scenario.robot, job.model)][1],
                  "quick": options.quick, "threads": threads, "batch": job.batch}
        if online_seed is not None:
            record["online_seed"] = online_seed
        key = episode_key(record)
        if key in done[job.model]:   # a retried Ray task's episode: written once
            return
        done[job.model].add(key)
        store.append(job.model, record)
        if result.states is not None:
            out = _trajectory_file(raw_dir, job.scenario.name, job.model, seed)
            out.parent.mkdir(parents=True, exist_ok=True)
            np.savez_compressed(out, states=result.states.astype(np.float32),
                                actions=result.actions.astype(np.float32))
        bar.set_postfix_str(f"{job.model} {job.scenario.name} s{seed}", refresh=False)
        bar.update()

    total = sum(len(seeds) for _, seeds in todo)
    with tqdm(total=total, desc=table, unit="episode", disable=not options.progress) as bar:
        remote = [(j, s) for j, s in todo if j.model not in ONLINE_KINDS] \
            if options.ray is not None else []
        if remote:
            _run_remote(remote, models, options, threads, write)
        for job, seeds in todo:
            if (job, seeds) not in remote:
                for block in _blocks(seeds, options.block):
                    for result in local(job, block):
                        write(job, result)
    wanted = {job.key(seed, models[(job.scenario.robot, job.model)][1], threads)
              for job in jobs for seed in job.seeds}
    latest: dict[tuple, dict[str, Any]] = {}
    for model in done:
        for record in store.load(model):
            if episode_key(record) in wanted:
                latest[(record["model"], *episode_key(record))] = record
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


def _plots(jobs: Sequence[Job], raw_dir: Path, plot_dir: Path, plot_seeds: int) -> list[Path]:
    pngs = []
    scenarios = {job.scenario.name: job.scenario for job in jobs}
    for name, scenario in scenarios.items():
        trajectories = {}
        for job in (j for j in jobs if j.scenario.name == name):
            episodes = []
            for seed in job.seeds[:plot_seeds]:
                f = _trajectory_file(raw_dir, name, job.model, seed)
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


def run_spec(spec: TableSpec, scenarios: dict[str, Scenario], models_root: str | Path,
             out_dir: str | Path | None, options: RunOptions, command: str = "") -> TableReport:
    """Run a table spec's episodes and write its summary and plots (module docstring)."""
    out = Path(out_dir) if out_dir is not None else (QUICK_OUT if options.quick else DEFAULT_OUT)
    raw_dir = out / "raw" / spec.name
    started = time.perf_counter()
    jobs = _jobs(spec.cells, scenarios, options)
    records = run_jobs(list(jobs.values()), models_root, raw_dir, options, spec.name)
    wall = time.perf_counter() - started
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
    text = summarize_table(spec, records, jobs, paper, header)
    out.mkdir(parents=True, exist_ok=True)
    md = out / f"{spec.name}.md"
    md.write_text(text)
    pngs = _plots(list(jobs.values()), raw_dir, out / "plots" / spec.name, options.plot_seeds)
    return TableReport(text, md, tuple(pngs), len(records))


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
    only those columns (cells whose scenario changed; a last run without it summarises
    them all)."""
    if name not in TABLES:
        raise ValueError(f"unknown table {name!r}; choose one of {', '.join(TABLES)}")
    spec = TABLES[name]
    if scenarios:
        spec = _only_cells(spec, "scenario", scenarios, "column", "scenarios")
    if kinds:
        spec = _only_cells(spec, "model", kinds, "row", "models")
    spec = _without_missing_variants(spec, models_root)
    folder = scenario_dir()
    scenarios = {c.scenario: load_scenario(folder / c.scenario) for c in spec.cells}
    return run_spec(spec, scenarios, models_root, out_dir, options, command)


def run_scenario_file(path: str | Path, models: Sequence[str], models_root: str | Path = "models",
                      out_dir: str | Path | None = None, options: RunOptions = RunOptions(),
                      command: str = "") -> TableReport:
    """Run one scenario file with ``models`` (``adnode eval run``)."""
    scenario = load_scenario(path)
    spec = scenario_table(scenario, models)
    out = Path(out_dir) if out_dir is not None else \
        (QUICK_OUT if options.quick else DEFAULT_OUT) / "runs"
    return run_spec(spec, {scenario.source: scenario}, models_root, out, options, command)

