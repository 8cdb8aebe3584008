"""The paper's Table 4 (Section 6, the Sphero BOLT on a pool table with paper patches) as
``adnode eval sphero``, run through the ROS graph.

Protocol (paper Section 6; the sizes are ours, the paper gives none):

* Goal reaching: from a random start near a short end of the table to the table centre
  (0, 0), :data:`GOAL_STEPS` control steps (10 s at 15 Hz); score = the minimum distance of the
  trajectory to the goal (mm).
* Path tracking (``quick``: the mean over the short episode, no lap asked for): the circle of
  radius 0.4 m about the centre (control/paths.sphero_circle_path),
  counter-clockwise from a similar start each run (its top, (0, 0.4 m) facing −x, perturbed);
  one lap, at most :data:`PATH_STEPS` steps (2 × the lap time at v_ref, as docs/architecture.md's
  stadium);
  score = the mean distance of the trajectory to the closest path point over the lap (mm).
  A lap not finished
  within the step limit is a fail and enters the cell as :data:`FAIL_MM`
  (docs/architecture.md's
  convention for path cells); its measured mean is kept in the record.
* Two friction layouts (config/sphero_layouts): ``layout1`` starts on the table, ``layout2`` on
  paper, for both tasks; a seed gives the same start pose in both layouts.
* 10 runs per cell (seeds 0–9; the paper's 3 runs are the first three); fixed NODE (its latent
g(e₀): the friction at the start
  location, as latent_inference holds it) against AD-NODE (Phase 2), with the same MPPI preset
  (``sphero_goal`` / ``sphero_path``), noise and warm-up seeds for both.

Every episode runs the graph as ``adnode graph sim_sphero --driver mppi`` starts it — sim_bridge
(the stand-in, lock-step), camera_blob_tracker, state_estimator, texture_labeler,
latent_inference, mppi_planner, each its own process — plus a ``goal_monitor`` that records the
ground truth. With ``hardware`` the ``sphero`` graph runs instead (sphero_driver, camera_driver,
realtime planner) and the monitor records ``/robot/odom``, the camera's estimate; before each
run the user places the robot at the printed start pose and presses Enter.

Node logs go to ``out/eval_sphero/`` (``log_dir``). Raw records go to
``<out>/raw/table4/<model>.jsonl`` (one JSON line per episode; ``resume``
skips the episodes already there: same scenario, seed, step limit, sample count and
checkpoint), trajectories of every run to ``<out>/raw/table4/trajectories/``, the summary in
the other tables' form to ``<out>/table4.md`` and one plot per cell under
``<out>/plots/table4/``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from adnode_ros.control.mppi import MPPISettings
from adnode_ros.control.paths import (
    SPHERO_CIRCLE_RADIUS,
    LapProgress,
    sphero_circle_path,
)
from adnode_ros.control.tasks import goal_distance
from adnode_ros.eval.table_specs import MODEL_LABELS, Cell, TableSpec
from adnode_ros.robots.sphero import DT, TextureLayout, read_layout

TABLE = "table4"
TITLE = ("Table 4: Sphero BOLT stand-in (sim), goal reaching and path tracking on two friction "
         "layouts; error (mm)")
ROBOT = "sphero"
MODELS = ("fixed_node", "adnode_p2")
TASKS = ("goal", "path")
#: Layout files (config/sphero_layouts) and the texture each one's runs start on.
LAYOUTS = ("layout1", "layout2")
START_TEXTURES = ("table", "paper")
#: Runs per cell: seeds 0–9 (the paper's 3 runs are the first three).
RUNS = 10
#: Suffix of the stand-in's scenario names: the third stand-in, which differs from the second
#: (``standin2``: results/table4_standin2.md) only in the Sphero state (the yaw rate added), the
#: command mapping (u_turn relative to the measured heading) and the table edges (a run that
#: leaves the table ends there and is a fail). The first one's records (``table4_<task>_<layout>``,
#: 3 runs) stay in the raw files too; its summary is results/table4_previous_standin.md.
STANDIN_SUFFIX = "standin3"
GOAL = (0.0, 0.0)
#: Goal reaching: control steps per episode (10 s at 15 Hz; the warm-up's M steps included).
GOAL_STEPS = 150
#: Goal starts: |x| in this range (a short end of the table; the side drawn), y in ±GOAL_START_Y,
#: heading uniform; m, rad.
GOAL_START_X = (0.75, 0.95)
GOAL_START_Y = 0.35
#: Path tracking: the planner's reference speed (the sphero_path preset's path_speed, m/s), the
#: lap's step limit (2 × the lap time, as docs/architecture.md's) and the start perturbation (m,
#: rad).
PATH_SPEED = MPPISettings.preset("sphero_path").path_critic.path_speed
PATH_STEPS = math.ceil(2.0 * 2.0 * math.pi * SPHERO_CIRCLE_RADIUS / PATH_SPEED / DT)
PATH_START = (0.0, SPHERO_CIRCLE_RADIUS, math.pi)
PATH_START_JITTER = (0.02, 0.1)
#: A path run that does not finish its lap, and a run of either task that leaves the table,
#: enters its cell as this error (1.0 m, docs/architecture.md's fail).
FAIL_MM = 1000.0
#: Preset and planner task of each task.
PRESETS = {"goal": "sphero_goal", "path": "sphero_path"}
PLANNER_TASKS = {"goal": "goal", "path": "sphero_circle"}
#: ``quick``: one run per cell, short episodes, fewer MPPI samples, a small camera.
QUICK_RUNS = 1
QUICK_STEPS = {"goal": 30, "path": 30}
QUICK_NUM_SAMPLES = 128
QUICK_CAMERA = (320, 240)
CAMERA = (640, 480)
#: Wall seconds one episode may take, start-up included, before it is abandoned (sim).
EPISODE_TIMEOUT_S = 600.0
#: Hardware: wall seconds to wait for the planner to load before the monitor starts.
PLANNER_READY_TIMEOUT_S = 120.0
PLANNER_READY_LOG = "planner for sphero"
LOCKSTEP_WAIT_S = 1.0
WATCH_PERIOD_S = 0.5
#: Seconds of the seed stream of the goal starts (the same start in both layouts).
START_STREAM = 0x7AB4
DEFAULT_OUT = Path("results")
QUICK_OUT = Path("results/quick")
HARDWARE_OUT = Path("results/hardware")
#: The paper's values in eval/paper_reported.yaml.
PAPER_KEY = "sphero_real_world"
PAPER_METRIC = {"goal": "goal_rmse_mm", "path": "path_rmse_mm"}
METRIC = {"goal": "goal_min_distance_mm", "path": "path_mean_distance_mm"}
COLUMN_LABEL = {"goal": "Goal-reaching", "path": "Path-tracking"}
LAYOUT_LABEL = {"layout1": "Layout 1", "layout2": "Layout 2"}


def scenario_name(task: str, layout: str, hardware: bool = False) -> str:
    """Name of a cell's episodes in the raw records: ``table4_goal_layout1_standin3`` on the
    stand-in, ``table4_goal_layout1`` on hardware."""
    return f"{TABLE}_{task}_{layout}" + ("" if hardware else f"_{STANDIN_SUFFIX}")


def scenario_cell(name: str) -> tuple[str, str]:
    """(task, layout) of a scenario name (:func:`scenario_name`)."""
    parts = name.split("_")
    return parts[1], parts[2]


def column(task: str, layout: str) -> str:
    return f"{COLUMN_LABEL[task]} {LAYOUT_LABEL.get(layout, layout)}"


def table_spec(tasks: Sequence[str] = TASKS, layouts: Sequence[str] = LAYOUTS,
               models: Sequence[str] = MODELS, hardware: bool = False) -> TableSpec:
    """Table 4's cells: rows = the models, columns = (task, layout) in the paper's order."""
    cells = []
    for model in models:
        for task in tasks:
            for i, layout in enumerate(layouts):
                cells.append(Cell(MODEL_LABELS[model], column(task, layout),
                                  scenario_name(task, layout, hardware), model, METRIC[task],
                                  (PAPER_KEY, PAPER_METRIC[task], model, i)))
    notes = (
        ("The stand-in is the MuJoCo diff-drive robot driven through the Sphero command mapping "
        "(sim/sphero.py), not a Sphero: these numbers test the pipeline, not the paper's "
        "hardware result. Its second texture model: loose paper slides on the felt (wheel "
        "contact 0.1 against the felt's 0.5) under a stiff firmware speed loop, so on paper the "
        "robot accelerates, turns and stops more slowly; the labels are the assigned "
        "coefficients (table 0.5, paper 0.2). Scenarios *_standin3: u_turn steers relative to "
        "the measured heading (no wind-up), the state carries the yaw rate, and a run that "
        "leaves the table ends there as a fail (the *_standin2 table without these: "
        "results/table4_standin2.md). Layout 1 starts on the table, "
        "Layout 2 on paper; the fixed NODE holds the label at its start location, AD-NODE "
        "(Phase 2) infers it from the last 5 state-action pairs. The first stand-in's 3-run "
        "table (textures as the labelled wheel friction): results/table4_previous_standin.md."),
        (f"Goal: min distance to the table centre over {GOAL_STEPS} steps from a random start "
        f"with |x| in [{GOAL_START_X[0]}, {GOAL_START_X[1]}] m, |y| <= {GOAL_START_Y} m (the "
        f"same start in both layouts). Path: mean distance to the closest point of the "
        f"{SPHERO_CIRCLE_RADIUS} m circle over one lap from its top (perturbed by "
        f"±{PATH_START_JITTER[0]} m, ±{PATH_START_JITTER[1]} rad), at most {PATH_STEPS} "
        f"steps; an unfinished lap is a fail and enters as {FAIL_MM:.0f} mm, as does a run "
        "of either task that leaves the table. The paper reports both as 'RMSE (mm)'."),
    )
    return TableSpec(TABLE, TITLE, tuple(cells), notes)


# -- starts and metrics ---------------------------------------------------------------------
def start_pose(task: str, seed: int, layout: TextureLayout | None = None,
               texture: str = "") -> np.ndarray:
    """The start [x, y, θ] (m, rad) of run ``seed`` of ``task`` (the same in both layouts);
    with ``layout``, ValueError unless it lies on ``texture`` there."""
    rng = np.random.default_rng([int(seed), START_STREAM, TASKS.index(task)])
    if task == "goal":
        side = 1.0 if rng.random() < 0.5 else -1.0
        pose = np.array([side * rng.uniform(*GOAL_START_X),
                         rng.uniform(-GOAL_START_Y, GOAL_START_Y), rng.uniform(-math.pi, math.pi)])
    else:
        dxy, dth = PATH_START_JITTER
        pose = np.array(PATH_START) + np.array([rng.uniform(-dxy, dxy), rng.uniform(-dxy, dxy),
                                                rng.uniform(-dth, dth)])
    if layout is not None and layout.texture_at(pose[:2]) != texture:
        raise ValueError(f"layout {layout.name}: the {task} start "
                         f"{np.round(pose[:2], 3).tolist()} of seed {seed} lies on "
                         f"{layout.texture_at(pose[:2])}, not {texture} (Table 4 starts "
                         f"layout 1 on {START_TEXTURES[0]}, layout 2 on {START_TEXTURES[1]})")
    return pose


def goal_metrics(states: np.ndarray, goal: Sequence[float] = GOAL) -> dict[str, Any]:
    """Goal reaching from states [T, nx]: min and final distance to ``goal`` (mm)."""
    d = goal_distance(states, goal)
    return {"min_distance_mm": 1e3 * float(np.min(d)), "final_distance_mm": 1e3 * float(d[-1]),
            "min_distance_step": int(np.argmin(d))}


def path_metrics(states: np.ndarray) -> dict[str, Any]:
    """Path tracking from states [T, nx]: the mean distance to the circle's closest point (mm)
    over the lap (until the progress reaches its length; every state when it never does)."""
    path = sphero_circle_path()
    progress = LapProgress(path, states[0, :2])
    end = len(states)
    for k in range(1, len(states)):
        progress.update(states[k, :2])
        if progress.complete:
            end = k + 1
            break
    _, d = path.closest(states[:end, :2])
    return {"mean_distance_mm": 1e3 * float(np.mean(d)), "lap_complete": bool(progress.complete),
            "lap_steps": end - 1, "progress_m": round(float(progress.progress), 4)}


def left_table(states: np.ndarray, layout: TextureLayout) -> dict[str, Any]:
    """Whether (and at which step) the positions of states [T, nx] left ``layout``'s table."""
    off = ~np.asarray(layout.on_table(states[:, :2]), dtype=bool)
    return {"left_table": bool(off.any()),
            "left_table_step": int(np.argmax(off)) if off.any() else None}


def path_failed(record: dict[str, Any]) -> bool:
    """Whether a path record is a fail: its lap unfinished, where a lap is asked for (not in a
    ``quick`` run, whose episodes are too short for one)."""
    return not record["lap_complete"] and record.get("lap_required", True)


def metric_value(task: str, record: dict[str, Any]) -> float:
    """A record's value in its cell (mm): a run that left the table and a failed lap count as
    :data:`FAIL_MM`."""
    if record.get("left_table"):
        return FAIL_MM
    if task == "goal":
        return float(record["min_distance_mm"])
    return FAIL_MM if path_failed(record) else float(record["mean_distance_mm"])


# -- options --------------------------------------------------------------------------------
@dataclass(frozen=True)
class Table4Options:
    """What to run: runs per cell (None = :data:`RUNS`, 1 with ``quick``), resume, quick,
    hardware (the real robot over the ``sphero`` graph), the layout files (on hardware: your
    table's hand-labelled layouts 1 and 2), tasks and models, the camera size (stand-in) and
    the toy name (hardware)."""

    runs: int | None = None
    resume: bool = False
    quick: bool = False
    hardware: bool = False
    layouts: tuple[str, ...] = LAYOUTS
    tasks: tuple[str, ...] = TASKS
    models: tuple[str, ...] = MODELS
    camera: tuple[int, int] | None = None
    toy_name: str = ""
    progress: bool = True
    env: dict[str, str] = field(default_factory=dict)
    #: Node logs of every episode go to <log_dir>/<scenario>/<model>_seed<k>/.
    log_dir: str = "out/eval_sphero"
    #: Further params files per node, read after the graph's own (graph.start_graph).
    params_files: dict[str, list[str]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if len(self.layouts) != len(LAYOUTS):
            raise ValueError(f"Table 4 has two layouts (start on table, start on paper); got "
                             f"{list(self.layouts)}")
        for name, values, allowed in (("task", self.tasks, TASKS),
                                      ("model", self.models, MODELS)):
            bad = [v for v in values if v not in allowed]
            if bad or not values:
                raise ValueError(f"unknown {name}(s) {bad or values}; choose from "
                                 f"{', '.join(allowed)}")
        if self.runs is not None and self.runs < 1:
            raise ValueError(f"runs must be >= 1, got {self.runs}")

    @property
    def seeds(self) -> tuple[int, ...]:
        return tuple(range(self.runs or (QUICK_RUNS if self.quick else RUNS)))

    def step_limit(self, task: str) -> int:
        full = GOAL_STEPS if task == "goal" else PATH_STEPS
        return min(full, QUICK_STEPS[task]) if self.quick else full

    def settings(self, task: str) -> MPPISettings:
        """The planner's MPPI settings for ``task`` (the same for both models)."""
        s = MPPISettings.preset(PRESETS[task])
        if self.quick:
            s = MPPISettings.preset(PRESETS[task], num_samples=min(s.num_samples,
                                                                   QUICK_NUM_SAMPLES))
        return s

    @property
    def camera_size(self) -> tuple[int, int]:
        return self.camera or (QUICK_CAMERA if self.quick else CAMERA)

    @property
    def out_default(self) -> Path:
        return HARDWARE_OUT if self.hardware else (QUICK_OUT if self.quick else DEFAULT_OUT)


@dataclass(frozen=True)
class Episode:
    """One run to do: task, layout (index and file), model, seed, start pose [x, y, θ]."""

    task: str
    layout_index: int
    layout: str
    model: str
    seed: int
    start: np.ndarray
    hardware: bool = False

    @property
    def scenario(self) -> str:
        return scenario_name(self.task, LAYOUTS[self.layout_index], self.hardware)


@dataclass(frozen=True)
class EpisodeRun:
    """What the graph produced for one episode: states [T, nx] (ground truth, or /robot/odom on
    hardware), their stamps [T] (ns), the planner's per-step compute times (ms) and effective
    sample sizes (planned steps), exit codes and the wall time (s, start-up included)."""

    states: np.ndarray
    stamps_ns: np.ndarray
    planner_compute_ms: np.ndarray
    exit_codes: dict[str, int]
    wall_s: float
    effective_samples: np.ndarray = field(default_factory=lambda: np.zeros(0))


# -- one episode through the graph ------------------------------------------------------------
def planner_params(settings: MPPISettings) -> dict[str, Any]:
    """The MPPI settings as ``-p`` overrides of mppi_planner (empty lists left to the params
    file: a ``-p`` empty list has no element type)."""
    return {k: v for k, v in settings.as_params().items() if v != []}


def graph_overrides(episode: Episode, model_dir: Path, settings: MPPISettings, steps: int,
                    options: Table4Options) -> dict[str, dict[str, Any]]:
    """Parameter overrides of the graph's nodes for ``episode`` (sim or hardware)."""
    x, y, th = (float(v) for v in episode.start)
    planner = {**planner_params(settings), "model_path": str(model_dir),
               "task": PLANNER_TASKS[episode.task], "warmup_seed": episode.seed,
               "seed": episode.seed}
    overrides: dict[str, dict[str, Any]] = {
        "texture_labeler": {"layout": episode.layout},
        "latent_inference": {"model_path": str(model_dir)},
        "mppi_planner": planner,
    }
    if options.hardware:
        planner["mode"] = "realtime"
        if options.toy_name:
            overrides["sphero_driver"] = {"toy_name": options.toy_name}
        return overrides
    from adnode_ros.graph import BRIDGE_WAITS
    width, height = options.camera_size
    overrides["sim_bridge"] = {
        "layout": episode.layout, "random_start": False, "seed": episode.seed,
        "initial_state": [x, y, math.cos(th), math.sin(th), 0.0, 0.0, 0.0],
        "end_off_table": True,
        "episode_steps": steps, "episodes": 1, "lockstep_wait_s": LOCKSTEP_WAIT_S,
        "camera_width": width, "camera_height": height,
        "wait_for_subscribers": [*BRIDGE_WAITS, "goal_monitor"]}   # it sees the first state
    planner["lockstep_wait_s"] = LOCKSTEP_WAIT_S
    return overrides


def _log_tail(path: Path | None) -> str:
    if path is None or not path.is_file():
        return ""
    lines = path.read_text(errors="replace").strip().splitlines()
    return lines[-1] if lines else ""


def _wait_for_log(path: Path, text: str, graph: list, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if path.is_file() and text in path.read_text(errors="replace"):
            return
        dead = next((p for p in graph if p.proc.poll() is not None), None)
        if dead is not None:
            raise RuntimeError(f"{dead.node} exited with {dead.proc.returncode}: "
                               f"{_log_tail(dead.log_path)} (log {dead.log_path})")
        time.sleep(WATCH_PERIOD_S)
    raise RuntimeError(f"{path.name} did not say {text!r} within {timeout_s:.0f} s")


def run_graph_episode(episode: Episode, model_dir: Path, settings: MPPISettings, steps: int,
                      options: Table4Options, log_dir: Path) -> EpisodeRun:
    """Run one episode through the graph (module docstring) and return what the monitor
    recorded. Raises RuntimeError when a node fails or the episode does not end in time."""
    from adnode_ros.graph import graph_env, start_graph, stop_graph, wait_for_monitor
    from adnode_ros.launching import NodeProcess, log_of

    log_dir.mkdir(parents=True, exist_ok=True)
    record = log_dir / "monitor.npz"
    record.unlink(missing_ok=True)
    env = graph_env(options.env)
    table = read_layout(episode.layout).table
    monitor_params = {"robot": ROBOT, "goal": list(GOAL), "tolerance_m": 0.0,
                      "max_steps": steps, "record_path": str(record),
                      "topic": "/robot/odom" if options.hardware else "/sim/ground_truth",
                      "bounds": [table.x_min, table.x_max, table.y_min, table.y_max]}
    began = time.monotonic()
    overrides = graph_overrides(episode, model_dir, settings, steps, options)
    processes: list = []
    monitor = None
    try:
        if options.hardware:
            processes = start_graph("sphero", log_dir, overrides, env=env, driver="mppi",
                                    params_files=options.params_files)
            _wait_for_log(log_of(processes, "mppi_planner"), PLANNER_READY_LOG, processes,
                          PLANNER_READY_TIMEOUT_S)
            monitor = NodeProcess("goal_monitor", monitor_params, log_dir=log_dir, env=env)
        else:   # the monitor first: it must see the episode's first lock-step state
            monitor = NodeProcess("goal_monitor", monitor_params, log_dir=log_dir, env=env)
            processes = start_graph("sim_sphero", log_dir, overrides, env=env, driver="mppi",
                                    params_files=options.params_files)
        code = wait_for_monitor(monitor, processes, began + EPISODE_TIMEOUT_S, "the episode")
    except BaseException:
        stop_graph([p for p in (monitor, *processes) if p is not None])
        raise
    codes = {"goal_monitor": code, **stop_graph(processes)}
    if code != 0 or not record.exists():
        raise RuntimeError(f"goal_monitor exited {code} without a record: "
                           f"{_log_tail(monitor.log_path)} (logs in {log_dir})")
    with np.load(record) as run:
        states = run["states_0"]
        stamps = run["stamps_ns_0"]
        compute = run["planner_compute_ms"]
        ess = run["planner_effective_samples"]
    # the monitor's record is complete; a node slow to exit after it (SIGKILL after
    # graph.STOP_TIMEOUT_S on a loaded machine) is reported with the record, not fatal
    return EpisodeRun(states, stamps, compute, codes, time.monotonic() - began, ess)
