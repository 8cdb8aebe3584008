"""``adnode demo``: the full diff-drive graph closing the loop in lock-step.

sim_bridge (MuJoCo, radial friction field, 640×480 overhead camera at 50 fps) →
camera_blob_tracker → state_estimator → latent_inference (AD-NODE Phase 2: z̃ from the last M
state-action pairs) → mppi_planner → /cmd_vel → sim_bridge, every node its own process
(graph.py), plus bag_recorder and a goal_monitor that decides the run from ground truth. The
demo prints the outcome and the per-step timings, and writes the bag and a trajectory PNG.

:func:`run_goal_episode` is one such goal run; the system tests use it too.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from adnode_ros.control.tasks import goal_distance
from adnode_ros.graph import BRIDGE_WAITS, graph_env, start_graph, stop_graph, wait_for_monitor
from adnode_ros.launching import NodeProcess
from adnode_ros.robots import get_robot

#: (x, y, θ) of the demo's start: the right boundary, facing the goal's side at an angle.
DEMO_START = (1.0, 0.5, math.pi / 2)
DEMO_MODEL = "models/diffdrive/adnode_p2"
GOAL = (0.0, 0.0)
GOAL_TOLERANCE_M = 0.01
STEP_LIMIT = 150
#: The README's claim for the shipped model from DEMO_START: within GOAL_TOLERANCE_M by this
#: step, on any x86-64 CPU (measured: step 93 on an Intel Xeon; 96 on an AMD EPYC, 97 there
#: with torch's generic kernels, 95 with MKL_CBWR=COMPATIBLE). The demo exits 1 beyond it.
BOUND_STEPS = 120
#: Wall seconds a goal run may take (start-up included) before it is abandoned.
RUN_TIMEOUT_S = 600.0
#: The bridge's lock-step re-publish period in the demo, wall s (the planner's watchdog: 2×).
LOCKSTEP_WAIT_S = 1.0


@dataclass(frozen=True)
class GoalRun:
    """The outcome of one goal run.

    Attributes:
        states: ground-truth states [T, nx] of the episode, one per step.
        stamps_ns: their stamps [T] (sim time, ns).
        reached_step: the first step within the tolerance, −1 if none ≤ the step limit.
        closest_m: the smallest distance to the goal, m.
        planner_compute_ms, planner_odom_to_cmd_ms: the planner's per-step timings [steps].
        exit_codes: each node process's exit code.
        wall_s: wall time of the whole run (start-up and shut-down included), s.
    """

    states: np.ndarray
    stamps_ns: np.ndarray
    reached_step: int
    closest_m: float
    planner_compute_ms: np.ndarray
    planner_odom_to_cmd_ms: np.ndarray
    exit_codes: dict[str, int]
    wall_s: float

    @property
    def reached(self) -> bool:
        return self.reached_step >= 0


def run_goal_episode(start: tuple[float, float, float], out_dir: Path, model: str = DEMO_MODEL,
                     field: str = "radial", seed: int = 0, steps: int = STEP_LIMIT,
                     bag: Path | None = None, bridge: dict | None = None,
                     env: dict[str, str] | None = None,
                     timeout_s: float = RUN_TIMEOUT_S, view: int | None = None) -> GoalRun:
    """One lock-step goal run of the diff-drive graph from pose ``start`` (x, y, θ).

    Args:
        out_dir: node logs and the monitor's record go here.
        model: checkpoint directory for latent_inference and mppi_planner.
        field, seed: the bridge's friction field and seed (also the warm-up seed).
        steps: step limit of the episode.
        bag: record the graph's topics (config/bag_recorder.yaml) into this bag folder.
        bridge: further sim_bridge parameters (e.g. camera size).
        env: environment additions (ROS_DOMAIN_ID, …) for every process.
        view: serve the run live on this port (graph.start_graph's ``view``).
    Raises RuntimeError when a node exits early or the monitor does not decide the run
    within ``timeout_s``.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    record = out_dir / "goal_run.npz"
    record.unlink(missing_ok=True)
    overrides = {
        "sim_bridge": {"field": field, "seed": seed,
                       "initial_state": [float(v) for v in start] + [0.0, 0.0, 0.0],
                       "episode_steps": steps, "episodes": 1, "lockstep_wait_s": LOCKSTEP_WAIT_S,
                       "wait_for_subscribers": [*BRIDGE_WAITS, "goal_monitor"], **(bridge or {})},
        "latent_inference": {"model_path": model},
        "mppi_planner": {"model_path": model, "warmup_seed": seed, "task": "goal",
                         "goal": list(GOAL), "lockstep_wait_s": LOCKSTEP_WAIT_S},
    }
    if bag is not None:
        overrides["bag_recorder"] = {"output": str(bag)}
    began = time.monotonic()
    env = graph_env(env)
    monitor = NodeProcess("goal_monitor", {"goal": list(GOAL), "tolerance_m": GOAL_TOLERANCE_M,
                                           "max_steps": steps, "record_path": str(record)},
                          log_dir=out_dir, env=env)
    processes = []
    try:
        processes = start_graph("sim_diffdrive", out_dir, overrides, record=bag is not None,
                                env=env, view=view)
        monitor_rc = wait_for_monitor(monitor, processes, began + timeout_s)
    except BaseException:
        stop_graph([monitor, *processes])
        raise
    codes = {"goal_monitor": monitor_rc, **stop_graph(processes)}
    if monitor_rc != 0 or not record.exists():
        raise RuntimeError(f"goal_monitor exited {monitor_rc} without a record; logs in "
                           f"{out_dir}")
    run = np.load(record)
    states = run["states_0"]
    closest = float(np.min(goal_distance(states, GOAL)))
    return GoalRun(states=states, stamps_ns=run["stamps_ns_0"],
                   reached_step=int(run["reached_step"][0]), closest_m=closest,
                   planner_compute_ms=run["planner_compute_ms"],
                   planner_odom_to_cmd_ms=run["planner_odom_to_cmd_ms"], exit_codes=codes,
                   wall_s=time.monotonic() - began)


def run_demo(out_dir: Path, steps: int = STEP_LIMIT, field: str = "radial", seed: int = 0,
             model: str = DEMO_MODEL, bound_steps: int = BOUND_STEPS,
             view: int | None = None) -> int:
    """Run the demo; writes ``out_dir/demo_trajectory.png`` and the bag ``out_dir/bag``;
    returns 0 when the graph ran, every node exited cleanly and the robot came within
    GOAL_TOLERANCE_M of the goal by step ``bound_steps`` (0: any step within ``steps``),
    1 otherwise. With ``view`` (a port) the run is served live (``adnode graph --view``)."""
    if bound_steps < 0 or steps < 1:
        raise ValueError(f"--steps must be >= 1 and --bound-steps >= 0, got {steps}, "
                         f"{bound_steps}")
    from adnode_ros.sim.friction_fields import make_field
    from adnode_ros.sim.plotting import plot_trajectory

    bag = out_dir / "bag"
    if bag.exists():
        raise ValueError(f"{bag} exists; remove it or choose another --out")
    try:
        run = run_goal_episode(DEMO_START, out_dir, model=model, field=field, seed=seed,
                               steps=steps, bag=bag, view=view)
    except RuntimeError as exc:
        print(f"demo failed: {exc}")
        return 1
    spec = get_robot("diffdrive")
    outcome = (f"reached the goal (within {GOAL_TOLERANCE_M * 1e3:.0f} mm) at step "
               f"{run.reached_step}" if run.reached else
               f"did not reach the goal in {steps} steps; closest {run.closest_m * 1e3:.1f} mm")
    png = plot_trajectory(run.states, spec, out_dir / "demo_trajectory.png",
                          field=make_field(field),
                          title=f"AD-NODE + MPPI through the ROS graph, {field} field\n{outcome}")
    clean = all(c == 0 for c in run.exit_codes.values())
    print(f"demo: {Path(model).name} from {DEMO_START[:2]} m, θ {DEMO_START[2]:.2f} rad: "
          f"{outcome}")
    compute, latency = run.planner_compute_ms, run.planner_odom_to_cmd_ms
    if len(compute) and len(latency):
        print(f"demo: {len(run.states) - 1} lock-step steps in {run.wall_s:.1f} s wall "
              f"(start-up included); planner per step: compute {np.median(compute):.1f} ms "
              f"median / {np.max(compute):.1f} max, odometry -> command "
              f"{np.median(latency):.1f} ms median")
    print(f"demo: nodes exited {'cleanly' if clean else run.exit_codes}; bag {bag}; "
          f"plot {png}; logs {out_dir}")
    bound = min(bound_steps or steps, steps)
    within = run.reached and run.reached_step <= bound
    print(f"demo: {'within' if within else 'MISSED'} the bound: {GOAL_TOLERANCE_M * 1e3:.0f} mm "
          f"by step {bound}")
    return 0 if clean and within else 1
