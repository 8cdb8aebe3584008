"""The tasks the loop plans for, in one place: which robots run each, how many goal values it
takes, the task -> critic map (:func:`make_critic`, the planner node, the evaluation harness and
the planner benchmark all use it) and the goal-success rule (:func:`goal_distance`,
:func:`goal_reached`: the evaluation's metrics, Table 4 and the ``goal_monitor`` node).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from adnode_ros.control.mppi import (
    Critic,
    GoalCritic,
    MPPISettings,
    MSDCritic,
    PathCritic,
    QuadrotorCritic,
)
from adnode_ros.control.mppi.critics import PositionReference
from adnode_ros.control.paths import (
    CircleReference,
    HoverReference,
    PolylinePath,
    sphero_circle_path,
    stadium_path,
    waypoint_path,
)

#: Task name -> the robots it runs on (``sphero_circle``: the Sphero's Table 4 circle,
#: control/paths.sphero_circle_path).
TASK_ROBOTS = {"goal": ("diffdrive", "sphero"), "stadium": ("diffdrive",),
               "path": ("diffdrive", "sphero"), "sphero_circle": ("sphero",),
               "hover": ("quadrotor",), "circle": ("quadrotor",), "msd_goal": ("msd",)}
#: Task name -> number of goal values it reads (0: the task has no goal).
GOAL_SIZES = {"goal": 2, "stadium": 0, "path": 0, "sphero_circle": 0, "hover": 3, "circle": 0,
              "msd_goal": 1}


#: Robot -> the task a /goal_pose sets and the goal components it reads from the pose.
GOAL_POSE_TASKS = {"diffdrive": ("goal", 2), "sphero": ("goal", 2), "quadrotor": ("hover", 3),
                   "msd": ("msd_goal", 1)}


def goal_pose_task(robot: str, position: Sequence[float]) -> tuple[str, tuple[float, ...]]:
    """(task, goal) a goal pose at ``position`` [x, y, z] sets on ``robot``."""
    task, size = GOAL_POSE_TASKS[robot]
    return task, tuple(float(v) for v in position[:size])


def make_critic(settings: MPPISettings, task: str, goal: Sequence[float] = (),
                path: PolylinePath | np.ndarray | None = None,
                reference: PositionReference | None = None) -> Critic:
    """The cost of ``task`` with the weights of ``settings``.

    Args:
        task: a key of :data:`TASK_ROBOTS`; it must run on ``settings.robot``.
        goal: goal [x, y] (goal), [x, y, z] (hover) or [x] (msd_goal), m; empty = zeros.
        path: the reference of ``path``: a :class:`PolylinePath`, or its vertices [P, 2] (m),
            closed when the last equals the first (a /plan message).
        reference: p_ref(t) of ``circle`` (default: the paper's circle); ``hover`` holds
            ``goal``.
    """
    if settings.robot not in TASK_ROBOTS.get(task, ()):
        raise ValueError(f"task {task!r} does not run on {settings.robot} (tasks: "
                         + ", ".join(t for t, r in TASK_ROBOTS.items() if settings.robot in r)
                         + ")")
    goal = tuple(goal) or (0.0,) * GOAL_SIZES[task]
    if task == "goal":
        return GoalCritic.from_settings(settings, goal)
    if task == "stadium":
        return PathCritic.from_settings(settings, stadium_path())
    if task == "sphero_circle":
        return PathCritic.from_settings(settings, sphero_circle_path())
    if task == "path":
        if path is None:
            raise ValueError("task path needs a path (waypoints, e.g. a /plan message)")
        if not isinstance(path, PolylinePath):
            pts = np.asarray(path, dtype=float)
            closed = len(pts) > 2 and np.allclose(pts[0], pts[-1])
            path = waypoint_path(pts[:-1] if closed else pts, closed=closed)
        return PathCritic.from_settings(settings, path)
    if task == "hover":
        return QuadrotorCritic.from_settings(settings, HoverReference(goal))
    if task == "circle":
        return QuadrotorCritic.from_settings(settings, reference or CircleReference())
    return MSDCritic.from_settings(settings, float(goal[0]))


def goal_distance(states: np.ndarray, goal: Sequence[float]) -> np.ndarray | float:
    """Distance (m) of the position of ``states`` ([nx] or [T, nx]: the leading len(goal)
    components) to ``goal``."""
    g = np.asarray(goal, dtype=float)
    d = np.asarray(states, dtype=float)[..., :len(g)] - g
    dist = np.hypot(d[..., 0], d[..., 1]) if len(g) == 2 else np.linalg.norm(d, axis=-1)
    return float(dist) if np.ndim(dist) == 0 else dist


def goal_reached(distance: float, tolerance_m: float) -> bool:
    """The goal-success rule: within ``tolerance_m`` (m) of the goal; a tolerance of 0 is never
    reached (the run goes to its step limit)."""
    return tolerance_m > 0.0 and distance <= tolerance_m
