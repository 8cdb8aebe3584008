"""Table 4's episodes in-process: the Sphero stand-in on ground-truth states through the
graph's loop cores (the planner node's ``PlannerCore``, the latent node's ``LatentCore``), with
Table 4's starts, step limits, presets, warm-up and MPPI seeds and the table edge.

What ``adnode eval sphero`` runs through the ROS graph (camera, tracker, estimator, texture
labeler, one process per node) takes about 48 s an episode; this loop takes a few, so presets and
models are chosen here and the graph table is run once at the end (docs/sphero.md). It differs
from the graph in what the cores see: the true state (not the camera's estimate) and the label
of the texture under the true position. Each planned step's MPPI effective sample size is kept.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from adnode_ros.control.mppi import MPPISettings
from adnode_ros.control.tasks import make_critic
from adnode_ros.dynamics import DynamicsModel
from adnode_ros.eval import table4
from adnode_ros.eval.episode import EpisodeRunner
from adnode_ros.eval.scenario import Scenario
from adnode_ros.robots.sphero import SPEC, read_layout, state_from_pose_velocity
from adnode_ros.sim.sphero import SpheroSim

#: Start states precomputed per seed (seeds beyond it are refused).
MAX_SEEDS = 64


class TableEdgeMonitor:
    """Ends an episode when the robot's centre leaves the table; records nothing else (the
    Table 4 metrics are computed from the states)."""

    def __init__(self, layout) -> None:
        self.layout = layout
        self.left_at: int | None = None

    def update(self, step: int, state: np.ndarray) -> bool:
        if self.left_at is None and not bool(self.layout.on_table(state[:2])):
            self.left_at = step
        return self.left_at is not None

    def result(self) -> dict:
        return {"left_table": self.left_at is not None, "left_table_step": self.left_at}


@dataclass(frozen=True)
class SpheroEpisode:
    """One in-process Table 4 episode: states [T, 7], actions [T−1, 2], the effective sample
    size of each planned step, the step the robot left the table at (None: it stayed) and
    the cell's score (mm; Table 4's rule, a fail = ``table4.FAIL_MM``)."""

    states: np.ndarray
    actions: np.ndarray
    effective_samples: np.ndarray
    left_table_step: int | None
    metrics: dict
    score_mm: float


def table4_scenario(task: str, layout: str, settings: MPPISettings, model: DynamicsModel,
                    steps: int | None = None) -> Scenario:
    """A Scenario holding a Table 4 cell's starts (seed s at index s), step limit and preset
    (the warm-up is the latent core's, as in the graph)."""
    starts = [state_from_pose_velocity(*table4.start_pose(task, s)[:3], 0.0, 0.0).tolist()
              for s in range(MAX_SEEDS)]
    limit = steps or (table4.GOAL_STEPS if task == "goal" else table4.PATH_STEPS)
    return Scenario(name=f"inprocess_{table4.scenario_name(task, layout)}", robot=SPEC.name,
                    task=task, planner_file=Path(f"mppi_{table4.PRESETS[task]}.yaml"),
                    settings=settings,
                    starts="explicit", start_options={"states": starts},
                    seeds=tuple(range(table4.RUNS)), step_limit=limit,
                    source=f"table4 {task} {layout} (in-process)", goal=table4.GOAL)


class SpheroEpisodeRunner(EpisodeRunner):
    """Runs Table 4 episodes of one cell in-process (module docstring).

    Args:
        task: ``goal`` or ``path``.  layout: ``layout1`` / ``layout2`` (or a layout file).
        model: a Sphero dynamics model.  settings: the planner preset (default Table 4's).
        steps: step limit (default Table 4's).
    """

    def __init__(self, task: str, layout: str, model: DynamicsModel,
                 settings: MPPISettings | None = None, steps: int | None = None) -> None:
        if task not in table4.TASKS:
            raise ValueError(f"task must be one of {', '.join(table4.TASKS)}, got {task!r}")
        self.task = task
        self.layout = read_layout(layout)
        settings = settings or MPPISettings.preset(table4.PRESETS[task])
        super().__init__(table4_scenario(task, layout, settings, model, steps), model,
                         settings, sim=SpheroSim(self.layout))

    def _critic(self):
        return make_critic(self.settings, table4.PLANNER_TASKS[self.task], table4.GOAL)

    def _monitor(self) -> TableEdgeMonitor:
        return TableEdgeMonitor(self.layout)

    @torch.no_grad()
    def episode(self, seed: int) -> SpheroEpisode:
        """One episode of ``seed`` (its start, MPPI noise and warm-up streams as in the
        graph), to the step limit or the table's edge."""
        if not 0 <= seed < MAX_SEEDS:
            raise ValueError(f"seed must be in [0, {MAX_SEEDS}), got {seed}")
        run = self.run(seed, record=True)
        states = run.states
        metrics = table4.goal_metrics(states) if self.task == "goal" else \
            table4.path_metrics(states)
        metrics.update(table4.left_table(states, self.layout))   # the graph table's rule
        return SpheroEpisode(states, run.actions, run.effective_samples,
                             metrics["left_table_step"], metrics,
                             table4.metric_value(self.task, metrics))
