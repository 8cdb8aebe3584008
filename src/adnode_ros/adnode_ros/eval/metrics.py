"""Task metrics on ground-truth states, one monitor per task (docs/architecture.md "Task
geometry").

A monitor sees the episode's states in order: ``update(step, state) -> done`` with step 0 the
start state and step k the state after the k-th applied action (warm-up included); ``done``
ends the episode early (goal reached, lap finished). ``result()`` gives the metrics as a flat
dict of JSON numbers / booleans. :func:`evaluate_trajectory` runs a monitor over a recorded or
hand-made trajectory, so the accounting is tested without a simulator.

* :class:`GoalMonitor` — diff-drive goal reaching: success = within ``tolerance_m`` of the
  goal at any step ≤ the step limit.
* :class:`PathMonitor` — path RMSE over one lap: RMS of the closest-point distance over the
  states from the start to the step where :class:`~adnode_ros.control.paths.LapProgress`
  reaches the path length (progress searched near the last projection, so a path that crosses
  itself is followed along the branch being driven; on the stadium and the Sphero circle the
  numbers are those of the whole-path closest point); an unfinished lap is a fail and enters
  as ``fail_rmse_m``.
* :class:`MSDMonitor` — mass-spring-damper: RMS of x − x_goal (mm) and ẋ (mm/s) from the first
  step with |x − x_goal| ≤ tol and |ẋ| ≤ vel_tol to the last step.
* :class:`QuadrotorMonitor` — RMS position error to p_ref(t) over the last ``window_s``
  (hover) or after the first ``window_s`` (circle).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Protocol

import numpy as np

from adnode_ros.control.paths import LapProgress, PolylinePath
from adnode_ros.control.tasks import goal_distance, goal_reached

MM_PER_M = 1000.0


class Monitor(Protocol):
    """What the episode runner feeds the states to."""

    def update(self, step: int, state: np.ndarray) -> bool:
        """Observe the state [nx] at ``step``; True ends the episode."""
        ...

    def result(self) -> dict[str, Any]:
        """The episode's metrics."""
        ...


class GoalMonitor:
    """Diff-drive goal reaching (module docstring). ``goal`` [2] (m)."""

    def __init__(self, goal: Sequence[float], tolerance_m: float) -> None:
        self.goal = np.asarray(goal, dtype=float)
        self.tolerance_m = tolerance_m
        self.success = False
        self.steps_to_goal: int | None = None
        self.min_distance = np.inf
        self.final_distance = np.inf

    def update(self, step: int, state: np.ndarray) -> bool:
        dist = goal_distance(state, self.goal)
        self.min_distance = min(self.min_distance, dist)
        self.final_distance = dist
        if goal_reached(dist, self.tolerance_m) and not self.success:
            self.success, self.steps_to_goal = True, step
        return self.success

    def result(self) -> dict[str, Any]:
        return {"success": self.success, "steps_to_goal": self.steps_to_goal,
                "min_distance_m": self.min_distance, "final_distance_m": self.final_distance}


class PathMonitor:
    """Path tracking over one lap (module docstring)."""

    def __init__(self, path: PolylinePath, fail_rmse_m: float) -> None:
        self.path = path
        self.fail_rmse_m = fail_rmse_m
        self._lap: LapProgress | None = None
        self._sq_sum = 0.0
        self._count = 0
        self.lap_steps: int | None = None

    def update(self, step: int, state: np.ndarray) -> bool:
        xy = np.asarray(state[:2], dtype=float)
        if self._lap is None:
            self._lap = LapProgress(self.path, xy)
        else:
            self._lap.update(xy)
        dist = float(self.path.closest(xy)[1])
        self._sq_sum += dist ** 2
        self._count += 1
        if self._lap.complete:
            self.lap_steps = step
        return self._lap.complete

    def result(self) -> dict[str, Any]:
        complete = self.lap_steps is not None
        driven = float(np.sqrt(self._sq_sum / max(self._count, 1)))
        return {"lap_complete": complete, "rmse_m": driven if complete else self.fail_rmse_m,
                "driven_rmse_m": driven, "lap_steps": self.lap_steps,
                "progress_m": self._lap.progress if self._lap else 0.0}


class MSDMonitor:
    """Mass-spring-damper error after reaching the goal (module docstring)."""

    def __init__(self, goal: float, tolerance_m: float, velocity_tolerance_m_s: float) -> None:
        self.goal = float(goal)
        self.tolerance_m = tolerance_m
        self.velocity_tolerance_m_s = velocity_tolerance_m_s
        self.goal_step: int | None = None
        self._errors: list[tuple[float, float]] = []

    def update(self, step: int, state: np.ndarray) -> bool:
        err_x, v = float(state[0]) - self.goal, float(state[1])
        if self.goal_step is None and abs(err_x) <= self.tolerance_m and \
                abs(v) <= self.velocity_tolerance_m_s:
            self.goal_step = step
        if self.goal_step is not None:
            self._errors.append((err_x, v))
        return False

    def result(self) -> dict[str, Any]:
        met = self.goal_step is not None
        if met:
            rms = np.sqrt(np.mean(np.square(self._errors), axis=0)) * MM_PER_M
        else:
            rms = (float("nan"), float("nan"))
        return {"goal_met": met, "goal_step": self.goal_step,
                "position_rmse_mm": float(rms[0]), "velocity_rmse_mm_s": float(rms[1])}


class QuadrotorMonitor:
    """RMS position error to ``reference`` (``position(t [K]) -> [K, 3]``) over steps with
    t ≥ ``t_from`` (s) and t ≤ ``t_to`` (s); ``dt`` the control period (s)."""

    def __init__(self, reference, dt: float, t_from: float, t_to: float) -> None:
        self.reference = reference
        self.dt = dt
        self.t_from, self.t_to = t_from, t_to
        self._sq: list[float] = []

    def update(self, step: int, state: np.ndarray) -> bool:
        t = step * self.dt
        if self.t_from - 1e-9 <= t <= self.t_to + 1e-9:
            ref = self.reference.position(np.array([t]))[0]
            self._sq.append(float(np.sum((state[:3] - ref) ** 2)))
        return False

    def result(self) -> dict[str, Any]:
        rmse = float(np.sqrt(np.mean(self._sq))) if self._sq else float("nan")
        return {"rmse_m": rmse, "window_steps": len(self._sq)}


def evaluate_trajectory(monitor: Monitor, states: np.ndarray) -> dict[str, Any]:
    """Feed ``states`` [T+1, nx] (row k = step k) to ``monitor`` until it says done; returns
    its result plus ``steps`` (the last step fed)."""
    step = 0
    for step, state in enumerate(np.asarray(states, dtype=float)):
        if monitor.update(step, state):
            break
    return {**monitor.result(), "steps": step}
