"""goal_monitor: watches /sim/ground_truth (or ``topic``) for a goal run and exits when it is
decided.

Records every new ground-truth stamp of the current episode (a stamp gap > 3·dt starts the
next one; repeated stamps are lock-step re-publishes), decides each episode as success (the
position within ``tolerance_m`` of ``goal`` at a step ≤ ``max_steps``) or failure (step
``max_steps`` passed), writes ``record_path`` (.npz: per episode ``stamps_ns_<e>``,
``states_<e>``; ``reached_step`` [episodes], −1 where not reached; and the planner's per-step
values from /diagnostics: ``planner_compute_ms``, ``planner_odom_to_cmd_ms`` and, for planned
steps, ``planner_effective_samples``) and exits 0 after ``episodes`` episodes. What the
demo and the system tests use instead of a scenario file;
``adnode eval sphero`` records its Table 4 episodes with it (``tolerance_m`` 0: every episode
runs to ``max_steps``; on hardware ``topic`` /robot/odom, the camera's estimate, as there is no
ground truth).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rclpy.node import Node

from adnode_ros.control.episodes import EpisodeTracker
from adnode_ros.control.tasks import goal_distance, goal_reached
from adnode_ros.node_support import rclpy_messages as conv
from adnode_ros.node_support.parameters import declare_settings, reject_unknown_parameters
from adnode_ros.node_support.runtime import LOCKSTEP_QOS, run_node
from adnode_ros.robots import get_robot
from adnode_ros.settings import setting

NOT_REACHED = -1
PLANNER = "mppi_planner"
#: Per-step planner diagnostics recorded (value key -> npz name).
PLANNER_TIMINGS = {"compute_ms": "planner_compute_ms", "odom_to_cmd_ms": "planner_odom_to_cmd_ms",
                   "effective_samples": "planner_effective_samples"}


@dataclass(frozen=True)
class GoalMonitorSettings:
    """What counts as reaching the goal, and how many episodes to watch."""

    robot: str = setting("diffdrive", "platform: diffdrive | sphero | quadrotor | msd")
    goal: tuple[float, ...] = setting((0.0, 0.0), "goal position (the state's leading "
                                      "components: [x, y] diff-drive and sphero), m")
    tolerance_m: float = setting(0.01, "success when the position is this close to the goal, "
                                 "m; 0 = never (every episode runs to max_steps)")
    topic: str = setting("/sim/ground_truth", "odometry topic the runs are decided and recorded "
                         "from (/robot/odom on hardware)")
    max_steps: int = setting(150, "control steps per episode before it counts as failed")
    episodes: int = setting(1, "episodes to decide before exiting")
    record_path: str = setting("", "write the runs here (.npz) when done; empty = nowhere")
    bounds: tuple[float, ...] = setting((), "[x_min, x_max, y_min, y_max] (m) of the surface the "
                                        "robot must stay on: a position outside decides the "
                                        "episode (left the table); empty = no bounds")

    def __post_init__(self) -> None:
        if self.tolerance_m < 0.0 or self.max_steps < 1 or self.episodes < 1:
            raise ValueError(f"tolerance_m must be >= 0, max_steps and episodes >= 1, got "
                             f"{self.tolerance_m}, {self.max_steps} and {self.episodes}")
        if self.bounds and not (len(self.bounds) == 4 and self.bounds[0] < self.bounds[1]
                                and self.bounds[2] < self.bounds[3]):
            raise ValueError(f"bounds must be [x_min, x_max, y_min, y_max] with x_min < x_max "
                             f"and y_min < y_max, got {list(self.bounds)}")

    def outside(self, state: np.ndarray) -> bool:
        """Whether the position of ``state`` lies outside ``bounds`` (never without them)."""
        if not self.bounds:
            return False
        x0, x1, y0, y1 = self.bounds
        return not (x0 <= state[0] <= x1 and y0 <= state[1] <= y1)


class GoalMonitor(Node):
    """Decides goal runs from ground truth (see module docstring)."""

    def __init__(self, **node_kwargs) -> None:
        super().__init__("goal_monitor", **node_kwargs)
        self.settings = declare_settings(self, GoalMonitorSettings)
        reject_unknown_parameters(self)
        self.spec = get_robot(self.settings.robot)
        self.goal = np.asarray(self.settings.goal, dtype=float)
        self.episodes = EpisodeTracker(self.spec.dt)
        self.stamps: list[list[int]] = []
        self.states: list[list[np.ndarray]] = []
        self.reached: list[int] = []
        self.decided = 0
        self.timings: dict[str, list[float]] = {k: [] for k in PLANNER_TIMINGS}
        self.create_subscription(Odometry, self.settings.topic, self._on_truth, LOCKSTEP_QOS)
        self.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics,
                                 LOCKSTEP_QOS)

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            if status.name != PLANNER or "stamp_ns" not in values:
                continue   # only the planner's per-step reports
            for key, samples in self.timings.items():
                if key in values:
                    samples.append(float(values[key]))

    def _on_truth(self, msg: Odometry) -> None:
        stamp = conv.stamp_ns(msg.header.stamp)
        if self.episodes.latest_ns is not None and stamp <= self.episodes.latest_ns:
            return   # a lock-step re-publish
        if self.episodes.observe(stamp):
            self.stamps.append([])
            self.states.append([])
            self.reached.append(NOT_REACHED)
        episode = len(self.stamps) - 1
        state = conv.state_from_odometry(self.spec, msg)
        self.stamps[episode].append(stamp)
        self.states[episode].append(state)
        if episode < self.decided:
            return   # decided already; keep recording until the next episode starts
        step = self.episodes.steps(stamp)
        if goal_reached(goal_distance(state, self.goal), self.settings.tolerance_m):
            self.reached[episode] = step
            self._decide(episode, f"reached the goal at step {step}")
        elif self.settings.outside(state):
            self._decide(episode, f"left the table at step {step}")
        elif step >= self.settings.max_steps:
            self._decide(episode, f"step limit {self.settings.max_steps}, closest "
                         f"{1e3 * self._closest(episode):.1f} mm")

    def _closest(self, episode: int) -> float:
        return float(np.min(goal_distance(np.array(self.states[episode]), self.goal)))

    def _decide(self, episode: int, why: str) -> None:
        self.decided = episode + 1
        self.get_logger().info(f"episode {episode}: {why}")
        if self.decided >= self.settings.episodes:
            self._write()
            rclpy.try_shutdown()

    def _write(self) -> None:
        if not self.settings.record_path:
            return
        arrays = {"reached_step": np.array(self.reached, dtype=int),
                  **{PLANNER_TIMINGS[k]: np.array(v) for k, v in self.timings.items()}}
        for e, (stamps, states) in enumerate(zip(self.stamps, self.states)):
            arrays[f"stamps_ns_{e}"] = np.array(stamps, dtype=np.int64)
            arrays[f"states_{e}"] = np.array(states)
        np.savez(self.settings.record_path, **arrays)


def main(args=None) -> int:
    """Entry point of the ``goal_monitor`` executable."""
    return run_node(GoalMonitor, args)


if __name__ == "__main__":
    sys.exit(main())
