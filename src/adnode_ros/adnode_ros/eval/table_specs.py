"""What each of the paper's tables is (eval/tables.py runs them): its cells (row, column,
scenario file, model kind, metric), the metrics, row labels, the notes printed under it, and the
--quick reductions."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from adnode_ros.dynamics import KINDS
from adnode_ros.eval.online import (
    BASE_KIND,
    ONLINE_KINDS,
    ONLINE_LABELS,
    QUICK_PROTOCOL,
    OnlineProtocol,
)
from adnode_ros.eval.scenario import Scenario
from adnode_ros.sim.quadrotor_torch import ORACLE_KIND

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
